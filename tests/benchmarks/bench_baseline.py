"""Benchmark 13: what the baseline's candidates cost against the `study` preset, side by side in
one process (issue 32, item 3: a candidate may cost a run no more than `study`).

The candidates are the runs of sweeps/reproduction/baseline-candidates.toml (plain SAC on
Cartpole, each the `study` preset with one change from the diagnosis of its falls), the first
seed of each, interleaved epoch by epoch as benchmark 9 does (bench_calibration.measure); the
costs go to results/reproduction/baseline-candidates/cost.csv (but with --quick), which
REPRODUCTION.md's baseline section reads.

    .venv/bin/python tests/benchmarks/bench_baseline.py [--epochs 60] [--markdown FILE]
    (or as section 13 of tests/benchmarks/run_all.py)
"""

from __future__ import annotations

import _common  # noqa: F401

from _common import ROOT, emit, interleaved_parser, machine, table
from bench_calibration import candidates, measure

from analysis.documents.reproduction import RESULTS_DIR, SWEEPS
from analysis.documents.reproduction.baseline import CANDIDATES, COST_BAR, COST_CSV, KNOBS

SWEEP = ROOT / "sweeps" / "reproduction" / "baseline-candidates.toml"


def main() -> None:
    args = interleaved_parser(__doc__).parse_args()
    cands = candidates(SWEEP, KNOBS, base="study", base_label="the `study` preset")
    rows = measure(args, cands, KNOBS, RESULTS_DIR / SWEEPS[CANDIDATES] / COST_CSV)
    emit(
        args,
        "## 13. The baseline's candidates: their cost against the study preset\n\n"
        f"`tests/benchmarks/bench_baseline.py`, {machine()}, {args.threads} torch thread(s). The first seed of each "
        f"candidate of `sweeps/reproduction/baseline-candidates.toml` (plain SAC, Cartpole), {args.epochs} epochs "
        "after the warm-up, interleaved epoch by epoch in one process, evaluations included; a whole run projected "
        f"as seconds per epoch x its epochs. The bar (issue 32: no costlier than `study`): at most {COST_BAR:g}, "
        "since the ratio of two candidates of the same compute per update is 1 only up to the measurement's noise.\n\n"
        + table(["candidate", "ms per epoch", "whole run s (projected)", "cost × study"], rows),
    )


if __name__ == "__main__":
    main()
