"""REPRODUCTION.md's section on NGOAC's KL bound: where it binds at beta_max = 1 (the grid),
and what delta does to NGOAC with the cap lifted (the ngoac-beta-max sweep)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import inference, tables
from ..document import Doc, fmt, fmt_ci, fmt_effect, markdown_table
from ...intervals import solved_share
from ...names import fmt_value
from ...thesis import LARGE_DELTA
from .study import AT_BOUND, NO_FALL_SCORE, SOLVED, SWEEPS, Study, beta_max_runs, preset_gap, reading, units


def _diag_table(runs: pd.DataFrame, value: str, rows: str, d: int, label: str | None = None) -> str:
    g = runs.groupby([rows, "delta"], sort=rows != "setting")[value].mean().unstack("delta")  # settings come ordered
    g = g[sorted(g.columns)]
    header = [(label or rows.replace("beta_ub", "β_UB")) + " \\ δ"] + [fmt_value(c) for c in g.columns]
    return markdown_table(
        header,
        [[i if isinstance(i, str) else fmt_value(i)] + [fmt(v, d) for v in r] for i, r in zip(g.index, g.to_numpy())],
    )


def section(study: Study, doc: Doc) -> None:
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
    bm = beta_max_runs(study)
    if bm.empty:
        doc.add(f"The {SWEEPS['beta_max']} sweep has no finished runs yet.\n")
        return
    doc.add("### NGOAC with the cap lifted\n")
    doc.add(
        f"With β_max = 1e3 or ∞ (∞: the KL bound alone limits the step; `sweeps/reproduction/{SWEEPS['beta_max']}.toml`) "
        "the bound binds, and δ sets how far NGOAC moves. Per setting, the score (mean ± sd over seeds), the "
        "share of states where the bound binds, the KL used, and the share of exploration actions at the bounds; "
        + (
            f"the grid's rows with β_max = 1 are left out until both sweeps share a preset ({gap}):\n"
            if (gap := preset_gap(study, "beta_max", "grid"))
            else "the rows with β_max = 1 are the grid's:\n"
        )
    )
    g = bm.groupby(["setting", "delta"], sort=False)["score"].agg(["mean", "std", "count"])
    # Cells short of their planned seeds are marked as in the grid tables: † (seeds / planned).
    g["planned"] = beta_max_runs(study, planned=True).groupby(["setting", "delta"], sort=False).size()
    cols = sorted(bm["delta"].unique())
    shares = {key: solved_share(part["score"], SOLVED) for key, part in bm.groupby(["setting", "delta"], sort=False)}

    def table(text) -> str:
        return markdown_table(
            ["setting \\ δ"] + [fmt_value(c) for c in cols],
            [
                [name]
                + [
                    text(name, d) + tables.short_mark(*g.loc[(name, d), ["count", "planned"]])
                    if (name, d) in g.index
                    else "–"
                    for d in cols
                ]
                for name in bm["setting"].unique()
            ],
        )

    doc.add("Score:\n")
    doc.add(table(lambda name, d: f"{fmt(g.loc[(name, d), 'mean'])} ± {fmt(g.loc[(name, d), 'std'])}"))
    doc.add(f"Share of seeds that solved (score ≥ {fmt(SOLVED, 0)}) [95% Wilson interval]:\n")
    doc.add(table(lambda name, d: fmt_ci(*shares[(name, d)], 2)))
    if (g["count"] < g["planned"]).any():
        doc.add(tables.SHORT_NOTE + "\n")
    for value, what, d in (
        ("binding_fraction", "Share of states where the bound binds", 3),
        ("kl", "KL used", 3),
        ("bound_fraction", f"Share of exploration actions with |a| > {AT_BOUND}", 3),
    ):
        doc.add(f"{what}:\n")
        doc.add(_diag_table(bm, value, "setting", d, label="setting"))
    lines, effects = [], {}
    for name, part in bm.groupby("setting", sort=False):
        eff = inference.grid_effect(part, ["delta"]).difference
        on_share = inference.grid_effect(tables.solved_runs(part, SOLVED), ["delta"]).difference
        effects[name] = (part["beta_max"].iloc[0], eff)
        lines.append(
            [
                name,
                fmt(part.loc[part["delta"].isin(inference.SMALL_DELTA), "score"].mean()),
                fmt(part.loc[part["delta"].isin(LARGE_DELTA), "score"].mean()),
                fmt_effect(eff),
                reading(eff, NO_FALL_SCORE),
                fmt_effect(on_share.within(-1, 1), d=2),
                units(part),
            ]
        )
    doc.add(
        "The effect of δ on the score (large − small; each setting's cells ran the same seeds, so paired by seed, "
        f"Student-t over seeds; read by the rule with C2's margin of {fmt(NO_FALL_SCORE, 0)} points), and on the "
        "share of seeds that solved:\n"
    )
    doc.add(
        markdown_table(
            [
                "setting",
                "small δ",
                "large δ",
                "effect [95% CI]",
                "score with δ",
                "effect on the solved share [95% CI]",
                "seeds (distinct runs)",
            ],
            lines,
        )
    )
    lifted = [n for n, (m, e) in effects.items() if m > 1 and not pd.isna(e.estimate)]
    if not lifted:
        doc.add("No lifted setting has runs at small and large δ yet.\n")
        return
    fell = "falls by more than the margin"
    falls = [n for n in lifted if reading(effects[n][1], NO_FALL_SCORE) == fell]
    capped = [n for n, (m, e) in effects.items() if m == 1 and not pd.isna(e.estimate)]
    capped_falls = [n for n in capped if reading(effects[n][1], NO_FALL_SCORE) == fell]
    binds = bm[bm["beta_max"] > 1]["binding_fraction"].mean()
    # like for like: the grid's cells at the beta_UB of the lifted settings (at a smaller beta_UB
    # the bound cannot bind at all)
    lifted_betas = sorted(bm.loc[bm["beta_max"] > 1, "beta_ub"].unique())
    capped_binds = ng.loc[ng["beta_ub"].isin(lifted_betas), "binding_fraction"].mean()
    free = bm[np.isinf(bm["beta_max"]) & bm["delta"].isin(LARGE_DELTA)]
    if len(free):
        doc.add(
            f"With β_max = ∞ and a large δ the bound binds in only {fmt(100 * free['binding_fraction'].mean())}% "
            "of the states. In the others the step reaches the Newton limit before its KL reaches δ (β at the "
            "line search's ceiling of 1e30: the mean at the maximum of Q_UCB, Σ ≈ 0; KL grows only like ½ log β "
            "in Cartpole's one action dimension), and a larger δ changes nothing more there.\n"
        )
    doc.add(
        f"**Which form of the claim the data supports.** In the β_UB = "
        f"{' and '.join(fmt_value(b) for b in lifted_betas)} columns the bound binds in "
        f"{fmt(100 * capped_binds)}% of the exploration states at β_max = 1 and in {fmt(100 * binds)}% with the "
        f"cap lifted. The score falls with δ by more than the margin in {len(falls)} of the {len(lifted)} lifted "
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
            f" (At β_max = 1 the score falls with δ by more than the margin in {len(capped_falls)} of these "
            f"{len(capped)} β_UB columns too"
            + (f": {'; '.join(capped_falls)}" if capped_falls else "")
            + "; pooled over the whole grid (C2) its effect reads: "
            f"{reading(inference.grid_effect(ng, ['beta_ub', 'delta']).difference, NO_FALL_SCORE)}.)"
            if capped
            else ""
        )
        + study.partial("beta_max")
        + "\n"
    )
