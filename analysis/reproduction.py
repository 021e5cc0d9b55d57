"""REPRODUCTION.md: the thesis's claims C1 to C5 against the reproduction study's data.

    sweep reproduction [--results results/reproduction] [--out REPRODUCTION.md] [--check]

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
- Intervals are 95%: percentile bootstrap over seeds (resampling the seeds within each
  cell, BOOTSTRAP_REPS replicates, seeded) for effects and importances; Student-t over
  seeds for single means; rliable's stratified bootstrap (analysis.stats) for IQMs.
- "Small delta" is delta in SMALL_DELTA, "large delta" is delta in LARGE_DELTA; the delta
  effect is the mean over the large-delta cells minus the mean over the small-delta cells,
  every beta_UB of the grid weighted the same.
- Exploration diagnostics of a run (share of actions at the bounds, share of states whose
  step the KL bound limited, the KL used, NGOAC's beta) are means over its epochs after
  the warm-up (the epochs that explore with the strategy).
"""
from __future__ import annotations

import argparse
import difflib
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from agents.schema import RunFileError

from . import figures
from . import sensitivity
from . import stats
from . import tables
from .load import THESIS_DIR, Results, load
from .names import ALGORITHM_COLORS, algorithm_name, fmt_value

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "results" / "reproduction"
DOCUMENT = ROOT / "REPRODUCTION.md"
FIGURES = "figures"                       # under the results folder
SWEEPS = dict(grid="c2-grid", benchmark="c4-benchmark", replay="c5-replay", beta_max="ngoac-beta-max")
TOY = "toy"

BOOTSTRAP_REPS = 2000
SEED = 0
SMALL_DELTA = (0.1, 1.0)
LARGE_DELTA = (100.0, 200.0, 1000.0)
SOLVED = 450.0                            # the evaluation return that counts as solved (the bar)
AT_BOUND = 0.95                           # agents.schema.BOUND_THRESHOLD, restated for the text


# ----------------------------------------------------------------------------- command
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--results", type=Path, default=RESULTS_DIR,
                        help=f"the study's results folder (default: {RESULTS_DIR.relative_to(ROOT)})")
    parser.add_argument("--out", type=Path, default=DOCUMENT, help="the document to write (default: REPRODUCTION.md)")
    parser.add_argument("--thesis", type=Path, default=THESIS_DIR, help="the thesis's reference folder")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if the document differs from what the data gives")


def main(args: argparse.Namespace) -> int:
    try:
        study = Study.load(args.results, args.thesis)
        text = render(study, args.results / FIGURES, document=args.out, write_figures=not args.check)
    except (RunFileError, ValueError) as e:
        print(f"sweep reproduction: error: {e}", file=sys.stderr)
        return 1
    if args.check:
        old = args.out.read_text() if args.out.exists() else ""
        if old == text:
            print(f"{args.out}: up to date with {args.results}")
            return 0
        diff = difflib.unified_diff(old.splitlines(), text.splitlines(), str(args.out), "rebuilt", lineterm="", n=1)
        print("\n".join(list(diff)[:60]))
        print(f"{args.out}: differs from what {args.results} gives; rebuild it with `sweep reproduction`",
              file=sys.stderr)
        return 1
    args.out.write_text(text)
    print(f"wrote {args.out} and its figures in {args.results / FIGURES}")
    return 0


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
            raise RunFileError(f"{path}: no such results folder (run the sweeps of sweeps/reproduction/ first)")
        sweeps = {}
        for key, name in SWEEPS.items():
            folder = path / name
            sweeps[key] = load(folder) if folder.is_dir() else None
        toy_csv = path / TOY / "toy.csv"
        study = cls(path, sweeps, load(thesis), pd.read_csv(toy_csv) if toy_csv.is_file() else None)
        study.per_run = study._per_run()
        return study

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
            explore = m.dropna(subset=["kl"]).groupby("run")[
                ["bound_fraction", "binding_fraction", "kl", "ls_step", "mean_shift"]].mean()
            extra = pd.DataFrame({"auc": evals.groupby("run")["eval_return"].mean(), "solved_at": solved,
                                  "wall": m.groupby("run")["wall_seconds"].max(),
                                  "budget": m.groupby("run")["env_steps"].max()}).join(explore)
            frames.append(runs.join(extra, on="run"))
        if not frames:
            raise RunFileError(f"{self.path}: no finished runs in any of the study's sweeps ({', '.join(SWEEPS.values())})")
        return pd.concat(frames, ignore_index=True)


# ----------------------------------------------------------------------------- statistics
def t_interval(x) -> tuple[float, float, float]:
    """Mean and 95% Student-t interval over the values (NaN interval for fewer than two)."""
    x = np.asarray(x, float)
    x = x[~np.isnan(x)]
    if len(x) == 0:
        return np.nan, np.nan, np.nan
    m = float(x.mean())
    if len(x) < 2:
        return m, np.nan, np.nan
    h = float(figures.t975(len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)))
    return m, m - h, m + h


def cell_bootstrap(runs: pd.DataFrame, keys: list[str], value: str = "score", reps: int = BOOTSTRAP_REPS,
                   seed: int = SEED) -> tuple[pd.DataFrame, np.ndarray]:
    """The cells of `keys` (their means of `value` over seeds, n) and (cells, reps) bootstrap
    replicates of those means, each cell's seeds resampled with replacement."""
    g = runs.dropna(subset=[value]).groupby(keys)[value]
    cells = g.agg(["mean", "count"]).reset_index().rename(columns={"count": "n"})
    rng = np.random.default_rng(seed)
    boot = np.stack([s.to_numpy(float)[rng.integers(0, len(s), size=(reps, len(s)))].mean(1) for _, s in g]) \
        if len(cells) else np.empty((0, reps))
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
    return dict(small=float(point[small].mean()), large=float(point[large].mean()),
                effect=float(point[large].mean() - point[small].mean()), low=float(low), high=float(high))


def thesis_delta_effect(thesis: Results, algorithm: str, beta_ubs) -> dict:
    cells = thesis.runs[(thesis.runs["algorithm"] == algorithm) & (thesis.runs["env"] == "cartpole")
                        & thesis.runs["beta_ub"].isin(list(beta_ubs))]
    small = cells[cells["delta"].isin(SMALL_DELTA)]["score"].mean()
    large = cells[cells["delta"].isin(LARGE_DELTA)]["score"].mean()
    return dict(small=small, large=large, effect=large - small)


# ----------------------------------------------------------------------------- text
def _f(v, d: int = 1) -> str:
    return "–" if v is None or pd.isna(v) else f"{v:.{d}f}"


def _ci(m, lo, hi, d: int = 1) -> str:
    if pd.isna(m):
        return "–"
    return f"{m:.{d}f}" if pd.isna(lo) else f"{m:.{d}f} [{lo:.{d}f}, {hi:.{d}f}]"


def _table(header: list[str], rows: list[list[str]]) -> str:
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

    def verdict(self, claim: str, verdict: str, why: str) -> None:
        self.verdicts.append((claim, verdict, why))
        self.add(f"**Verdict: {verdict}.** {why}\n")


def _relative(path: Path, start: Path) -> str:
    return Path(os.path.relpath(path.resolve(), start.resolve())).as_posix()


def render(study: Study, figures_dir: Path, document: Path = DOCUMENT, write_figures: bool = True) -> str:
    """The document's text, with links to its figures in `figures_dir`, which it writes
    there unless write_figures is false (the text is the same either way)."""
    doc = Doc(figures_dir, document, write_figures)
    body = Doc(figures_dir, document, write_figures)
    _c1(study, body)
    _c2(study, body)
    _ngoac_bound(study, body)
    _c3(study, body)
    _c4(study, body)
    _c5(study, body)
    _cost(study, body)
    doc.add(_header(study))
    doc.add(_table(["claim", "verdict", "in one line"], [[c, v, w.split(". ")[0].rstrip(".") + "."]
                                                         for c, v, w in body.verdicts]))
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


# ----------------------------------------------------------------------------- C1
def _c1(study: Study, doc: Doc) -> None:
    doc.add("## C1: the toy example (Figures 3.1, 4.1 to 4.4, 5.1)\n")
    doc.add("**The thesis:** OAC's mean shift grows as √(2δ), so for large δ its tanh-squashed exploration "
            "actions sit at the action bounds; NGOAC's and OAC-RepTrick's exploration policies move toward "
            "the maximum of Q_UCB and stop there, whatever δ is. (Figures only, no numbers.)\n")
    toy = study.toy
    if toy is None:
        doc.verdict("C1", "not measured", "There is no results/reproduction/toy/toy.csv (run `sweep toy`).")
        return
    piv = toy.pivot(index="delta", columns="strategy", values=["bound_fraction", "expected_q_ucb", "mu_E"])
    rows = [[fmt_value(d), _f(piv.loc[d, ("mu_E", "oac")], 3), _f(piv.loc[d, ("bound_fraction", "oac")], 3),
             _f(piv.loc[d, ("expected_q_ucb", "oac")]), _f(piv.loc[d, ("mu_E", "ngoac")], 3),
             _f(piv.loc[d, ("bound_fraction", "ngoac")], 3), _f(piv.loc[d, ("expected_q_ucb", "ngoac")])]
            for d in piv.index]
    doc.add("**Measured** (`sweep toy`, β_UB = 3, π_T = N(0, 0.3²), the maximum of Q_UCB is at tanh(a) = 0.5; "
            f"share of actions with |a| > {AT_BOUND} in closed form, E[Q_UCB] by quadrature):\n")
    doc.add(_table(["δ", "OAC μ_E", f"OAC share at bounds", "OAC E[Q_UCB]", "NGOAC μ_E", "NGOAC share at bounds",
                    "NGOAC E[Q_UCB]"], rows))
    rep = toy[toy["strategy"] == "oac_reptrick"]
    doc.add(f"OAC-RepTrick (no KL bound; λ = 1, 300 SGD steps): E[Q_UCB] = {_f(rep['expected_q_ucb'].iloc[0])}, "
            f"share at the bounds {_f(rep['bound_fraction'].iloc[0], 3)}.\n")
    doc.add(f"![The toy example in tanh space]({_relative(study.path / TOY / 'toy_tanh.png', doc.document.parent)})\n")
    oac, ng = piv[("bound_fraction", "oac")], piv[("bound_fraction", "ngoac")]
    q = piv[("expected_q_ucb", "ngoac")]
    oac_bang = oac.iloc[-1] > 0.99 and oac.iloc[0] < 0.01
    ng_inside = (ng < 0.01).all()
    ng_stops = (q.iloc[-1] - q[q.index >= 10]).abs().max() < 1e-6 if (q.index >= 10).any() else False
    ok = oac_bang and ng_inside and ng_stops
    doc.verdict("C1", "reproduced" if ok else "not reproduced",
                f"OAC's share of actions at the bounds goes from {_f(oac.iloc[0], 3)} at δ = {fmt_value(oac.index[0])} "
                f"to {_f(oac.iloc[-1], 3)} at δ = {fmt_value(oac.index[-1])}, while NGOAC's stays at most "
                f"{_f(ng.max(), 3)} and its E[Q_UCB] is the same ({_f(q.iloc[-1])}) for every δ ≥ 10: its step "
                "reaches the maximum of Q_UCB and stops.")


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
    ref = tables.GridTable(ref.algorithm, ref.env, ref.param, ref.cells[ref.cells["beta_ub"].isin(betas)]
                           .reset_index(drop=True), ref.title.replace("Mean rewards", "The thesis's mean rewards"))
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
        doc.add(f"**Measured** (mean ± standard deviation over seeds):\n")
        doc.add(tables.to_markdown(mine, std=True))
        eff = delta_effect(runs[runs["algorithm"] == alg], ["beta_ub", "delta"])
        th = thesis_delta_effect(study.thesis, alg, betas)
        effects[alg] = eff
        imp = sensitivity.importance_interval(runs, alg, "cartpole", reps=BOOTSTRAP_REPS, seed=SEED) \
            if _complete(runs[runs["algorithm"] == alg]) else None
        th_imp = sensitivity.importance(study.thesis.runs[study.thesis.runs["beta_ub"].isin(betas)], alg, "cartpole")
        lines.append([algorithm_name(alg), _f(th["small"]), _f(th["large"]), _f(th["effect"]),
                      _f(eff["small"]), _f(eff["large"]), _ci(eff["effect"], eff["low"], eff["high"]),
                      _f(th_imp["delta"], 2),
                      "–" if imp is None else _ci(*imp.loc["delta", ["estimate", "low", "high"]], d=2)])
    if not effects:
        doc.verdict("C2", "not measured", "The c2-grid sweep has no finished runs yet.")
        return
    doc.add("### The effect of δ\n")
    doc.add(f"Mean score over the small-δ and the large-δ cells (every β_UB in "
            f"{{{', '.join(fmt_value(b) for b in betas)}}} weighted the same), their difference (large − small), "
            "and the fANOVA importance of δ (the share of the grid's variance of cell means explained by δ alone; "
            "analysis.sensitivity), the thesis's from its cells of the same β_UB rows:\n")
    doc.add(_table(["strategy", "thesis: small δ", "thesis: large δ", "thesis: effect", "measured: small δ",
                    "measured: large δ", "measured: effect [95% CI]", "thesis: importance of δ",
                    "measured: importance of δ [95% CI]"], lines))
    oac, ng = effects.get("oac"), effects.get("ngoac")
    oac_falls = oac is not None and _sign(oac) == "falls"
    ng_holds = ng is not None and _sign(ng) != "falls"
    verdict = "reproduced" if oac_falls and ng_holds else "partly reproduced" if oac_falls or ng_holds \
        else "not reproduced"
    parts = []
    if oac is not None:
        parts.append(f"OAC's score {_sign(oac)} from small to large δ ({_ci(oac['effect'], oac['low'], oac['high'])})")
    if ng is not None:
        parts.append(f"NGOAC's: {_sign(ng)} ({_ci(ng['effect'], ng['low'], ng['high'])})")
    doc.verdict("C2", verdict, "; ".join(parts) + ". " + _C2_NOTE)


_C2_NOTE = ("NGOAC run as Algorithm 3 (β_max = 1) barely uses its KL bound (next section), so its insensitivity "
            "to δ holds by construction there; the section after it lifts the cap.")


def _complete(runs: pd.DataFrame) -> bool:
    return len(runs) > 0 and runs.groupby(["beta_ub", "delta"]).ngroups == runs["beta_ub"].nunique() * \
        runs["delta"].nunique()


# ----------------------------------------------------------------------------- NGOAC's bound
def _diag_table(runs: pd.DataFrame, value: str, rows: str, d: int) -> str:
    g = runs.groupby([rows, "delta"])[value].mean().unstack("delta")
    header = [rows.replace("beta_ub", "β_UB").replace("beta_max", "β_max") + " \\ δ"] + [fmt_value(c) for c in g.columns]
    return _table(header, [[fmt_value(i)] + [_f(v, d) for v in r] for i, r in zip(g.index, g.to_numpy())])


def _beta_max_runs(study: Study) -> pd.DataFrame:
    """NGOAC at the beta_UB of the beta-max sweep: beta_max = 1 from the grid, the others from the sweep."""
    lifted = study.runs("beta_max")
    if lifted.empty:
        return lifted
    beta = lifted["beta_ub"].iloc[0]
    capped = study.runs("grid", algorithm="ngoac", beta_ub=beta)
    return pd.concat([capped, lifted], ignore_index=True)


def _ngoac_bound(study: Study, doc: Doc) -> None:
    doc.add("## Does NGOAC's KL bound bind?\n")
    ng = study.runs("grid", algorithm="ngoac")
    if ng.empty:
        doc.add("No finished NGOAC run of the grid yet.\n")
        return
    doc.add("NGOAC's line search returns the largest β ≤ β_max that keeps Σ positive definite and KL ≤ δ "
            "(Algorithm 3 starts at β = 1: β_max = 1). Where β stops at its ceiling the bound does not bind and δ "
            "cannot matter. Per cell of the grid (β_max = 1), the share of exploration states whose step the KL "
            "bound limited, and the KL(π_E ‖ π_T) actually used (means over training after the warm-up):\n")
    doc.add("Share of states where the bound binds:\n")
    doc.add(_diag_table(ng, "binding_fraction", "beta_ub", 3))
    doc.add("KL used:\n")
    doc.add(_diag_table(ng, "kl", "beta_ub", 4))
    bm = _beta_max_runs(study)
    if bm.empty or bm["beta_max"].nunique() < 2:
        doc.add("The ngoac-beta-max sweep has no finished runs yet.\n")
        return
    beta = bm["beta_ub"].iloc[0]
    doc.add(f"### NGOAC with the cap lifted (β_UB = {fmt_value(beta)})\n")
    doc.add("With β_max = 1e3 or ∞ (the KL bound alone limits the step; `sweeps/reproduction/ngoac-beta-max.toml`) "
            "the bound binds, and δ sets how far NGOAC moves. Score (mean ± sd over seeds), share of states where "
            "the bound binds, KL used, and share of exploration actions at the bounds; the row β_max = 1 is the "
            "grid's:\n")
    g = bm.groupby(["beta_max", "delta"])["score"].agg(["mean", "std", "count"])
    cols = sorted(bm["delta"].unique())
    rows = [[fmt_value(b)] + [f"{_f(g.loc[(b, d), 'mean'])} ± {_f(g.loc[(b, d), 'std'])}" if (b, d) in g.index else "–"
                              for d in cols] for b in sorted(bm["beta_max"].unique())]
    doc.add("Score:\n")
    doc.add(_table(["β_max \\ δ"] + [fmt_value(c) for c in cols], rows))
    doc.add("Share of states where the bound binds:\n")
    doc.add(_diag_table(bm, "binding_fraction", "beta_max", 3))
    doc.add("KL used:\n")
    doc.add(_diag_table(bm, "kl", "beta_max", 3))
    doc.add(f"Share of exploration actions with |a| > {AT_BOUND}:\n")
    doc.add(_diag_table(bm, "bound_fraction", "beta_max", 3))
    lines, effects = [], {}
    for b in sorted(bm["beta_max"].unique()):
        eff = delta_effect(bm[bm["beta_max"] == b], ["delta"])
        effects[b] = eff
        lines.append([fmt_value(b), _f(eff["small"]), _f(eff["large"]), _ci(eff["effect"], eff["low"], eff["high"]),
                      _sign(eff)])
    doc.add("The effect of δ on the score (large − small):\n")
    doc.add(_table(["β_max", "small δ", "large δ", "effect [95% CI]", "score with δ"], lines))
    lifted = [b for b in effects if b > 1]
    falls = [b for b in lifted if _sign(effects[b]) == "falls"]
    binds = bm[bm["beta_max"].isin(lifted)]["binding_fraction"].mean()
    capped_binds = ng["binding_fraction"].mean()
    doc.add(f"**Which form of the claim the data supports.** At β_max = 1 the bound binds in "
            f"{_f(100 * capped_binds)}% of the states (over the whole grid); with the cap lifted in "
            f"{_f(100 * binds)}%. " + (
                "Where the bound binds, NGOAC's score falls with δ too (β_max = "
                f"{', '.join(fmt_value(b) for b in falls)}): NGOAC is insensitive to δ only because Algorithm 3's "
                "β ≤ 1 keeps the bound slack, not because its step is bounded by the maximum of Q_UCB."
                if falls else
                "Where the bound binds, NGOAC's score still does not fall with δ: the data supports the strong form "
                "of the claim (NGOAC's step moves toward the maximum of Q_UCB, so a larger δ does no harm), not only "
                "the weak one (a cap that keeps the bound slack).") + "\n")


# ----------------------------------------------------------------------------- C3
def _c3(study: Study, doc: Doc) -> None:
    doc.add("## C3: OAC with large δ explores at the action bounds; NGOAC does not (Figures 5.8, 5.9)\n")
    doc.add("**The thesis:** action histograms of OAC and NGOAC on Cartpole for several δ (figures only): OAC's "
            "exploration actions pile up at ±1 for large δ, NGOAC's do not.\n")
    grid = study.runs("grid")
    if grid.empty:
        doc.verdict("C3", "not measured", "The c2-grid sweep has no finished runs yet.")
        return
    variants = [(algorithm_name(a) + " (all β_UB)", grid[grid["algorithm"] == a]) for a in ("oac", "ngoac")]
    bm = _beta_max_runs(study)
    if not bm.empty:
        beta = bm["beta_ub"].iloc[0]
        variants.append((f"OAC (β_UB = {fmt_value(beta)})", study.runs("grid", algorithm="oac", beta_ub=beta)))
        for b in sorted(bm["beta_max"].unique()):
            variants.append((f"NGOAC (β_UB = {fmt_value(beta)}, β_max = {fmt_value(b)})", bm[bm["beta_max"] == b]))
    deltas = sorted(grid["delta"].unique())
    rows = []
    for name, r in variants:
        cells = r.groupby("delta")["bound_fraction"]
        rows.append([name] + [_ci(*t_interval(cells.get_group(d))) if d in cells.groups else "–" for d in deltas])
    doc.add(f"**Measured:** the share of exploration actions with |a| > {AT_BOUND} (mean over training after the "
            "warm-up; mean over runs [95% t-interval]):\n")
    doc.add(_table(["strategy \\ δ"] + [fmt_value(d) for d in deltas], rows, ))
    doc.figure(lambda: _bound_fraction_figure(variants), "c3-bound-fraction", "Share of exploration actions at the bounds against δ (band: 95% t-interval "
                                         "over runs)")
    res = study.sweeps["grid"]
    for alg in ("oac", "ngoac"):
        sel = res.runs[(res.runs["algorithm"] == alg) & (res.runs["status"] == "finished")]
        beta = 16.0 if (sel["beta_ub"] == 16).any() else sel["beta_ub"].max()
        doc.figure(lambda: figures.plot_histograms(sel, res.histograms, "delta", algorithm=alg, env="cartpole",
                                                   beta_ub=beta, epoch="all"), f"c3-histograms-{alg}", f"Action histograms of {algorithm_name(alg)}, β_UB = "
                                                f"{fmt_value(beta)}, seeds and all evaluations pooled (cf. Figure "
                                                f"{'5.8' if alg == 'oac' else '5.9'})")
    oac = grid[grid["algorithm"] == "oac"].groupby("delta")["bound_fraction"].mean()
    ng = grid[grid["algorithm"] == "ngoac"].groupby("delta")["bound_fraction"].mean()
    oac_bang = len(oac) and oac.iloc[-1] > 0.5 and oac.iloc[-1] > 5 * max(oac.iloc[0], 1e-3)
    ng_inside = len(ng) and ng.max() < 0.25
    verdict = "reproduced" if oac_bang and ng_inside else "partly reproduced" if oac_bang or ng_inside \
        else "not reproduced"
    why = (f"OAC's share of exploration actions at the bounds grows from {_f(oac.iloc[0], 3)} at δ = "
           f"{fmt_value(oac.index[0])} to {_f(oac.iloc[-1], 3)} at δ = {fmt_value(oac.index[-1])}; NGOAC's "
           f"(β_max = 1) stays between {_f(ng.min(), 3)} and {_f(ng.max(), 3)}.")
    if not bm.empty:
        lifted = bm[bm["beta_max"] > 1].groupby("delta")["bound_fraction"].mean()
        if len(lifted):
            why += (f" With the cap lifted, NGOAC's share is at most {_f(lifted.max(), 3)} "
                    f"(at δ = {fmt_value(lifted.idxmax())}).")
    doc.verdict("C3", verdict, why)


def _bound_fraction_figure(variants: list[tuple[str, pd.DataFrame]]):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    styles = ["-", "-", "--", "--", ":", "-."]
    for (name, r), ls in zip(variants, styles):
        if r.empty:
            continue
        m = r.groupby("delta")["bound_fraction"].agg(["mean", "std", "count"])
        h = figures.t975(m["count"].to_numpy() - 1) * m["std"] / np.sqrt(m["count"])
        color = ALGORITHM_COLORS["oac" if name.startswith("OAC") else "ngoac"]
        ax.plot(m.index, m["mean"], ls, marker="o", color=color, label=name)
        ax.fill_between(m.index, m["mean"] - h, m["mean"] + h, color=color, alpha=0.12, lw=0)
    ax.set_xscale("log")
    ax.set_xlabel("KL bound δ")
    ax.set_ylabel(f"share of exploration actions, |a| > {AT_BOUND}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return fig


# ----------------------------------------------------------------------------- C4
def _c4(study: Study, doc: Doc) -> None:
    doc.add("## C4: SAC-Bang-Bang fails on Cartpole; NGOAC converges fastest (Figure 5.2)\n")
    doc.add("**The thesis:** learning curves of the five strategies at their best pairs (Tables 5.2, 5.3, C.1, "
            "rank 1), 5 seeds (figure only): SAC-Bang-Bang does not learn Cartpole, NGOAC reaches the top first.\n")
    runs = study.runs("benchmark")
    if runs.empty:
        doc.verdict("C4", "not measured", "The c4-benchmark sweep has no finished runs yet.")
        return
    res = study.sweeps["benchmark"]
    algs = [a for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang") if (runs["algorithm"] == a).any()]
    iqm = stats.interval_estimates({a: runs.loc[runs["algorithm"] == a, "score"].to_numpy() for a in algs},
                                   stats.iqm, reps=BOOTSTRAP_REPS, seed=SEED)
    rows = []
    for a in algs:
        r = runs[runs["algorithm"] == a]
        solved = r["solved_at"].dropna()
        rows.append([algorithm_name(a), len(r), _ci(*t_interval(r["score"])),
                     _ci(*iqm.loc[a, ["estimate", "low", "high"]]), _ci(*t_interval(r["auc"])),
                     f"{len(solved)}/{len(r)}", _f(solved.median() / 1e3, 0) + "k" if len(solved) else "–"])
    doc.add(f"**Measured:** score, its IQM (stratified bootstrap), the mean of all evaluations of a run (the area "
            f"under its learning curve: higher is faster), and the runs whose evaluation reached {_f(SOLVED, 0)} with "
            "the median environment steps they took:\n")
    doc.add(_table(["strategy", "runs", "score [95% t-CI]", "IQM [95% CI]", "mean of all evaluations [95% t-CI]",
                    f"reached {_f(SOLVED, 0)}", "median steps to it"], rows))
    doc.figure(lambda: figures.plot_curves(res.runs, res.metrics, "algorithm"), "c4-curves", "Evaluation return of the five strategies at their best pairs on Cartpole "
                                 "(mean and 95% t-band over seeds; cf. Figure 5.2)")
    diffs = {}
    if "ngoac" in algs:
        cells, boot = cell_bootstrap(runs, ["algorithm"], "auc")
        idx = {a: i for i, a in enumerate(cells["algorithm"])}
        for a in algs:
            if a != "ngoac":
                d = boot[idx["ngoac"]] - boot[idx[a]]
                diffs[a] = (float(cells["mean"].iloc[idx["ngoac"]] - cells["mean"].iloc[idx[a]]),
                            *np.percentile(d, [2.5, 97.5]))
        doc.add("NGOAC's mean of all evaluations minus each other strategy's [95% bootstrap CI]: " +
                ", ".join(f"{algorithm_name(a)} {_ci(*v)}" for a, v in diffs.items()) + ".\n")
    bang_fails = "sac_bangbang" in algs and "sac" in algs and \
        iqm.loc["sac_bangbang", "high"] < iqm.loc["sac", "low"]
    ng_fastest = bool(diffs) and all(v[1] > 0 for v in diffs.values())
    ng_first = bool(diffs) and all(v[0] > 0 for v in diffs.values())
    verdict = "reproduced" if bang_fails and ng_fastest else "partly reproduced" if bang_fails or ng_fastest \
        else "not reproduced"
    why = []
    if "sac_bangbang" in algs:
        why.append(f"SAC-Bang-Bang {'fails' if bang_fails else 'does not fail'}: its IQM is "
                   f"{_ci(*iqm.loc['sac_bangbang', ['estimate', 'low', 'high']])} against SAC's "
                   f"{_ci(*iqm.loc['sac', ['estimate', 'low', 'high']])}" if "sac" in algs else "")
    if diffs:
        why.append("NGOAC is the fastest learner with confidence" if ng_fastest else
                   "NGOAC has the highest mean of all evaluations but not with confidence" if ng_first else
                   "NGOAC is not the fastest learner")
    doc.verdict("C4", verdict, "; ".join(w for w in why if w) + ".")


# ----------------------------------------------------------------------------- C5
def _c5(study: Study, doc: Doc) -> None:
    doc.add("## C5: the online/offline prioritized replay buffer brings no gain (Chapter 5.3)\n")
    doc.add("**The thesis:** learning curves with online fractions α ∈ {0.25, 0.5, 0.75} against uniform replay "
            "(α = 0) for OAC, NGOAC and OAC-RepTrick (Figures 5.17 to 5.19, figures only): no fraction helps.\n")
    runs = study.runs("replay")
    if runs.empty:
        doc.verdict("C5", "not measured", "The c5-replay sweep has no finished runs yet.")
        return
    rows, gains = [], {}
    for a in ("oac", "ngoac"):
        r = runs[runs["algorithm"] == a]
        if r["online_fraction"].nunique() < 2:
            continue
        by = {f: r.loc[r["online_fraction"] == f, "score"].to_numpy() for f in sorted(r["online_fraction"].unique())}
        iqm = stats.interval_estimates(by, stats.iqm, reps=BOOTSTRAP_REPS, seed=SEED)
        base, other = min(by), max(by)
        poi = stats.interval_estimates({"p": (by[other], by[base])}, stats.probability_of_improvement,
                                       reps=BOOTSTRAP_REPS, seed=SEED).loc["p"]
        gains[a] = poi
        for f in by:
            rows.append([algorithm_name(a), fmt_value(f), len(by[f]), _ci(*iqm.loc[f, ["estimate", "low", "high"]]),
                         _ci(*t_interval(r.loc[r["online_fraction"] == f, "auc"])),
                         _ci(poi["estimate"], poi["low"], poi["high"], 2) if f == other else ""])
    if not gains:
        doc.verdict("C5", "not measured", "The c5-replay sweep has no strategy with both fractions finished yet.")
        return
    doc.add("**Measured:** IQM of the score (stratified bootstrap), the mean of all evaluations, and the "
            "probability that a run with α = 0.5 scores higher than one with α = 0 [95% CI]:\n")
    doc.add(_table(["strategy", "online fraction α", "runs", "IQM of the score [95% CI]",
                    "mean of all evaluations [95% t-CI]", "P(α = 0.5 beats α = 0)"], rows))
    res = study.sweeps["replay"]
    doc.figure(lambda: figures.plot_curves(res.runs, res.metrics, "online_fraction", panels="algorithm"), "c5-curves", "Evaluation return with uniform replay (α = 0) and half of each batch from the "
                                 "newest transitions (α = 0.5), mean and 95% t-band over seeds")
    helped = [a for a, p in gains.items() if p["low"] > 0.5]
    verdict = "reproduced" if not helped else "partly reproduced" if len(helped) < len(gains) else "not reproduced"
    doc.verdict("C5", verdict, ("No strategy gains from the online fraction with confidence" if not helped else
                                "The online fraction helps " + " and ".join(algorithm_name(a) for a in helped)) +
                " (" + ", ".join(f"{algorithm_name(a)}: P = {_ci(p['estimate'], p['low'], p['high'], 2)}"
                                 for a, p in gains.items()) + "); with 3 seeds, only a large gain would show.")


# ----------------------------------------------------------------------------- cost
def _cost(study: Study, doc: Doc) -> None:
    doc.add("## What the study cost\n")
    r = study.per_run
    g = r.groupby("algorithm")["wall"]
    rows = [[algorithm_name(a), int(g.get_group(a).count()), _f(g.get_group(a).median()), _f(g.get_group(a).max())]
            for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang") if a in g.groups]
    doc.add("Training seconds per run (one torch thread, two runs at a time on this 2-core machine), from the "
            "runs' own `wall_seconds`:\n")
    doc.add(_table(["strategy", "runs", "median s", "max s"], rows))
    doc.add(f"In all {len(r)} finished runs took {_f(r['wall'].sum() / 3600, 2)} core-hours.\n")
