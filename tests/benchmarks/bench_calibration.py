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

from analysis.documents.reproduction import RESULTS_DIR, SWEEPS
from analysis.documents.reproduction.calibration import CALIBRATION_KNOBS, COST_CSV as CALIBRATION_COST_CSV

SWEEP = ROOT / "sweeps" / "reproduction" / "calibration.toml"
# the knobs a candidate changes, and where its costs go: the calibration's own (REPRODUCTION.md reads them)
KNOBS = CALIBRATION_KNOBS
COST_CSV = RESULTS_DIR / SWEEPS["calibration"] / CALIBRATION_COST_CSV


def candidates(sweep=SWEEP, knobs=KNOBS, base: str = "grid", base_label: str = "the grid preset"):
    """(label, config) of the first seed of each candidate of `sweep`, the base preset's first:
    each candidate labelled by the `knobs` it changes from `base`."""
    from agents.config import preset
    from launcher import load_sweep

    reference = preset(base, "cartpole", algorithm="sac")
    runs = load_sweep(sweep).runs
    first = min(run.config.seed for run in runs)
    out = []
    for run in runs:
        if run.config.seed != first:
            continue
        changed = [k for k in knobs if getattr(run.config, k) != getattr(reference, k)]
        label = ", ".join(f"{k} {getattr(run.config, k)}" for k in changed) or base_label
        out.append((label, run.config))
    return sorted(out, key=lambda c: c[0] != base_label)


def measure(args, cands, knobs=KNOBS, cost_csv=COST_CSV) -> list[list]:
    """Interleave the candidates' epochs; rows (label, ms per epoch, whole run s, cost x the first),
    and (but with --quick) the costs as a CSV a document reads: one row per candidate, its knobs as
    the sweep file's values."""
    seconds, projected = projected_runs({label: cfg for label, cfg in cands}, args)
    per_epoch = [seconds[label] for label, _ in cands]
    whole = [projected[label] for label, _ in cands]
    if not args.quick:
        import pandas as pd
        from agents.schema import atomic_write_bytes

        frame = pd.DataFrame([{k: str(getattr(cfg, k)) for k in knobs} for _, cfg in cands]).assign(
            seconds_per_epoch=per_epoch, whole_run_seconds=whole, cost=[w / whole[0] for w in whole]
        )
        atomic_write_bytes(cost_csv, frame.to_csv(index=False).encode())
    return [[label, pe * 1e3, w, w / whole[0]] for (label, _), pe, w in zip(cands, per_epoch, whole)]


def main() -> None:
    args = interleaved_parser(__doc__).parse_args()
    rows = measure(args, candidates())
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
