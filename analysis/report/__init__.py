"""Every table and figure that a results folder allows, in one folder with an index page
(Report; the command `sweep report` is launcher.commands.report).

Per sweep folder it writes, where the runs allow: the grid tables (Tables C.2 to C.10)
and best-pair tables (5.2, 5.3, C.1) as Markdown, LaTeX and CSV; reward curves for each
delta, lambda and beta_UB (Figures 5.5, 5.7, 5.11, 5.13, C.1 to C.10); sensitivity plots
(5.6, 5.10, 5.12, 5.14 to 5.16); action histograms (5.8, 5.9, C.6); the benchmark of all
strategies (5.2 to 5.4) and the prioritized-replay study (5.17 to 5.19, D.1 to D.3), as
PNG and PDF. A "Sensitivity" section per sweep of grids gives the fANOVA importance of δ
or λ and of β_UB and the share of cells near the best cell (analysis.sensitivity), in a
table, two figures and a paragraph of plain words; a "Statistics" section per benchmark
sweep gives IQMs with stratified bootstrap CIs, the probability of improvement of NGOAC
over each strategy and performance profiles (analysis.stats, after Agarwal et al. 2021).
DIR/index.md shows them all and lists what was skipped and why (a figure with nothing to
plot says so, checked before matplotlib is called); DIR/index.html is the same page for a
browser (relative links only, no JavaScript: the folder reads after a copy off a cluster). Tables and figures count the runs of
`statuses` (finished only, by default); cells short of seeds are marked †. Given the
thesis's reference, each grid and best-pair table gets the thesis's table beside it and the
difference (reproduced − thesis).

Results loaded with strict=False may hold unreadable files (Results.broken): every readable
run is reported, and the unreadable files are listed (file, what is wrong, what to do:
usually `sweep run FILE --retry-failed`, which trains the run again) in index.md under
"Unreadable run files"; a finished run that lost its metrics is "damaged" and, like a failed
run, counts in no table.

The package, by section: plan (Report: its items and plan, build, the index page and the
summary; resolve_target), grids (GridSections: grid tables, best pairs, sensitivity, effects,
grid figures), statistics (StatisticsSections: benchmark, replay, statistics over seeds and
environments) and pages (Writers: tables and figures into the folder; html_page and the other
page writers). Report inherits the sections; the public names of all four are here.
"""

from .grids import FAMILIES
from .pages import HTML_STYLE, Skip, html_page
from ..thesis import ERRATUM_7
from .plan import UNFINISHED, Report, resolve_target
from .statistics import BOOTSTRAP_REPS, MIN_RUNS

__all__ = [
    "BOOTSTRAP_REPS",
    "ERRATUM_7",
    "FAMILIES",
    "HTML_STYLE",
    "MIN_RUNS",
    "UNFINISHED",
    "Report",
    "Skip",
    "html_page",
    "resolve_target",
]
