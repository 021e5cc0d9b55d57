"""REPRODUCTION.md's C3 on Humanoid (issue 19, item 5): the geometry of the exploration step over
Humanoid's 17 action dimensions, from short runs (at most 100 epochs, one seed) of OAC and NGOAC
at delta 1 and 1000, beta_UB 16: the share of exploration actions at the bounds, the KL used
and the share of states whose step the KL bound limited. Short runs say nothing about learning.
"""

from __future__ import annotations

import pandas as pd

from ..document import Doc, fmt, markdown_table
from ..names import algorithm_name, fmt_value
from .study import AT_BOUND, SWEEPS, Study, bound_verdict

KEY = "humanoid"
STRATEGIES = ("oac", "ngoac")
TITLE = "## C3 on Humanoid: the exploration step's geometry over 17 action dimensions\n"


def section(study: Study, doc: Doc) -> None:
    doc.add(TITLE)
    doc.add(
        "Short runs of OAC and NGOAC at δ 1 and 1000 (β_UB 16, one seed, at most 100 epochs at Ant's preset; "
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
    runs = runs[runs["algorithm"].isin(STRATEGIES)].sort_values(["algorithm", "delta", "seed"], kind="stable")
    rows = [
        [
            algorithm_name(r.algorithm),
            fmt_value(r.beta_ub),
            fmt_value(r.delta),
            str(r.seed),
            str(int(r.epoch)),
            fmt(r.bound_fraction, 3),
            fmt(r.kl, 3),
            fmt(r.binding_fraction, 2),
        ]
        for r in runs.itertuples()
    ]
    doc.add(
        markdown_table(
            [
                "strategy",
                "β_UB",
                "δ",
                "seed",
                "epochs",
                f"share of actions with |a| > {AT_BOUND}",
                "KL used",
                "share of states the bound limits",
            ],
            rows,
        )
    )
    shares = runs.groupby(["algorithm", "delta"])["bound_fraction"].mean()
    oac = shares.get("oac", pd.Series(dtype=float))
    ng = shares.get("ngoac", pd.Series(dtype=float))
    if len(oac) < 2 or ng.empty:
        doc.verdict(
            "C3 (Humanoid)", "not measured", "OAC needs runs at δ 1 and δ 1000, and NGOAC one.", study.partial(KEY)
        )
        return
    verdict = bound_verdict(oac.iloc[0], oac.iloc[-1], ng.max())
    doc.verdict(
        "C3 (Humanoid)",
        verdict,
        f"OAC's share of exploration actions at the bounds goes from {fmt(oac.iloc[0], 3)} at δ "
        f"{fmt_value(oac.index[0])} to {fmt(oac.iloc[-1], 3)} at δ {fmt_value(oac.index[-1])}; NGOAC's is at most "
        f"{fmt(ng.max(), 3)}. One seed of short runs, by the same rule as on Cartpole: the geometry of the step, "
        "not learning.",
        study.partial(KEY),
    )
