"""Results -> tables, figures, notebook. Reads only the run files (agents.schema), never
the training code (and never imports torch).

    res = analysis.load("results/grid")        # a run dir, a sweep folder or a results root
    res.runs, res.metrics, res.histograms      # pandas DataFrames; res.problems: what is unfinished
    analysis.grid_table(res.runs, "oac", "cartpole")     # Tables C.2 to C.10
    analysis.best_pairs(res.runs, "oac")                 # Tables 5.2, 5.3, C.1
    analysis.to_markdown(t), to_latex(t), to_csv(t)
    analysis.plot_curves(res.runs, res.metrics, "delta", panels="algorithm")
    analysis.plot_sensitivity(res.runs, "delta", env="cartpole")
    analysis.plot_histograms(res.runs, res.histograms, "delta", algorithm="oac", env="cartpole")
    thesis = analysis.load(analysis.THESIS_DIR)          # the thesis's own numbers, same API

`sweep report` (analysis.report) writes all of them into a folder with an index page.
"""
from agents.schema import RunFileError

from .figures import curve_stats, plot_curves, plot_histograms, plot_sensitivity, save_figure
from .load import STATUSES, THESIS_DIR, Results, load
from .tables import (BestPairs, GridTable, best_pairs, difference, grid_table, thesis_best_pairs, to_csv,
                     to_latex, to_markdown)

__all__ = [
    "load", "Results", "STATUSES", "THESIS_DIR", "RunFileError",
    "grid_table", "best_pairs", "thesis_best_pairs", "difference", "GridTable", "BestPairs",
    "to_markdown", "to_latex", "to_csv",
    "plot_curves", "plot_sensitivity", "plot_histograms", "curve_stats", "save_figure",
]
