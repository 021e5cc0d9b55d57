"""Every table and figure that a results folder allows, in one folder with an index page
(Report; the command `sweep report` is launcher.commands.report).

Per sweep folder it writes, where the runs allow: the grid tables (Tables C.2 to C.10)
and best-pair tables (5.2, 5.3, C.1) as Markdown, LaTeX and CSV; reward curves for each
delta, lambda and beta_UB (Figures 5.5, 5.7, 5.11, 5.13, C.1 to C.10); sensitivity plots
(5.6, 5.10, 5.12, 5.14 to 5.16); action histograms (5.8, 5.9, C.6); the benchmark of all
strategies (5.2 to 5.4) and the prioritized-replay study (5.17 to 5.19, D.1 to D.3), as
PNG and PDF. A "Sensitivity" section per sweep of grids gives the fANOVA importance of δ
or λ and of β_UB and the share of cells near the best cell (analysis.sensitivity), in a
table, two figures and a paragraph of plain words; a "Statistics" section per benchmark
sweep gives IQMs with stratified bootstrap CIs, the probability of improvement of NGOAC
over each strategy and performance profiles (analysis.stats, after Agarwal et al. 2021).
DIR/index.md shows them all and lists what was skipped and why (a figure with nothing to
plot says so, checked before matplotlib is called); DIR/index.html is the same page for a
browser (relative links only, no JavaScript: the folder reads after a copy off a cluster). Tables and figures count the runs of
`statuses` (finished only, by default); cells short of seeds are marked †. Given the
thesis's reference, each grid and best-pair table gets the thesis's table beside it and the
difference (reproduced − thesis).

Results loaded with strict=False may hold unreadable files (Results.broken): every readable
run is reported, and the unreadable files are listed (file, what is wrong, what to do:
usually `sweep run FILE --retry-failed`, which trains the run again) in index.md under
"Unreadable run files"; a finished run that lost its metrics is "damaged" and, like a failed
run, counts in no table.
"""

from __future__ import annotations

import datetime
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from agents.schema import RunFileError

from . import figures, inference, sensitivity, stats, tables
from .load import Results
from .names import GRID_PARAM, algorithm_name, env_name, fmt_value, param_label, sort_key_algorithm, sort_key_env

ERRATUM_7 = (
    "**The environments differ in reward scale (erratum 7).** The thesis ran Isaac Gym's Cartpole, Ant and "
    "Humanoid; this platform's Ant and Humanoid are Gymnasium's MuJoCo tasks (different observations, "
    "rewards and episode lengths) and its Cartpole reimplements the Isaac Gym reward (erratum 6). Compare "
    "patterns (which δ, λ and β_UB work, how the reward falls with δ), not the numbers: a difference "
    "below is reproduced − thesis in each environment's own reward units."
)

UNFINISHED = ("finished", "running", "interrupted")
# The statistics need this many scored runs of every strategy in every environment.
MIN_RUNS = 3
BOOTSTRAP_REPS = 2000
# Grid families drawn together: OAC beside NGOAC over delta (Figures 5.11, 5.13), RepTrick alone over lambda.
FAMILIES = {"delta": ("oac", "ngoac"), "lambda_": ("oac_reptrick",)}


class Skip(Exception):
    """An output the data does not allow; the message says why."""


def resolve_target(target: str | Path, results: str | Path = "results", name: str | None = None) -> Path:
    """A results folder as given, or <results>/<name>/ of a sweep TOML file (its `name` key,
    or `name`: a `--set name=...` override)."""
    p = Path(target)
    if p.suffix == ".toml" and name:
        return Path(results) / name
    if p.suffix == ".toml":
        try:
            with open(p, "rb") as f:
                name = tomllib.load(f).get("name")
        except FileNotFoundError:
            raise RunFileError(f"{p}: no such sweep file") from None
        except tomllib.TOMLDecodeError as e:
            raise RunFileError(f"{p}: not valid TOML ({e})") from None
        if not name or not isinstance(name, str):
            raise RunFileError(f"{p}: no `name` key (the sweep's results folder is {Path(results)}/<name>/)")
        return Path(results) / name
    return p


# ----------------------------------------------------------------------------- the report
@dataclass
class _Item:
    name: str
    section: str
    make: Callable[[], str]


@dataclass
class Report:
    res: Results
    out: Path
    thesis: Results | None = None
    statuses: tuple = tables.FINISHED
    std: bool = False
    seeds: bool = False
    figures: bool = True
    items: list = field(default_factory=list)
    sections: dict = field(default_factory=dict)
    skipped: list = field(default_factory=list)
    files: list = field(default_factory=list)
    n_tables: int = 0
    n_figures: int = 0

    # -- writing
    def _write_table(self, table, stem: str, heading: str | None = None, level: int = 4) -> str:
        d = self.out / "tables"
        d.mkdir(parents=True, exist_ok=True)
        kw = dict(std=self.std, seeds=self.seeds) if isinstance(table, tables.GridTable) else {}
        md = tables.to_markdown(table, **kw)
        (d / f"{stem}.md").write_text(f"{table.title}\n\n{md}")
        (d / f"{stem}.tex").write_text(tables.to_latex(table, label=f"tab:{stem}", **kw))
        tables.to_csv(table, d / f"{stem}.csv")
        self.files += [d / f"{stem}.{x}" for x in ("md", "tex", "csv")]
        self.n_tables += 1
        links = " · ".join(f"[{x}](tables/{stem}.{x})" for x in ("md", "tex", "csv"))
        return f"{'#' * level} {heading or table.title}\n\n{md}\n{links}\n\n"

    def _write_frame(
        self, frame: pd.DataFrame, stem: str, heading: str, *, csv: pd.DataFrame | None = None, level: int = 4
    ) -> str:
        """A table of strings (index: first column) as Markdown and LaTeX, and `csv` (its numbers;
        default the table itself) as CSV, with the index as first column where it has a name."""
        d = self.out / "tables"
        d.mkdir(parents=True, exist_ok=True)
        md = _frame_markdown(frame)
        (d / f"{stem}.md").write_text(f"{heading}\n\n{md}")
        (d / f"{stem}.tex").write_text(_frame_latex(frame, heading, f"tab:{stem}"))
        numbers = csv if csv is not None else frame
        numbers.to_csv(d / f"{stem}.csv", index=numbers.index.name is not None, float_format="%.10g")
        self.files += [d / f"{stem}.{x}" for x in ("md", "tex", "csv")]
        self.n_tables += 1
        links = " · ".join(f"[{x}](tables/{stem}.{x})" for x in ("md", "tex", "csv"))
        return f"{'#' * level} {heading}\n\n{md}\n{links}\n\n"

    def _write_figure(self, fig, stem: str, heading: str) -> str:
        files = figures.save_figure(fig, self.out / "figures" / stem)
        self.files += files
        self.n_figures += 1
        return f"#### {heading}\n\n![{heading}](figures/{stem}.png)\n\n[PDF](figures/{stem}.pdf)\n"

    def add(self, name: str, section: str, make: Callable[[], str]) -> None:
        self.items.append(_Item(name, section, make))

    def skip(self, name: str, reason: str) -> None:
        self.skipped.append((name, reason))

    # -- plan and run
    def build(self, progress: bool = True) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        self._plan()
        try:
            from tqdm import tqdm

            it = tqdm(self.items, desc="report", unit="item", disable=not progress, file=sys.stderr)
        except ImportError:  # pragma: no cover
            it = self.items
        for item in it:
            try:
                md = item.make()
            except Skip as e:
                self.skip(item.name, str(e))
                continue
            self.sections.setdefault(item.section, []).append(md)
        index = self.out / "index.md"
        text = self._index()
        index.write_text(text)
        page = self.out / "index.html"
        page.write_text(html_page(text, title=f"Report: {Path(self.res.path).name}"))
        self.files += [index, page]
        return index

    def _plan(self) -> None:
        res = self.res
        if self.thesis is not None and res.reference and Path(res.path).resolve() == Path(self.thesis.path).resolve():
            self.skip("comparison with the thesis", "the results are the thesis reference itself")
            self.thesis = None
        for sweep in sorted(res.runs["sweep"].unique()):
            self._plan_sweep(sweep, res.select(sweep=sweep))

    def _plan_sweep(self, sweep: str, sres: Results) -> None:
        runs = sres.runs
        sec = "Thesis reference" if sres.reference else f"Sweep `{sweep}`"
        slug = _slug(sweep)
        fractions = sorted(runs["online_fraction"].dropna().unique()) if "online_fraction" in runs else []
        splits = [None] if len(fractions) <= 1 else fractions
        envs = sorted(runs["env"].dropna().unique(), key=sort_key_env)
        algs = sorted(runs["algorithm"].dropna().unique(), key=sort_key_algorithm)
        for frac in splits:
            fr = runs if frac is None else runs[runs["online_fraction"] == frac]
            suffix = "" if frac is None else f", α = {fmt_value(frac)}"
            fslug = slug if frac is None else f"{slug}-alpha{fmt_value(frac)}"
            units = {}  # (alg, env) -> runs of a grid
            no_grid = []
            for env in envs:
                for alg in algs:
                    unit = fr[(fr["algorithm"] == alg) & (fr["env"] == env)]
                    if unit.empty:
                        continue
                    what = f"{sweep}: grid table {algorithm_name(alg)} / {env_name(env)}{suffix}"
                    if alg not in GRID_PARAM:
                        no_grid.append((what, f"{algorithm_name(alg)} has no δ or λ to grid"))
                        continue
                    param = GRID_PARAM[alg]
                    extra = set(tables.varying_fields(unit)) - {"beta_ub", param, "online_fraction"}
                    if extra:
                        self.skip(
                            what,
                            f"the runs differ in {', '.join(sorted(extra))} beyond β_UB and "
                            f"{param_label(param)}; select them in the notebook",
                        )
                        continue
                    if unit["beta_ub"].nunique() < 2 and unit[param].nunique() < 2:
                        no_grid.append((what, f"one (β_UB, {param_label(param)}) pair only: not a grid"))
                        continue
                    units[(alg, env)] = unit
                    self.add(what, sec, self._grid_item(unit, alg, env, f"{fslug}-grid-{alg}-{env}", suffix))
            if units:
                self.skipped += no_grid
            elif no_grid:
                self.skip(
                    f"{sweep}: grid tables, best pairs and their figures{suffix}",
                    "no strategy ran a grid of β_UB × δ or λ here",
                )
            self._plan_best_pairs(sweep, sec, units, fslug, suffix)
            self._plan_sensitivity(sweep, sec, sres, units, fslug, suffix)
            if not sres.reference:
                self._plan_effects(sweep, sec, sres, units, fslug, suffix)
            if self.figures:
                self._plan_grid_figures(sweep, sec, sres, units, fslug, suffix)
        if not self.figures:
            self.skip(f"{sweep}: figures", "--tables-only")
        elif sres.reference:
            self.skip(
                f"{sweep}: reward curves, action histograms, benchmark and replay figures",
                "the thesis reference holds only its tables (no per-epoch metrics, no histograms)",
            )
        else:
            self._plan_benchmark(sweep, sec, sres, envs, slug)
            self._plan_replay(sweep, sec, sres, slug)
        if not sres.reference:
            self._plan_statistics(sweep, sec, sres, slug)

    # -- tables
    def _grid_item(self, unit, alg, env, stem, suffix):
        def make():
            t = tables.grid_table(unit, alg, env, statuses=self.statuses)
            if t.cells["n"].sum() == 0:
                raise Skip("no finished run with a score yet")
            md = self._write_table(t, stem, heading=t.title + suffix)
            if env == "cartpole" and not self.res.reference:  # bimodal returns: the share that solved too
                shares = tables.success_table(unit, alg, env, statuses=self.statuses)
                md += self._write_table(shares, f"{stem}-solved", level=5)
            if self.thesis is not None:
                md += self._compare_grid(t, stem)
            return md

        return make

    def _compare_grid(self, t: tables.GridTable, stem: str) -> str:
        try:
            ref = tables.grid_table(self.thesis.runs, t.algorithm, t.env, t.param)
        except ValueError:
            self.skip(f"thesis comparison of {t.title}", "the thesis has no such table")
            return ""
        ref = tables.GridTable(ref.algorithm, ref.env, ref.param, ref.cells, "Thesis: " + ref.title, ref.decimals)
        diff = tables.difference(t, ref, title=f"Difference (reproduced − thesis): {t.title}")
        md = self._write_table(ref, f"{stem}-thesis", level=5)
        md += self._write_table(diff, f"{stem}-diff", level=5)
        return md

    def _plan_best_pairs(self, sweep, sec, units, fslug, suffix):
        for alg in sorted({a for a, _ in units}, key=sort_key_algorithm):
            envs = sorted((e for a, e in units if a == alg), key=sort_key_env)
            runs = pd.concat([units[(alg, e)] for e in envs])

            def make(alg=alg, envs=envs, runs=runs):
                dec = 1 if self.res.reference else 2  # the thesis grids print one decimal
                bp = tables.best_pairs(runs, alg, envs=envs, statuses=self.statuses, decimals=dec)
                if bp.pairs.empty:
                    raise Skip("no finished run with a score yet")
                stem = f"{fslug}-best-{alg}"
                md = self._write_table(bp, stem, heading=bp.title + suffix)
                if self.thesis is not None:
                    try:
                        ref = tables.thesis_best_pairs(alg, self.thesis.path)
                        md += self._write_table(ref, f"{stem}-thesis", level=5)
                    except (ValueError, RunFileError) as e:
                        self.skip(f"thesis comparison of {bp.title}", str(e))
                return md

            self.add(f"{sweep}: best pairs {algorithm_name(alg)}{suffix}", sec, make)

    # -- sensitivity of grids
    def _plan_sensitivity(self, sweep, sec, sres, units, fslug, suffix):
        grids = {k: u for k, u in units.items() if k[0] in GRID_PARAM}
        if not grids:
            return
        runs = pd.concat(list(grids.values()))
        what = f"{sweep}: sensitivity (fANOVA importance and robustness){suffix}"

        def make():
            table = sensitivity.sensitivity_table(runs, statuses=self.statuses)
            for r in table[table["note"] != ""].itertuples():
                self.skip(f"{sweep}: sensitivity of {algorithm_name(r.algorithm)} / {env_name(r.env)}{suffix}", r.note)
            if (table["note"] != "").all():
                raise Skip("no grid allows an importance estimate")
            ok = table[table["note"] == ""]
            source = "the thesis's tables" if sres.reference else "these grids"
            pct = f"{sensitivity.THRESHOLD:.0%}"
            md = [
                sensitivity.describe_sensitivity(ok, source=source),
                "",
                "*Importance* is the share of the variance of a grid's cell means (over seeds) that one "
                "hyperparameter explains on its own: functional ANOVA (fANOVA, Hutter et al. 2014) with every "
                "cell of the grid weighted equally, computed exactly from the complete grid; the *interaction* "
                f"is the rest (with the seed noise of the cell means). A cell is *within {pct} of the best* "
                f"when its mean ≥ best − {sensitivity.THRESHOLD:g} × |best|; the *spread* is the standard deviation of "
                "the cell means, in reward units.",
                "",
            ]
            md.append(
                self._write_frame(
                    sensitivity.importance_frame(ok),
                    f"{fslug}-importance",
                    f"Hyperparameter importance (fANOVA){suffix}",
                    csv=table,
                )
            )
            md.append(
                self._write_frame(
                    sensitivity.robustness_frame(ok),
                    f"{fslug}-robustness",
                    f"Cells within {pct} of the best cell{suffix}",
                    csv=table,
                )
            )
            if self.figures:
                md.append(
                    self._write_figure(
                        sensitivity.plot_importance(ok), f"{fslug}-importance", f"Hyperparameter importance{suffix}"
                    )
                )
                md.append(
                    self._write_figure(
                        sensitivity.plot_robustness(runs, statuses=self.statuses),
                        f"{fslug}-robustness",
                        f"Robustness{suffix}",
                    )
                )
            return "\n".join(md) + "\n"

        self.add(what, f"Sensitivity: {sec}", make)

    def _plan_effects(self, sweep, sec, sres, units, fslug, suffix):
        """Per grid, the effect of its delta or lambda from the smallest to the largest value, paired
        by seed where the cells share seeds, with identical runs counted once (analysis.inference)."""
        if not units:
            return
        twins = inference.identical_runs(sres.metrics) if len(sres.metrics) else None
        for (alg, env), unit in units.items():
            param = GRID_PARAM[alg]
            done = unit[unit["status"].isin(self.statuses)]

            def make(done=done, param=param, alg=alg, env=env):
                table = inference.effect_table(done, param, twins=twins)
                if table.empty:
                    raise Skip(f"fewer than two {param_label(param)} values with finished runs")
                small, large = table.columns[1:3]
                shown = pd.DataFrame(
                    {
                        "β_UB": [v if v == "all" else fmt_value(v) for v in table["beta_ub"]],
                        f"{param_label(param)} {small.split()[-1]}": table[small].map(lambda v: f"{v:.1f}"),
                        f"{param_label(param)} {large.split()[-1]}": table[large].map(lambda v: f"{v:.1f}"),
                        "effect [95% CI]": [
                            f"{e:.1f} [{lo:.1f}, {hi:.1f}]" if pd.notna(lo) else f"{e:.1f}"
                            for e, lo, hi in zip(table["effect"], table["low"], table["high"])
                        ],
                        "ratio": table["ratio"].map(lambda v: f"{v:.2f}"),
                        "seeds": table["seeds"].astype(str),
                        "distinct runs": [f"{d} of {n}" for d, n in zip(table["distinct runs"], table["runs"])],
                        "method": table["method"],
                    }
                ).set_index("β_UB")
                return (
                    f"The effect of {param_label(param)} on the score, from its smallest to its largest value, per "
                    "β_UB column and pooled: seed by seed (Student-t over seeds) where the cells ran the same "
                    "seeds, else Welch; 'distinct runs' counts runs whose metrics are identical once.\n\n"
                    + self._write_frame(
                        shown,
                        f"{fslug}-effect-{alg}-{env}",
                        f"Effect of {param_label(param)}: {algorithm_name(alg)} / {env_name(env)}{suffix}",
                        csv=table,
                    )
                )

            self.add(
                f"{sweep}: effect of {param_label(param)}, {algorithm_name(alg)} / {env_name(env)}{suffix}",
                f"Sensitivity: {sec}",
                make,
            )

    # -- statistics of benchmarks
    def _plan_statistics(self, sweep, sec, sres, slug):
        runs = sres.runs
        algs = sorted(runs["algorithm"].dropna().unique(), key=sort_key_algorithm)
        if len(algs) < 2:
            return
        what = f"{sweep}: statistics over seeds and environments"
        multi = [
            a for a in algs if any(tables.varying_fields(g) for _, g in runs[runs["algorithm"] == a].groupby("env"))
        ]
        if multi:
            self.skip(
                what,
                f"{', '.join(algorithm_name(a) for a in multi)} ran several hyperparameter settings here; "
                "the statistics compare one setting per strategy",
            )
            return
        section = f"Statistics: {sec}"

        def matrix() -> stats.ScoreMatrix:
            try:
                m = stats.score_matrix(runs, statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            few = [
                f"{algorithm_name(a)} has {n} on {env_name(e)}"
                for a, ns in m.runs.items()
                for e, n in zip(m.tasks, ns)
                if n < MIN_RUNS
            ]
            if few:
                raise Skip(
                    f"too few scored runs ({'; '.join(few)}); the interval estimates need at least "
                    f"{MIN_RUNS} runs of every strategy in every environment"
                )
            return m

        def iqm_item():
            m = matrix()
            est = stats.interval_estimates(m.scores, stats.iqm, reps=BOOTSTRAP_REPS)
            envs = ", ".join(env_name(e) for e in m.tasks)
            bounds = "; ".join(f"{env_name(e)} {lo:.1f} to {hi:.1f}" for e, (lo, hi) in m.bounds.items())
            frame = pd.DataFrame(
                {
                    "IQM": [f"{r.estimate:.3f}" for r in est.itertuples()],
                    "95% CI": [f"[{r.low:.3f}, {r.high:.3f}]" for r in est.itertuples()],
                    "runs": [str(r.runs) for r in est.itertuples()],
                },
                index=pd.Index([algorithm_name(k) for k in est.index], name="strategy"),
            )
            md = [
                f"Tasks: {envs} ({len(m.tasks)} environment{'s' if len(m.tasks) > 1 else ''}); the runs of a "
                "task are its seeds. Scores are normalized per environment by min-max over all runs of this "
                f"comparison (0: the worst run of any strategy, 1: the best; raw bounds {bounds}). The "
                "interquartile mean (IQM) is the mean of the middle 50% of all runs' normalized scores; its 95% "
                f"confidence interval is the percentile interval of {BOOTSTRAP_REPS} stratified bootstrap "
                "resamples (runs drawn with replacement within each environment), as Agarwal et al. (2021, "
                '"Deep RL at the Edge of the Statistical Precipice") and their rliable library recommend.',
                "",
            ]
            md.append(
                self._write_frame(
                    frame,
                    f"{slug}-stats-iqm",
                    "Interquartile mean with 95% stratified bootstrap confidence intervals",
                    csv=est.rename_axis("algorithm"),
                )
            )
            if self.figures:
                md.append(
                    self._write_figure(
                        stats.plot_interval_estimates(est), f"{slug}-stats-iqm", "IQM of the normalized score"
                    )
                )
            return "\n".join(md) + "\n"

        def poi_item():
            m = matrix()
            if "ngoac" not in m.scores:
                raise Skip("no NGOAC runs to compare the other strategies with")
            pairs = {a: (m.scores["ngoac"], m.scores[a]) for a in m.scores if a != "ngoac"}
            est = stats.interval_estimates(pairs, stats.probability_of_improvement, reps=BOOTSTRAP_REPS)
            frame = pd.DataFrame(
                {
                    "P(NGOAC > X)": [f"{r.estimate:.3f}" for r in est.itertuples()],
                    "95% CI": [f"[{r.low:.3f}, {r.high:.3f}]" for r in est.itertuples()],
                },
                index=pd.Index([algorithm_name(k) for k in est.index], name="X"),
            )
            md = [
                "P(NGOAC > X) is the probability that a run of NGOAC scores higher than a run of X in the same "
                "environment (ties count half: the Mann-Whitney U statistic over the number of pairs), averaged "
                "over the environments; 0.5 means neither is better. It compares runs within an environment "
                "only, so it does not depend on the normalization. The 95% intervals resample the runs of both "
                "strategies independently within each environment.",
                "",
            ]
            md.append(
                self._write_frame(
                    frame,
                    f"{slug}-stats-improvement",
                    "Probability of improvement of NGOAC",
                    csv=est.drop(columns="tasks").rename_axis("other"),
                )
            )
            if self.figures:
                md.append(
                    self._write_figure(
                        stats.plot_interval_estimates(
                            est,
                            xlabel="P(NGOAC > X)",
                            reference=0.5,
                            title="Probability of improvement of NGOAC over each strategy "
                            "(95% stratified bootstrap CIs)",
                        ),
                        f"{slug}-stats-improvement",
                        "Probability of improvement of NGOAC",
                    )
                )
            return "\n".join(md) + "\n"

        def profile_item():
            m = matrix()
            prof = stats.performance_profile(m.scores, np.linspace(0, 1, 101), reps=BOOTSTRAP_REPS)
            return (
                "For each normalized score τ, the fraction of runs (all environments, each weighted equally) "
                "that score above τ, with 95% pointwise stratified bootstrap bands: a curve above another "
                "is better everywhere.\n\n"
                + self._write_figure(
                    stats.plot_performance_profiles(prof), f"{slug}-stats-profiles", "Performance profiles"
                )
            )

        self.add(f"{what}: interquartile mean", section, iqm_item)
        self.add(f"{what}: probability of improvement", section, poi_item)
        if self.figures:
            self.add(f"{what}: performance profiles", section, profile_item)

    # -- figures of grids
    def _plan_grid_figures(self, sweep, sec, sres, units, fslug, suffix):
        envs = sorted({e for _, e in units}, key=sort_key_env)
        for env in envs:
            for param, family in FAMILIES.items():
                algs = [a for a in family if (a, env) in units]
                if not algs:
                    continue
                runs = pd.concat([units[(a, env)] for a in algs])
                names = " and ".join(algorithm_name(a) for a in algs)
                fam = "-".join(algs)
                for by in (param, "beta_ub"):
                    what = f"{sweep}: reward curves of {names} / {env_name(env)} for each {param_label(by)}{suffix}"
                    if not sres.reference:
                        self.add(
                            what,
                            sec,
                            self._curves_item(
                                sres, runs, by, f"{fslug}-curves-{fam}-{env}-{_slug(by)}", what.split(": ", 1)[1]
                            ),
                        )
                    what = f"{sweep}: sensitivity of {names} / {env_name(env)} to {param_label(by)}{suffix}"
                    self.add(
                        what,
                        sec,
                        self._sensitivity_item(
                            runs, by, algs, env, f"{fslug}-sensitivity-{fam}-{env}-{_slug(by)}", what.split(": ", 1)[1]
                        ),
                    )
                for a in algs if not sres.reference else []:
                    what = f"{sweep}: action histograms of {algorithm_name(a)} / {env_name(env)}{suffix}"
                    self.add(
                        what,
                        sec,
                        self._histogram_item(
                            sres,
                            units[(a, env)],
                            a,
                            env,
                            param,
                            f"{fslug}-histograms-{a}-{env}",
                            what.split(": ", 1)[1],
                        ),
                    )

    def _to_plot(
        self, runs: pd.DataFrame, metrics: pd.DataFrame | None = None, y: str = "eval_return", scored: bool = False
    ) -> pd.DataFrame:
        """The runs a figure counts (self.statuses), or Skip in plain words where there is
        nothing to plot: checked before matplotlib is called, so no skip reason is its error.
        metrics: the runs also need a `y` value; scored: a score."""
        counted = runs[runs["status"].isin(list(self.statuses))]
        what = "finished" if self.statuses == tables.FINISHED else "finished, running or interrupted"
        if counted.empty:
            raise Skip(f"nothing to plot: no {what} run yet{_not_counted(runs, self.statuses)}")
        if scored and not counted["score"].notna().any():
            raise Skip(f"nothing to plot: no {what} run has a score yet (no evaluation)")
        if metrics is not None:
            m = metrics[metrics["run"].isin(list(counted["run"]))]
            if not m[y].notna().any():
                raise Skip(
                    "nothing to plot: no evaluation yet"
                    if y == "eval_return"
                    else f"nothing to plot: no {y} values yet"
                )
        return counted

    def _metrics_of(self, sres: Results, runs: pd.DataFrame) -> pd.DataFrame:
        if sres.reference:
            raise Skip("the thesis reference holds only the grid tables (no per-epoch metrics)")
        m = sres.metrics
        m = m[m["run"].isin(list(runs["run"]))]
        if m.empty:
            raise Skip("no per-epoch metrics (metrics.parquet) yet")
        return m

    def _curves_item(self, sres, runs, by, stem, heading):
        def make():
            self._to_plot(runs)
            m = self._metrics_of(sres, runs)
            self._to_plot(runs, m)
            try:
                fig = figures.plot_curves(runs, m, by, panels="algorithm", statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            return self._write_figure(fig, stem, heading[0].upper() + heading[1:])

        return make

    def _sensitivity_item(self, runs, by, algs, env, stem, heading):
        def make():
            self._to_plot(runs[runs[by].notna()], scored=True)
            try:
                fig = figures.plot_sensitivity(runs, by, algorithms=algs, env=env, statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            return self._write_figure(fig, stem, heading[0].upper() + heading[1:])

        return make

    def _histogram_item(self, sres, unit, alg, env, param, stem, heading):
        def make():
            if sres.reference:
                raise Skip("the thesis reference holds no action histograms")
            h = sres.select(run=list(unit["run"])).histograms
            if h.empty:
                raise Skip("no action histograms (histograms.parquet) yet")
            cells = tables.grid_table(unit, alg, env, param, statuses=self.statuses).cells.dropna(subset=["mean"])
            if cells.empty:
                raise Skip("no finished run with a score yet")
            beta = cells.sort_values("mean", ascending=False)["beta_ub"].iloc[0]
            at = self._to_plot(unit[unit["beta_ub"] == beta])
            if not h["run"].isin(list(at["run"])).any():
                raise Skip(
                    f"nothing to plot: the runs at the best {param_label('beta_ub')} = {fmt_value(beta)} "
                    "have no action histograms"
                )
            try:
                fig = figures.plot_histograms(unit, h, param, beta_ub=beta, statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            return self._write_figure(
                fig,
                stem,
                f"{heading[0].upper() + heading[1:]} at the best {param_label('beta_ub')} = {fmt_value(beta)}",
            )

        return make

    # -- benchmark and replay
    def _plan_benchmark(self, sweep, sec, sres, envs, slug):
        runs = sres.runs
        for env in envs:
            er = runs[runs["env"] == env]
            algs = sorted(er["algorithm"].dropna().unique(), key=sort_key_algorithm)
            what = f"{sweep}: performance benchmark / {env_name(env)}"
            if len(algs) < 2:
                continue
            multi = [a for a in algs if tables.varying_fields(er[er["algorithm"] == a])]
            if multi:
                self.skip(
                    what,
                    f"{', '.join(algorithm_name(a) for a in multi)} ran several hyperparameter settings "
                    "here; a benchmark needs one setting per strategy",
                )
                continue

            def make(er=er, env=env):
                self._to_plot(er)
                m = self._metrics_of(sres, er)
                self._to_plot(er, m)
                try:
                    fig = figures.plot_curves(er, m, "algorithm", statuses=self.statuses)
                except ValueError as e:
                    raise Skip(str(e)) from None
                return self._write_figure(
                    fig, f"{slug}-benchmark-{env}", f"Performance benchmark in the {env_name(env)} environment"
                )

            self.add(what, sec, make)

    def _plan_replay(self, sweep, sec, sres, slug):
        runs = sres.runs
        if "online_fraction" not in runs or runs["online_fraction"].nunique() < 2:
            return
        for alg in sorted(runs["algorithm"].dropna().unique(), key=sort_key_algorithm):
            ar = runs[runs["algorithm"] == alg]
            if ar["online_fraction"].nunique() < 2:
                continue
            what = f"{sweep}: prioritized replay study of {algorithm_name(alg)}"

            def make(ar=ar, alg=alg):
                self._to_plot(ar)
                m = self._metrics_of(sres, ar)
                self._to_plot(ar, m)
                fig = figures.plot_curves(
                    ar,
                    m,
                    "online_fraction",
                    panels="env",
                    statuses=self.statuses,
                    title=f"Reward of {algorithm_name(alg)} for different prioritized replay buffers "
                    "(α: online fraction of each batch)",
                )
                return self._write_figure(
                    fig,
                    f"{slug}-replay-{alg}",
                    f"Reward of {algorithm_name(alg)} for different prioritized replay buffers",
                )

            self.add(what, sec, make)

    # -- index and summary
    def _index(self) -> str:
        res = self.res
        now = datetime.datetime.now().isoformat(timespec="seconds")
        counted = "finished runs" if self.statuses == tables.FINISHED else "finished, running and interrupted runs"
        lines = [
            f"# Report: {res.path}",
            "",
            f"Written by `sweep report` on {now}: {self.n_tables} tables, {self.n_figures} figures. "
            f"Tables and figures count {counted}; failed runs never count. Scores are the mean of "
            "the last five evaluations of a run; a cell marked † has fewer seeds than planned.",
            "",
            "## Runs",
            "",
            _status_table(res),
            "",
        ]
        broken = {b.line for b in res.broken}
        problems = [p for p in res.problems if p not in broken]
        if problems:
            lines += [f"{len(problems)} runs or files need attention:", ""]
            lines += [f"- `{p}`" for p in problems[:50]]
            if len(problems) > 50:
                lines.append(f"- ... and {len(problems) - 50} more")
            lines.append("")
        if res.broken:
            lines += [
                "## Unreadable run files",
                "",
                f"{len(res.broken)} run files could not be read; their runs go without them (a finished run "
                "without its metrics is *damaged* and counts in no table).",
                "",
                _md_line(["file", "what is wrong", "what to do"]),
                _md_line(["---"] * 3),
            ]
            lines += [_md_line([f"`{b.file}`", b.error, b.remedy]) for b in res.broken]
            lines.append("")
        if self.thesis is not None:
            lines += [
                "## Comparison with the thesis",
                "",
                f"> {ERRATUM_7}",
                "",
                "Each grid and best-pair table below is followed by the thesis's table in the same "
                "layout and, for grids, the difference reproduced − thesis.",
                "",
            ]
        for title, parts in self.sections.items():
            lines += [f"## {title}", ""] + parts
        if self.skipped:
            lines += ["## Skipped", ""] + [f"- {n}: {r}" for n, r in self.skipped] + [""]
        return "\n".join(lines)

    def summary_text(self) -> str:
        lines = [self.res.summary(max_problems=10)]
        if self.thesis is not None:
            lines.append("Note: " + re.sub(r"\*\*", "", ERRATUM_7))
        lines.append(
            f"wrote {self.n_tables} tables and {self.n_figures} figures to {self.out} (index: {self.out / 'index.md'}, "
            f"in a browser: {self.out / 'index.html'})"
        )
        if self.skipped:
            lines.append(f"skipped {len(self.skipped)}:")
            lines += [f"  {n}: {r}" for n, r in self.skipped]
        return "\n".join(lines)


# The page's look, inline: the folder stays self-contained (no network, no JavaScript).
HTML_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.5rem; text-align: right; }
th:first-child, td:first-child { text-align: left; }
img { max-width: 100%; height: auto; }
code { background: #f4f4f4; padding: 0 0.2rem; }
blockquote { border-left: 3px solid #ccc; margin-left: 0; padding-left: 1rem; color: #444; }
"""


def html_page(markdown_text: str, title: str) -> str:
    """index.md as a page for a browser (Python-Markdown with its tables extension): the same
    tables, figures and links, all relative, so the folder reads as it is after a copy."""
    import html

    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{HTML_STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def _not_counted(runs: pd.DataFrame, statuses) -> str:
    """ " (4 unfinished, 1 failed)": the runs a figure does not count, by kind."""
    st = runs.loc[~runs["status"].isin(list(statuses)), "status"]
    kinds = {"failed": "failed", "damaged": "damaged"}
    counts = st.map(lambda s: kinds.get(s, "unfinished")).value_counts()
    parts = [f"{int(counts[k])} {k}" for k in ("unfinished", "failed", "damaged") if k in counts]
    return f" ({', '.join(parts)})" if parts else ""


def _status_table(res: Results) -> str:
    from .load import STATUSES

    counts = res.runs.groupby(["sweep", "status"]).size().unstack(fill_value=0)
    cols = [s for s in STATUSES if s in counts.columns]
    head = ["sweep", "runs" if not res.reference else "cells"] + cols
    rows = [
        [f"`{s}`", str(int(counts.loc[s].sum()))] + [str(int(counts.loc[s, c])) for c in cols] for s in counts.index
    ]
    return "\n".join(tables._md_row(r) for r in [head, ["---"] + ["---:"] * (len(head) - 1)] + rows)


def _md_line(cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def _frame_markdown(frame: pd.DataFrame) -> str:
    head = [frame.index.name or ""] + [str(c) for c in frame.columns]
    rows = [[str(i)] + [str(v) for v in r] for i, r in zip(frame.index, frame.values)]
    lines = [tables._md_row(head), tables._md_row(["---"] + ["---:"] * len(frame.columns))] + [
        tables._md_row(r) for r in rows
    ]
    return "\n".join(lines) + "\n"


def _frame_latex(frame: pd.DataFrame, caption: str, label: str) -> str:
    out = [
        r"\begin{table}[htbp]",
        r"\centering",
        r"\begin{tabular}{l" + "r" * len(frame.columns) + "}",
        r"\toprule",
        " & ".join(tables._tex(c) for c in [frame.index.name or ""] + list(frame.columns)) + r" \\",
        r"\midrule",
    ]
    out += [" & ".join(tables._tex(v) for v in [i] + list(r)) + r" \\" for i, r in zip(frame.index, frame.values)]
    out += [
        r"\bottomrule",
        r"\end{tabular}",
        rf"\caption{{{tables._tex(caption)}}}",
        rf"\label{{{label}}}",
        r"\end{table}",
    ]
    return "\n".join(out) + "\n"


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "-", str(s)).strip("-") or "results"
