"""Stop what runs for a sweep: its local sweep process (every run saves a checkpoint at the
end of its epoch) or its SLURM jobs (scancel; they save a checkpoint and are not
requeued). `sweep run FILE` continues the runs later."""
from __future__ import annotations

import argparse

from . import add_common, error


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)
    p.add_argument("--wait", metavar="S", type=float, default=60.0,
                   help="seconds to wait for a local sweep to stop (default: 60)")


def main(args: argparse.Namespace) -> int:
    from launcher.api import cancel
    from launcher.sweepfile import SweepError, load_sweep
    try:
        sweep = load_sweep(args.file)
        done = cancel(sweep, args.results, wait_s=args.wait)
    except SweepError as e:
        return error("cancel", e)
    print("\n".join(done) if done else f"sweep {sweep.name}: nothing is running")
    if done:
        extra = f" --results {args.results}" if str(args.results) != "results" else ""
        print(f"continue with: sweep run {args.file}{extra}")
    return 0
