"""REPRODUCTION.md's C2: the (delta x beta_UB) grids of OAC and NGOAC against the thesis's,
and the effect of delta on their scores (pooled, per beta_UB column, and its importance)."""

from __future__ import annotations

import pandas as pd

from ... import sensitivity
from ... import tables
from ... import inference
from ..document import Doc, fmt, fmt_ci, fmt_effect, markdown_table
from ...intervals import BOOTSTRAP_REPS, SEED
from ...load import Results
from ...names import algorithm_name, fmt_value
from ...thesis import LARGE_DELTA, SMALL_DELTA
from .study import NO_FALL_SCORE, PER_RUN, SOLVED, SWEEPS, Study, claim_half, reading, units, verdict_of


def thesis_delta_effect(thesis: Results, algorithm: str, beta_ubs) -> dict:
    """The thesis's delta effect on Cartpole over the beta_UB rows `beta_ubs` (both means and
    their difference; no interval: it has one mean per cell)."""
    cells = thesis.runs[
        (thesis.runs["algorithm"] == algorithm)
        & (thesis.runs["env"] == "cartpole")
        & thesis.runs["beta_ub"].isin(list(beta_ubs))
    ]
    small = cells[cells["delta"].isin(SMALL_DELTA)]["score"].mean()
    large = cells[cells["delta"].isin(LARGE_DELTA)]["score"].mean()
    return dict(small=small, large=large, effect=large - small)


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


def section(study: Study, doc: Doc) -> None:
    doc.add("## C2: OAC's reward falls for large δ, NGOAC's does not (Tables C.2, C.3)\n")
    runs = study.runs("grid")
    betas = sorted(runs["beta_ub"].unique()) if len(runs) else []
    effects, shares, lines = {}, {}, []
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
        doc.add(f"**Measured: the share of seeds that solved** (score ≥ {fmt(SOLVED, 0)}) [95% Wilson interval]:\n")
        doc.add(tables.to_markdown(tables.success_table(study.sweeps["grid"].runs, alg, "cartpole")))
        eff = inference.grid_effect(runs[runs["algorithm"] == alg], ["beta_ub", "delta"])
        solved_eff = inference.grid_effect(
            tables.solved_runs(runs[runs["algorithm"] == alg], SOLVED), ["beta_ub", "delta"]
        )
        shares[alg] = solved_eff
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
                fmt(eff.small),
                fmt(eff.large),
                fmt_effect(eff.difference),
                reading(eff.difference, NO_FALL_SCORE),
                fmt_effect(solved_eff.difference.within(-1, 1), d=2),
                units(runs[runs["algorithm"] == alg], eff),
                fmt(th_imp["delta"], 2),
                "–" if imp is None else fmt_ci(*imp.loc["delta", ["estimate", "low", "high"]], d=2),
            ]
        )
    if not effects:
        doc.verdict("C2", "not measured", f"The {SWEEPS['grid']} sweep has no finished runs yet.")
        return
    doc.add("### The effect of δ\n")
    doc.add(
        f"Mean score over the small-δ and the large-δ cells (every β_UB in "
        f"{{{', '.join(fmt_value(b) for b in betas)}}} weighted the same), their difference (large − small), "
        f"read by the rule with its margin of {fmt(NO_FALL_SCORE, 0)} points (analysis.inference.judge), "
        "the same difference in the share of seeds that solved, the seeds and distinct runs behind it, "
        "and the fANOVA importance of δ (the share of the grid's variance of cell means explained by δ alone; "
        "analysis.sensitivity; percentile bootstrap over each cell's seeds), the thesis's from its cells of the "
        "same β_UB rows. Every cell ran the same seeds, so the effect is paired: computed seed by seed (that "
        "seed's large-δ cells minus its small-δ cells) with a Student-t interval over seeds:\n"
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
                "read as",
                "measured: effect on the solved share [95% CI]",
                "seeds (distinct runs)",
                "thesis: importance of δ",
                "measured: importance of δ [95% CI]",
            ],
            lines,
        )
    )
    oac, ng = effects.get("oac"), effects.get("ngoac")
    if oac is None or ng is None or pd.isna(oac.difference.estimate) or pd.isna(ng.difference.estimate):
        doc.verdict(
            "C2", "not measured", "OAC and NGOAC need finished runs at small and at large δ.", study.partial("grid")
        )
        return
    columns = {
        (a, b): inference.grid_effect(runs[(runs["algorithm"] == a) & (runs["beta_ub"] == b)], ["delta"])
        for a in ("oac", "ngoac")
        for b in betas
    }
    doc.add(
        "The same effect in each β_UB column (large − small δ, paired by seed [95% CI], read by the same rule; "
        "where a column's runs are identical at every δ, its effect is zero by construction):\n"
    )
    doc.add(
        markdown_table(
            ["strategy"] + [f"β_UB = {fmt_value(b)}" for b in betas],
            [
                [algorithm_name(a)]
                + [
                    f"{fmt_effect(columns[(a, b)].difference)} ({reading(columns[(a, b)].difference, NO_FALL_SCORE)}"
                    f"; {units(runs[(runs['algorithm'] == a) & (runs['beta_ub'] == b)], columns[(a, b)])})"
                    for b in betas
                ]
                for a in ("oac", "ngoac")
            ],
        )
    )
    ng_columns_fall = [
        b for b in betas if claim_half(columns[("ngoac", b)].difference, NO_FALL_SCORE, "does not fall") == "no"
    ]
    # each half by the one rule, with the margin fixed before the rerun: OAC's score falls by
    # more than the margin; NGOAC's does not fall by that much (a smaller effect holds it)
    halves = [
        claim_half(oac.difference, NO_FALL_SCORE, "falls"),
        claim_half(ng.difference, NO_FALL_SCORE, "does not fall"),
    ]
    verdict = verdict_of(halves)
    parts = [
        f"OAC's score from small to large δ: {reading(oac.difference, NO_FALL_SCORE)} "
        f"({fmt_effect(oac.difference)}, paired over {oac.seeds} seeds)",
        f"NGOAC's: {reading(ng.difference, NO_FALL_SCORE)} ({fmt_effect(ng.difference)})"
        + (
            f", and it falls by more than the margin in the β_UB = {', '.join(fmt_value(b) for b in ng_columns_fall)} "
            "column"
            if ng_columns_fall
            else ""
        ),
    ]
    on_share = (
        f"The verdict rests on the mean score, by the rule with a margin of {fmt(NO_FALL_SCORE, 0)} points fixed "
        "before the rerun; on the share of seeds that solved, OAC's effect is "
        f"{fmt_effect(shares['oac'].difference.within(-1, 1), d=2)} and NGOAC's "
        f"{fmt_effect(shares['ngoac'].difference.within(-1, 1), d=2)}."
    )
    ng_runs = study.runs("grid", algorithm="ngoac")
    binds = ng_runs.groupby("beta_ub")["binding_fraction"].mean()
    where = sorted(binds.index[binds >= 0.01])  # the columns where it binds at all (in 1 % of the states or more)
    binding = ng_runs.loc[ng_runs["beta_ub"].isin(where), "binding_fraction"].mean()
    note = (
        f"NGOAC runs as Algorithm 3 (β_max = 1): its KL bound limits the step in only {fmt(100 * binding)}% of "
        f"the exploration states in the β_UB = {' and '.join(fmt_value(b) for b in where)} columns and almost "
        "never at a smaller β_UB (next section); those states are the only ones where δ acts, and the section "
        "after it lifts the cap."
        if where
        else ""
    )
    doc.verdict("C2", verdict, "; ".join(parts) + ". " + on_share + " " + note, study.partial("grid"))


def _complete(runs: pd.DataFrame) -> bool:
    return (
        len(runs) > 0
        and runs.groupby(["beta_ub", "delta"]).ngroups == runs["beta_ub"].nunique() * runs["delta"].nunique()
    )
