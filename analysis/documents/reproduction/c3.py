"""REPRODUCTION.md's C3: the share of exploration actions at the action bounds against delta,
for OAC and NGOAC (capped and lifted), with the action histograms."""

from __future__ import annotations

import pandas as pd

from ... import figures
from ..document import Doc, fmt, fmt_ci, markdown_table
from ...inference import mean_interval
from ...intervals import SEED, mean_band
from ...names import ALGORITHM_COLORS, algorithm_name, fmt_value
from .study import AT_BOUND, Study, beta_max_runs, bound_verdict, open_claim


TITLE = "## C3: OAC with large δ explores at the action bounds; NGOAC does not (Figures 5.8, 5.9)\n"
THESIS = (
    "**The thesis:** action histograms of OAC and NGOAC on Cartpole for several δ (figures only): "
    "OAC's exploration actions pile up at ±1 for large δ, NGOAC's do not.\n"
)


def _bound_fraction_figure(variants: list[tuple[str, pd.DataFrame]]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    styles = ["-", "-", "--", "--", ":", "-."]
    for (name, r), ls in zip(variants, styles):
        if r.empty:
            continue
        by_delta = r.assign(_i=r.groupby("delta").cumcount()).pivot(
            index="_i", columns="delta", values="bound_fraction"
        )
        mean, low, high = mean_band(by_delta.to_numpy(), seed=SEED)
        color = ALGORITHM_COLORS["oac" if name.startswith("OAC") else "ngoac"]
        ax.plot(by_delta.columns, mean, ls, marker="o", color=color, label=name)
        ax.fill_between(by_delta.columns, low, high, color=color, alpha=0.12, lw=0)
    ax.set_xscale("log")
    ax.set_xlabel("KL bound δ")
    ax.set_ylabel(f"share of exploration actions, |a| > {AT_BOUND}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def section(study: Study, doc: Doc) -> None:
    grid = open_claim(study, doc, "C3", "grid", TITLE, THESIS)
    if grid is None:
        return
    variants = [(algorithm_name(a) + " (all β_UB)", grid[grid["algorithm"] == a]) for a in ("oac", "ngoac")]
    bm = beta_max_runs(study)
    lifted = bm[bm["beta_max"] > 1]
    for m in sorted(lifted["beta_max"].unique()):
        part = lifted[lifted["beta_max"] == m]
        betas = ", ".join(fmt_value(b) for b in sorted(part["beta_ub"].unique()))
        other = sorted(set(part["preset"]) - set(grid["preset"]))  # named while a rerun moves sweep by sweep
        at = f", {', '.join(other)} preset" if other else ""
        variants.append((f"NGOAC (β_max = {fmt_value(m)}, β_UB {betas}{at})", part))
    deltas = sorted(grid["delta"].unique())
    rows = []
    for name, r in variants:
        # the seed is the unit: a seed's runs in the beta_UB rows share it, so they are averaged first
        per_seed = r.groupby(["delta", "seed"])["bound_fraction"].mean()
        rows.append(
            [name]
            + [
                fmt_ci(*mean_interval(per_seed.loc[d], within=(0, 1)), d=3)
                if d in per_seed.index.get_level_values(0)
                else "–"
                for d in deltas
            ]
        )
    doc.add(
        f"**Measured:** the share of exploration actions with |a| > {AT_BOUND} (mean over training after the "
        "warm-up; mean over seeds, a seed's runs in the β_UB rows averaged first [95% Student-t CI over seeds]):\n"
    )
    doc.add(
        markdown_table(
            ["strategy \\ δ"] + [fmt_value(d) for d in deltas],
            rows,
        )
    )
    doc.figure(
        lambda: _bound_fraction_figure(variants),
        "c3-bound-fraction",
        "Share of exploration actions at the bounds against δ (band: 95% bootstrap interval of the mean over runs)",
    )
    res = study.sweeps["grid"]
    for alg in ("oac", "ngoac"):
        sel = res.runs[(res.runs["algorithm"] == alg) & (res.runs["status"] == "finished")]
        if sel.empty:
            doc.add(f"(No finished {algorithm_name(alg)} run for its histograms yet.)\n")
            continue
        beta = 16.0 if (sel["beta_ub"] == 16).any() else sel["beta_ub"].max()
        sel = sel[sel["beta_ub"] == beta]
        doc.figure(
            lambda: figures.plot_histograms(
                sel, res.histograms, "delta", algorithm=alg, env="cartpole", beta_ub=beta, epoch="all"
            ),
            f"c3-histograms-{alg}",
            f"Action histograms of {algorithm_name(alg)}, β_UB = "
            f"{fmt_value(beta)}, seeds and all evaluations pooled (cf. Figure "
            f"{'5.8' if alg == 'oac' else '5.9'})",
        )
    oac = grid[grid["algorithm"] == "oac"].groupby("delta")["bound_fraction"].mean()
    ng = grid[grid["algorithm"] == "ngoac"].groupby("delta")["bound_fraction"].mean()
    if len(oac) < 2 or len(ng) < 2:
        doc.verdict(
            "C3",
            "not measured",
            "OAC and NGOAC need finished runs at two δ or more.",
            study.partial("grid", "beta_max"),
        )
        return
    cells = grid[grid["algorithm"] == "ngoac"].groupby(["beta_ub", "delta"])["bound_fraction"].mean()
    worst = cells.idxmax()  # every cell of the grid, not only pooled over beta_UB
    verdict = bound_verdict(oac.iloc[0], oac.iloc[-1], cells.max())
    why = (
        f"OAC's share of exploration actions at the bounds grows from {fmt(oac.iloc[0], 3)} at δ = "
        f"{fmt_value(oac.index[0])} to {fmt(oac.iloc[-1], 3)} at δ = {fmt_value(oac.index[-1])}; NGOAC's "
        f"(β_max = 1) stays between {fmt(ng.min(), 3)} and {fmt(ng.max(), 3)} over the β_UB of the grid, though "
        f"in its worst cell (β_UB = {fmt_value(worst[0])}, δ = {fmt_value(worst[1])}) it reaches "
        f"{fmt(cells.max(), 3)}."
    )
    if len(lifted):
        share = lifted.groupby("delta")["bound_fraction"].mean()
        why += f" With the cap lifted, NGOAC's share is at most {fmt(share.max(), 3)} (at δ = {fmt_value(share.idxmax())})."
    why += (
        " The verdict rests on the share of exploration actions with |a| > "
        f"{AT_BOUND} (the runs' histograms after the warm-up), not on the score."
    )
    doc.verdict("C3", verdict, why, study.partial("grid", "beta_max"))
