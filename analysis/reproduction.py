"""REPRODUCTION.md: the thesis's claims C1 to C5 against the reproduction study's data.

    sweep reproduction [--results results/reproduction] [--out REPRODUCTION.md] [--check]

(the command: launcher.commands.reproduction; here: Study.load and render).

The study is the four sweep files of sweeps/reproduction/ (run with `--results
results/reproduction`) and the toy example (`sweep toy --out results/reproduction/toy`);
their run files are committed. This module reads them (and the thesis's numbers in
results/thesis/) and writes the document, every number in it computed here from those
files, and its figures as PNG files under results/reproduction/figures/. `--check`
rebuilds the text and exits 1 if the committed document differs (the test suite does
this, so the document cannot drift from the data).

Conventions (the same in every section):
- A run's score is the mean of its last five evaluations (agents.schema.score); a cell's
  score is the mean over its seeds. Only finished runs count.
- Intervals are 95% percentile bootstrap intervals over seeds (BOOTSTRAP_REPS replicates,
  seeded): for means over runs, and for effects and importances by resampling the seeds
  within each cell; rliable's stratified bootstrap (analysis.stats) for IQMs. The figures'
  bands are Student-t intervals (analysis.figures).
- "Small delta" is delta in SMALL_DELTA, "large delta" is delta in LARGE_DELTA; the delta
  effect is the mean over the large-delta cells minus the mean over the small-delta cells,
  every beta_UB of the grid weighted the same.
- Exploration diagnostics of a run (share of actions at the bounds, share of states whose
  step the KL bound limited, the KL used, NGOAC's beta) are means over its epochs after
  the warm-up (the epochs that explore with the strategy).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from agents.schema import HIST_EDGES, RunFileError

from . import figures
from . import intervals
from . import sensitivity
from . import stats
from . import tables
from .load import THESIS_DIR, NotAResultsFolder, Results, load
from .names import ALGORITHM_COLORS, algorithm_name, fmt_value

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "results" / "reproduction"
DOCUMENT = ROOT / "REPRODUCTION.md"
FIGURES = "figures"  # under the results folder
SWEEPS = dict(
    calibration="calibration", grid="c2-grid", benchmark="c4-benchmark", replay="c5-replay", beta_max="ngoac-beta-max"
)
TOY = "toy"

BOOTSTRAP_REPS = 2000
SEED = 0
SMALL_DELTA = (0.1, 1.0)
LARGE_DELTA = (100.0, 200.0, 1000.0)
SOLVED = tables.CARTPOLE_SOLVED  # the evaluation return that counts as solved (the bar)
# The calibration's bars (issue 18): plain SAC solves in at least 9 of 10 seeds, at a cost of at
# most ~90 s of one core where the `grid` preset took 35 s: that ratio, on whatever machine ran it.
CALIBRATION_SOLVED = 9 / 10
CALIBRATION_COST = 90.0 / 35.0
CALIBRATION_KNOBS = ("epochs", "updates_per_step", "hidden", "batch_size", "lr_actor", "lr_critic", "n_mc")
AT_BOUND = 0.95  # agents.schema.BOUND_THRESHOLD, restated for the text
DIAGNOSTICS = ("bound_fraction", "binding_fraction", "kl", "ls_step", "mean_shift")
PER_RUN = ("auc", "solved_at", "wall") + DIAGNOSTICS  # what Study adds to a run's row


# ----------------------------------------------------------------------------- data
@dataclass
class Study:
    """The study's results, one Results per sweep (None where a sweep has no run yet)."""

    path: Path
    sweeps: dict[str, Results | None]
    thesis: Results
    toy: pd.DataFrame | None
    per_run: pd.DataFrame = field(default=None, repr=False)

    @classmethod
    def load(cls, path: Path, thesis: Path = THESIS_DIR) -> "Study":
        path = Path(path)
        if not path.is_dir():
            raise NotAResultsFolder(f"{path}: no such results folder (run the sweeps of sweeps/reproduction/ first)")
        sweeps = {}
        for key, name in SWEEPS.items():
            folder = path / name
            sweeps[key] = load(folder) if folder.is_dir() else None
        toy_csv = path / TOY / "toy.csv"
        study = cls(path, sweeps, load(thesis), pd.read_csv(toy_csv) if toy_csv.is_file() else None)
        study.per_run = study._per_run()
        return study

    def partial(self, *keys: str) -> str:
        """A sentence saying how much of these sweeps has finished, if not all of it."""
        missing = []
        for key in keys:
            res = self.sweeps.get(key)
            planned = 0 if res is None else len(res.runs)
            done = len(self.runs(key))
            if res is None or done < planned:
                missing.append(f"{done} of {planned or 'its'} runs of {SWEEPS[key]}")
        return f" Preliminary: only {', '.join(missing)} have finished." if missing else ""

    def runs(self, key: str, **where) -> pd.DataFrame:
        """The finished, scored runs of one sweep (with their exploration diagnostics)."""
        res = self.sweeps.get(key)
        if res is None:
            return self.per_run.iloc[0:0]
        sel = self.per_run[self.per_run["sweep"] == SWEEPS[key]]
        for col, value in where.items():
            sel = sel[sel[col].isin(value)] if isinstance(value, (list, tuple)) else sel[sel[col] == value]
        return sel

    def _per_run(self) -> pd.DataFrame:
        """One row per finished run of every sweep: the run's columns, `auc` (the mean of all its
        evaluations), `solved_at` (env steps of its first evaluation >= SOLVED; NaN if never),
        `wall` (its training seconds) and its exploration diagnostics after the warm-up."""
        frames = []
        for res in self.sweeps.values():
            if res is None:
                continue
            runs = res.runs[(res.runs["status"] == "finished") & res.runs["score"].notna()]
            if runs.empty:
                continue
            m = res.metrics[res.metrics["run"].isin(list(runs["run"]))]
            m = m.assign(run=m["run"].astype(str))
            evals = m.dropna(subset=["eval_return"])
            solved = evals[evals["eval_return"] >= SOLVED].groupby("run")["env_steps"].min()
            explore = m.dropna(subset=["kl"]).groupby("run")[list(DIAGNOSTICS)].mean()
            extra = pd.DataFrame(
                {
                    "auc": evals.groupby("run")["eval_return"].mean(),
                    "solved_at": solved,
                    "wall": m.groupby("run")["wall_seconds"].max(),
                }
            ).join(explore)
            frames.append(runs.join(extra, on="run"))
        if not frames:
            raise RunFileError(
                f"{self.path}: no finished runs in any of the study's sweeps ({', '.join(SWEEPS.values())})"
            )
        return pd.concat(frames, ignore_index=True)


# ----------------------------------------------------------------------------- statistics
def mean_interval(x, reps: int = BOOTSTRAP_REPS, seed: int = SEED) -> tuple[float, float, float]:
    """Mean and 95% percentile bootstrap interval over the values (NaN interval for fewer than
    two). Unlike a t-interval it stays inside the values' range (returns lie in [-2, 499])."""
    x = np.asarray(x, float)
    x = x[~np.isnan(x)]
    if len(x) == 0:
        return np.nan, np.nan, np.nan
    if len(x) < 2:
        return float(x.mean()), np.nan, np.nan
    boot = x[np.random.default_rng(seed).integers(0, len(x), size=(reps, len(x)))].mean(1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return float(x.mean()), float(low), float(high)


def cell_bootstrap(
    runs: pd.DataFrame, keys: list[str], value: str = "score", reps: int = BOOTSTRAP_REPS, seed: int = SEED
) -> tuple[pd.DataFrame, np.ndarray]:
    """The cells of `keys` (their means of `value` over seeds, n) and (cells, reps) bootstrap
    replicates of those means, each cell's seeds resampled with replacement."""
    g = runs.dropna(subset=[value]).groupby(keys)[value]
    cells = g.agg(["mean", "count"]).reset_index().rename(columns={"count": "n"})
    rng = np.random.default_rng(seed)
    boot = (
        np.stack([s.to_numpy(float)[rng.integers(0, len(s), size=(reps, len(s)))].mean(1) for _, s in g])
        if len(cells)
        else np.empty((0, reps))
    )
    return cells, boot


def delta_effect(runs: pd.DataFrame, keys: list[str], value: str = "score") -> dict:
    """Mean over the large-delta cells minus mean over the small-delta cells of `value`, with
    its bootstrap interval; also both means. `keys` must include delta."""
    cells, boot = cell_bootstrap(runs, keys, value)
    small = cells["delta"].isin(SMALL_DELTA).to_numpy()
    large = cells["delta"].isin(LARGE_DELTA).to_numpy()
    if not small.any() or not large.any():
        return dict(small=np.nan, large=np.nan, effect=np.nan, low=np.nan, high=np.nan)
    point = cells["mean"].to_numpy()
    reps = boot[large].mean(0) - boot[small].mean(0)
    low, high = np.percentile(reps, [2.5, 97.5])
    return dict(
        small=float(point[small].mean()),
        large=float(point[large].mean()),
        effect=float(point[large].mean() - point[small].mean()),
        low=float(low),
        high=float(high),
    )


def thesis_delta_effect(thesis: Results, algorithm: str, beta_ubs) -> dict:
    cells = thesis.runs[
        (thesis.runs["algorithm"] == algorithm)
        & (thesis.runs["env"] == "cartpole")
        & thesis.runs["beta_ub"].isin(list(beta_ubs))
    ]
    small = cells[cells["delta"].isin(SMALL_DELTA)]["score"].mean()
    large = cells[cells["delta"].isin(LARGE_DELTA)]["score"].mean()
    return dict(small=small, large=large, effect=large - small)


# ----------------------------------------------------------------------------- text
def fmt(v, d: int = 1) -> str:
    """A number with d decimals for the documents (a dash for a missing one)."""
    return "–" if v is None or pd.isna(v) else f"{v:.{d}f}"


def fmt_ci(m, lo, hi, d: int = 1) -> str:
    """A mean and its interval, "m [lo, hi]"."""
    if pd.isna(m):
        return "–"
    return f"{m:.{d}f}" if pd.isna(lo) else f"{m:.{d}f} [{lo:.{d}f}, {hi:.{d}f}]"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of the rows under the header (the documents' tables)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _sign(effect: dict) -> str:
    """'falls', 'rises' or 'no clear change' for a delta effect with its interval."""
    if pd.isna(effect["effect"]):
        return "unknown (no data)"
    if effect["high"] < 0:
        return "falls"
    if effect["low"] > 0:
        return "rises"
    return "no clear change"


@dataclass
class Doc:
    """The document being written, and its figures."""

    figures_dir: Path
    document: Path
    write_figures: bool = True
    parts: list[str] = field(default_factory=list)
    verdicts: list[tuple[str, str, str]] = field(default_factory=list)

    def add(self, text: str) -> None:
        self.parts.append(text.rstrip("\n") + "\n")

    def figure(self, make, name: str, caption: str) -> None:
        """Link figures/NAME.png, relative to the document, and write it from `make()` (a
        matplotlib Figure) when writing figures."""
        path = self.figures_dir / f"{name}.png"
        if self.write_figures:
            path.parent.mkdir(parents=True, exist_ok=True)
            make().savefig(path, dpi=110, format="png")
        self.add(f"![{caption}]({_relative(path, self.document.parent)})\n\n*{caption}*\n")

    def verdict(self, claim: str, verdict: str, why: str, partial: str = "") -> None:
        """The claim's verdict, with `partial` (Study.partial) where its sweeps are unfinished."""
        self.verdicts.append((claim, verdict + (" (preliminary)" if partial else ""), why))
        self.add(f"**Verdict: {verdict}.** {why}{partial}\n")


def _relative(path: Path, start: Path) -> str:
    """`path` relative to `start`, through symbolic links as given (not resolved)."""
    return Path(os.path.relpath(os.path.abspath(path), os.path.abspath(start))).as_posix()


def render(study: Study, figures_dir: Path, document: Path = DOCUMENT, write_figures: bool = True) -> str:
    """The document's text, with links to its figures in `figures_dir`, which it writes
    there unless write_figures is false (the text is the same either way)."""
    doc = Doc(figures_dir, document, write_figures)
    body = Doc(figures_dir, document, write_figures)
    _calibration(study, body)
    _c1(study, body)
    _c2(study, body)
    _ngoac_bound(study, body)
    _c3(study, body)
    _c4(study, body)
    _c5(study, body)
    _scale(study, body)
    _cost(study, body)
    doc.add(_header(study))
    doc.add(
        markdown_table(
            ["claim", "verdict", "in one line"],
            [[c, v, w.split(". ")[0].rstrip(".") + "."] for c, v, w in body.verdicts],
        )
    )
    return "\n".join(doc.parts + body.parts)


def _header(study: Study) -> str:
    counts = []
    for key, name in SWEEPS.items():
        res = study.sweeps.get(key)
        planned = 0 if res is None else len(res.runs)
        done = len(study.runs(key))
        counts.append(f"`{name}` {done}/{planned}")
    return f"""# Reproduction: the thesis's Cartpole evidence, measured with seeds

This document is written by `sweep reproduction` from the run files committed under
`results/reproduction/` and the thesis's own numbers in `results/thesis/`; a test rebuilds
it and fails if this file differs, so every number here comes from that data. The study:

```bash
sweep run sweeps/reproduction/calibration.toml --results results/reproduction   # the baseline's calibration
sweep toy --out results/reproduction/toy                                          # C1
sweep run sweeps/reproduction/c2-grid.toml --results results/reproduction         # C2, C3
sweep run sweeps/reproduction/ngoac-beta-max.toml --results results/reproduction  # NGOAC's bound
sweep run sweeps/reproduction/c4-benchmark.toml --results results/reproduction    # C4
sweep run sweeps/reproduction/c5-replay.toml --results results/reproduction       # C5
sweep reproduction                                                                # this file
```

All runs are Cartpole at the `grid` preset (`agents/config.py`: the `laptop` preset with an
MLP of 64-64, batch 256, learning rate 1e-3 for actor and critics, 1000 epochs; the same for
every strategy), far smaller than the thesis's 512 environments, batch 4096 and 12 updates
per step. Finished runs per sweep: {", ".join(counts)}. A run's score is the mean of its last
five evaluations; a cell is the mean over its seeds; intervals are 95% (bootstrap over seeds
unless said otherwise). "Small δ" means δ ∈ {{{", ".join(fmt_value(d) for d in SMALL_DELTA)}}},
"large δ" δ ∈ {{{", ".join(fmt_value(d) for d in LARGE_DELTA)}}}. Conventions in full:
`analysis/reproduction.py`.

## Verdicts
"""


# ----------------------------------------------------------------------------- calibration
def calibration_frontier(runs: pd.DataFrame, reference: dict | None = None) -> pd.DataFrame:
    """One row per candidate preset of the calibration (plain SAC runs that differ in
    CALIBRATION_KNOBS): what it changes against `reference` (by default the value of each knob
    that most candidates share: each changes one knob of the `grid` preset), its seeds' scores in seed order, the share that solved with its Wilson
    interval, its median training seconds a run and that cost as a multiple of the
    reference's; sorted by cost."""
    knobs = [k for k in CALIBRATION_KNOBS if k in runs.columns]
    keyed = runs.assign(**{k: runs[k].map(lambda v: tuple(v) if isinstance(v, list) else v) for k in knobs})
    groups = list(keyed.groupby(knobs, sort=False))
    if not groups:
        return pd.DataFrame()
    # each candidate changes one knob of the reference, so the reference's value of a knob is
    # the one most candidates share
    candidates = pd.DataFrame([values for values, _ in groups], columns=knobs)
    reference = reference or {k: candidates[k].mode().iloc[0] for k in knobs}
    rows = []
    for values, part in groups:
        part = part.sort_values("seed")
        changed = {k: v for k, v in zip(knobs, values) if v != reference[k]}
        share, low, high = intervals.solved_share(part["score"], SOLVED)
        rows.append(
            dict(
                candidate=", ".join(f"{k} {_knob(v)}" for k, v in changed.items()) or "the `grid` preset",
                changes=changed,
                scores=part["score"].tolist(),
                seeds=len(part),
                solved=int((part["score"] >= SOLVED).sum()),
                share=share,
                low=low,
                high=high,
                seconds=float(part["wall"].median()),
            )
        )
    frame = pd.DataFrame(rows)
    base = frame.loc[frame["changes"].map(len) == 0, "seconds"]
    frame["cost"] = frame["seconds"] / (base.iloc[0] if len(base) else np.nan)
    return frame.sort_values("cost", kind="stable").reset_index(drop=True)


def _knob(v) -> str:
    return "-".join(map(str, v)) if isinstance(v, tuple) else fmt_value(v)


def calibration_choice(frontier: pd.DataFrame, seeds: int = 10) -> pd.Series | None:
    """The cheapest candidate with all `seeds` finished that meets both bars, or None."""
    ok = (
        (frontier["seeds"] >= seeds)
        & (frontier["solved"] >= CALIBRATION_SOLVED * frontier["seeds"])
        & (frontier["cost"] <= CALIBRATION_COST)
    )
    return frontier[ok].iloc[0] if ok.any() else None


def _calibration(study: Study, doc: Doc) -> None:
    doc.add("## The baseline's calibration: a preset whose SAC solves Cartpole\n")
    runs = study.runs("calibration")
    res = study.sweeps.get("calibration")
    if runs.empty or res is None:
        doc.add("No calibration run has finished yet.\n")
        return
    planned = res.runs.groupby("seed").size().size
    frontier = calibration_frontier(runs)
    doc.add(
        "Cartpole's returns are bimodal: a run either balances the pole for the whole episode (~497) or is "
        "still on the ~200 plateau at its last epoch, so a cell mean over a few seeds mostly counts the seeds "
        "that escaped. Before the study, plain SAC was run at candidate presets, each the `grid` preset with one "
        f"change, {planned} seeds each (`sweeps/reproduction/calibration.toml`). The bars: at least "
        f"{fmt(CALIBRATION_SOLVED * 10, 0)} of 10 seeds score ≥ {fmt(SOLVED, 0)}, at a cost of at most "
        f"{fmt(CALIBRATION_COST, 1)} times the `grid` preset's (the issue's ~90 s against its 35 s). Seconds are "
        "the runs' own `wall_seconds` (one torch thread, two runs at a time); the share's interval is Wilson's.\n"
    )
    rows = [
        [
            r.candidate,
            ", ".join(fmt(v, 0) for v in r.scores),
            f"{r.solved} of {r.seeds} ({fmt(r.low, 2)}–{fmt(r.high, 2)})",
            fmt(r.seconds, 0),
            fmt(r.cost, 2),
            "yes"
            if r.seeds >= planned and r.solved >= CALIBRATION_SOLVED * r.seeds and r.cost <= CALIBRATION_COST
            else "no",
        ]
        for r in frontier.itertuples()
    ]
    doc.add(
        markdown_table(
            [
                "candidate",
                "scores, seed by seed",
                f"solved (≥ {fmt(SOLVED, 0)}) [95%]",
                "median s a run",
                "cost × grid",
                "meets both bars",
            ],
            rows,
        )
    )
    choice = calibration_choice(frontier, planned)
    unfinished = frontier["seeds"] < planned
    note = (
        f" Preliminary: {int(unfinished.sum())} candidate(s) have fewer than {planned} seeds."
        if unfinished.any()
        else ""
    )
    if choice is None:
        doc.add(f"No candidate meets both bars so far.{note}\n")
    else:
        doc.add(
            f"The cheapest candidate that meets both bars: **{choice.candidate}** ({choice.solved} of "
            f"{choice.seeds} solved, {fmt(choice.cost, 2)} times the `grid` preset's cost).{note}\n"
        )


# ----------------------------------------------------------------------------- C1
def _c1(study: Study, doc: Doc) -> None:
    doc.add("## C1: the toy example (Figures 3.1, 4.1 to 4.4, 5.1)\n")
    doc.add(
        "**The thesis:** OAC's mean shift grows as √(2δ), so for large δ its tanh-squashed exploration "
        "actions sit at the action bounds; NGOAC's and OAC-RepTrick's exploration policies move toward "
        "the maximum of Q_UCB and stop there, whatever δ is. (Figures only, no numbers.)\n"
    )
    toy = study.toy
    if toy is None:
        doc.verdict("C1", "not measured", "There is no results/reproduction/toy/toy.csv (run `sweep toy`).")
        return
    piv = toy.pivot(index="delta", columns="strategy", values=["bound_fraction", "expected_q_ucb", "mu_E"])
    rows = [
        [
            fmt_value(d),
            fmt(piv.loc[d, ("mu_E", "oac")], 3),
            fmt(piv.loc[d, ("bound_fraction", "oac")], 3),
            fmt(piv.loc[d, ("expected_q_ucb", "oac")]),
            fmt(piv.loc[d, ("mu_E", "ngoac")], 3),
            fmt(piv.loc[d, ("bound_fraction", "ngoac")], 3),
            fmt(piv.loc[d, ("expected_q_ucb", "ngoac")]),
        ]
        for d in piv.index
    ]
    doc.add(
        "**Measured** (`sweep toy`, β_UB = 3, π_T = N(0, 0.3²), the maximum of Q_UCB is at tanh(a) = 0.5; "
        f"share of actions with |a| > {AT_BOUND} in closed form, E[Q_UCB] by quadrature):\n"
    )
    doc.add(
        markdown_table(
            [
                "δ",
                "OAC μ_E",
                "OAC share at bounds",
                "OAC E[Q_UCB]",
                "NGOAC μ_E",
                "NGOAC share at bounds",
                "NGOAC E[Q_UCB]",
            ],
            rows,
        )
    )
    rep = toy[toy["strategy"] == "oac_reptrick"]
    doc.add(
        f"OAC-RepTrick (no KL bound; λ = 1, 300 SGD steps): E[Q_UCB] = {fmt(rep['expected_q_ucb'].iloc[0])}, "
        f"share at the bounds {fmt(rep['bound_fraction'].iloc[0], 3)}.\n"
    )
    doc.add(f"![The toy example in tanh space]({_relative(study.path / TOY / 'toy_tanh.png', doc.document.parent)})\n")
    oac, ng = piv[("bound_fraction", "oac")], piv[("bound_fraction", "ngoac")]
    q = piv[("expected_q_ucb", "ngoac")]
    oac_bang = oac.iloc[-1] > 0.99 and oac.iloc[0] < 0.01
    ng_inside = (ng < 0.01).all()
    ng_stops = (q.iloc[-1] - q[q.index >= 10]).abs().max() < 1e-6 if (q.index >= 10).any() else False
    ok = oac_bang and ng_inside and ng_stops
    doc.verdict(
        "C1",
        "reproduced" if ok else "not reproduced",
        f"OAC's share of actions at the bounds goes from {fmt(oac.iloc[0], 3)} at δ = {fmt_value(oac.index[0])} "
        f"to {fmt(oac.iloc[-1], 3)} at δ = {fmt_value(oac.index[-1])}, while NGOAC's stays at most "
        f"{fmt(ng.max(), 3)} and its E[Q_UCB] is the same ({fmt(q.iloc[-1])}) for every δ ≥ 10: its step "
        "reaches the maximum of Q_UCB and stops.",
    )


# ----------------------------------------------------------------------------- C2
def _grid_pair(study: Study, algorithm: str) -> tuple[tables.GridTable, tables.GridTable] | None:
    ours = study.sweeps.get("grid")
    if ours is None:
        return None
    sel = ours.runs[ours.runs["algorithm"] == algorithm]
    if sel.empty:
        return None
    mine = tables.grid_table(sel, algorithm, "cartpole")
    ref = tables.grid_table(study.thesis.runs, algorithm, "cartpole")
    betas = set(mine.cells["beta_ub"])
    ref = tables.GridTable(
        ref.algorithm,
        ref.env,
        ref.param,
        ref.cells[ref.cells["beta_ub"].isin(betas)].reset_index(drop=True),
        ref.title.replace("Mean rewards", "The thesis's mean rewards"),
    )
    return mine, ref


def _c2(study: Study, doc: Doc) -> None:
    doc.add("## C2: OAC's reward falls for large δ, NGOAC's does not (Tables C.2, C.3)\n")
    runs = study.runs("grid")
    betas = sorted(runs["beta_ub"].unique()) if len(runs) else []
    effects, lines = {}, []
    for alg in ("oac", "ngoac"):
        pair = _grid_pair(study, alg)
        if pair is None:
            continue
        mine, ref = pair
        doc.add(f"### {algorithm_name(alg)}\n")
        doc.add(f"**The thesis** ({ref.title.split('(cf. ')[-1].rstrip(')')}, the β_UB rows we ran; 5 seeds):\n")
        doc.add(tables.to_markdown(ref))
        doc.add("**Measured** (mean ± standard deviation over seeds):\n")
        doc.add(tables.to_markdown(mine, std=True))
        eff = delta_effect(runs[runs["algorithm"] == alg], ["beta_ub", "delta"])
        th = thesis_delta_effect(study.thesis, alg, betas)
        effects[alg] = eff
        imp = (
            sensitivity.importance_interval(
                runs.drop(columns=list(PER_RUN)), alg, "cartpole", reps=BOOTSTRAP_REPS, seed=SEED
            )
            if _complete(runs[runs["algorithm"] == alg])
            else None
        )
        th_imp = sensitivity.importance(study.thesis.runs[study.thesis.runs["beta_ub"].isin(betas)], alg, "cartpole")
        lines.append(
            [
                algorithm_name(alg),
                fmt(th["small"]),
                fmt(th["large"]),
                fmt(th["effect"]),
                fmt(eff["small"]),
                fmt(eff["large"]),
                fmt_ci(eff["effect"], eff["low"], eff["high"]),
                fmt(th_imp["delta"], 2),
                "–" if imp is None else fmt_ci(*imp.loc["delta", ["estimate", "low", "high"]], d=2),
            ]
        )
    if not effects:
        doc.verdict("C2", "not measured", "The c2-grid sweep has no finished runs yet.")
        return
    doc.add("### The effect of δ\n")
    doc.add(
        f"Mean score over the small-δ and the large-δ cells (every β_UB in "
        f"{{{', '.join(fmt_value(b) for b in betas)}}} weighted the same), their difference (large − small), "
        "and the fANOVA importance of δ (the share of the grid's variance of cell means explained by δ alone; "
        "analysis.sensitivity), the thesis's from its cells of the same β_UB rows:\n"
    )
    doc.add(
        markdown_table(
            [
                "strategy",
                "thesis: small δ",
                "thesis: large δ",
                "thesis: effect",
                "measured: small δ",
                "measured: large δ",
                "measured: effect [95% CI]",
                "thesis: importance of δ",
                "measured: importance of δ [95% CI]",
            ],
            lines,
        )
    )
    oac, ng = effects.get("oac"), effects.get("ngoac")
    if oac is None or ng is None or pd.isna(oac["effect"]) or pd.isna(ng["effect"]):
        doc.verdict(
            "C2", "not measured", "OAC and NGOAC need finished runs at small and at large δ.", study.partial("grid")
        )
        return
    columns = {
        (a, b): delta_effect(runs[(runs["algorithm"] == a) & (runs["beta_ub"] == b)], ["delta"])
        for a in ("oac", "ngoac")
        for b in betas
    }
    doc.add("The same effect in each β_UB column (large − small δ, [95% CI]):\n")
    doc.add(
        markdown_table(
            ["strategy"] + [f"β_UB = {fmt_value(b)}" for b in betas],
            [
                [algorithm_name(a)]
                + [
                    f"{fmt_ci(columns[(a, b)]['effect'], columns[(a, b)]['low'], columns[(a, b)]['high'])}"
                    f" ({_sign(columns[(a, b)])})"
                    for b in betas
                ]
                for a in ("oac", "ngoac")
            ],
        )
    )
    ng_columns_fall = [b for b in betas if _sign(columns[("ngoac", b)]) == "falls"]
    oac_falls = _sign(oac) == "falls"
    ng_holds = _sign(ng) != "falls" and not ng_columns_fall  # pooled and in every column
    verdict = (
        "reproduced"
        if oac_falls and ng_holds
        else "partly reproduced"
        if oac_falls or _sign(ng) != "falls"
        else "not reproduced"
    )
    parts = [
        f"OAC's score {_sign(oac)} from small to large δ ({fmt_ci(oac['effect'], oac['low'], oac['high'])})",
        f"NGOAC's: {_sign(ng)} ({fmt_ci(ng['effect'], ng['low'], ng['high'])})"
        + (
            f", but it falls in the β_UB = {', '.join(fmt_value(b) for b in ng_columns_fall)} column"
            if ng_columns_fall
            else ""
        ),
    ]
    binding = study.runs("grid", algorithm="ngoac")["binding_fraction"].mean()
    note = (
        f"NGOAC runs as Algorithm 3 (β_max = 1): its KL bound limits the step in only {fmt(100 * binding)}% of "
        "the exploration states (next section), the only ones where δ acts; the section after it lifts the cap."
        if not pd.isna(binding)
        else ""
    )
    doc.verdict("C2", verdict, "; ".join(parts) + ". " + note, study.partial("grid"))


def _complete(runs: pd.DataFrame) -> bool:
    return (
        len(runs) > 0
        and runs.groupby(["beta_ub", "delta"]).ngroups == runs["beta_ub"].nunique() * runs["delta"].nunique()
    )


# ----------------------------------------------------------------------------- NGOAC's bound
def _diag_table(runs: pd.DataFrame, value: str, rows: str, d: int, label: str | None = None) -> str:
    g = runs.groupby([rows, "delta"], sort=rows != "setting")[value].mean().unstack("delta")  # settings come ordered
    g = g[sorted(g.columns)]
    header = [(label or rows.replace("beta_ub", "β_UB")) + " \\ δ"] + [fmt_value(c) for c in g.columns]
    return markdown_table(
        header,
        [[i if isinstance(i, str) else fmt_value(i)] + [fmt(v, d) for v in r] for i, r in zip(g.index, g.to_numpy())],
    )


def _beta_max_runs(study: Study) -> pd.DataFrame:
    """NGOAC at every beta_UB of the beta-max sweep, with beta_max = 1 from the grid and the
    lifted caps from the sweep; `setting` names the (beta_UB, beta_max) pair, in order."""
    lifted = study.runs("beta_max")
    if lifted.empty:
        return lifted.assign(setting=pd.Series(dtype=str))
    capped = study.runs("grid", algorithm="ngoac", beta_ub=sorted(lifted["beta_ub"].unique()))
    both = pd.concat([capped, lifted], ignore_index=True).sort_values(["beta_ub", "beta_max", "delta"], kind="stable")
    return both.assign(
        setting=[f"β_UB {fmt_value(b)}, β_max {fmt_value(m)}" for b, m in zip(both["beta_ub"], both["beta_max"])]
    )


def _ngoac_bound(study: Study, doc: Doc) -> None:
    doc.add("## Does NGOAC's KL bound bind?\n")
    ng = study.runs("grid", algorithm="ngoac")
    if ng.empty:
        doc.add("No finished NGOAC run of the grid yet.\n")
        return
    doc.add(
        "NGOAC's line search returns the largest β ≤ β_max that keeps Σ positive definite and KL ≤ δ "
        "(Algorithm 3 starts at β = 1: β_max = 1). Where β stops at its ceiling the bound does not bind and δ "
        "cannot matter. Per cell of the grid (β_max = 1), the share of exploration states whose step the KL "
        "bound limited, and the KL(π_E ‖ π_T) actually used (means over training after the warm-up):\n"
    )
    doc.add("Share of states where the bound binds:\n")
    doc.add(_diag_table(ng, "binding_fraction", "beta_ub", 3))
    doc.add("KL used:\n")
    doc.add(_diag_table(ng, "kl", "beta_ub", 4))
    bm = _beta_max_runs(study)
    if bm.empty:
        doc.add("The ngoac-beta-max sweep has no finished runs yet.\n")
        return
    doc.add("### NGOAC with the cap lifted\n")
    doc.add(
        "With β_max = 1e3 or ∞ (∞: the KL bound alone limits the step; `sweeps/reproduction/ngoac-beta-max.toml`) "
        "the bound binds, and δ sets how far NGOAC moves. Per setting, the score (mean ± sd over seeds), the "
        "share of states where the bound binds, the KL used, and the share of exploration actions at the bounds; "
        "the rows with β_max = 1 are the grid's:\n"
    )
    g = bm.groupby(["setting", "delta"], sort=False)["score"].agg(["mean", "std"])
    cols = sorted(bm["delta"].unique())
    rows = [
        [name]
        + [
            f"{fmt(g.loc[(name, d), 'mean'])} ± {fmt(g.loc[(name, d), 'std'])}" if (name, d) in g.index else "–"
            for d in cols
        ]
        for name in bm["setting"].unique()
    ]
    doc.add("Score:\n")
    doc.add(markdown_table(["setting \\ δ"] + [fmt_value(c) for c in cols], rows))
    for value, what, d in (
        ("binding_fraction", "Share of states where the bound binds", 3),
        ("kl", "KL used", 3),
        ("bound_fraction", f"Share of exploration actions with |a| > {AT_BOUND}", 3),
    ):
        doc.add(f"{what}:\n")
        doc.add(_diag_table(bm, value, "setting", d, label="setting"))
    lines, effects = [], {}
    for name, part in bm.groupby("setting", sort=False):
        eff = delta_effect(part, ["delta"])
        effects[name] = (part["beta_max"].iloc[0], eff)
        lines.append(
            [name, fmt(eff["small"]), fmt(eff["large"]), fmt_ci(eff["effect"], eff["low"], eff["high"]), _sign(eff)]
        )
    doc.add("The effect of δ on the score (large − small):\n")
    doc.add(markdown_table(["setting", "small δ", "large δ", "effect [95% CI]", "score with δ"], lines))
    lifted = [n for n, (m, _) in effects.items() if m > 1 and not pd.isna(effects[n][1]["effect"])]
    if not lifted:
        doc.add("No lifted setting has runs at small and large δ yet.\n")
        return
    falls = [n for n in lifted if _sign(effects[n][1]) == "falls"]
    capped = [n for n, (m, e) in effects.items() if m == 1 and not pd.isna(e["effect"])]
    capped_falls = [n for n in capped if _sign(effects[n][1]) == "falls"]
    binds = bm[bm["beta_max"] > 1]["binding_fraction"].mean()
    free = bm[np.isinf(bm["beta_max"]) & bm["delta"].isin(LARGE_DELTA)]
    if len(free):
        doc.add(
            f"With β_max = ∞ and a large δ the bound binds in only {fmt(100 * free['binding_fraction'].mean())}% "
            "of the states. In the others the step reaches the Newton limit before its KL reaches δ (β at the "
            "line search's ceiling of 1e30: the mean at the maximum of Q_UCB, Σ ≈ 0; KL grows only like ½ log β "
            "in Cartpole's one action dimension), and a larger δ changes nothing more there.\n"
        )
    doc.add(
        f"**Which form of the claim the data supports.** At β_max = 1 the bound binds in "
        f"{fmt(100 * ng['binding_fraction'].mean())}% of the exploration states (over the whole grid); with the "
        f"cap lifted in {fmt(100 * binds)}%. The score falls with δ in {len(falls)} of the {len(lifted)} lifted "
        "settings"
        + (f" ({'; '.join(falls)})" if falls else "")
        + ". "
        + (
            "So where NGOAC's bound binds, a large δ harms it too: its insensitivity to δ at β_max = 1 comes from "
            "Algorithm 3's β ≤ 1 keeping the bound slack (the weak form of the claim), not from a step that stops "
            "at the maximum of Q_UCB whatever δ is (the strong form)."
            if len(falls) == len(lifted)
            else "So even where NGOAC's bound binds, a large δ does not harm it: the data supports the strong form of "
            "the claim (NGOAC's step moves toward the maximum of Q_UCB and stops there), not only the weak one (a "
            "cap that keeps the bound slack)."
            if not falls
            else "The data is mixed: it supports the strong form of the claim (a step that stops at the maximum of "
            "Q_UCB whatever δ is) in some settings and only the weak form (a cap that keeps the bound slack) in "
            "others."
        )
        + (
            f" (At β_max = 1 the score falls with δ in {len(capped_falls)} of these {len(capped)} "
            "β_UB columns too"
            + (f": {'; '.join(capped_falls)}" if capped_falls else "")
            + f"; pooled over the whole grid (C2) its score shows: "
            f"{_sign(delta_effect(ng, ['beta_ub', 'delta']))}.)"
            if capped
            else ""
        )
        + study.partial("beta_max")
        + "\n"
    )


# ----------------------------------------------------------------------------- C3 to C5
def _claim(study: Study, doc: Doc, claim: str, key: str, title: str, thesis: str) -> pd.DataFrame | None:
    """Open a claim's section: its title and what the thesis shows; the finished runs of the
    sweep `key` it is measured on, or None (and the verdict "not measured") if there are none."""
    doc.add(title)
    doc.add(thesis)
    runs = study.runs(key)
    if runs.empty:
        doc.verdict(claim, "not measured", f"The {SWEEPS[key]} sweep has no finished runs yet.")
        return None
    return runs


# ----------------------------------------------------------------------------- C3
def _c3(study: Study, doc: Doc) -> None:
    grid = _claim(
        study,
        doc,
        "C3",
        "grid",
        "## C3: OAC with large δ explores at the action bounds; NGOAC does not (Figures 5.8, 5.9)\n",
        "**The thesis:** action histograms of OAC and NGOAC on Cartpole for several δ (figures only): "
        "OAC's exploration actions pile up at ±1 for large δ, NGOAC's do not.\n",
    )
    if grid is None:
        return
    variants = [(algorithm_name(a) + " (all β_UB)", grid[grid["algorithm"] == a]) for a in ("oac", "ngoac")]
    bm = _beta_max_runs(study)
    lifted = bm[bm["beta_max"] > 1]
    for m in sorted(lifted["beta_max"].unique()):
        part = lifted[lifted["beta_max"] == m]
        betas = ", ".join(fmt_value(b) for b in sorted(part["beta_ub"].unique()))
        variants.append((f"NGOAC (β_max = {fmt_value(m)}, β_UB {betas})", part))
    deltas = sorted(grid["delta"].unique())
    rows = []
    for name, r in variants:
        cells = r.groupby("delta")["bound_fraction"]
        rows.append(
            [name] + [fmt_ci(*mean_interval(cells.get_group(d)), d=3) if d in cells.groups else "–" for d in deltas]
        )
    doc.add(
        f"**Measured:** the share of exploration actions with |a| > {AT_BOUND} (mean over training after the "
        "warm-up; mean over runs [95% bootstrap CI]):\n"
    )
    doc.add(
        markdown_table(
            ["strategy \\ δ"] + [fmt_value(d) for d in deltas],
            rows,
        )
    )
    doc.figure(
        lambda: _bound_fraction_figure(variants),
        "c3-bound-fraction",
        "Share of exploration actions at the bounds against δ (band: 95% bootstrap interval of the mean over runs)",
    )
    res = study.sweeps["grid"]
    for alg in ("oac", "ngoac"):
        sel = res.runs[(res.runs["algorithm"] == alg) & (res.runs["status"] == "finished")]
        if sel.empty:
            doc.add(f"(No finished {algorithm_name(alg)} run for its histograms yet.)\n")
            continue
        beta = 16.0 if (sel["beta_ub"] == 16).any() else sel["beta_ub"].max()
        sel = sel[sel["beta_ub"] == beta]
        doc.figure(
            lambda: figures.plot_histograms(
                sel, res.histograms, "delta", algorithm=alg, env="cartpole", beta_ub=beta, epoch="all"
            ),
            f"c3-histograms-{alg}",
            f"Action histograms of {algorithm_name(alg)}, β_UB = "
            f"{fmt_value(beta)}, seeds and all evaluations pooled (cf. Figure "
            f"{'5.8' if alg == 'oac' else '5.9'})",
        )
    oac = grid[grid["algorithm"] == "oac"].groupby("delta")["bound_fraction"].mean()
    ng = grid[grid["algorithm"] == "ngoac"].groupby("delta")["bound_fraction"].mean()
    if len(oac) < 2 or len(ng) < 2:
        doc.verdict(
            "C3",
            "not measured",
            "OAC and NGOAC need finished runs at two δ or more.",
            study.partial("grid", "beta_max"),
        )
        return
    oac_bang = len(oac) and oac.iloc[-1] > 0.5 and oac.iloc[-1] > 5 * max(oac.iloc[0], 1e-3)
    cells = grid[grid["algorithm"] == "ngoac"].groupby(["beta_ub", "delta"])["bound_fraction"].mean()
    worst = cells.idxmax()
    ng_inside = cells.max() < 0.25  # in every cell of the grid, not only pooled over beta_UB
    verdict = (
        "reproduced" if oac_bang and ng_inside else "partly reproduced" if oac_bang or ng_inside else "not reproduced"
    )
    why = (
        f"OAC's share of exploration actions at the bounds grows from {fmt(oac.iloc[0], 3)} at δ = "
        f"{fmt_value(oac.index[0])} to {fmt(oac.iloc[-1], 3)} at δ = {fmt_value(oac.index[-1])}; NGOAC's "
        f"(β_max = 1) stays between {fmt(ng.min(), 3)} and {fmt(ng.max(), 3)} over the β_UB of the grid, though "
        f"in its worst cell (β_UB = {fmt_value(worst[0])}, δ = {fmt_value(worst[1])}) it reaches "
        f"{fmt(cells.max(), 3)}."
    )
    if len(lifted):
        share = lifted.groupby("delta")["bound_fraction"].mean()
        why += f" With the cap lifted, NGOAC's share is at most {fmt(share.max(), 3)} (at δ = {fmt_value(share.idxmax())})."
    doc.verdict("C3", verdict, why, study.partial("grid", "beta_max"))


def _bound_fraction_figure(variants: list[tuple[str, pd.DataFrame]]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    styles = ["-", "-", "--", "--", ":", "-."]
    for (name, r), ls in zip(variants, styles):
        if r.empty:
            continue
        by_delta = r.assign(_i=r.groupby("delta").cumcount()).pivot(
            index="_i", columns="delta", values="bound_fraction"
        )
        mean, low, high = intervals.mean_band(by_delta.to_numpy(), seed=SEED)
        color = ALGORITHM_COLORS["oac" if name.startswith("OAC") else "ngoac"]
        ax.plot(by_delta.columns, mean, ls, marker="o", color=color, label=name)
        ax.fill_between(by_delta.columns, low, high, color=color, alpha=0.12, lw=0)
    ax.set_xscale("log")
    ax.set_xlabel("KL bound δ")
    ax.set_ylabel(f"share of exploration actions, |a| > {AT_BOUND}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return fig


# ----------------------------------------------------------------------------- C4
def _bound_share(res: Results, runs: pd.DataFrame, source: str) -> dict[str, float]:
    """Per strategy, the share of the `source` actions (agents.schema.HIST_SOURCES) in the
    histogram bins beyond AT_BOUND, over all evaluations and seeds of `runs`."""
    h = res.histograms
    h = h[(h["source"] == source) & h["run"].isin(list(runs["run"]))]
    centers = (HIST_EDGES[:-1] + HIST_EDGES[1:]) / 2
    at = np.abs(centers[h["bin"].to_numpy()]) > AT_BOUND
    algorithm = h["run"].astype(str).map(runs.set_index("run")["algorithm"])
    counts = pd.DataFrame({"algorithm": algorithm, "at": at * h["count"].to_numpy(), "all": h["count"].to_numpy()})
    g = counts.groupby("algorithm")[["at", "all"]].sum()
    return (g["at"] / g["all"]).to_dict()


def _c4(study: Study, doc: Doc) -> None:
    runs = _claim(
        study,
        doc,
        "C4",
        "benchmark",
        "## C4: SAC-Bang-Bang fails on Cartpole; NGOAC converges fastest (Figure 5.2)\n",
        "**The thesis:** learning curves of the five strategies at their best pairs (Tables 5.2, 5.3, "
        "C.1, rank 1), 5 seeds (figure only): SAC-Bang-Bang does not learn Cartpole, NGOAC reaches the "
        "top first.\n",
    )
    if runs is None:
        return
    res = study.sweeps["benchmark"]
    algs = [a for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang") if (runs["algorithm"] == a).any()]
    iqm = stats.interval_estimates(
        {a: runs.loc[runs["algorithm"] == a, "score"].to_numpy() for a in algs},
        stats.iqm,
        reps=BOOTSTRAP_REPS,
        seed=SEED,
    )
    at_bounds = _bound_share(res, runs, "evaluation")
    rows = []
    for a in algs:
        r = runs[runs["algorithm"] == a]
        solved = r["solved_at"].dropna()
        rows.append(
            [
                algorithm_name(a),
                len(r),
                fmt_ci(*mean_interval(r["score"])),
                fmt_ci(*iqm.loc[a, ["estimate", "low", "high"]]),
                fmt_ci(*mean_interval(r["auc"])),
                f"{len(solved)}/{len(r)}",
                fmt(solved.median() / 1e3, 0) + "k" if len(solved) else "–",
                fmt(at_bounds.get(a), 3),
                fmt(r["bound_fraction"].mean(), 3),
            ]
        )
    doc.add(
        f"**Measured:** score, its IQM (stratified bootstrap), the mean of all evaluations of a run (the area "
        f"under its learning curve: higher is faster), the runs whose evaluation reached {fmt(SOLVED, 0)} with "
        f"the median environment steps they took, and the share of actions with |a| > {AT_BOUND} of the "
        "deterministic evaluation policy tanh(μ) (all evaluations, seeds pooled) and of the exploration:\n"
    )
    doc.add(
        markdown_table(
            [
                "strategy",
                "runs",
                "score [95% CI]",
                "IQM [95% CI]",
                "mean of all evaluations [95% CI]",
                f"reached {fmt(SOLVED, 0)}",
                "median steps to it",
                "evaluation actions at the bounds",
                "exploration actions at the bounds",
            ],
            rows,
        )
    )
    if "sac" in algs:
        sac = runs[runs["algorithm"] == "sac"]["score"]
        doc.add(
            f"Plain SAC scores at least {fmt(SOLVED, 0)} in {int((sac >= SOLVED).sum())} of {len(sac)} seeds at the "
            f"`grid` preset (its bar: 4 of 5); its scores: {', '.join(fmt(v) for v in sac)}.\n"
        )
    doc.figure(
        lambda: figures.plot_curves(res.runs, res.metrics, "algorithm"),
        "c4-curves",
        "Evaluation return of the five strategies at their best pairs on Cartpole "
        f"(mean over seeds; {figures.BAND}; cf. Figure 5.2)",
    )
    diffs = {}
    if "ngoac" in algs:
        cells, boot = cell_bootstrap(runs, ["algorithm"], "auc")
        idx = {a: i for i, a in enumerate(cells["algorithm"])}
        for a in algs:
            if a != "ngoac":
                d = boot[idx["ngoac"]] - boot[idx[a]]
                diffs[a] = (
                    float(cells["mean"].iloc[idx["ngoac"]] - cells["mean"].iloc[idx[a]]),
                    *np.percentile(d, [2.5, 97.5]),
                )
        doc.add(
            "NGOAC's mean of all evaluations minus each other strategy's [95% bootstrap CI]: "
            + ", ".join(f"{algorithm_name(a)} {fmt_ci(*v)}" for a, v in diffs.items())
            + ".\n"
        )
    bang_fails = "sac_bangbang" in algs and "sac" in algs and iqm.loc["sac_bangbang", "high"] < iqm.loc["sac", "low"]
    ng_fastest = bool(diffs) and all(v[1] > 0 for v in diffs.values())
    ng_first = bool(diffs) and all(v[0] > 0 for v in diffs.values())
    verdict = (
        "reproduced"
        if bang_fails and ng_fastest
        else "partly reproduced"
        if bang_fails or ng_fastest
        else "not reproduced"
    )
    why = []
    if "sac_bangbang" in algs:
        why.append(
            f"SAC-Bang-Bang {'fails' if bang_fails else 'does not fail'}: its IQM is "
            f"{fmt_ci(*iqm.loc['sac_bangbang', ['estimate', 'low', 'high']])} against SAC's "
            f"{fmt_ci(*iqm.loc['sac', ['estimate', 'low', 'high']])}"
            if "sac" in algs
            else ""
        )
    if diffs:
        why.append(
            "NGOAC is the fastest learner with confidence"
            if ng_fastest
            else "NGOAC has the highest mean of all evaluations but not with confidence"
            if ng_first
            else "NGOAC is not the fastest learner"
        )
    doc.verdict("C4", verdict, "; ".join(w for w in why if w) + ".", study.partial("benchmark"))
    if "sac_bangbang" in algs and not bang_fails:
        bang = runs[runs["algorithm"] == "sac_bangbang"]
        solved = runs.dropna(subset=["solved_at"]).groupby("algorithm")["solved_at"].median()
        first = solved.idxmin() if len(solved) else None
        doc.add(
            f"**Why SAC-Bang-Bang does not fail here.** Its exploration is bang-bang as eq. 5.3 says (a share of "
            f"{fmt(bang['bound_fraction'].mean(), 3)} of its exploration actions at the bounds), so its critics "
            "learn from a = ±1 only; yet the deterministic policy tanh(μ) that SAC's actor learns from them keeps "
            f"{fmt(100 * (1 - at_bounds.get('sac_bangbang', np.nan)))}% of its evaluation actions inside. "
            + (
                f"It is even the first to reach {fmt(SOLVED, 0)} (median {fmt(solved['sac_bangbang'] / 1e3, 0)}k "
                "environment steps): full-force pushes seem to cover Cartpole's states faster than Gaussian noise. "
                if first == "sac_bangbang"
                else ""
            )
            + 'The thesis does not say why its SAC-Bang-Bang failed; its scale (see "Where the claims may depend on scale") is one '
            "difference we could not test on CPUs.\n"
        )


# ----------------------------------------------------------------------------- C5
def _c5(study: Study, doc: Doc) -> None:
    runs = _claim(
        study,
        doc,
        "C5",
        "replay",
        "## C5: the online/offline prioritized replay buffer brings no gain (Chapter 5.3)\n",
        "**The thesis:** learning curves with online fractions α ∈ {0.25, 0.5, 0.75} against uniform "
        "replay (α = 0) for OAC, NGOAC and OAC-RepTrick (Figures 5.17 to 5.19, figures only): no fraction "
        "helps.\n",
    )
    if runs is None:
        return
    rows, gains = [], {}
    for a in ("oac", "ngoac"):
        r = runs[runs["algorithm"] == a]
        if r["online_fraction"].nunique() < 2:
            continue
        by = {f: r.loc[r["online_fraction"] == f, "score"].to_numpy() for f in sorted(r["online_fraction"].unique())}
        iqm = stats.interval_estimates(by, stats.iqm, reps=BOOTSTRAP_REPS, seed=SEED)
        base, other = min(by), max(by)
        poi = stats.interval_estimates(
            {"p": (by[other], by[base])}, stats.probability_of_improvement, reps=BOOTSTRAP_REPS, seed=SEED
        ).loc["p"]
        gains[a] = poi
        for f in by:
            rows.append(
                [
                    algorithm_name(a),
                    fmt_value(f),
                    len(by[f]),
                    fmt_ci(*iqm.loc[f, ["estimate", "low", "high"]]),
                    fmt_ci(*mean_interval(r.loc[r["online_fraction"] == f, "auc"])),
                    fmt_ci(poi["estimate"], poi["low"], poi["high"], 2) if f == other else "",
                ]
            )
    if not gains:
        doc.verdict("C5", "not measured", "The c5-replay sweep has no strategy with both fractions finished yet.")
        return
    doc.add(
        "**Measured:** IQM of the score (stratified bootstrap), the mean of all evaluations, and the "
        "probability that a run with α = 0.5 scores higher than one with α = 0 [95% CI]:\n"
    )
    doc.add(
        markdown_table(
            [
                "strategy",
                "online fraction α",
                "runs",
                "IQM of the score [95% CI]",
                "mean of all evaluations [95% CI]",
                "P(α = 0.5 beats α = 0)",
            ],
            rows,
        )
    )
    res = study.sweeps["replay"]
    doc.figure(
        lambda: figures.plot_curves(res.runs, res.metrics, "online_fraction", panels="algorithm"),
        "c5-curves",
        "Evaluation return with uniform replay (α = 0) and half of each batch from the "
        f"newest transitions (α = 0.5), mean over seeds; {figures.BAND}",
    )
    helped = [a for a, p in gains.items() if p["low"] > 0.5]
    verdict = "reproduced" if not helped else "partly reproduced" if len(helped) < len(gains) else "not reproduced"
    doc.verdict(
        "C5",
        verdict,
        (
            "No strategy gains from the online fraction with confidence"
            if not helped
            else "The online fraction helps " + " and ".join(algorithm_name(a) for a in helped)
        )
        + " ("
        + ", ".join(
            f"{algorithm_name(a)}: P = {fmt_ci(p['estimate'], p['low'], p['high'], 2)}" for a, p in gains.items()
        )
        + "); with 3 seeds, only a large gain would show.",
        study.partial("replay"),
    )


# ----------------------------------------------------------------------------- scale
# The thesis's Cartpole runs (Tables B.1 and B.2): environments, vectorized steps per epoch,
# updates per step, batch, epochs, hidden layers (rl_games' network).
THESIS_SCALE = dict(num_envs=512, n_steps=8, updates_per_step=12, batch_size=4096, epochs=1000, hidden=(512, 256))


def _scale(study: Study, doc: Doc) -> None:
    doc.add("## Where the claims may depend on scale\n")
    r = study.per_run
    if r.empty:
        return
    first = r.iloc[0]
    ours = {k: first[k] for k in THESIS_SCALE}
    hidden = tuple(ours["hidden"]) if not isinstance(ours["hidden"], str) else ours["hidden"]

    def numbers(c) -> tuple[float, float, float]:
        steps = c["epochs"] * c["n_steps"] * c["num_envs"]
        updates = c["epochs"] * c["n_steps"] * c["updates_per_step"]
        return steps, updates, updates * c["batch_size"]

    o, t = numbers(ours), numbers(THESIS_SCALE)
    uniform = all(
        r[k].astype(str).nunique() == 1
        for k in ("num_envs", "n_steps", "updates_per_step", "batch_size", "epochs", "hidden")
    )
    doc.add(
        markdown_table(
            [
                "per run",
                "this study" + ("" if uniform else " (first run)"),
                "the thesis (Tables B.1, B.2)",
                "thesis / ours",
            ],
            [
                ["environment steps", f"{o[0]:,.0f}", f"{t[0]:,.0f}", fmt(t[0] / o[0])],
                ["gradient updates (warm-up included)", f"{o[1]:,.0f}", f"{t[1]:,.0f}", fmt(t[1] / o[1])],
                ["transitions drawn by the updates", f"{o[2]:,.0f}", f"{t[2]:,.0f}", fmt(t[2] / o[2])],
                ["hidden layers", "-".join(str(h) for h in hidden), "-".join(map(str, THESIS_SCALE["hidden"])), ""],
            ],
        )
    )
    doc.add(
        "The reward is the thesis's (Isaac Gym's Cartpole, erratum 6: at most 499 per episode here), so scores "
        "are in the same units; what differs is how much each agent learns from. The C4 claims are about "
        "learning speed, which depends on that scale most; the δ effects of C2 and C3 come from the geometry of "
        "the exploration step (OAC's shift of √(2δ) in Σ-norm), which does not.\n"
    )


# ----------------------------------------------------------------------------- cost
def _cost(study: Study, doc: Doc) -> None:
    doc.add("## What the study cost\n")
    r = study.per_run
    g = r.groupby("algorithm")["wall"]
    rows = [
        [algorithm_name(a), int(g.get_group(a).count()), fmt(g.get_group(a).median()), fmt(g.get_group(a).max())]
        for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang")
        if a in g.groups
    ]
    doc.add(
        "Training seconds per run (one torch thread, two runs at a time on this 2-core machine), from the "
        "runs' own `wall_seconds`:\n"
    )
    doc.add(markdown_table(["strategy", "runs", "median s", "max s"], rows))
    doc.add(f"In all {len(r)} finished runs took {fmt(r['wall'].sum() / 3600, 2)} core-hours.\n")
