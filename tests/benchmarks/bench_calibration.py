"""Benchmark 9: what the calibration's candidate presets cost, side by side in one process
(issue 18, item 1).

The candidates are the runs of sweeps/reproduction/calibration.toml (plain SAC on Cartpole,
each the `grid` preset with one change), seed 0 of each. They advance epoch by epoch in turn
(the order rotated each epoch; evaluations included, file writes not) for --epochs epochs
after the warm-up; a whole run is projected as seconds per epoch x its epochs, and its cost is
given as a multiple of the `grid` preset's, the ratio the calibration's cost bar is about. The
calibration's own runs ran two at a time beside other work, so their wall seconds are noisier
than these ratios, which REPRODUCTION.md's calibration takes as the cost: the script writes them
to results/reproduction/calibration/cost.csv (but with --quick).

    .venv/bin/python tests/benchmarks/bench_calibration.py [--epochs 60] [--markdown FILE]
    (or as section 9 of tests/benchmarks/run_all.py)
"""

from __future__ import annotations

import _common  # noqa: F401

from _common import ROOT, emit, interleaved_parser, machine, projected_runs, table

from analysis.reproduction import RESULTS_DIR, SWEEPS
from analysis.reproduction.calibration import CALIBRATION_KNOBS, COST_CSV as CALIBRATION_COST_CSV

SWEEP = ROOT / "sweeps" / "reproduction" / "calibration.toml"
# the knobs a candidate changes, and where its costs go: the calibration's own (REPRODUCTION.md reads them)
KNOBS = CALIBRATION_KNOBS
COST_CSV = RESULTS_DIR / SWEEPS["calibration"] / CALIBRATION_COST_CSV


def candidates():
    """(label, config) of seed 0 of each candidate, the `grid` preset's first."""
    from agents.config import preset
    from launcher import load_sweep

    grid = preset("grid", "cartpole", algorithm="sac")
    out = []
    for run in load_sweep(SWEEP).runs:
        if run.config.seed != 0:
            continue
        changed = [k for k in KNOBS if getattr(run.config, k) != getattr(grid, k)]
        label = ", ".join(f"{k} {getattr(run.config, k)}" for k in changed) or "the grid preset"
        out.append((label, run.config))
    return sorted(out, key=lambda c: c[0] != "the grid preset")


def main() -> None:
    args = interleaved_parser(__doc__).parse_args()
    cands = candidates()
    seconds, projected = projected_runs({label: cfg for label, cfg in cands}, args)
    per_epoch = [seconds[label] for label, _ in cands]
    whole = [projected[label] for label, _ in cands]
    rows = [[label, pe * 1e3, w, w / whole[0]] for (label, _), pe, w in zip(cands, per_epoch, whole)]
    if not args.quick:  # one row per candidate, its knobs as the sweep file's values: REPRODUCTION.md reads it
        import pandas as pd
        from agents.schema import atomic_write_bytes

        frame = pd.DataFrame([{k: str(getattr(cfg, k)) for k in KNOBS} for _, cfg in cands]).assign(
            seconds_per_epoch=per_epoch, whole_run_seconds=whole, cost=[w / whole[0] for w in whole]
        )
        atomic_write_bytes(COST_CSV, frame.to_csv(index=False).encode())
    emit(
        args,
        "## 9. The calibration's candidate presets: their cost against the grid preset\n\n"
        f"`tests/benchmarks/bench_calibration.py`, {machine()}, {args.threads} torch thread(s). Seed 0 of each "
        f"candidate of `sweeps/reproduction/calibration.toml` (plain SAC, Cartpole), {args.epochs} epochs after "
        "the warm-up, interleaved epoch by epoch in one process; a whole run projected as seconds per epoch x "
        "its epochs. The calibration's cost bar is the last column: at most 2.6 (90 s where grid took 35 s).\n\n"
        + table(["candidate", "ms per epoch", "whole run s (projected)", "cost × grid"], rows),
    )


if __name__ == "__main__":
    main()
