"""REPRODUCTION.md's C3 on Humanoid (issue 19, item 5): the geometry of the exploration step over
Humanoid's 17 action dimensions, from short runs (at most 100 epochs, 3 seeds) of OAC and NGOAC
at delta 1 and 1000, beta_UB 16: the share of exploration actions at the bounds (over the epochs
after the warm-up, and over the last END_EPOCHS, since the share moves during a run), the KL used
and the share of states whose step the KL bound limited. Short runs say nothing about learning.
C3's rule is applied to both readings of the share; a claim resting on fewer than MIN_SEEDS
seeds a cell is preliminary.
"""

from __future__ import annotations

import pandas as pd

from ..document import Doc, fmt, fmt_ci, markdown_table, plural
from ...inference import mean_interval
from ...names import algorithm_name, fmt_value
from .study import AT_BOUND, SWEEPS, Study, bound_verdict

KEY = "humanoid"
STRATEGIES = ("oac", "ngoac")
TITLE = "## C3 on Humanoid: the exploration step's geometry over 17 action dimensions\n"
END_EPOCHS = 10  # "the end of training": a run's last 10 epochs
MIN_SEEDS = 3  # fewer seeds in a cell: the verdict is preliminary, by rule


def section(study: Study, doc: Doc) -> None:
    doc.add(TITLE)
    doc.add(
        "Short runs of OAC and NGOAC at δ 1 and 1000 (β_UB 16, 3 seeds, at most 100 epochs at Ant's preset; "
        f"`sweeps/reproduction/{SWEEPS[KEY]}.toml`): whether OAC's step pushes Humanoid's exploration actions to "
        "the bounds for large δ and NGOAC's does not. **They say nothing about learning**: the runs are far too "
        "short for Humanoid to learn anything; only the geometry of the step is read, means over the epochs "
        "after the warm-up.\n"
    )
    runs = study.runs(KEY)
    if runs.empty:
        doc.add(f"No run of the {SWEEPS[KEY]} sweep has finished yet.\n")
        doc.verdict("C3 (Humanoid)", "not measured", f"The {SWEEPS[KEY]} sweep has no finished runs yet.")
        return
    runs = runs[runs["algorithm"].isin(STRATEGIES)]
    m = study.sweeps[KEY].metrics.dropna(subset=["kl"])
    m = m[m["run"].astype(str).isin(list(runs["run"].astype(str)))]
    last = m.groupby("run")["epoch"].transform("max")
    end = m[m["epoch"] > last - END_EPOCHS].groupby("run")["bound_fraction"].mean()
    runs = runs.assign(end_share=runs["run"].astype(str).map(end))
    cells = runs.groupby(["algorithm", "delta"], sort=False)
    rows = []
    for (alg, delta), c in sorted(cells, key=lambda kv: (STRATEGIES.index(kv[0][0]), kv[0][1])):
        rows.append(
            [
                algorithm_name(alg),
                fmt_value(c["beta_ub"].iloc[0]),
                fmt_value(delta),
                ", ".join(str(s) for s in sorted(c["seed"])),
                str(int(c["epoch"].max())),
                fmt_ci(*mean_interval(c["bound_fraction"], within=(0, 1)), d=3),
                fmt_ci(*mean_interval(c["end_share"], within=(0, 1)), d=3),
                fmt(c["kl"].mean(), 3),
                fmt(c["binding_fraction"].mean(), 2),
            ]
        )
    doc.add(
        f"Per cell, mean over its seeds [95% Student-t CI over seeds]; the share at the bounds over the epochs after "
        f"the warm-up and over the last {END_EPOCHS} epochs (it moves during a run):\n"
    )
    doc.add(
        markdown_table(
            [
                "strategy",
                "β_UB",
                "δ",
                "seeds",
                "epochs",
                f"share of actions with |a| > {AT_BOUND}",
                f"the same, last {END_EPOCHS} epochs",
                "KL used",
                "share of states the bound limits",
            ],
            rows,
        )
    )
    readings = {}
    for column in ("bound_fraction", "end_share"):
        shares = runs.groupby(["algorithm", "delta"])[column].mean()
        readings[column] = (shares.get("oac", pd.Series(dtype=float)), shares.get("ngoac", pd.Series(dtype=float)))
    oac, ng = readings["bound_fraction"]
    oac_end, ng_end = readings["end_share"]
    if len(oac) < 2 or ng.empty:
        doc.verdict(
            "C3 (Humanoid)", "not measured", "OAC needs runs at δ 1 and δ 1000, and NGOAC one.", study.partial(KEY)
        )
        return
    over, at_end = (
        bound_verdict(oac.iloc[0], oac.iloc[-1], ng.max()),
        bound_verdict(oac_end.iloc[0], oac_end.iloc[-1], ng_end.max()),
    )
    verdict = over if over == at_end else "partly reproduced"
    seeds = int(cells["seed"].nunique().min())
    few = (
        f" Preliminary: a cell rests on {plural(seeds, 'seed')} (the rule asks {MIN_SEEDS})."
        if seeds < MIN_SEEDS
        else ""
    )
    doc.verdict(
        "C3 (Humanoid)",
        verdict,
        f"OAC's share of exploration actions at the bounds goes from {fmt(oac.iloc[0], 3)} at δ "
        f"{fmt_value(oac.index[0])} to {fmt(oac.iloc[-1], 3)} at δ {fmt_value(oac.index[-1])}; NGOAC's is at most "
        f"{fmt(ng.max(), 3)} (over the last {END_EPOCHS} epochs: OAC {fmt(oac_end.iloc[0], 3)} to "
        f"{fmt(oac_end.iloc[-1], 3)}, NGOAC at most {fmt(ng_end.max(), 3)}). By C3's rule on both readings "
        f"({over} over training, {at_end} at its end), {plural(seeds, 'seed')} a cell of short runs: the geometry of the "
        "step, not learning.",
        study.partial(KEY) + few,
    )
