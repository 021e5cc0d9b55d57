"""REPRODUCTION.md's C4: the five strategies at their best pairs (c4-benchmark): scores, IQMs,
how fast they learn, and their actions at the bounds."""

from __future__ import annotations

import numpy as np
import pandas as pd

from agents.schema import HIST_EDGES

from .. import figures
from .. import stats
from ..document import Doc, fmt, fmt_ci, markdown_table
from ..intervals import BOOTSTRAP_REPS, SEED, cell_bootstrap, mean_interval, solved_share
from ..load import Results
from ..names import algorithm_name
from .study import AT_BOUND, SOLVED, Study, open_claim, verdict_of


SEYDE = (
    'Seyde et al. (NeurIPS 2021, "Is Bang-Bang Control All You Need?") found bang-bang policies competitive '
    "with continuous ones on several continuous-control benchmarks."
)
TITLE = "## C4: SAC-Bang-Bang fails on Cartpole; NGOAC converges fastest (Figure 5.2)\n"
THESIS = (
    "**The thesis:** learning curves of the five strategies at their best pairs (Tables 5.2, 5.3, "
    "C.1, rank 1), 5 seeds (figure only): SAC-Bang-Bang does not learn Cartpole, NGOAC reaches the "
    "top first.\n"
)


def _bound_share(res: Results, runs: pd.DataFrame, source: str) -> dict[str, float]:
    """Per strategy, the share of the `source` actions (agents.schema.HIST_SOURCES) in the
    histogram bins beyond AT_BOUND, over all evaluations and seeds of `runs`."""
    h = res.histograms
    h = h[(h["source"] == source) & h["run"].isin(list(runs["run"]))]
    centers = (HIST_EDGES[:-1] + HIST_EDGES[1:]) / 2
    at = np.abs(centers[h["bin"].to_numpy()]) > AT_BOUND
    algorithm = h["run"].astype(str).map(runs.set_index("run")["algorithm"])
    counts = pd.DataFrame({"algorithm": algorithm, "at": at * h["count"].to_numpy(), "all": h["count"].to_numpy()})
    g = counts.groupby("algorithm")[["at", "all"]].sum()
    return (g["at"] / g["all"]).to_dict()


def section(study: Study, doc: Doc) -> None:
    runs = open_claim(study, doc, "C4", "benchmark", TITLE, THESIS)
    if runs is None:
        return
    res = study.sweeps["benchmark"]
    algs = [a for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang") if (runs["algorithm"] == a).any()]
    iqm = stats.interval_estimates(
        {a: runs.loc[runs["algorithm"] == a, "score"].to_numpy() for a in algs},
        stats.iqm,
        reps=BOOTSTRAP_REPS,
        seed=SEED,
    )
    at_bounds = _bound_share(res, runs, "evaluation")
    rows = []
    for a in algs:
        r = runs[runs["algorithm"] == a]
        solved = r["solved_at"].dropna()
        rows.append(
            [
                algorithm_name(a),
                len(r),
                fmt_ci(*mean_interval(r["score"])),
                fmt_ci(*iqm.loc[a, ["estimate", "low", "high"]]),
                fmt_ci(*solved_share(r["score"], SOLVED), 2),
                fmt_ci(*mean_interval(r["auc"])),
                f"{len(solved)}/{len(r)}",
                fmt(solved.median() / 1e3, 0) + "k" if len(solved) else "–",
                fmt(at_bounds.get(a), 3),
                fmt(r["bound_fraction"].mean(), 3),
            ]
        )
    doc.add(
        f"**Measured:** score, its IQM (stratified bootstrap), the share of seeds that solved (score ≥ "
        f"{fmt(SOLVED, 0)}, Wilson interval), the mean of all evaluations of a run (the area "
        f"under its learning curve: higher is faster), the runs whose evaluation reached {fmt(SOLVED, 0)} with "
        f"the median environment steps they took, and the share of actions with |a| > {AT_BOUND} of the "
        "deterministic evaluation policy tanh(μ) (all evaluations, seeds pooled) and of the exploration:\n"
    )
    doc.add(
        markdown_table(
            [
                "strategy",
                "runs",
                "score [95% CI]",
                "IQM [95% CI]",
                f"solved (≥ {fmt(SOLVED, 0)}) [95% CI]",
                "mean of all evaluations [95% CI]",
                f"reached {fmt(SOLVED, 0)}",
                "median steps to it",
                "evaluation actions at the bounds",
                "exploration actions at the bounds",
            ],
            rows,
        )
    )
    if "sac" in algs:
        sac = runs[runs["algorithm"] == "sac"]["score"]
        presets = " and ".join(f"`{p}`" for p in sorted(runs["preset"].unique()))
        doc.add(
            f"Plain SAC scores at least {fmt(SOLVED, 0)} in {int((sac >= SOLVED).sum())} of {len(sac)} seeds at the "
            f"{presets} preset (the calibration's bar: 9 of 10); its scores, seed by seed: "
            f"{', '.join(fmt(v) for v in sac)}.\n"
        )
    doc.figure(
        lambda: figures.plot_curves(res.runs, res.metrics, "algorithm"),
        "c4-curves",
        "Evaluation return of the five strategies at their best pairs on Cartpole "
        f"(mean over seeds; {figures.BAND}; cf. Figure 5.2)",
    )
    diffs = {}
    if "ngoac" in algs:
        cells, boot = cell_bootstrap(runs, ["algorithm"], "auc")
        idx = {a: i for i, a in enumerate(cells["algorithm"])}
        for a in algs:
            if a != "ngoac":
                d = boot[idx["ngoac"]] - boot[idx[a]]
                diffs[a] = (
                    float(cells["mean"].iloc[idx["ngoac"]] - cells["mean"].iloc[idx[a]]),
                    *np.percentile(d, [2.5, 97.5]),
                )
        doc.add(
            "NGOAC's mean of all evaluations minus each other strategy's [95% bootstrap CI]: "
            + ", ".join(f"{algorithm_name(a)} {fmt_ci(*v)}" for a, v in diffs.items())
            + ".\n"
        )
    both = "sac_bangbang" in algs and "sac" in algs
    bang_fails = both and iqm.loc["sac_bangbang", "high"] < iqm.loc["sac", "low"]
    # it holds its own where its interval reaches SAC's IQM; in between it scores lower, not surely
    bang_holds = both and iqm.loc["sac_bangbang", "high"] >= iqm.loc["sac", "estimate"]
    ng_fastest = bool(diffs) and all(v[1] > 0 for v in diffs.values())
    ng_first = bool(diffs) and all(v[0] > 0 for v in diffs.values())
    # each half of the claim: shown ("yes"), refuted ("no") or open (the intervals cannot tell)
    halves = [
        "yes" if bang_fails else "no" if bang_holds else "open",
        "yes" if ng_fastest else "open" if ng_first else "no",
    ][: 1 + bool(diffs)]
    verdict = verdict_of(halves)
    why = []
    if "sac_bangbang" in algs:
        why.append(
            f"SAC-Bang-Bang {'fails' if bang_fails else 'does not fail' if bang_holds else 'scores lower, but not with confidence'}: its IQM is "
            f"{fmt_ci(*iqm.loc['sac_bangbang', ['estimate', 'low', 'high']])} against SAC's "
            f"{fmt_ci(*iqm.loc['sac', ['estimate', 'low', 'high']])}"
            if "sac" in algs
            else ""
        )
    if diffs:
        why.append(
            "NGOAC is the fastest learner with confidence"
            if ng_fastest
            else "NGOAC has the highest mean of all evaluations but not with confidence"
            if ng_first
            else "NGOAC is not the fastest learner"
        )
    rests = (
        " The verdict rests on the IQM of the score (does SAC-Bang-Bang fail) and on the mean of all evaluations "
        "(who learns fastest); the share of seeds that solved is in the table."
    )
    doc.verdict("C4", verdict, "; ".join(w for w in why if w) + "." + rests, study.partial("benchmark"))
    if bang_holds:
        bang = runs[runs["algorithm"] == "sac_bangbang"]
        solved = runs.dropna(subset=["solved_at"]).groupby("algorithm")["solved_at"].median()
        first = solved.idxmin() if len(solved) else None
        doc.add(
            f"**Why SAC-Bang-Bang does not fail here.** Its exploration is bang-bang as eq. 5.3 says (a share of "
            f"{fmt(bang['bound_fraction'].mean(), 3)} of its exploration actions at the bounds), so its critics "
            "learn from a = ±1 only; yet the deterministic policy tanh(μ) that SAC's actor learns from them keeps "
            f"{fmt(100 * (1 - at_bounds.get('sac_bangbang', np.nan)))}% of its evaluation actions inside. "
            + (
                f"It is even the first to reach {fmt(SOLVED, 0)} (median {fmt(solved['sac_bangbang'] / 1e3, 0)}k "
                "environment steps): full-force pushes seem to cover Cartpole's states faster than Gaussian noise. "
                if first == "sac_bangbang"
                else ""
            )
            + 'The thesis does not say why its SAC-Bang-Bang failed; its scale (see "Where the claims may depend on scale") is one '
            "difference we could not test on CPUs. The literature does not back a failure either: " + SEYDE + "\n"
        )
    elif both and not bang_fails:
        bang = runs[runs["algorithm"] == "sac_bangbang"]
        doc.add(
            "**SAC-Bang-Bang against SAC.** It scores lower (IQM above), and solves in "
            f"{int((bang['score'] >= SOLVED).sum())} of {len(bang)} seeds, but the intervals overlap, so the "
            "failure the thesis reports is neither shown nor ruled out by these seeds. The literature would "
            "not expect a failure: " + SEYDE + "\n"
        )
