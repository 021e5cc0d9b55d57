"""REPRODUCTION.md's diagnosis of the baseline's falls (issue 32, item 1): plain SAC at the `study`
preset on fresh seeds (the sac-falls sweep), recorded with the learner's diagnostics; which runs
fall back after solving (tables.stability), what the diagnostics do before a fall against before
a hold, and a figure of them, run by run."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import figures, tables
from ..document import Doc, fmt, markdown_table
from .study import SOLVED, SWEEPS, Study

KEY = "falls"
WINDOW = 20  # epochs before a solved evaluation whose diagnostics are compared (one evaluation interval)
# the diagnostics compared before falls and before holds, with the words the table gives them
COMPARED = {
    "q_mean": "mean Q",
    "q_gap": "critics' gap",
    "td_abs": "TD error (abs.)",
    "critic_loss": "critic loss",
    "temperature": "temperature",
    "entropy": "entropy",
    "sigma": "policy σ",
    "obs_clip_fraction": "observations at the clip",
}


def before(metrics: pd.DataFrame) -> pd.DataFrame:
    """Per evaluation at or above SOLVED that another evaluation follows: whether that one fell
    (below tables.FALLEN) or held (at or above SOLVED; the rest are neither), and the means of the
    COMPARED diagnostics over the WINDOW epochs up to it."""
    rows = []
    for run, m in metrics.assign(run=metrics["run"].astype(str)).groupby("run"):
        ev = m.dropna(subset=["eval_return"]).sort_values("epoch")
        e, r = ev["epoch"].to_numpy(), ev["eval_return"].to_numpy()
        for i in np.flatnonzero(r[:-1] >= SOLVED):
            after = r[i + 1]
            what = "fall" if after < tables.FALLEN else "hold" if after >= SOLVED else None
            if what is None:
                continue
            window = m[(m["epoch"] > e[i] - WINDOW) & (m["epoch"] <= e[i])]
            rows.append(dict(run=run, epoch=int(e[i]), next=what, **window[list(COMPARED)].mean().to_dict()))
    return pd.DataFrame(rows)


def section(study: Study, doc: Doc) -> None:
    res = study.sweeps.get(KEY)
    runs = study.runs(KEY)
    if res is None or runs.empty:
        return
    doc.add("### Why plain SAC falls back after solving\n")
    m = res.metrics[res.metrics["run"].astype(str).isin(list(runs["run"].astype(str)))]
    stab = tables.stability(m, SOLVED)
    runs = runs.sort_values("seed")
    seeds = ", ".join(str(s) for s in runs["seed"])
    doc.add(
        f"Plain SAC at the `{runs['preset'].iloc[0]}` preset on seeds {seeds}, which no other sweep of the study "
        f"uses (`sweeps/reproduction/{SWEEPS[KEY]}.toml`), recorded with the learner's diagnostics (docs/analysis.md, "
        f'"Run files"). A fall is an evaluation at or above {fmt(SOLVED, 0)} followed by one below '
        f"{fmt(tables.FALLEN, 0)}; the stability is the share of a run's evaluations at or above {fmt(SOLVED, 0)} "
        "from its first one on (`analysis.tables.stability`):\n"
    )
    rows = []
    for r in runs.itertuples():
        s = stab.loc[str(r.run)]
        rows.append(
            [
                str(r.seed),
                fmt(r.score),
                "never" if pd.isna(s["first_solved"]) else str(int(s["first_solved"])),
                fmt(s["share_after"], 2),
                ", ".join(str(e) for e in s["fall_epochs"]) or "none",
            ]
        )
    doc.add(
        markdown_table(
            ["seed", "score", f"first evaluation ≥ {fmt(SOLVED, 0)} (epoch)", "stability", "falls (epoch fallen to)"],
            rows,
        )
    )
    doc.figure(
        lambda: figures.plot_diagnostics(runs, m, solved=SOLVED, marks=stab["fall_epochs"].to_dict()),
        "falls-diagnostics",
        "Plain SAC's learner diagnostics on the four fresh seeds, epoch by epoch (red: the evaluation interval "
        f"before each fall; dotted: {fmt(SOLVED, 0)})",
    )
    ahead = before(m)
    if ahead.empty or not {"fall", "hold"} <= set(ahead["next"]):
        return
    g = ahead.groupby("next")[["epoch"] + list(COMPARED)].mean()
    n = ahead["next"].value_counts()
    doc.add(
        f"The diagnostics over the {WINDOW} epochs before an evaluation at or above {fmt(SOLVED, 0)}, by what the "
        f"next evaluation did (means over the {n['fall']} that fell and the {n['hold']} that held):\n"
    )
    doc.add(
        markdown_table(
            ["next evaluation", "at epoch (mean)"] + list(COMPARED.values()),
            [
                [f"{what} ({n[what]})", fmt(g.loc[what, "epoch"], 0)] + [fmt(g.loc[what, c], 3) for c in COMPARED]
                for what in ("fall", "hold")
            ],
        )
    )
    last = m.sort_values("epoch").groupby("run").tail(1)
    fill = int(runs["buffer_size"].iloc[0] // (runs["num_envs"].iloc[0] * runs["n_steps"].iloc[0]))
    loss = m.assign(full=m["epoch"] > fill).groupby(["run", "full"])["critic_loss"].mean().unstack("full")
    doc.add(
        f"**What the diagnostics show** ({n['fall']} falls on {len(runs)} seeds: a lead, not a proof). Before a "
        "fall they differ from before a hold mostly as earlier epochs differ from later ones (the falls come "
        f"earlier: epoch {fmt(g.loc['fall', 'epoch'], 0)} against {fmt(g.loc['hold', 'epoch'], 0)} on average), "
        "and nothing collapses before one: not the critics, the temperature, the entropy or σ, nor the "
        "normalizer's statistics (the figure). What they do show: the critics' mean value is still rising at the "
        "last epoch "
        f"({fmt(last['q_mean'].min(), 0)} to {fmt(last['q_mean'].max(), 0)}, against a fixed point of about "
        f"{fmt(1 / (1 - runs['gamma'].iloc[0]), 0)} for a reward of about 1 a step at γ = "
        f"{fmt(runs['gamma'].iloc[0], 2)}): the value has not propagated. Cartpole's reward has no term for the "
        "cart's position (erratum 6), so the only cost of drifting is the termination at the track's end, "
        "hundreds of steps ahead, which such critics barely see; a policy that balances the pole can then drift "
        f"off the track (a reading these metrics fit, not one they show). And the replay is full from epoch {fill}, when its oldest transitions (the warm-up's random "
        f"ones first) begin to leave it: the critic loss falls from {fmt(loss[False].mean(), 2)} before to "
        f"{fmt(loss[True].mean(), 2)} after, in {int((loss[True] < loss[False]).sum())} of {len(loss)} runs. "
        "The candidates of the next calibration come from these two readings (faster target critics; a replay the "
        "warm-up leaves sooner) and from the evaluation's noise (more episodes a score).\n"
    )
