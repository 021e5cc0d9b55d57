"""The sweep subcommands plan, run, status, cancel and adopt: one module each (launcher.cli
imports only the one asked for). What they share: the FILE and --results arguments, and
turning a SweepError into one line on stderr and exit status 2."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", type=Path, help="the sweep file (TOML), e.g. sweeps/quickstart.toml")
    p.add_argument("--results", metavar="DIR", type=Path, default=Path("results"),
                   help="the results root; the sweep's folder is DIR/<sweep name> (default: results)")


def error(command: str, e: Exception) -> int:
    print(f"sweep {command}: {e}", file=sys.stderr)
    return 2


def emit(text: str) -> None:
    """Print; a reader that went away (`sweep plan FILE | head`) is no error."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
