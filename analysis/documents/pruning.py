"""PRUNING.md: what pruning saves on a real search, measured on the pruning study.

    sweep pruning [--results results/pruning] [--out PRUNING.md] [--check]

(the command: launcher.commands.pruning; here: Study.load, replay and render).

The study is the three sweep files of sweeps/pruning/: one search, OAC on Cartpole over the
24 points of (delta x beta_UB) with 2 seeds at the grid preset, its points in one seeded
order (the grid sampler), run without a pruner and with the median and the Wilcoxon
pruner, one local worker each, side by side on the 2 cores. Their run files are committed
(results/pruning/). Measured here from them:

- compute: the epochs each search trained (a pruned run's up to its verdict, the later seeds
  of a pruned trial none), against the unpruned search's, and the training seconds of its
  runs (`wall_seconds`; the three ran at the same time, so their seconds compare with each
  other, not with a quiet machine);
- the result: each search's best trial and that point's value and rank in the unpruned
  search, where every point has all its epochs;
- what was pruned: the pruned points' values in the unpruned search.

Replay. A pruner's verdicts depend only on the evaluations reported to it, and a pruned
run's evaluations up to its verdict are the unpruned run's (same config, same seed: the
same numbers on a CPU, which the document checks). So the unpruned search's curves replay
any order of the points exactly, through Optuna's pruner itself (`replay`: one worker's
loop under launcher.tune.worker's rules: each evaluation reported at step seed * epochs +
epoch; a verdict before a run's last epoch stops it there; a verdict at its last epoch, or
after it, prunes the trial's later seeds). Replayed in the live order it must give the live
searches' outcomes (the document says whether it does); replayed over REPLAYS random
orders it gives the compute saved and how often the best point survives, with 95%
intervals over the orders: one live search is one order, and a pruner's luck depends on
which points come first.

The pruners are passed in (Study.load(..., pruners=)): the launcher builds them from the
sweep files ([tune] pruner) as `sweep tune` does, so that this module imports no launcher
code.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from agents import schema
from agents.schema import RunFileError

from .document import ROOT, Doc, fmt, fmt_ci, markdown_table
from ..intervals import mean_interval
from ..load import NotAResultsFolder, Results, load

RESULTS_DIR = ROOT / "results" / "pruning"
DOCUMENT = ROOT / "PRUNING.md"
FIGURES = "figures"  # under the results folder
BASELINE = "pruning-none"
SEARCHES = ("pruning-median", "pruning-wilcoxon")  # the pruned searches, beside the baseline
# The same runs in the reproduction study's first c2-grid (grid preset, made on another machine),
# kept here when that sweep was rerun at the study preset: OAC, seeds 0 and 1, 48 runs.
REFERENCE_GRID = RESULTS_DIR / "reference-c2-grid"
POINT = ("delta", "beta_ub")  # a trial's params
REPLAYS = 200
SEED = 0
REPLAYS_FILE = "replays.csv"  # the replays over random orders, written by `sweep pruning --replay`

SWEEPS_DIR = ROOT / "sweeps" / "pruning"
PrunerFactory = Callable[[], object]  # () -> a fresh optuna pruner


@dataclass(frozen=True)
class Outcome:
    """What one trial of a search did: pruned or complete, the epochs it trained over its
    seeds, and where the verdict came (seed index, epoch; None for a complete trial)."""

    state: str  # "complete" | "pruned"
    epochs: int
    at: tuple[int, int] | None = None


def sweep_file(name: str) -> Path:
    """The sweep file of one of the study's searches (pruning-median: sweeps/pruning/oac-median.toml)."""
    return SWEEPS_DIR / f"oac-{name.removeprefix('pruning-')}.toml"


# ----------------------------------------------------------------------------- data
@dataclass
class Study:
    """The searches' results, their trials' outcomes, and the unpruned search's curves."""

    path: Path
    searches: dict[str, Results]
    pruners: dict[str, PrunerFactory]
    epochs: int = 0
    seeds: tuple[int, ...] = ()
    order: list[tuple] = field(default_factory=list)  # the points in the order the searches ran them
    curves: dict[tuple, list[np.ndarray]] = field(default_factory=dict)  # point -> per seed: (epoch, return) rows
    values: pd.Series = None  # point -> the unpruned search's value (mean score over the seeds)
    live: dict[str, dict[tuple, Outcome]] = field(default_factory=dict)
    replays: pd.DataFrame | None = None  # REPLAYS_FILE, where it was written

    @classmethod
    def load(cls, path: Path, pruners: dict[str, PrunerFactory]) -> "Study":
        path = Path(path)
        if not path.is_dir():
            raise NotAResultsFolder(f"{path}: no such results folder (run the sweeps of sweeps/pruning/ first)")
        searches = {}
        for name in (BASELINE, *SEARCHES):
            if not (path / name).is_dir():
                raise NotAResultsFolder(
                    f"{path / name}: missing: run `sweep tune {sweep_file(name).relative_to(ROOT)}`"
                )
            searches[name] = load(path / name)
        study = cls(path, searches, pruners)
        study._read()
        return study

    def _read(self) -> None:
        base = self.searches[BASELINE]
        runs = base.runs
        if not (runs["status"] == "finished").all():
            raise RunFileError(
                f"{self.path / BASELINE}: {int((runs['status'] != 'finished').sum())} of its runs are not finished: "
                "the unpruned search must be complete (run `sweep tune` on it again)"
            )
        self.epochs = int(runs["epochs"].iloc[0])
        self.seeds = tuple(sorted(int(s) for s in runs["seed"].unique()))
        evals = base.metrics.dropna(subset=["eval_return"]).assign(run=lambda m: m["run"].astype(str))
        by_run = {run: g[["epoch", "eval_return"]].to_numpy(float) for run, g in evals.groupby("run")}
        for point, g in runs.groupby(list(POINT)):
            g = g.sort_values("seed")
            self.curves[point] = [by_run[r] for r in g["run"]]
        self.values = runs.groupby(list(POINT))["score"].mean()
        self.order = _order(base, self.path / BASELINE)
        for name in SEARCHES:
            self.live[name] = _outcomes(self.searches[name], self.epochs)
        path = self.path / REPLAYS_FILE
        if path.is_file():
            self.replays = pd.read_csv(path)
            missing = [c for c in REPLAY_COLUMNS if c not in self.replays.columns]
            if missing:
                raise RunFileError(f"{path}: columns {missing} missing (rebuild it: `sweep pruning --replay`)")

    def ranks(self) -> pd.Series:
        """Each point's rank in the unpruned search (1: the best value)."""
        return self.values.rank(ascending=False, method="min").astype(int)

    @property
    def best(self) -> tuple:
        return self.values.idxmax()


def _order(res: Results, folder: Path) -> list[tuple]:
    """The points in the order their trials were asked: by trial number, from the study's
    journal (Optuna's JournalStorage, read only), the trials naming their runs."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    path = folder / "study.journal"
    if not path.is_file():
        raise RunFileError(f"{path}: missing: the order of the search's trials is in its study's journal")
    storage = JournalStorage(JournalFileBackend(str(path)))
    (name,) = optuna.get_all_study_names(storage)
    point_of = {r.run_id: tuple(getattr(r, k) for k in POINT) for r in res.runs.itertuples(index=False)}
    study = optuna.load_study(study_name=name, storage=storage)
    trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    order = []
    for t in trials:
        for rid in t.user_attrs.get("run_ids") or []:
            if point_of.get(rid) is not None and point_of[rid] not in order:
                order.append(point_of[rid])
    return order


def _outcomes(res: Results, epochs: int) -> dict[tuple, Outcome]:
    """Each point's outcome in a live search, from its runs' statuses."""
    out = {}
    for point, g in res.runs.groupby(list(POINT)):
        g = g.sort_values("seed")
        trained = int(g["epoch"].fillna(0).sum())
        pruned = g[g["status"] == "pruned"]
        if pruned.empty:
            out[point] = Outcome("complete", trained)
            continue
        first = pruned.iloc[0]
        index = list(g["seed"]).index(first["seed"])
        if int(first["epoch"] or 0) == 0:  # untrained: the verdict came at the end of the seed before
            out[point] = Outcome("pruned", trained, (index - 1, epochs))
        else:
            out[point] = Outcome("pruned", trained, (index, int(first["epoch"])))
    return out


# ----------------------------------------------------------------------------- replay
def replay(
    curves: dict[tuple, list[np.ndarray]], order: list[tuple], make_pruner: PrunerFactory, epochs: int
) -> dict[tuple, Outcome]:
    """The outcomes of a one-worker search of the points in `order` with the pruner, from the
    unpruned runs' evaluations (module docstring): launcher.tune.worker's loop, replayed."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", pruner=make_pruner())
    out = {}
    for point in order:
        trial = study.ask()
        seeds = curves[point]
        trained, at, scores = 0, None, []
        for index, rows in enumerate(seeds):
            verdict = False
            for epoch, value in rows:
                trial.report(float(value), index * epochs + int(epoch))
                verdict = trial.should_prune()
                if verdict and epoch < epochs:
                    at = (index, int(epoch))
                    break
            trained += at[1] if at else epochs
            if at:
                break
            scores.append(schema.score(rows[:, 1]))
            if verdict and index + 1 < len(seeds):  # at the run's last epoch: the later seeds go
                at = (index, epochs)
                break
        if at is None:
            study.tell(trial, statistics.fmean(scores))  # as the worker tells it
            out[point] = Outcome("complete", trained)
        else:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
            out[point] = Outcome("pruned", trained, at)
    return out


REPLAY_COLUMNS = ["pruner", "order", "epochs_share", "best_kept", "found_rank", "value_lost"]


def orders(points: list[tuple], n: int = REPLAYS, seed: int = SEED) -> list[list[tuple]]:
    """The random orders the replays use: n seeded permutations of the points."""
    rng = np.random.default_rng(seed)
    return [[points[i] for i in rng.permutation(len(points))] for _ in range(n)]


def replay_rows(study: Study, name: str, n: int = REPLAYS, which: range | None = None) -> pd.DataFrame:
    """One row per replayed order (REPLAY_COLUMNS): epochs_share, the epochs trained over
    the unpruned search's; best_kept, whether the unpruned search's best point completed;
    found_rank, the unpruned rank of the best point the search completed; value_lost, the
    best unpruned value minus that point's. The first `n` orders, or of them those in `which`."""
    points = list(study.curves)
    full = len(points) * len(study.seeds) * study.epochs
    ranks, best_value = study.ranks(), study.values.max()
    rows = []
    for i, order in enumerate(orders(points, n)):
        if which is not None and i not in which:
            continue
        out = replay(study.curves, order, study.pruners[name], study.epochs)
        complete = [p for p, o in out.items() if o.state == "complete"]
        found = max(complete, key=lambda p: study.values[p])  # a complete trial's value is the unpruned one
        rows.append(
            {
                "pruner": _pruner_name(name),
                "order": i,
                "epochs_share": sum(o.epochs for o in out.values()) / full,
                "best_kept": out[study.best].state == "complete",
                "found_rank": int(ranks[found]),
                "value_lost": float(best_value - study.values[found]),
            }
        )
    return pd.DataFrame(rows, columns=REPLAY_COLUMNS)


def write_replays(study: Study, n: int = REPLAYS) -> Path:
    """Replay every pruned search's pruner over `n` orders into the study folder's
    REPLAYS_FILE (minutes: the Wilcoxon pruner runs a test at every evaluation)."""
    table = pd.concat([replay_rows(study, name, n) for name in SEARCHES], ignore_index=True)
    path = study.path / REPLAYS_FILE
    schema.atomic_write_bytes(path, table.to_csv(index=False, float_format="%.17g").encode())
    study.replays = table
    return path


# ----------------------------------------------------------------------------- the document
def _point(point: tuple) -> str:
    return f"delta {point[0]:g}, beta_UB {point[1]:g}"


def _pruner_name(name: str) -> str:
    return name.removeprefix("pruning-")


def render(study: Study, figures_dir: Path, document: Path = DOCUMENT, write_figures: bool = True) -> str:
    """The document's text, with links to its figure in `figures_dir`, which it writes there
    unless write_figures is false (the text is the same either way)."""
    doc = Doc(figures_dir, document, write_figures)
    doc.add("# Pruning in `sweep tune`: what it saves on a real search\n")
    doc.add(
        "Rebuilt from the committed run files in `results/pruning/` by `sweep pruning` (`analysis/documents/pruning.py`); "
        "the test suite checks that it is what the data gives.\n\n"
        f"One search, **OAC on Cartpole over the {len(study.curves)} points of (delta x beta_UB)** with "
        f"{len(study.seeds)} seeds each at the `grid` preset ({study.epochs} epochs a run), its points in one seeded "
        "order (the grid sampler), run three times with one local worker each, side by side on the 2 cores: "
        "without a pruner, with Optuna's median pruner and with its Wilcoxon pruner (`sweeps/pruning/`). Both "
        "pruners wait 200 epochs (a fifth of the first seed's run) and keep Optuna's other defaults; the "
        "settings were chosen once, before any run. A trial reports every evaluation return at the step "
        "that counts its epochs over its seeds (`launcher/tunespec.py`).\n"
    )
    _live(study, doc)
    _replayed(study, doc)
    _points(study, doc)
    _identity(study, doc)
    return "\n".join(doc.parts)


def _live(study: Study, doc: Doc) -> None:
    doc.add("## The three searches\n")
    base = study.searches[BASELINE]
    full_epochs = len(base.runs) * study.epochs
    full_wall = _wall(base).sum()
    ranks, best = study.ranks(), study.best
    rows = []
    for name in (BASELINE, *SEARCHES):
        res = study.searches[name]
        outcomes = study.live.get(name) or {
            p: Outcome("complete", study.epochs * len(study.seeds)) for p in study.curves
        }
        pruned = [p for p, o in outcomes.items() if o.state == "pruned"]
        complete = [p for p in outcomes if p not in pruned]
        found = max(complete, key=lambda p: study.values[p])
        epochs = int(res.runs["epoch"].fillna(0).sum())
        wall = _wall(res).sum()
        untrained = int(((res.runs["status"] == "pruned") & (res.runs["epoch"].fillna(0) == 0)).sum())
        rows.append(
            [
                _pruner_name(name),
                f"{len(complete)} / {len(pruned)}",
                f"{int((res.runs['status'] == 'finished').sum())} / {int((res.runs['status'] == 'pruned').sum())}"
                + (f" ({untrained} untrained)" if untrained else ""),
                f"{epochs} ({fmt(100 * epochs / full_epochs)}%)",
                f"{fmt(wall / 3600, 2)} ({fmt(100 * wall / full_wall)}%)",
                f"{_point(found)}: {fmt(study.values[found])} (rank {ranks[found]})",
                "yes" if outcomes[best].state == "complete" else "no",
            ]
        )
    doc.add(
        markdown_table(
            [
                "pruner",
                "trials complete / pruned",
                "runs finished / pruned",
                "epochs trained (share)",
                "training hours (share)",
                "best trial found: value, rank without pruning",
                "best point kept",
            ],
            rows,
        )
    )
    doc.add(
        f"The value of a point is the mean score (mean of the last {schema.SCORE_LAST_EVALS} evaluations) over its "
        f"{len(study.seeds)} seeds in the unpruned search, where it has all its epochs; the rank is among the "
        f"{len(study.curves)} points there. A complete trial's runs are the unpruned search's own (the same "
        "configs and seeds), so its value is the same in every search.\n"
    )
    lines = []
    for name in SEARCHES:
        out = study.live[name]
        replayed = replay(study.curves, study.order, study.pruners[name], study.epochs)
        lines.append(
            f"- {_pruner_name(name)}: the replay of the live order from the unpruned curves "
            + (
                "gives exactly the live search's verdicts (state, epochs and where each trial was pruned)."
                if replayed == out
                else f"differs from the live search in {sum(replayed[p] != out[p] for p in out)} trials."
            )
        )
    doc.add("\n".join(lines) + "\n")


def _wall(res: Results) -> pd.Series:
    m = res.metrics
    return m.groupby(m["run"].astype(str))["wall_seconds"].max()


def _replayed(study: Study, doc: Doc) -> None:
    if study.replays is None:
        doc.add("## Over random orders of the points (replayed)\n")
        doc.add(f"Not replayed yet: `sweep pruning --replay` writes `{REPLAYS_FILE}` (minutes).\n")
        return
    n = int(study.replays["order"].nunique())
    doc.add(f"## Over {n} random orders of the points (replayed)\n")
    rows = []
    for name in SEARCHES:
        r = study.replays[study.replays["pruner"] == _pruner_name(name)]
        m, lo, hi = mean_interval(r["epochs_share"].to_numpy())
        lost_m, lost_lo, lost_hi = mean_interval(r["value_lost"].to_numpy())
        rows.append(
            [
                _pruner_name(name),
                f"{fmt(100 * m)}% [{fmt(100 * lo)}, {fmt(100 * hi)}]",
                f"{fmt(100 * (1 - m))}%",
                f"{fmt(100 * r['best_kept'].mean())}%",
                f"{int(r['found_rank'].median())} (worst {int(r['found_rank'].max())})",
                fmt_ci(lost_m, lost_lo, lost_hi),
            ]
        )
    doc.add(
        markdown_table(
            [
                "pruner",
                "epochs trained: share of the unpruned search's, mean [95% interval]",
                "saved",
                "orders that keep the best point",
                "rank of the best point found: median",
                "value lost against the best point, mean [95% interval]",
            ],
            rows,
        )
    )
    doc.add(
        f"Each order is a one-worker search of the {len(study.curves)} points in that order with the same pruner "
        f"settings, replayed from the unpruned runs' evaluations; {n} orders, seeded "
        f"(numpy seed {SEED}; `{REPLAYS_FILE}` in the study's folder holds each one's numbers); the intervals are 95% "
        "bootstrap intervals of the mean over the orders.\n"
    )


def _points(study: Study, doc: Doc) -> None:
    doc.add("## Where the pruners stopped\n")
    ranks = study.ranks()
    rows = []
    for point in study.order:
        cells = [f"{point[0]:g}", f"{point[1]:g}", fmt(study.values[point]), str(ranks[point])]
        for name in SEARCHES:
            o = study.live[name][point]
            cells.append(
                "complete" if o.state == "complete" else f"pruned: seed {study.seeds[o.at[0]]}, epoch {o.at[1]}"
            )
        rows.append(cells)
    doc.add("In the order the searches ran them:\n")
    doc.add(markdown_table(["delta", "beta_UB", "value without pruning", "rank", *map(_pruner_name, SEARCHES)], rows))
    doc.figure(
        lambda: _curves_figure(study),
        "pruned-curves",
        "Evaluation return against the trial's step "
        "(seed 0's epochs, then seed 1's) in the two pruned searches; a line ends where its trial was pruned.",
    )


def _curves_figure(study: Study):
    import matplotlib.pyplot as plt
    from matplotlib import colors

    fig, axes = plt.subplots(1, len(SEARCHES), figsize=(6 * len(SEARCHES), 4), sharey=True)
    deltas = sorted({p[0] for p in study.curves})
    norm = colors.LogNorm(min(deltas), max(deltas))
    cmap = plt.get_cmap("viridis")
    for ax, name in zip(np.atleast_1d(axes), SEARCHES):
        for point, seeds in study.curves.items():
            o = study.live[name][point]
            steps = np.concatenate([i * study.epochs + rows[:, 0] for i, rows in enumerate(seeds)])
            values = np.concatenate([rows[:, 1] for rows in seeds])
            if o.state == "pruned":
                keep = steps <= o.at[0] * study.epochs + o.at[1]
                steps, values = steps[keep], values[keep]
            ax.plot(steps, values, color=cmap(norm(point[0])), lw=0.9, alpha=0.8)
            if o.state == "pruned":
                ax.plot(steps[-1], values[-1], "x", color=cmap(norm(point[0])), ms=6)
        ax.axvline(study.epochs, color="grey", lw=0.6, ls=":")
        ax.set_title(f"{_pruner_name(name)} pruner")
        ax.set_xlabel("step (epochs over the trial's seeds)")
    np.atleast_1d(axes)[0].set_ylabel("evaluation return")
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes, label="delta")
    return fig


def _identity(study: Study, doc: Doc) -> None:
    doc.add("## The same runs\n")
    base = _eval_curves(study.searches[BASELINE])
    lines = []
    for name in SEARCHES:
        curves = _eval_curves(study.searches[name])
        prefix = sum(np.array_equal(c, base[r][: len(c)]) for r, c in curves.items() if r in base)
        lines.append(
            f"- {_pruner_name(name)}: {prefix} of its {len(curves)} trained runs have the unpruned runs' evaluation "
            "returns up to where they stopped (the replay above rests on this)."
        )
    if REFERENCE_GRID.is_dir():
        ref_res = load(REFERENCE_GRID)
        ref = _eval_curves(ref_res)
        shared = sorted(set(base) & set(ref))
        same = sum(np.array_equal(base[r], ref[r]) for r in shared)
        here = study.searches[BASELINE].runs.set_index("run_id")["score"]
        there = ref_res.runs.set_index("run_id")["score"]
        diff = (here[shared] - there[shared]).to_numpy()
        m, lo, hi = mean_interval(diff)
        versions = {_versions(study.searches[BASELINE]), _versions(ref_res.select(run_id=shared))}
        lines.append(
            f"- The unpruned search's {len(base)} runs have the run ids of {len(shared)} runs of the reproduction "
            f"study's first `c2-grid`, at the `grid` preset (OAC, seeds {', '.join(str(s) for s in study.seeds)}: "
            f"the same configs; kept in `{REFERENCE_GRID.relative_to(ROOT)}`), trained there on another machine; "
            f"{same} of them have the same evaluation returns to the last bit. Their "
            f"scores: mean {fmt(here[shared].mean())} here, {fmt(there[shared].mean())} there; the paired "
            f"difference (here minus there) {fmt_ci(m, lo, hi)} (95% bootstrap interval over the "
            f"{len(shared)} runs). Library versions recorded in their config.json: "
            + "; ".join(sorted(versions))
            + ". A run repeats bit for bit on the same kind of machine; on another CPU the last bits of the "
            "floating-point kernels differ and a run's learning amplifies them."
        )
    doc.add("\n".join(lines) + "\n")


def _versions(res: Results) -> str:
    """The package versions the runs' config.json files record, as one line (each set once)."""
    seen = set()
    for path in res.runs["path"]:
        v = schema.read_json(Path(path) / schema.CONFIG).get("versions") or {}
        seen.add(", ".join(f"{k} {v[k]}" for k in sorted(v)))
    return " / ".join(sorted(seen))


def _eval_curves(res: Results) -> dict[str, np.ndarray]:
    m = res.metrics.dropna(subset=["eval_return"])
    runs = res.runs.set_index("run")["run_id"]
    return {
        runs[str(run)]: g.sort_values("epoch")["eval_return"].to_numpy() for run, g in m.groupby("run", observed=True)
    }
