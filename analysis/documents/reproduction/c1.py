"""REPRODUCTION.md's C1: the toy example (sweep toy), OAC's and NGOAC's exploration steps."""

from __future__ import annotations

from ..document import Doc, fmt, markdown_table, relative
from ...names import fmt_value
from .study import AT_BOUND, TOY, Study


def section(study: Study, doc: Doc) -> None:
    doc.add("## C1: the toy example (Figures 3.1, 4.1 to 4.4, 5.1)\n")
    doc.add(
        "**The thesis:** OAC's mean shift grows as √(2δ), so for large δ its tanh-squashed exploration "
        "actions sit at the action bounds; NGOAC's and OAC-RepTrick's exploration policies move toward "
        "the maximum of Q_UCB and stop there, whatever δ is. (Figures only, no numbers.)\n"
    )
    toy = study.toy
    if toy is None:
        doc.verdict("C1", "not measured", "There is no results/reproduction/toy/toy.csv (run `sweep toy`).")
        return
    piv = toy.pivot(index="delta", columns="strategy", values=["bound_fraction", "expected_q_ucb", "mu_E"])
    rows = [
        [
            fmt_value(d),
            fmt(piv.loc[d, ("mu_E", "oac")], 3),
            fmt(piv.loc[d, ("bound_fraction", "oac")], 3),
            fmt(piv.loc[d, ("expected_q_ucb", "oac")]),
            fmt(piv.loc[d, ("mu_E", "ngoac")], 3),
            fmt(piv.loc[d, ("bound_fraction", "ngoac")], 3),
            fmt(piv.loc[d, ("expected_q_ucb", "ngoac")]),
        ]
        for d in piv.index
    ]
    doc.add(
        "**Measured** (`sweep toy`, β_UB = 3, π_T = N(0, 0.3²), the maximum of Q_UCB is at tanh(a) = 0.5; "
        f"share of actions with |a| > {AT_BOUND} in closed form, E[Q_UCB] by quadrature):\n"
    )
    doc.add(
        markdown_table(
            [
                "δ",
                "OAC μ_E",
                "OAC share at bounds",
                "OAC E[Q_UCB]",
                "NGOAC μ_E",
                "NGOAC share at bounds",
                "NGOAC E[Q_UCB]",
            ],
            rows,
        )
    )
    rep = toy[toy["strategy"] == "oac_reptrick"]
    doc.add(
        f"OAC-RepTrick (no KL bound; λ = 1, 300 SGD steps): E[Q_UCB] = {fmt(rep['expected_q_ucb'].iloc[0])}, "
        f"share at the bounds {fmt(rep['bound_fraction'].iloc[0], 3)}.\n"
    )
    doc.add(f"![The toy example in tanh space]({relative(study.path / TOY / 'toy_tanh.png', doc.document.parent)})\n")
    oac, ng = piv[("bound_fraction", "oac")], piv[("bound_fraction", "ngoac")]
    q = piv[("expected_q_ucb", "ngoac")]
    oac_bang = oac.iloc[-1] > 0.99 and oac.iloc[0] < 0.01
    ng_inside = (ng < 0.01).all()
    ng_stops = (q.iloc[-1] - q[q.index >= 10]).abs().max() < 1e-6 if (q.index >= 10).any() else False
    ok = oac_bang and ng_inside and ng_stops
    doc.verdict(
        "C1",
        "reproduced" if ok else "not reproduced",
        f"OAC's share of actions at the bounds goes from {fmt(oac.iloc[0], 3)} at δ = {fmt_value(oac.index[0])} "
        f"to {fmt(oac.iloc[-1], 3)} at δ = {fmt_value(oac.index[-1])}, while NGOAC's stays at most "
        f"{fmt(ng.max(), 3)} and its E[Q_UCB] is the same ({fmt(q.iloc[-1])}) for every δ ≥ 10: its step "
        "reaches the maximum of Q_UCB and stops. The verdict rests on the closed-form share of actions at the "
        "bounds and E[Q_UCB] (no seeds: the toy example is exact).",
    )
