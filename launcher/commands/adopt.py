"""Make a sweep file the owner of its results folder again, after its sweep.json (the plan
that marks the folder as this sweep's) was deleted or became unreadable. Every run folder
in it must be one of the file's planned runs (by name, and by the config in its
config.json where that is readable), else nothing is written. An unreadable sweep.json is
moved to results/<name>/_damaged/; no run is touched, so `sweep run FILE` afterwards skips
the finished runs and continues the others. Trains nothing."""

from __future__ import annotations

import argparse

from . import add_common, emit, error


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)


def main(args: argparse.Namespace) -> int:
    from launcher.api import adopt
    from launcher.sweepfile import SweepError, load_sweep

    try:
        emit(adopt(load_sweep(args.file, args.overrides), args.results))
    except SweepError as e:
        return error("adopt", e)
    return 0
