"""REPRODUCTION.md's calibration of Ant's preset (issue 19, item 1): plain SAC on Ant at
candidate presets, a few seeds each, their scores against standing and walking and their
minutes a run, and the preset the Ant study runs at: the cheapest candidate within the
budget that walks, else the cheapest that stands, else the one that got furthest, whose
verdicts then say "early learning"."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import figures
from ..document import Doc, fmt, markdown_table
from .calibration import calibration_frontier
from .study import ANT_STANDING, ANT_WALKING, SWEEPS, Study

KEY = "ant_calibration"
# What a candidate may change (issue 19: trade updates for wall time), never per strategy.
ANT_CALIBRATION_KNOBS = (
    "num_envs",
    "n_steps",
    "epochs",
    "updates_per_step",
    "batch_size",
    "hidden",
    "lr_actor",
    "lr_critic",
    "lr_alpha",
    "init_alpha",
    "normalize_obs",
    "compile",
)
# The bars: walking (the goal) or at least standing (the least that can test C2) in 2
# of 3 seeds, within ~45 minutes of one core a run.
ANT_BAR_SHARE = 2 / 3
ANT_MINUTES = 45.0
LEVELS = ("walking", "standing", "early learning")  # what a chosen candidate reaches, best first


def ant_frontier(runs: pd.DataFrame, planned: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per candidate of Ant's calibration (calibration_frontier's columns, standing
    in its `solved`), with `walking` (its seeds >= ANT_WALKING), `mean_score`,
    `minutes` (median minutes a run), `steps` (environment steps a run) and `reaches` (the
    best of LEVELS its finished seeds reach in ANT_BAR_SHARE of them), sorted by minutes."""
    frame = calibration_frontier(
        runs, planned, knobs=ANT_CALIBRATION_KNOBS, solved=ANT_STANDING, reference="the base settings"
    )
    if frame.empty:
        return frame
    frame["walking"] = frame["scores"].map(lambda s: int(sum(v >= ANT_WALKING for v in s)))
    frame["mean_score"] = frame["scores"].map(lambda s: float(np.mean(s)) if s else np.nan)
    frame["minutes"] = frame["seconds"] / 60
    frame["steps"] = [int(v["epochs"] * v["n_steps"] * v["num_envs"]) for v in frame["values"]]
    frame["reaches"] = [
        LEVELS[0] if w >= ANT_BAR_SHARE * n and n else LEVELS[1] if s >= ANT_BAR_SHARE * n and n else LEVELS[2]
        for w, s, n in zip(frame["walking"], frame["solved"], frame["seeds"])
    ]
    return frame.sort_values("minutes", kind="stable").reset_index(drop=True)


def ant_choice(frontier: pd.DataFrame) -> tuple[pd.Series, str] | None:
    """The preset the Ant study runs at, and what it reaches: among the candidates whose seeds
    have all finished within ANT_MINUTES a run, the cheapest that walks, else the cheapest that
    stands, else the one with the highest mean score ("early learning"); None if none qualifies."""
    if frontier.empty:
        return None
    ok = frontier[(frontier["seeds"] >= frontier["planned"]) & (frontier["minutes"] <= ANT_MINUTES)]
    for level in LEVELS[:2]:
        reached = ok[ok["reaches"] == level]
        if len(reached):
            return reached.iloc[0], level
    if ok.empty:
        return None
    return ok.loc[ok["mean_score"].idxmax()], LEVELS[2]


def candidate_runs(runs: pd.DataFrame, frontier: pd.DataFrame) -> pd.DataFrame:
    """`runs` (the frame `frontier` was made from) with a `candidate` column: the name of the
    frontier's candidate each finished run belongs to."""
    names = {i: c for c, members in zip(frontier["candidate"], frontier["members"]) for i in members}
    return runs.assign(candidate=runs.index.map(names.get))


def calibration_curves(runs: pd.DataFrame, metrics: pd.DataFrame, frontier: pd.DataFrame):
    """Each candidate's evaluation return over environment steps (mean and band over its finished
    seeds), with the standing and walking bars drawn across."""
    fig = figures.plot_curves(
        candidate_runs(runs, frontier), metrics, "candidate", title="Plain SAC on Ant at each candidate preset"
    )
    draw_bars(fig.axes[0])
    return fig


def draw_bars(axis) -> None:
    """Ant's standing and walking bars (ANT_STANDING, ANT_WALKING) across a curve's panel."""
    for bar, name in ((ANT_STANDING, "standing"), (ANT_WALKING, "walking")):
        axis.axhline(bar, color="grey", lw=0.8, ls="--")
        axis.annotate(name, (0, bar), xycoords=("axes fraction", "data"), fontsize="small", color="grey", va="bottom")


def section(study: Study, doc: Doc) -> None:
    doc.add("## Ant's preset: a calibration a laptop can learn with\n")
    runs = study.runs(KEY)
    res = study.sweeps.get(KEY)
    if runs.empty or res is None:
        doc.add(
            f"No run of Ant's calibration has finished yet (`sweeps/reproduction/{SWEEPS[KEY]}.toml`; issue 19 "
            "checks our SAC against Stable-Baselines3's first, BENCHMARKS.md section 11).\n"
        )
        return
    frontier = ant_frontier(runs, res.runs)
    seeds = int(frontier["planned"].max())
    doc.add(
        "Gymnasium's Ant-v5 pays 1 a step for staying healthy, minus the control cost, plus the forward "
        f"velocity: ~{fmt(ANT_STANDING, 0)} is standing still without flailing, ≥ {fmt(ANT_WALKING, 0)} "
        "walking; a policy that does nothing (every action 0) scores just under 1000 (BENCHMARKS.md, section 11), "
        "so a score below that has not yet learned to stay up. Plain SAC was run at candidate presets, each the "
        f"base settings with one change, {seeds} seeds each (`sweeps/reproduction/{SWEEPS[KEY]}.toml`). The bars: "
        "walking (the goal) or at least standing (the least that can test C2) in "
        f"{fmt(ANT_BAR_SHARE * 3, 0)} of 3 seeds, within ~{fmt(ANT_MINUTES, 0)} minutes of one core a run. "
        "Minutes are the runs' own training seconds (one torch thread, two runs at a time).\n"
    )
    rows = [
        [
            r.candidate,
            ", ".join(fmt(v, 0) for v in r.scores) or "–",
            f"{r.solved} of {r.seeds}" + (f" [{r.planned - r.seeds} to run]" if r.seeds < r.planned else ""),
            f"{r.walking} of {r.seeds}",
            fmt(r.minutes, 1),
            f"{r.steps:,}",
            r.reaches if r.seeds >= r.planned else "not yet",
        ]
        for r in frontier.itertuples()
    ]
    doc.add(
        markdown_table(
            [
                "candidate",
                "scores, seed by seed",
                f"standing (≥ {fmt(ANT_STANDING, 0)})",
                f"walking (≥ {fmt(ANT_WALKING, 0)})",
                "median min a run",
                "env steps a run",
                "reaches",
            ],
            rows,
        )
    )
    doc.figure(
        lambda: calibration_curves(runs, res.metrics, frontier),
        "ant-calibration-curves",
        "Ant's calibration: plain SAC's evaluation return at each candidate preset over environment steps "
        "(mean over its finished seeds, with a 95 % bootstrap band of the mean), the standing and walking "
        "bars dashed",
    )
    choice = ant_choice(frontier)
    unfinished = frontier.loc[frontier["seeds"] < frontier["planned"], "candidate"]
    verb = "has not finished its" if len(unfinished) == 1 else "have not finished their"
    note = f" Preliminary: {'; '.join(unfinished)} {verb} seeds." if len(unfinished) else ""
    if choice is None:
        doc.add(f"No candidate has finished its seeds within {fmt(ANT_MINUTES, 0)} minutes a run yet.{note}\n")
        return
    row, level = choice
    reading = {
        LEVELS[0]: "it walks",
        LEVELS[1]: "it stands but does not walk",
        LEVELS[2]: "no candidate stands within the budget; this is the one that got furthest, so the Ant "
        "verdicts are about early learning only",
    }[level]
    registered = (
        " It is the `study` preset's entry for Ant and Humanoid (`agents/config.py`, `ENV_PRESETS`; a test holds "
        "the two equal field by field): `sweep train --env ant --preset study`."
        if not note
        else ""
    )
    doc.add(
        f"The preset of the Ant study: **{row.candidate}** ({fmt(row.minutes, 1)} minutes a run, mean score "
        f"{fmt(row.mean_score, 0)}; {reading}).{note}{registered}\n"
    )
