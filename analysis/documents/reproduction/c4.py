"""REPRODUCTION.md's C4: the five strategies at their best pairs (c4-benchmark): scores, IQMs,
how fast they learn, and their actions at the bounds."""

from __future__ import annotations

import numpy as np
import pandas as pd

from agents.schema import HIST_EDGES

from ... import figures
from ... import stats
from ..document import Doc, fmt, fmt_ci, fmt_effect, markdown_table
from ...inference import BOUNDED_METHOD, bounded_interval, mean_interval
from ...intervals import BOOTSTRAP_REPS, SEED, solved_share
from ...load import Results
from ...names import algorithm_name
from .baseline import CONFIRM_SEEDS, CONFIRM_SOLVED
from .calibration import CALIBRATION_SOLVED
from .study import AT_BOUND, CARTPOLE_RANGE, SOLVED, Study, bootstrap_effect, open_claim, verdict_of

# the bar each preset of plain SAC was chosen or confirmed by, for the sentence on C4's SAC runs
BAR = {
    "`study`": f"the calibration's bar: {round(CALIBRATION_SOLVED * 10)} of 10",
    "`study2`": f"the confirmation's bar: {CONFIRM_SOLVED} of {CONFIRM_SEEDS}",
}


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
                fmt_ci(*bounded_interval(r["score"], CARTPOLE_RANGE)),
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
        f"**Measured:** score (its interval: the {BOUNDED_METHOD} "
        f"[{fmt(CARTPOLE_RANGE[0], 0)}, {fmt(CARTPOLE_RANGE[1], 0)}], which covers at any n on bimodal scores and is "
        "wide for it), its IQM (stratified bootstrap), the share of seeds that solved (score ≥ "
        f"{fmt(SOLVED, 0)}, Wilson interval), the mean of all evaluations of a run (the area "
        f"under its learning curve: higher is faster; Student-t interval), the runs whose evaluation reached {fmt(SOLVED, 0)} with "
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
            f"{presets} preset ({BAR.get(presets, 'no bar was set at it')}); its scores, seed by seed: "
            f"{', '.join(fmt(v) for v in sac)}.\n"
        )
    doc.figure(
        lambda: figures.plot_curves(res.runs, res.metrics, "algorithm"),
        "c4-curves",
        "Evaluation return of the five strategies at their best pairs on Cartpole "
        f"(mean over seeds; {figures.BAND}; cf. Figure 5.2)",
    )
    # the claim's halves, each tested on a difference, with stratified bootstrap intervals (runs of
    # different strategies are independent: each strategy's seeds resampled on its own)
    score = {a: runs.loc[runs["algorithm"] == a, "score"].to_numpy() for a in algs}
    auc = {a: runs.loc[runs["algorithm"] == a, "auc"].to_numpy() for a in algs}
    both = "sac_bangbang" in algs and "sac" in algs
    halves, why = [], []
    if both:
        lower = bootstrap_effect(stats.iqm_difference, score["sac_bangbang"], score["sac"])
        beats = bootstrap_effect(stats.probability_of_improvement, score["sac_bangbang"], score["sac"], null=0.5)
        bang = runs[runs["algorithm"] == "sac_bangbang"]
        reached = int(bang["solved_at"].notna().sum())
        doc.add(
            "**Does SAC-Bang-Bang fail?** Its IQM minus SAC's: "
            f"{fmt_effect(lower)}; the probability that a run of it scores higher than a run of SAC: "
            f"{fmt_effect(beats, d=2)} (stratified bootstrap, 95%). {reached} of its {len(bang)} runs reached "
            f"{fmt(SOLVED, 0)} at some evaluation.\n"
        )
        shown_lower = lower.high < 0 and beats.high < 0.5
        halves.append("yes" if shown_lower else "no" if lower.low > 0 else "open")
        learns = reached >= len(bang) / 2  # most of its runs solve at some point: not a failure to learn
        halves.append("no" if learns else "yes")
        why.append(
            f"SAC-Bang-Bang scores lower than SAC ({'shown' if shown_lower else 'not shown'}: IQM difference "
            f"{fmt_effect(lower)}, P(it beats SAC) = {fmt_effect(beats, d=2)}), but "
            + (
                f"it does not fail to learn: {reached} of {len(bang)} runs reach {fmt(SOLVED, 0)}, then fall back"
                if learns
                else f"only {reached} of {len(bang)} runs ever reach {fmt(SOLVED, 0)}"
            )
        )
    if "ngoac" in algs and len(algs) > 1:
        faster = {
            a: bootstrap_effect(stats.probability_of_improvement, auc["ngoac"], auc[a], null=0.5)
            for a in algs
            if a != "ngoac"
        }
        doc.add(
            "**Does NGOAC learn fastest?** The probability that a run of NGOAC has a higher mean of all evaluations "
            "than a run of each other strategy [95% stratified bootstrap CI]: "
            + ", ".join(f"{algorithm_name(a)} {fmt_effect(e, d=2)}" for a, e in faster.items())
            + ".\n"
        )
        fastest = all(e.low > 0.5 for e in faster.values())
        slower_than = [a for a, e in faster.items() if e.high < 0.5]
        halves.append("yes" if fastest else "no" if slower_than else "open")
        why.append(
            "NGOAC learns fastest: shown"
            if fastest
            else f"NGOAC learns fastest: refuted ({', '.join(algorithm_name(a) for a in slower_than)} learns faster)"
            if slower_than
            else "NGOAC learns fastest: not shown (every interval of P holds 0.5)"
        )
    verdict = verdict_of(halves)
    rests = (
        " The verdict rests on the IQM difference and the probability of improvement of the score (does "
        "SAC-Bang-Bang score lower), on whether its runs ever reach the solved bar (does it fail to learn), and on "
        "the probability of improvement of the mean of all evaluations (who learns fastest)."
    )
    doc.verdict("C4", verdict, "; ".join(why) + "." + rests, study.partial("benchmark"))
    if both:
        solved = runs.dropna(subset=["solved_at"]).groupby("algorithm")["solved_at"].median()
        first = solved.idxmin() if len(solved) else None
        doc.add(
            f"**Why SAC-Bang-Bang learns at all.** Its exploration is bang-bang as eq. 5.3 says (a share of "
            f"{fmt(bang['bound_fraction'].mean(), 3)} of its exploration actions at the bounds), so its critics "
            "learn from a = ±1 only; yet the deterministic policy tanh(μ) that SAC's actor learns from them keeps "
            f"{fmt(100 * (1 - at_bounds.get('sac_bangbang', np.nan)))}% of its evaluation actions inside. "
            + (
                f"It is even the first to reach {fmt(SOLVED, 0)} (median {fmt(solved['sac_bangbang'] / 1e3, 0)}k "
                "environment steps): full-force pushes seem to cover Cartpole's states faster than Gaussian noise; "
                "it is the staying there that it does worse. "
                if first == "sac_bangbang"
                else ""
            )
            + 'The thesis does not say why its SAC-Bang-Bang failed; its scale (see "Where the claims may depend on '
            'scale") is one difference we could not test on CPUs. The literature does not back a failure either: '
            + SEYDE
            + "\n"
        )
