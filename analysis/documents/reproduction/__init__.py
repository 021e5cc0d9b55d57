"""REPRODUCTION.md: the thesis's claims C1 to C5 against the reproduction study's data.

    sweep reproduction [--results results/reproduction] [--out REPRODUCTION.md] [--check]

(the command: launcher.commands.reproduction; here: Study.load and render).

The study is the sweep files of sweeps/reproduction/ (run with `--results
results/reproduction`) and the toy example (`sweep toy --out results/reproduction/toy`);
their run files are committed. This package reads them (and the thesis's numbers in
results/thesis/) and writes the document, every number in it computed here from those
files, and its figures as PNG files under results/reproduction/figures/. `--check`
rebuilds the text and exits 1 if the committed document differs (the test suite does
this, so the document cannot drift from the data).

One module per part of the document, in its order (SECTIONS; each has `section(study,
doc)`): calibration, falls (why the baseline falls back after solving), baseline (a preset that holds,
confirmed on fresh seeds), seeds (which seeds chose and which made the evidence), c1, c2, ngoac_bound (does NGOAC's KL bound bind), c3, c4, c5,
ant_calibration (Ant's preset), ant_walk (a second Ant calibration, where SAC walks), ant (C2
and C3 on Ant, in relative terms), humanoid (C3's
geometry on Humanoid), cost (scale and cost), and header (the opening, written above the
verdicts' table) with changes (the verdicts before the rerun beside today's, written under
that table). They share
study (the constants, Study and the helpers of more than one section), which imports none
of them; the statistics any sweep can use are in analysis.intervals, the text formatters
and Doc in analysis.documents.document.

Conventions (the same in every section):
- A run's score is the mean of its last five evaluations (agents.schema.score); a cell's
  score is the mean over its seeds. Only finished runs count.
- Intervals are 95% and name their method (analysis.inference): where the cells compared
  ran the same seeds (the delta cells of a sweep), the seed is the unit and an effect is
  computed seed by seed (Student-t over seeds; Fieller's interval for a ratio, written
  "[unbounded]" where the denominator's own interval holds 0: document.fmt_effect); a mean over
  a few seeds has a Student-t interval; a Cartpole score's mean (bimodal) the DKW interval
  in the score's known range (study.CARTPOLE_RANGE), which covers at any n; IQMs and
  probabilities of improvement rliable's stratified bootstrap (analysis.stats); fANOVA
  importances a percentile bootstrap over each cell's seeds. The figures' bands are
  bootstrap intervals of the mean curve over runs (intervals.mean_band). Shares of seeds
  that solved (score >= SOLVED) have Wilson intervals (intervals.solved_share).
- Every verdict reads its effect by one rule (inference.judge; study.claim_half for a
  claim's side) against a margin fixed before the rerun (study.NO_FALL_SCORE,
  study.NO_GAIN_P, study.NO_FALL_RATIO): an effect that matters, no effect that matters,
  an effect smaller than the margin, or inconclusive.
- Runs whose metrics are identical (NGOAC where its bound never binds, at every delta)
  count once: Study's twin_of, and the tables' "distinct runs".
- "Small delta" is delta in SMALL_DELTA, "large delta" is delta in LARGE_DELTA; the delta
  effect is the mean over the large-delta cells minus the mean over the small-delta cells,
  every beta_UB of the grid weighted the same.
- Exploration diagnostics of a run (share of actions at the bounds, share of states whose
  step the KL bound limited, the KL used, NGOAC's beta) are means over its epochs after
  the warm-up (the epochs that explore with the strategy).
"""

from __future__ import annotations

from pathlib import Path

from ..document import Doc, markdown_table
from ...intervals import BOOTSTRAP_REPS, SEED
from ...thesis import LARGE_DELTA, SMALL_DELTA
from . import (
    ant,
    ant_calibration,
    ant_walk,
    baseline,
    c1,
    c2,
    c3,
    c4,
    c5,
    calibration,
    changes,
    cost,
    falls,
    header,
    humanoid,
    ngoac_bound,
    seeds,
)
from .calibration import (
    CALIBRATION_COST,
    CALIBRATION_KNOBS,
    CALIBRATION_SOLVED,
    calibration_choice,
    calibration_frontier,
)
from .study import AT_BOUND, DOCUMENT, FIGURES, RESULTS_DIR, ROOT, SOLVED, SWEEPS, TOY, Study

__all__ = [
    "AT_BOUND",
    "BOOTSTRAP_REPS",
    "CALIBRATION_COST",
    "CALIBRATION_KNOBS",
    "CALIBRATION_SOLVED",
    "DOCUMENT",
    "FIGURES",
    "LARGE_DELTA",
    "RESULTS_DIR",
    "ROOT",
    "SECTIONS",
    "SEED",
    "SMALL_DELTA",
    "SOLVED",
    "SWEEPS",
    "TOY",
    "Study",
    "calibration_choice",
    "calibration_frontier",
    "render",
]

SECTIONS = (
    calibration,
    falls,
    baseline,
    seeds,
    c1,
    c2,
    ngoac_bound,
    c3,
    c4,
    c5,
    ant_calibration,
    ant_walk,
    ant,
    humanoid,
    cost,
)  # the document's parts, in order


def render(study: Study, figures_dir: Path, document: Path = DOCUMENT, write_figures: bool = True) -> str:
    """The document's text, with links to its figures in `figures_dir`, which it writes
    there unless write_figures is false (the text is the same either way)."""
    doc = Doc(figures_dir, document, write_figures)
    body = Doc(figures_dir, document, write_figures)
    for part in SECTIONS:
        part.section(study, body)
    header.section(study, doc)
    doc.add(
        markdown_table(
            ["claim", "verdict", "in one line"],
            [[c, v, w.split(". ")[0].rstrip(".") + "."] for c, v, w in body.verdicts],
        )
    )
    changes.section(study, doc, body.verdicts)
    return "\n".join(doc.parts + body.parts)
