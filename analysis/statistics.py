"""Statistics over runs, by role: the public functions of four modules in one namespace
(analysis.statistics); each module keeps them, with the rest of its own.

Inference a referee would accept (analysis.inference): the seed as the unit, intervals that
cover at n = 3, one rule for an effect and its absence, identical runs counted once:

    e = grid_effect(runs, ["beta_ub", "delta"])   # large- minus small-delta cells, paired by seed
    judge(e.difference, 50)                       # "an effect that matters", "no effect that matters", ...
    difference(x, y, paired=True)                 # Effect of mean(x) - mean(y): Student-t over seeds, or Welch
    ratio(x, y, paired=True)                      # Effect of mean(x) / mean(y): Fieller's interval
    mean_interval(x), bounded_interval(scores, (-2, 499))   # small-n means (t; DKW in a known range)
    identical_runs(res.metrics)                   # run -> its first identical twin; Effect

Over seeds and tasks (analysis.stats, after Agarwal et al. 2021):

    m = score_matrix(bench.runs)                  # strategy -> (runs, tasks), min-max per env; ScoreMatrix
    interval_estimates(m.scores, iqm)             # IQM, 95% stratified bootstrap CIs
    interval_estimates({"oac": (m.scores["ngoac"], m.scores["oac"])}, probability_of_improvement)
    performance_profile(m.scores)                 # plot_interval_estimates, plot_performance_profiles

Bands, shares and bootstrap effects (analysis.intervals):

    mean_band(values)                             # a curve's bootstrap band of the mean over runs
    solved_share(scores, 450), wilson_interval(k, n)   # success rates
    delta_effect(runs, ["beta_ub", "delta"])      # large- minus small-delta cells (and ratio), bootstrap CI
    mean_ratio(oac_scores, sac_scores)            # a ratio of means (a share of SAC's), bootstrap CI
    rules_out(low, high, below=-50)               # does a CI rule out the effects that would matter

Sensitivity to the hyperparameters (analysis.sensitivity):

    importance(runs, "oac", "cartpole")           # fANOVA: delta, beta_ub, interaction; importance_interval
    robustness(runs, "oac", "cartpole")           # share of cells within 10% of the best
    t = sensitivity_table(runs)                   # every grid; importance_frame(t), robustness_frame(t)
    describe_sensitivity(t), plot_importance(t), plot_robustness(runs)

Two names differ from their namesakes elsewhere: `difference` is inference's (of two samples;
tables.difference subtracts two tables) and `mean_interval` inference's Student-t interval
(intervals.mean_interval is a bootstrap one).
"""

from .inference import Effect, bounded_interval, difference, grid_effect, identical_runs, judge, mean_interval, ratio
from .intervals import delta_effect, mean_band, mean_ratio, rules_out, solved_share, wilson_interval
from .sensitivity import (
    describe_sensitivity,
    importance,
    importance_frame,
    importance_interval,
    plot_importance,
    plot_robustness,
    robustness,
    robustness_frame,
    sensitivity_table,
)
from .stats import (
    ScoreMatrix,
    interval_estimates,
    iqm,
    performance_profile,
    plot_interval_estimates,
    plot_performance_profiles,
    probability_of_improvement,
    score_matrix,
)

__all__ = [
    # inference over a few seeds
    "grid_effect",
    "judge",
    "difference",
    "ratio",
    "mean_interval",
    "bounded_interval",
    "identical_runs",
    "Effect",
    # over seeds and tasks
    "score_matrix",
    "ScoreMatrix",
    "interval_estimates",
    "iqm",
    "probability_of_improvement",
    "performance_profile",
    "plot_interval_estimates",
    "plot_performance_profiles",
    # bands, shares, bootstrap effects
    "mean_band",
    "solved_share",
    "wilson_interval",
    "delta_effect",
    "mean_ratio",
    "rules_out",
    # sensitivity
    "importance",
    "importance_interval",
    "robustness",
    "sensitivity_table",
    "importance_frame",
    "robustness_frame",
    "describe_sensitivity",
    "plot_importance",
    "plot_robustness",
]
