"""REPRODUCTION.md's calibration of the baseline: the candidate presets of plain SAC, their
share of solved seeds and their cost, and the cheapest that meets both bars."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..document import Doc, fmt, markdown_table
from ..intervals import solved_share
from ..names import fmt_value
from .study import SOLVED, Study

# The calibration's bars (issue 18): plain SAC solves in at least 9 of 10 seeds, at a cost of at
# most ~90 s of one core where the `grid` preset took 35 s: that ratio, on whatever machine ran it.
CALIBRATION_SOLVED = 9 / 10
CALIBRATION_COST = 90.0 / 35.0
CALIBRATION_KNOBS = ("epochs", "updates_per_step", "hidden", "batch_size", "lr_actor", "lr_critic", "n_mc")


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
        share, low, high = solved_share(part["score"], SOLVED)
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


def section(study: Study, doc: Doc) -> None:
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
