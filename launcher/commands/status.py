"""Show how far a sweep is: counts and a table of finished / running / pending / failed /
damaged runs with the disk use of each (disk_mb: its files, in MB) and of the sweep, each
failure's reason and traceback, each damaged run's unreadable file (`sweep run FILE
--retry-failed` trains those again), the local sweep's processes (running, or dead: killed
without finishing) and the SLURM job ids and states. Works from any shell (it reads the
results folder)."""

from __future__ import annotations

import argparse

from . import add_common, emit, error


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)
    p.add_argument("--all", action="store_true", help="print every run, also of a long sweep")


def main(args: argparse.Namespace) -> int:
    from launcher.api import status_text
    from launcher.sweepfile import SweepError, load_sweep

    try:
        emit(status_text(load_sweep(args.file, args.overrides), args.results, show_all=args.all))
    except SweepError as e:
        return error("status", e)
    return 0
