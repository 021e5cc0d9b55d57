"""REPRODUCTION.md's baseline that holds on fresh seeds (issue 32, item 3): plain SAC at the
`study` preset and at candidates from the diagnosis of its falls (falls.py), each tried on one set
of fresh seeds (baseline-candidates), the choice by a rule fixed before the data, and the chosen
candidate confirmed on other fresh seeds (baseline-confirmation), which alone count for the bar:
the winner's curse (the best of several noisy shares is biased upwards) stays with the seeds that
chose."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import tables
from ..document import Doc, fmt, markdown_table
from ...intervals import solved_share
from .calibration import calibration_frontier, scores_text, solved_text
from .study import CONFIRMED_PRESET, SOLVED, SWEEPS, Study, seed_ranges

CANDIDATES, CONFIRMATION = "candidates", "confirmation"
KNOBS = ("tau", "buffer_size", "eval_episodes")  # what the candidates change (baseline-candidates.toml)
COST_CSV = "cost.csv"  # in the candidates' folder: tests/benchmarks/bench_baseline.py writes it
# The bar of the confirmation (issue 32): at least 19 of 20 fresh seeds solve, at a cost a run no
# higher than the `study` preset's, measured side by side (bench_baseline.py): 1.1 at most, since
# the ratio of two candidates of the same compute per update (tau, buffer_size) is 1 only up to the
# measurement's noise. Fixed before the measurement (2026-12-23).
CONFIRM_SOLVED, CONFIRM_SEEDS = 19, 20
COST_BAR = 1.1


def choice(frontier: pd.DataFrame) -> pd.Series | None:
    """The rule, fixed before the candidates ran (2026-12-23): once every candidate has finished
    its seeds, the one with the most seeds solved; a tie goes to the higher median stability, then
    to the fewer median seconds a run. None while a candidate is unfinished."""
    if frontier.empty or (frontier["seeds"] < frontier["planned"]).any():
        return None
    ranked = frontier.sort_values(["solved", "stability", "seconds"], ascending=[False, False, True], kind="stable")
    return ranked.iloc[0]


def _costs(study: Study) -> pd.DataFrame | None:
    path = study.path / SWEEPS[CANDIDATES] / COST_CSV
    return pd.read_csv(path) if path.is_file() else None


def _with_stability(frontier: pd.DataFrame, runs: pd.DataFrame, metrics: pd.DataFrame) -> pd.DataFrame:
    stab = tables.stability(metrics, SOLVED)
    names = runs["run"].astype(str)
    per_run = pd.DataFrame(
        {"share": names.map(stab["share_after"]), "falls": names.map(stab["falls"])}, index=runs.index
    )
    return frontier.assign(
        stability=[float(per_run.loc[m, "share"].median()) if m else np.nan for m in frontier["members"]],
        falls=[int(per_run.loc[m, "falls"].sum()) if m else 0 for m in frontier["members"]],
    )


def section(study: Study, doc: Doc) -> None:
    res, runs = study.sweeps.get(CANDIDATES), study.runs(CANDIDATES)
    if res is None or runs.empty:
        return
    doc.add("### A baseline that holds on seeds it was not chosen on\n")
    costs = _costs(study)
    frontier = _with_stability(
        calibration_frontier(runs, res.runs, costs, knobs=KNOBS, reference="the `study` preset"), runs, res.metrics
    )
    seeds = sorted(res.runs["seed"].unique())
    doc.add(
        f"Plain SAC at the `study` preset and at three candidates from the diagnosis, each `study` with one change "
        "and none costlier per update (eval_episodes 10 spends a little longer evaluating; "
        f"`sweeps/reproduction/{SWEEPS[CANDIDATES]}.toml`), on seeds "
        f"{seeds[0]} to {seeds[-1]}, which chose nothing before. The stability is the median over seeds of the share "
        f"of evaluations at or above {fmt(SOLVED, 0)} after the first (`analysis.tables.stability`). The rule, "
        "fixed before these runs: the candidate with the most seeds solved, a tie to the higher stability, then to "
        "the fewer seconds a run. It is then confirmed on other fresh seeds, which alone count for the bar "
        f"({CONFIRM_SOLVED} of {CONFIRM_SEEDS} solved): the seeds that chose carry the winner's curse.\n"
    )
    rows = [
        [
            r.candidate,
            scores_text(r),
            solved_text(r),
            fmt(r.stability, 2),
            str(r.falls),
            fmt(r.seconds, 0),
            fmt(r.cost, 2) if costs is not None else "–",
        ]
        for r in frontier.itertuples()
    ]
    doc.add(
        markdown_table(
            [
                "candidate",
                "scores, seed by seed",
                f"solved (≥ {fmt(SOLVED, 0)}) [95% Wilson]",
                "stability",
                "falls",
                "median s a run",
                "cost × study",
            ],
            rows,
        )
    )
    doc.add(
        "Median seconds are the runs' own (two at a time beside other work: noisy); "
        + (
            "the cost is measured apart, the candidates interleaved epoch by epoch in one process "
            f"(`tests/benchmarks/bench_baseline.py`, BENCHMARKS.md section 13; `{COST_CSV}` in the sweep's folder), "
            f"and the bar is at most {fmt(COST_BAR, 1)} times `study`'s."
            if costs is not None
            else "the cost is not measured yet (`tests/benchmarks/bench_baseline.py`)."
        )
        + "\n"
    )
    chosen = choice(frontier)
    if chosen is None:
        left = int((frontier["planned"] - frontier["seeds"]).sum())
        doc.add(f"Preliminary: {left} of the candidates' runs have not finished; the choice waits for them.\n")
        return
    cheap = costs is not None and chosen.cost <= COST_BAR
    doc.add(
        f"By the rule: **{chosen.candidate}** ({chosen.solved} of {chosen.seeds} solved, stability "
        f"{fmt(chosen.stability, 2)}"
        + (
            f", {fmt(chosen.cost, 2)} times `study`'s cost: {'within' if cheap else 'above'} the bar"
            if costs is not None
            else ""
        )
        + ").\n"
    )
    confirm = study.runs(CONFIRMATION)
    planned = study.plan(CONFIRMATION)
    if planned.empty:
        doc.add(f"Its confirmation on {CONFIRM_SEEDS} fresh seeds has not run yet.\n")
        return
    changed = {k: sorted(planned[k].unique()) for k in KNOBS if k in planned}
    if any(v != [chosen["values"][k]] for k, v in changed.items()):
        doc.add(f"The confirmation sweep does not run the chosen candidate ({changed}): it confirms nothing.\n")
        return
    if confirm.empty:
        doc.add(
            f"**The confirmation** (`sweeps/reproduction/{SWEEPS[CONFIRMATION]}.toml`): none of its {len(planned)} "
            "runs has finished yet.\n"
        )
        return
    share, low, high = solved_share(confirm["score"], SOLVED)
    k = int((confirm["score"] >= SOLVED).sum())
    held = tables.stability(study.sweeps[CONFIRMATION].metrics, SOLVED).reindex(confirm["run"].astype(str))
    doc.add(
        f"**The confirmation** (`sweeps/reproduction/{SWEEPS[CONFIRMATION]}.toml`, seeds "
        f"{', '.join(str(s) for s in sorted(planned['seed'].unique()))}): {k} of {len(confirm)} solved "
        f"({fmt(low, 2)}–{fmt(high, 2)}, Wilson; scores {fmt(confirm['score'].min(), 0)} to "
        f"{fmt(confirm['score'].max(), 0)}), stability {fmt(held['share_after'].median(), 2)} (median), "
        f"{int(held['falls'].sum())} falls in all"
        + (
            f"; {len(planned) - len(confirm)} of its {len(planned)} runs have not finished (preliminary)."
            if len(confirm) < len(planned)
            else (
                f": the bar of {CONFIRM_SOLVED} of {CONFIRM_SEEDS} is "
                + ("met." if k >= CONFIRM_SOLVED and len(confirm) >= CONFIRM_SEEDS else "not met.")
            )
        )
        + "\n"
    )
    on_the_evidence_seeds(study, doc, confirm)


def on_the_evidence_seeds(study: Study, doc: Doc, confirm: pd.DataFrame) -> None:
    """Plain SAC of C4's rerun at the confirmed preset: seeds that chose nothing either, so a second
    confirmation, pooled with the first."""
    sac = study.runs("benchmark", algorithm="sac", preset=CONFIRMED_PRESET)
    if sac.empty:
        return
    k = int((sac["score"] >= SOLVED).sum())
    _, low, high = solved_share(sac["score"], SOLVED)
    held = tables.stability(study.sweeps["benchmark"].metrics, SOLVED).reindex(sac["run"].astype(str))
    below = sac[sac["score"] < SOLVED]
    told = [
        f"seed {int(r.seed)} {fmt(r.score, 1)}"
        + (
            f" (first at {fmt(SOLVED, 0)} at epoch {int(held.loc[str(r.run), 'first_solved'])})"
            if np.isfinite(held.loc[str(r.run), "first_solved"])
            else f" (never at {fmt(SOLVED, 0)})"
        )
        for r in below.itertuples()
    ]
    both = pd.concat([confirm["score"], sac["score"]])
    _, both_low, both_high = solved_share(both, SOLVED)
    doc.add(
        f"**On the evidence's own seeds.** C4's plain SAC runs at `{CONFIRMED_PRESET}` "
        f"(`{SWEEPS['benchmark']}`, seeds {seed_ranges(sac['seed'])}), which chose "
        f"nothing either: {k} of {len(sac)} solved ({fmt(low, 2)}–{fmt(high, 2)}, Wilson), stability "
        f"{fmt(held['share_after'].median(), 2)} (median), {int(held['falls'].sum())} falls in all"
        + (f"; below the bar: {'; '.join(told)}" if told else "")
        + f". With the confirmation's: {int((both >= SOLVED).sum())} of {len(both)} "
        f"({fmt(both_low, 2)}–{fmt(both_high, 2)}, Wilson)."
        + (
            f" At `{CONFIRMED_PRESET}` too, a run that reached {fmt(SOLVED, 0)} can end below it."
            if any(np.isfinite(held.loc[str(r), "first_solved"]) for r in below["run"])
            else ""
        )
        + "\n"
    )
