"""Results -> tables, figures, notebook. Reads only the run files (agents.schema), never
the training code (and never imports torch).

    res = analysis.load("results/grid")        # a run dir, a sweep folder or a results root
    res.runs, res.metrics, res.histograms      # pandas DataFrames; res.problems: what is unfinished
    analysis.load("results/grid", strict=False).broken   # unreadable files listed (with what to do), not raised
    analysis.grid_table(res.runs, "oac", "cartpole")     # Tables C.2 to C.10
    analysis.success_table(res.runs, "oac", "cartpole")  # the share of seeds that solved (>= 450), Wilson CIs
    analysis.solved_runs(res.runs)                       # score -> 1 if solved else 0 (shares, effects on them)
    analysis.best_pairs(res.runs, "oac")                 # Tables 5.2, 5.3, C.1
    analysis.to_markdown(t), to_latex(t), to_csv(t)
    analysis.plot_curves(res.runs, res.metrics, "delta", panels="algorithm")
    analysis.plot_sensitivity(res.runs, "delta", env="cartpole")
    analysis.plot_histograms(res.runs, res.histograms, "delta", algorithm="oac", env="cartpole")
    thesis = analysis.load(analysis.THESIS_DIR)          # the thesis's own numbers, same API

Sensitivity (analysis.sensitivity) and statistics over seeds and tasks (analysis.stats):

    analysis.importance(res.runs, "oac", "cartpole")     # fANOVA: delta, beta_ub, interaction
    analysis.robustness(res.runs, "oac", "cartpole")     # share of cells within 10% of the best
    t = analysis.sensitivity_table(res.runs)             # every grid; importance_frame(t), robustness_frame(t)
    analysis.describe_sensitivity(t), analysis.plot_importance(t), analysis.plot_robustness(res.runs)
    m = analysis.score_matrix(bench.runs)                # strategy -> (runs, tasks), min-max per env
    analysis.interval_estimates(m.scores, analysis.iqm)  # IQM, 95% stratified bootstrap CIs
    analysis.interval_estimates({"oac": (m.scores["ngoac"], m.scores["oac"])},
                                analysis.probability_of_improvement)
    analysis.performance_profile(m.scores)               # plot_interval_estimates, plot_performance_profiles
    analysis.solved_share(scores, 450), analysis.wilson_interval(k, n)  # success rates (analysis.intervals)
    analysis.mean_band(values)                           # a curve's bootstrap band of the mean over runs
    analysis.delta_effect(runs, ["beta_ub", "delta"])     # large- minus small-delta cells (and ratio), bootstrap CI
    analysis.mean_ratio(oac_scores, sac_scores)          # a ratio of means (a share of SAC's), bootstrap CI
    analysis.rules_out(low, high, below=-50)             # does a CI rule out the effects that would matter

Inference a referee would accept (analysis.inference): the seed as the unit, intervals that
cover at n = 3, one rule for an effect and its absence, identical runs counted once:

    e = analysis.grid_effect(runs, ["beta_ub", "delta"])  # paired by seed where the cells share seeds
    analysis.judge(e.difference, 50)                      # "an effect that matters", "no effect that matters", ...
    analysis.inference.difference(x, y, paired=True)     # Student-t over seeds, or Welch; .ratio: Fieller
    analysis.inference.mean_interval(x), analysis.bounded_interval(scores, (-2, 499))  # small-n means
    analysis.identical_runs(res.metrics)                  # run -> its first identical twin

`sweep report` (analysis.report, launcher.commands.report) writes all of them into a folder with
an index page.
"""

from agents.schema import RunFileError

from .figures import curve_stats, plot_curves, plot_histograms, plot_sensitivity, save_figure
from .load import STATUSES, THESIS_DIR, BrokenFile, NotAResultsFolder, Results, load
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
from . import inference
from .inference import Effect, bounded_interval, grid_effect, identical_runs, judge
from .intervals import delta_effect, mean_band, mean_ratio, rules_out, solved_share, wilson_interval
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
from .tables import (
    BestPairs,
    GridTable,
    best_pairs,
    difference,
    grid_table,
    solved_runs,
    success_table,
    thesis_best_pairs,
    to_csv,
    to_latex,
    to_markdown,
)

__all__ = [
    "load",
    "Results",
    "BrokenFile",
    "STATUSES",
    "THESIS_DIR",
    "RunFileError",
    "NotAResultsFolder",
    "grid_table",
    "success_table",
    "solved_runs",
    "solved_share",
    "rules_out",
    "delta_effect",
    "mean_ratio",
    "wilson_interval",
    "mean_band",
    "best_pairs",
    "thesis_best_pairs",
    "difference",
    "GridTable",
    "BestPairs",
    "to_markdown",
    "to_latex",
    "to_csv",
    "plot_curves",
    "plot_sensitivity",
    "plot_histograms",
    "curve_stats",
    "save_figure",
    "importance",
    "importance_interval",
    "robustness",
    "sensitivity_table",
    "importance_frame",
    "robustness_frame",
    "describe_sensitivity",
    "plot_importance",
    "plot_robustness",
    "iqm",
    "probability_of_improvement",
    "interval_estimates",
    "performance_profile",
    "score_matrix",
    "ScoreMatrix",
    "plot_interval_estimates",
    "plot_performance_profiles",
    "inference",
    "Effect",
    "grid_effect",
    "judge",
    "bounded_interval",
    "identical_runs",
]
