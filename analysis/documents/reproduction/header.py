"""REPRODUCTION.md's opening: what the document is, the study's commands, its scale and
conventions, and the heading of the verdicts' table (render writes the table under it)."""

from __future__ import annotations

from ..document import Doc, fmt, markdown_table
from ...names import fmt_value
from ...thesis import LARGE_DELTA, SMALL_DELTA
from .study import SWEEPS, Study


def study_commands() -> str:
    """The commands that make the study, in its order, with the sweeps the document reads (SWEEPS)."""
    run = "sweep run sweeps/reproduction/{}.toml --results results/reproduction"
    lines = [
        (run.format(SWEEPS["calibration"]), "the baseline's calibration"),
        ("sweep toy --out results/reproduction/toy", "C1"),
        (run.format(SWEEPS["grid"]), "C2, C3"),
        (run.format(SWEEPS["beta_max"]), "NGOAC's bound"),
        (run.format(SWEEPS["candidates"]), "the baseline's fix"),
        (run.format(SWEEPS["confirmation"]), "... confirmed"),
        (run.format(SWEEPS["benchmark"]), "C4"),
        (run.format(SWEEPS["replay"]), "C5"),
        ("sweep reproduction", "this file"),
    ]
    width = max(len(command) for command, _ in lines) + 2
    return "\n".join(f"{command:<{width}}# {what}" for command, what in lines)


def sweeps_table(study: Study) -> str:
    """One row per sweep, from its runs' own records: the preset and what it sets that matters
    for cost, the seeds, how many runs finished, and the commits of the code that made them."""
    rows = []
    for key, name in SWEEPS.items():
        res = study.sweeps.get(key)
        if res is None:
            rows.append([f"`{name}`", "not run yet", "–", "–", "–", "–"])
            continue
        planned, done = res.runs, study.runs(key)
        described = done if len(done) else planned
        settings = sorted(
            {
                f"{'-'.join(str(h) for h in hidden)}, batch {batch}, lr {fmt_value(lr)}, {epochs} epochs"
                for hidden, batch, lr, epochs in zip(
                    described["hidden"], described["batch_size"], described["lr_critic"], described["epochs"]
                )
            }
        )
        commits = sorted({c[:7] for c in done["git_commit"] if isinstance(c, str)})
        rows.append(
            [
                f"`{name}`",
                ", ".join(f"`{p}`" for p in sorted(planned["preset"].unique())),
                "; ".join(settings) if len(settings) <= 2 else "one knob per candidate",
                fmt(planned["seed"].nunique(), 0),
                f"{len(done)}/{len(planned)}",
                ", ".join(commits) or "–",
            ]
        )
    return markdown_table(
        ["sweep", "preset", "networks, batch, learning rate, epochs", "seeds", "finished/planned", "commits"], rows
    )


def section(study: Study, doc: Doc) -> None:
    doc.add(
        f"""# Reproduction: the thesis's Cartpole evidence, measured with seeds

This document is written by `sweep reproduction` from the run files committed under
`results/reproduction/` and the thesis's own numbers in `results/thesis/`; a test rebuilds
it and fails if this file differs, so every number here comes from that data. The study:

```bash
{study_commands()}
```

Every sweep runs one preset for all its strategies. On Cartpole (`agents/config.py`): `grid`
is the `laptop` preset with an MLP of 64-64, batch 256, learning rate 1e-3 for actor and
critics, 1000 epochs; `study` is `grid` with 128-128, the calibrated baseline below; `study2` is
`study` with a slower target update, tau 0.02, the baseline confirmed on seeds that chose nothing,
which the evidence sweeps are rerun at on fresh seeds, `-study2` in their names), far
smaller than the thesis's 512 environments, batch 4096 and 12 updates per step; Ant and Humanoid
run at their own entries of these presets, chosen by Ant's calibrations below. The sweeps,
from their runs' own records (the preset is part of a run's identity, so a sweep rerun at
another preset trains new runs; git keeps the earlier study):

{sweeps_table(study)}
A run's score is the mean of its last
five evaluations; a cell is the mean over its seeds. Intervals are 95% and name their method:
where the cells compared ran the same seeds, the seed is the unit and an effect is paired by
seed (Student-t over seeds; Fieller's interval for a ratio, "[unbounded]" where the
denominator's own interval holds 0); a mean over a few seeds has a
Student-t interval; a Cartpole score's mean, bimodal, the DKW interval in the score's known
range; IQMs and probabilities of improvement rliable's stratified bootstrap. Each claim's
verdict reads its effect by one rule against a margin fixed before the data (an effect that
matters, no effect that matters, an effect smaller than the margin, or inconclusive;
`analysis.inference`), and identical runs count once. "Small δ" means δ ∈ {{{", ".join(fmt_value(d) for d in SMALL_DELTA)}}},
"large δ" δ ∈ {{{", ".join(fmt_value(d) for d in LARGE_DELTA)}}}. Conventions in full:
`analysis/documents/reproduction/__init__.py`.

## Verdicts
"""
    )
