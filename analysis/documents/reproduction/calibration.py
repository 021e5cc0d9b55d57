"""REPRODUCTION.md's calibration of the baseline: the candidate presets of plain SAC, their
share of solved seeds and their cost, and the cheapest that meets both bars."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..document import Doc, fmt, markdown_table
from ...intervals import solved_share
from ...names import fmt_value
from .study import SOLVED, SWEEPS, Study

# The calibration's bars (issue 18): plain SAC solves in at least 9 of 10 seeds, at a cost of at
# most ~90 s of one core where the `grid` preset took 35 s: that ratio, on whatever machine ran it.
CALIBRATION_SOLVED = 9 / 10
CALIBRATION_COST = 90.0 / 35.0
CALIBRATION_KNOBS = ("epochs", "updates_per_step", "hidden", "batch_size", "lr_actor", "lr_critic", "n_mc")
COST_CSV = "cost.csv"  # in the calibration's folder, written by tests/benchmarks/bench_calibration.py


def calibration_frontier(
    runs: pd.DataFrame,
    planned: pd.DataFrame | None = None,
    costs: pd.DataFrame | None = None,
    *,
    knobs: tuple[str, ...] = CALIBRATION_KNOBS,
    solved: float = SOLVED,
    reference: str = "the `grid` preset",
) -> pd.DataFrame:
    """One row per candidate preset of a calibration (plain SAC runs that differ in `knobs`;
    `planned`: every run of the sweep, finished or not, default `runs`): what it changes
    against the base (the value of each knob that most candidates share: each changes one
    knob, and the candidate that changes none is named `reference`), all its knobs' `values`,
    its finished seeds' scores in seed order (and `members`, their index labels in `runs`) and
    how many were planned, the share that scored
    >= `solved` with its Wilson interval, its median training seconds a run (`wall`), and its
    cost as a multiple of the base's: from `costs` where given (the interleaved benchmark's
    ratios, bench_calibration.py: one row per candidate, the knobs' values as text and
    `cost`), else from the median seconds; sorted by cost. Cartpole's calibration and Ant's
    (ant_calibration) both read their sweeps with it."""
    planned = runs if planned is None else planned
    knobs = [k for k in knobs if k in planned.columns]

    def keyed(frame: pd.DataFrame) -> pd.DataFrame:
        return frame.assign(**{k: frame[k].map(lambda v: tuple(v) if isinstance(v, list) else v) for k in knobs})

    groups = list(keyed(planned).groupby(knobs, sort=False))
    if not groups:
        return pd.DataFrame()
    candidates = pd.DataFrame([values for values, _ in groups], columns=knobs)
    shared = {k: candidates[k].mode().iloc[0] for k in knobs}  # the base: each knob's most common value
    done = keyed(runs)
    measured = (
        {}
        if costs is None
        else {tuple(r[k] for k in knobs): r["cost"] for _, r in costs.astype({k: str for k in knobs}).iterrows()}
    )
    rows = []
    for values, part in groups:
        finished = done[(done[knobs] == pd.Series(values, index=knobs)).all(axis=1)].sort_values("seed")
        changed = {k: v for k, v in zip(knobs, values) if v != shared[k]}
        share, low, high = solved_share(finished["score"], solved)
        rows.append(
            dict(
                candidate=", ".join(f"{k} {_knob(v)}" for k, v in changed.items()) or reference,
                changes=changed,
                values=dict(zip(knobs, values)),
                scores=finished["score"].tolist(),
                members=finished.index.tolist(),
                seeds=len(finished),
                planned=len(part),
                solved=int((finished["score"] >= solved).sum()),
                share=share,
                low=low,
                high=high,
                seconds=float(finished["wall"].median()) if len(finished) else np.nan,
                benchmark=measured.get(tuple(str(v) for v in values), np.nan),
            )
        )
    frame = pd.DataFrame(rows)
    base = frame.loc[frame["changes"].map(len) == 0, "seconds"]
    frame["cost"] = (
        frame["benchmark"] if costs is not None else frame["seconds"] / (base.iloc[0] if len(base) else np.nan)
    )
    return frame.sort_values("cost", kind="stable").reset_index(drop=True)


def solved_text(r) -> str:
    """A frontier row's solved seeds as its table gives them: "k of n (low–high)", and how many
    are still to run (the Cartpole and baseline calibrations' tables)."""
    return (
        f"{r.solved} of {r.seeds}"
        + (f" ({fmt(r.low, 2)}–{fmt(r.high, 2)})" if r.seeds else "")
        + (f" [{r.planned - r.seeds} to run]" if r.seeds < r.planned else "")
    )


def scores_text(r) -> str:
    """A frontier row's scores, seed by seed, as its table gives them."""
    return ", ".join(fmt(v, 0) for v in r.scores) or "–"


def _knob(v) -> str:
    return "-".join(map(str, v)) if isinstance(v, tuple) else fmt_value(v)


def meets_bars(r) -> bool:
    """All its planned seeds finished, at least CALIBRATION_SOLVED of them solved, at most
    CALIBRATION_COST times the grid preset's cost."""
    return bool(
        r["seeds"] >= r["planned"] and r["solved"] >= CALIBRATION_SOLVED * r["seeds"] and r["cost"] <= CALIBRATION_COST
    )


def calibration_choice(frontier: pd.DataFrame) -> pd.Series | None:
    """The cheapest candidate that meets both bars (meets_bars), or None."""
    ok = frontier.apply(meets_bars, axis=1) if len(frontier) else pd.Series(dtype=bool)
    return frontier[ok].iloc[0] if ok.any() else None


def section(study: Study, doc: Doc) -> None:
    doc.add("## The baseline's calibration: a preset whose SAC solves Cartpole\n")
    runs = study.runs("calibration")
    res = study.sweeps.get("calibration")
    if runs.empty or res is None:
        doc.add("No calibration run has finished yet.\n")
        return
    cost_file = study.path / SWEEPS["calibration"] / COST_CSV
    costs = pd.read_csv(cost_file) if cost_file.is_file() else None
    frontier = calibration_frontier(runs, res.runs, costs)
    seeds = int(frontier["planned"].max())
    doc.add(
        "Cartpole's returns are bimodal: a run either balances the pole for the whole episode (~497) or is "
        "still on the ~200 plateau at its last epoch, so a cell mean over a few seeds mostly counts the seeds "
        "that escaped. Before the study, plain SAC was run at candidate presets, each the `grid` preset with one "
        f"change, {seeds} seeds each (`sweeps/reproduction/calibration.toml`). The bars: at least "
        f"{fmt(CALIBRATION_SOLVED * 10, 0)} of 10 seeds score ≥ {fmt(SOLVED, 0)}, at a cost of at most "
        f"{fmt(CALIBRATION_COST, 1)} times the `grid` preset's (the issue's ~90 s against its 35 s). The share's "
        "interval is Wilson's. Median seconds are the runs' own `wall_seconds` (one torch thread, two runs at a "
        "time beside other work, so they are noisy); "
        + (
            f"the cost is measured apart, the candidates interleaved epoch by epoch in one process "
            f"(`tests/benchmarks/bench_calibration.py`, BENCHMARKS.md section 9; `{COST_CSV}` in the sweep's folder)."
            if costs is not None
            else "the cost is the ratio of those medians."
        )
        + "\n"
    )
    rows = [
        [
            r.candidate,
            scores_text(r),
            solved_text(r),
            fmt(r.seconds, 0),
            fmt(r.cost, 2),
            "yes" if meets_bars(r._asdict()) else "no" if r.seeds >= r.planned else "not yet",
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
    choice = calibration_choice(frontier)
    unfinished = frontier["seeds"] < frontier["planned"]
    # an unfinished candidate changes the choice only if it costs less than the choice
    open_ = unfinished & (frontier["cost"] < (np.inf if choice is None else choice.cost))
    note = (
        f" Preliminary: {', '.join(frontier.loc[open_, 'candidate'])} has not finished its {seeds} seeds; "
        "the choice may change when it has."
        if open_.any()
        else f" {', '.join(frontier.loc[unfinished, 'candidate'])} has not finished its {seeds} seeds, but it costs "
        "more than the choice, which it cannot change."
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
