"""REPRODUCTION.md's section on NGOAC's KL bound: where it binds at beta_max = 1 (the grid),
and what delta does to NGOAC with the cap lifted (the ngoac-beta-max sweep)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import tables
from ..document import Doc, fmt, fmt_ci, markdown_table, sign
from ..intervals import LARGE_DELTA, delta_effect, solved_share
from ..names import fmt_value
from .study import AT_BOUND, SOLVED, Study, beta_max_runs, preset_gap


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
        doc.add("The ngoac-beta-max sweep has no finished runs yet.\n")
        return
    doc.add("### NGOAC with the cap lifted\n")
    doc.add(
        "With β_max = 1e3 or ∞ (∞: the KL bound alone limits the step; `sweeps/reproduction/ngoac-beta-max.toml`) "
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
        eff = delta_effect(part, ["delta"])
        on_share = delta_effect(tables.solved_runs(part, SOLVED), ["delta"])
        effects[name] = (part["beta_max"].iloc[0], eff)
        lines.append(
            [
                name,
                fmt(eff["small"]),
                fmt(eff["large"]),
                fmt_ci(eff["effect"], eff["low"], eff["high"]),
                sign(eff),
                fmt_ci(on_share["effect"], on_share["low"], on_share["high"], 2),
            ]
        )
    doc.add("The effect of δ on the score (large − small), and on the share of seeds that solved:\n")
    doc.add(
        markdown_table(
            ["setting", "small δ", "large δ", "effect [95% CI]", "score with δ", "effect on the solved share [95% CI]"],
            lines,
        )
    )
    lifted = [n for n, (m, _) in effects.items() if m > 1 and not pd.isna(effects[n][1]["effect"])]
    if not lifted:
        doc.add("No lifted setting has runs at small and large δ yet.\n")
        return
    falls = [n for n in lifted if sign(effects[n][1]) == "falls"]
    capped = [n for n, (m, e) in effects.items() if m == 1 and not pd.isna(e["effect"])]
    capped_falls = [n for n in capped if sign(effects[n][1]) == "falls"]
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
            f"{sign(delta_effect(ng, ['beta_ub', 'delta']))}.)"
            if capped
            else ""
        )
        + study.partial("beta_max")
        + "\n"
    )
