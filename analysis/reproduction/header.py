"""REPRODUCTION.md's opening: what the document is, the study's commands, its scale and
conventions, and the heading of the verdicts' table (render writes the table under it)."""

from __future__ import annotations

from ..document import Doc
from ..intervals import LARGE_DELTA, SMALL_DELTA
from ..names import fmt_value
from .study import SWEEPS, Study


def section(study: Study, doc: Doc) -> None:
    counts = []
    for key, name in SWEEPS.items():
        res = study.sweeps.get(key)
        planned = 0 if res is None else len(res.runs)
        done = len(study.runs(key))
        counts.append(f"`{name}` {done}/{planned}")
    doc.add(
        f"""# Reproduction: the thesis's Cartpole evidence, measured with seeds

This document is written by `sweep reproduction` from the run files committed under
`results/reproduction/` and the thesis's own numbers in `results/thesis/`; a test rebuilds
it and fails if this file differs, so every number here comes from that data. The study:

```bash
sweep run sweeps/reproduction/calibration.toml --results results/reproduction   # the baseline's calibration
sweep toy --out results/reproduction/toy                                          # C1
sweep run sweeps/reproduction/c2-grid.toml --results results/reproduction         # C2, C3
sweep run sweeps/reproduction/ngoac-beta-max.toml --results results/reproduction  # NGOAC's bound
sweep run sweeps/reproduction/c4-benchmark.toml --results results/reproduction    # C4
sweep run sweeps/reproduction/c5-replay.toml --results results/reproduction       # C5
sweep reproduction                                                                # this file
```

All runs are Cartpole at the `grid` preset (`agents/config.py`: the `laptop` preset with an
MLP of 64-64, batch 256, learning rate 1e-3 for actor and critics, 1000 epochs; the same for
every strategy), far smaller than the thesis's 512 environments, batch 4096 and 12 updates
per step. Finished runs per sweep: {", ".join(counts)}. A run's score is the mean of its last
five evaluations; a cell is the mean over its seeds; intervals are 95% (bootstrap over seeds
unless said otherwise). "Small δ" means δ ∈ {{{", ".join(fmt_value(d) for d in SMALL_DELTA)}}},
"large δ" δ ∈ {{{", ".join(fmt_value(d) for d in LARGE_DELTA)}}}. Conventions in full:
`analysis/reproduction/__init__.py`.

## Verdicts
"""
    )
