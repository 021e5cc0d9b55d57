"""Show the runs a sweep file expands to (their count, the fields that vary, how many are
already finished); launches nothing and writes nothing."""

from __future__ import annotations

import argparse

from . import add_common, emit, error


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)
    p.add_argument("--all", action="store_true", help="print every run, also of a long sweep")


def main(args: argparse.Namespace) -> int:
    from launcher.api import plan_text
    from launcher.sweepfile import SweepError, load_sweep

    try:
        emit(plan_text(load_sweep(args.file, args.overrides), args.results, show_all=args.all))
    except SweepError as e:
        return error("plan", e)
    return 0
