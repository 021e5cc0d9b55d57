"""Stop what runs for a sweep: its local sweep process (every run saves a checkpoint at the
end of its epoch) or its SLURM jobs (scancel; they save a checkpoint and are not
requeued). It waits until the local sweep has stopped, at most --timeout seconds (its runs
stop at the end of their epoch); SLURM's scancel returns at once. `sweep run FILE` continues
the runs later."""

from __future__ import annotations

import argparse

from . import add_common, error


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)
    p.add_argument(
        "--timeout",
        metavar="S",
        type=float,
        default=60.0,
        help="local: wait at most S seconds for the sweep to stop (default: 60; 0: do not wait)",
    )


def main(args: argparse.Namespace) -> int:
    from launcher.api import cancel
    from launcher.sweepfile import SweepError, load_sweep

    if not args.timeout >= 0:  # NaN too
        return error("cancel", f"--timeout {args.timeout:g}: the seconds to wait must be >= 0")
    try:
        sweep = load_sweep(args.file, args.overrides)
        done = cancel(sweep, args.results, wait_s=args.timeout)
    except SweepError as e:
        return error("cancel", e)
    print("\n".join(done) if done else f"sweep {sweep.name}: nothing is running")
    if done:
        extra = f" --results {args.results}" if str(args.results) != "results" else ""
        print(f"continue with: sweep run {args.file}{extra}")
    return 0
