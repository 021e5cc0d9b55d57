"""Results -> tables, figures, statistics. Reads only the run files (agents.schema), never
the training code (and never imports torch).

    res = analysis.load("results/grid")        # a run dir, a sweep folder or a results root: Results
    res.runs, res.metrics, res.histograms      # pandas DataFrames; res.problems: what is unfinished
    t = analysis.tables.grid_table(res.runs, "oac", "cartpole")   # Tables C.2 to C.10
    analysis.tables.best_pairs(res.runs, "oac")                    # Tables 5.2, 5.3, C.1
    analysis.tables.to_markdown(t)                                 # to_latex(t), to_csv(t)
    analysis.figures.plot_curves(res.runs, res.metrics, "delta", panels="algorithm")
    e = analysis.statistics.grid_effect(res.runs, ["beta_ub", "delta"])   # paired by seed
    analysis.statistics.judge(e.difference, 50)   # "an effect that matters", "no effect that matters", ...
    thesis = analysis.load(analysis.thesis.THESIS_DIR)   # the thesis's own numbers, same API
    analysis.tables.thesis_best_pairs("oac")             # Table 5.2 as printed

Where the rest is:

    analysis.load, Results    loading; load(path, strict=False).broken lists unreadable files
                              (analysis.load's BrokenFile, NotAResultsFolder, STATUSES; RunFileError)
    analysis.tables           grid_table, success_table (shares that solved, Wilson CIs), solved_runs,
                              best_pairs, thesis_best_pairs, difference (reproduced - thesis),
                              to_markdown, to_latex, to_csv
    analysis.figures          plot_curves, plot_sensitivity, plot_histograms, curve_stats, save_figure
    analysis.statistics       by role: inference over a few seeds (analysis.inference), IQMs and
                              performance profiles over seeds and tasks (analysis.stats), bands,
                              shares and bootstrap effects (analysis.intervals), fANOVA importance
                              and robustness (analysis.sensitivity)
    analysis.thesis           the thesis's facts the analysis compares against: its tables,
                              its small and large deltas, erratum 7
    analysis.report           `sweep report`: every table and figure of a folder, with an index page
    analysis.documents        the builders of REPRODUCTION.md, PRUNING.md and the notebook

The names of the flat list this package exported before (analysis.grid_table, analysis.iqm,
analysis.plot_curves, analysis.delta_effect, ...) still resolve, to the same objects, from the
modules that define them (OLD_NAMES); they are no longer in __all__.
"""

from agents.schema import RunFileError

from . import figures, statistics, tables, thesis
from .load import Results, load

__all__ = ["load", "Results", "RunFileError", "tables", "figures", "statistics", "thesis"]

# The flat names of the face before, by the module each now resolves from (analysis.MODULE.NAME),
# the same objects as before. The modules themselves (inference, intervals, stats, sensitivity,
# names) stay attributes too.
_OLD_FACE = {
    "load": ("BrokenFile", "NotAResultsFolder", "STATUSES"),
    "thesis": ("THESIS_DIR",),
    "tables": (
        "thesis_best_pairs",
        "grid_table",
        "success_table",
        "solved_runs",
        "best_pairs",
        "difference",
        "GridTable",
        "BestPairs",
        "to_markdown",
        "to_latex",
        "to_csv",
    ),
    "figures": ("plot_curves", "plot_sensitivity", "plot_histograms", "curve_stats", "save_figure"),
    # every name of analysis.statistics was flat before, but the three it added (inference's
    # difference, ratio and mean_interval: the flat `difference` was tables')
    "statistics": tuple(n for n in statistics.__all__ if n not in ("difference", "ratio", "mean_interval")),
}
OLD_NAMES = {name: module for module, names in _OLD_FACE.items() for name in names}


def __getattr__(name: str):
    """An old flat name (analysis.grid_table, ...), resolved when first asked for."""
    if name in OLD_NAMES:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{OLD_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
