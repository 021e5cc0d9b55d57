"""REPRODUCTION.md's C5: the online/offline prioritized replay buffer against uniform replay
(c5-replay)."""

from __future__ import annotations

from ... import figures
from ... import stats
from ..document import Doc, fmt, fmt_ci, fmt_effect, markdown_table
from ...inference import mean_interval
from ...intervals import BOOTSTRAP_REPS, SEED, solved_share
from ...names import algorithm_name, fmt_value
from .study import NO_GAIN_P, SOLVED, SWEEPS, Study, bootstrap_effect, claim_half, open_claim, verdict_of

# the probabilities of improvement that do not matter: within NO_GAIN_P's distance of 0.5, either way
P_MARGIN = (1 - NO_GAIN_P, NO_GAIN_P)
# the claim "no gain" read one-sided by the rule (study.claim_half): its words
GAIN_WORDS = {"yes": "no gain that matters", "no": "a gain that matters", "open": "inconclusive"}


TITLE = "## C5: the online/offline prioritized replay buffer brings no gain (Chapter 5.3)\n"
THESIS = (
    "**The thesis:** learning curves with online fractions α ∈ {0.25, 0.5, 0.75} against uniform "
    "replay (α = 0) for OAC, NGOAC and OAC-RepTrick (Figures 5.17 to 5.19, figures only): no fraction "
    "helps.\n"
)


def section(study: Study, doc: Doc) -> None:
    runs = open_claim(study, doc, "C5", "replay", TITLE, THESIS)
    if runs is None:
        return
    rows, gains = [], {}
    for a in ("oac", "ngoac"):
        r = runs[runs["algorithm"] == a]
        if r["online_fraction"].nunique() < 2:
            continue
        by = {f: r.loc[r["online_fraction"] == f, "score"].to_numpy() for f in sorted(r["online_fraction"].unique())}
        iqm = stats.interval_estimates(by, stats.iqm, reps=BOOTSTRAP_REPS, seed=SEED)
        base, other = min(by), max(by)
        poi = bootstrap_effect(stats.probability_of_improvement, by[other], by[base], null=0.5)
        gains[a] = poi
        for f in by:
            rows.append(
                [
                    algorithm_name(a),
                    fmt_value(f),
                    len(by[f]),
                    fmt_ci(*solved_share(by[f], SOLVED), 2),
                    fmt_ci(*iqm.loc[f, ["estimate", "low", "high"]]),
                    fmt_ci(*mean_interval(r.loc[r["online_fraction"] == f, "auc"])),
                    f"{fmt_effect(poi, 2)} ({GAIN_WORDS[claim_half(poi, P_MARGIN, 'does not rise')]})"
                    if f == other
                    else "",
                ]
            )
    if not gains:
        doc.verdict("C5", "not measured", "The c5-replay sweep has no strategy with both fractions finished yet.")
        return
    doc.add(
        f"**Measured:** the share of seeds that solved (score ≥ {fmt(SOLVED, 0)}, Wilson interval), the IQM of "
        "the score (stratified bootstrap), the mean of all evaluations (Student-t interval), and the "
        "probability that a run with α = 0.5 scores higher than one with α = 0 [95% stratified bootstrap CI], "
        f"read by the rule on the claim's side: a gain that matters is a P above {fmt(NO_GAIN_P, 2)}:\n"
    )
    doc.add(
        markdown_table(
            [
                "strategy",
                "online fraction α",
                "runs",
                f"solved (≥ {fmt(SOLVED, 0)}) [95% CI]",
                "IQM of the score [95% CI]",
                "mean of all evaluations [95% CI]",
                "P(α = 0.5 beats α = 0)",
            ],
            rows,
        )
    )
    shared = sorted(set(runs["run_id"]) & set(study.runs("benchmark")["run_id"]))
    if shared:
        same = sum(_curve(study, "replay", r).equals(_curve(study, "benchmark", r)) for r in shared)
        walls = study.per_run.set_index(["sweep", "run_id"])["wall"]
        trained = [r for r in shared if walls[(SWEEPS["replay"], r)] != walls[(SWEEPS["benchmark"], r)]]
        doc.add(
            f"{len(shared)} of these runs (α = 0) are C4's runs at the same best pairs: the same configs, so the "
            "same run ids. "
            + (
                f"{len(trained)} of them were trained in both sweeps, the others copied from C4's folder"
                if trained
                else "All of them were copied from C4's folder"
            )
            + f" (their wall seconds are C4's); the evaluation curves of {same} of the {len(shared)} are "
            "identical in both folders.\n"
        )
    res = study.sweeps["replay"]
    doc.figure(
        lambda: figures.plot_curves(res.runs, res.metrics, "online_fraction", panels="algorithm"),
        "c5-curves",
        "Evaluation return with uniform replay (α = 0) and half of each batch from the "
        f"newest transitions (α = 0.5), mean over seeds; {figures.BAND}",
    )
    # a claim of no gain, by the one rule: it holds for a strategy unless P shows a gain that
    # matters; a P whose interval holds gains that matter leaves it open
    halves = {a: claim_half(p, P_MARGIN, "does not rise") for a, p in gains.items()}
    verdict = verdict_of(list(halves.values()))
    helped = [a for a, h in halves.items() if h == "no"]
    reading_text = (
        "No strategy gains from the online fraction by a margin that matters"
        if all(h == "yes" for h in halves.values())
        else "The online fraction helps " + " and ".join(algorithm_name(a) for a in helped)
        if helped
        else f"No strategy gains with confidence, but not every interval rules out a gain that matters, P above "
        f"{fmt(NO_GAIN_P, 2)}"
    )
    seeds = int(runs.groupby(["algorithm", "online_fraction"]).size().min())
    doc.verdict(
        "C5",
        verdict,
        reading_text
        + " ("
        + ", ".join(f"{algorithm_name(a)}: P = {fmt_effect(p, 2)} ({GAIN_WORDS[halves[a]]})" for a, p in gains.items())
        + f"). The verdict rests on P, the probability of improvement of the score, by the rule with a margin fixed "
        f"before the rerun (a gain that matters: P above {fmt(NO_GAIN_P, 2)}; no gain that matters: the 90% "
        f"interval below it); "
        f"with {seeds} seeds a cell, only a large gain or loss would show.",
        study.partial("replay"),
    )


def _curve(study: Study, key: str, run_id: str):
    """The evaluation returns of one run of a sweep, epoch by epoch (to compare two folders' copies)."""
    res = study.sweeps[key]
    run = res.runs.loc[res.runs["run_id"] == run_id, "run"].iloc[0]
    m = res.metrics[res.metrics["run"] == run].dropna(subset=["eval_return"])
    return m.set_index("epoch")["eval_return"]
