"""REPRODUCTION.md's second Ant calibration (issue 33, item 1): where plain SAC walks. SAC on Ant-v5
to 500k environment steps at a learned and at a fixed temperature, 3 seeds each
(sweeps/reproduction/ant-walk-calibration.toml). Its frontier over environment steps is read from
the runs' curves: a run's first N epochs are the N-epoch run's, bit for bit (tests/test_train.py),
so the score at N steps is analysis.tables.scores_at's and the minutes are the run's own
wall_seconds at that epoch. The preset of the corners in the walking regime is the cheapest
(temperature, steps) at which SAC scores >= ANT_WALKING in 2 of 3 seeds within WALK_MINUTES of
one core a run; where none does, the best within the budget, whose regime the verdicts then name."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import figures
from ...names import fmt_value
from ...tables import scores_at
from ..document import Doc, fmt, markdown_table
from .ant_calibration import ANT_BAR_SHARE, LEVELS, draw_bars
from .study import ANT_STANDING, ANT_WALKING, SWEEPS, Study

KEY = "ant_walk"
WALK_STEPS = (250_000, 300_000, 400_000, 500_000)  # the step counts the frontier reads
WALK_MINUTES = 60.0  # issue 33: ~60 minutes of one core a run, compiled
WALK_GOAL = 3000.0  # issue 33's goal, beyond the bar of walking


def temperature(lr_alpha: float, init_alpha: float) -> str:
    """A candidate's name: its one knob, the temperature (lr_alpha 0 holds it at init_alpha)."""
    if lr_alpha == 0:
        return f"fixed temperature {fmt_value(init_alpha)}"
    return f"learned temperature (init {fmt_value(init_alpha)}, lr {fmt_value(lr_alpha)})"


def candidates(frame: pd.DataFrame) -> pd.Series:
    """Each run's candidate (temperature), aligned with `frame`."""
    return pd.Series([temperature(a, b) for a, b in zip(frame["lr_alpha"], frame["init_alpha"])], index=frame.index)


def walk_frontier(
    runs: pd.DataFrame, metrics: pd.DataFrame, planned: pd.DataFrame, steps: tuple[int, ...] = WALK_STEPS
) -> pd.DataFrame:
    """One row per candidate and step count (of `steps` its runs reach): `candidate`, `steps`,
    `epoch`, its finished seeds' `scores` at that epoch in seed order, `seeds` and `planned`,
    `walking` and `goal` (seeds >= ANT_WALKING, >= WALK_GOAL), `mean_score`, `minutes` (the median
    over its seeds of the wall time at that epoch) and `reaches` (the best of LEVELS its seeds reach
    in ANT_BAR_SHARE of the planned ones; "not yet" before every seed has finished), sorted by
    candidate (in plan order) and steps."""
    planned_names = candidates(planned)
    planned_of = planned_names.value_counts()
    runs = runs.assign(candidate=candidates(runs)).sort_values("seed", kind="stable")
    m = metrics.assign(run=metrics["run"].astype(str))
    wall = m.set_index(["run", "epoch"])["wall_seconds"]
    rows = []
    for name in dict.fromkeys(planned_names):
        part = runs[runs["candidate"] == name]
        if part.empty:
            continue
        per_epoch = int(part["n_steps"].iloc[0] * part["num_envs"].iloc[0])
        epochs = [s // per_epoch for s in steps if s // per_epoch <= part["epochs"].max()]
        at = scores_at(m[m["run"].isin(part["run"])], epochs).reindex(part["run"])
        for epoch in epochs:
            reached = at[epoch].dropna()
            scores, n = reached.tolist(), int(planned_of[name])
            walking, standing = sum(v >= ANT_WALKING for v in scores), sum(v >= ANT_STANDING for v in scores)
            level = (
                LEVELS[0] if walking >= ANT_BAR_SHARE * n else LEVELS[1] if standing >= ANT_BAR_SHARE * n else LEVELS[2]
            )
            rows.append(
                dict(
                    candidate=name,
                    steps=epoch * per_epoch,
                    epoch=epoch,
                    scores=scores,
                    seeds=len(scores),
                    planned=n,
                    walking=int(walking),
                    goal=int(sum(v >= WALK_GOAL for v in scores)),
                    mean_score=float(np.mean(scores)) if scores else np.nan,
                    minutes=float(np.median([wall[(run, epoch)] for run in reached.index])) / 60 if scores else np.nan,
                    reaches=level if len(scores) >= n else "not yet",
                )
            )
    return pd.DataFrame(rows)


def walk_choice(frontier: pd.DataFrame) -> tuple[pd.Series, str] | None:
    """The corners' preset and what it reaches: among the rows whose seeds have all finished within
    WALK_MINUTES a run, the cheapest that walks; else the one with the highest mean score (what it
    reaches then names the regime); None while no row qualifies. Cheapest is fewest environment
    steps: the temperatures cost the same computation a step, so at one step count their minutes
    differ by the clock's noise alone, and the higher mean score is taken there."""
    if frontier.empty:
        return None
    ok = frontier[(frontier["seeds"] >= frontier["planned"]) & (frontier["minutes"] <= WALK_MINUTES)]
    if ok.empty:
        return None
    walks = ok[ok["reaches"] == LEVELS[0]].sort_values(["steps", "mean_score"], ascending=[True, False], kind="stable")
    row = walks.iloc[0] if len(walks) else ok.loc[ok["mean_score"].idxmax()]
    return row, row["reaches"]


def walk_curves(runs: pd.DataFrame, metrics: pd.DataFrame):
    """Each candidate's evaluation return over environment steps (mean and band over its finished
    seeds), with the standing and walking bars drawn across."""
    fig = figures.plot_curves(
        runs.assign(candidate=candidates(runs)), metrics, "candidate", title="Plain SAC on Ant to 500k steps"
    )
    draw_bars(fig.axes[0])
    return fig


def section(study: Study, doc: Doc) -> None:
    doc.add("## Ant where SAC walks: a second calibration\n")
    runs, res = study.runs(KEY), study.sweeps.get(KEY)
    file = f"`sweeps/reproduction/{SWEEPS[KEY]}.toml`"
    if runs.empty or res is None:
        doc.add(
            f"No run of the second Ant calibration has finished yet ({file}; issue 33): plain SAC to 500k "
            f"environment steps, where published SAC runs walk, at a learned and at a fixed temperature, to find "
            f"the cheapest preset at which it scores ≥ {fmt(ANT_WALKING, 0)} in 2 of 3 seeds within "
            f"~{fmt(WALK_MINUTES, 0)} minutes of one core a run.\n"
        )
        return
    frontier = walk_frontier(runs, res.metrics, study.plan(KEY))
    doc.add(
        "The first calibration's agents stand but do not walk. This one starts from its best candidate "
        "(learning rate 1e-3, one update per environment step) and runs it to 500k environment steps, "
        f"with one knob: the temperature, learned or fixed ({file}; seeds never used by another Ant sweep). "
        "A run's first N epochs are the N-epoch run's, bit for bit, so each row below is what a preset of "
        "that many steps scores, read from the runs' curves (the mean of the last five evaluations up to "
        "that step), and its minutes are the runs' own wall time up to it (compiled, one torch thread, two runs "
        f"at a time). The bar: ≥ {fmt(ANT_WALKING, 0)} in {fmt(ANT_BAR_SHARE * 3, 0)} of 3 seeds within "
        f"~{fmt(WALK_MINUTES, 0)} minutes (the goal: ≥ {fmt(WALK_GOAL, 0)}); the cheapest is the fewest steps, and where "
        "both temperatures walk at that many (the same computation, minutes apart only by the clock's noise), the "
        "higher mean score.\n"
    )
    rows = [
        [
            r.candidate,
            f"{r.steps:,}",
            ", ".join(fmt(v, 0) for v in r.scores) or "–",
            f"{r.walking} of {r.seeds}" + (f" [{r.planned - r.seeds} to run]" if r.seeds < r.planned else ""),
            f"{r.goal} of {r.seeds}",
            fmt(r.minutes, 1),
            r.reaches,
        ]
        for r in frontier.itertuples()
    ]
    doc.add(
        markdown_table(
            [
                "candidate",
                "env steps",
                "scores, seed by seed",
                f"walking (≥ {fmt(ANT_WALKING, 0)})",
                f"goal (≥ {fmt(WALK_GOAL, 0)})",
                "median min a run",
                "reaches",
            ],
            rows,
        )
    )
    doc.figure(
        lambda: walk_curves(runs, res.metrics),
        "ant-walk-calibration-curves",
        "The second Ant calibration: plain SAC's evaluation return at each temperature over environment steps "
        "(mean over its finished seeds, with a 95 % bootstrap band of the mean), the standing and walking bars "
        "dashed",
    )
    choice = walk_choice(frontier)
    if choice is None:
        doc.add(f"No candidate has finished its seeds within {fmt(WALK_MINUTES, 0)} minutes a run yet.\n")
        return
    row, level = choice
    reading = {
        LEVELS[0]: "it walks",
        LEVELS[1]: "no preset walks within the budget; this one stands, so the corners at it are evidence from "
        "the standing regime",
        LEVELS[2]: "no preset stands within the budget; the corners at it are evidence from early learning",
    }[level]
    doc.add(
        f"The preset of the corners in this regime: **{row.candidate}, {row.steps:,} environment steps** "
        f"({fmt(row.minutes, 1)} minutes a run, mean score {fmt(row.mean_score, 0)}; {reading}).\n"
    )
