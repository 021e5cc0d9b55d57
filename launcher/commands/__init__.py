"""The sweep subcommands, one module each (launcher.cli imports only the one asked for): thin
commands that parse their arguments and call the library (agents, launcher, analysis). What
they share: the FILE and --results arguments, and turning bad input into one line on stderr
and exit status 2 (every command's exit statuses: `sweep --help`, docs/commands.md "Exit status")."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

RESULTS = Path("results")  # the default results root (launcher.results.DEFAULT_RESULTS, without its imports)


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", type=Path, help="the sweep file (TOML), e.g. sweeps/quickstart.toml")
    add_results(p)
    add_overrides(p)


def add_overrides(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        metavar="TABLE.KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override a value of the sweep file, read as TOML: base.epochs=5, grid.seeds=1, "
        "slurm.partition=gpu, grid[1].delta=[0.1, 10] (repeatable; launcher.sweepfile.apply_overrides)",
    )


def add_launch_arguments(p: argparse.ArgumentParser, slurm: str, workers: str, wait: str, progress: str) -> None:
    """--backend, --workers, --threads, --wait and --no-progress of a command that launches
    training (`sweep run`, `sweep tune`); the helps say what SLURM runs, what a worker is,
    what --wait waits for and what is shown without progress bars."""
    p.add_argument(
        "--backend",
        choices=("local", "slurm"),
        default="local",
        help=f"local: worker processes on this machine (default); slurm: {slurm}",
    )
    p.add_argument("--workers", metavar="N", type=int, default=None, help=workers)
    p.add_argument("--threads", metavar="T", type=int, default=1, help="local: torch threads per worker (default: 1)")
    p.add_argument("--wait", action="store_true", help=f"slurm: {wait}")
    p.add_argument("--no-progress", action="store_true", help=f"local: {progress}")


def same_sweep(args: argparse.Namespace) -> str:
    """The words after `sweep COMMAND` that name the same sweep again: " FILE", --results
    unless the default and each --set, all quoted for a shell, for the command lines a
    command prints to continue or follow it (`sweep run{same_sweep(args)}`)."""
    words = [str(args.file)]
    if args.results != RESULTS:
        words += ["--results", str(args.results)]
    for o in args.overrides:
        words += ["--set", o]
    return "".join(f" {shlex.quote(w)}" for w in words)


def add_results(p: argparse.ArgumentParser, default: Path | None = RESULTS, when: str = "") -> None:
    """--results DIR; `when` says when it applies ("with a sweep FILE: "), `default` None
    tells a given --results from the default one."""
    p.add_argument(
        "--results",
        metavar="DIR",
        type=Path,
        default=default,
        help=f"{when}the results root; the sweep's folder is DIR/<sweep name> (default: {RESULTS})",
    )


def error(command: str, e: Exception) -> int:
    print(f"sweep {command}: {e}", file=sys.stderr)
    return 2


def emit(text: str) -> None:
    """Print; a reader that went away (`sweep plan FILE | head`) is no error."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def add_document_arguments(p: argparse.ArgumentParser, results: Path, document: Path, root: Path) -> None:
    """--results, --out and --check of a document rebuilt from a committed study
    (`sweep reproduction`, `sweep pruning`); their defaults: the study's folder and document."""
    p.add_argument(
        "--results",
        type=Path,
        default=results,
        help=f"the study's results folder (default: {results.relative_to(root)})",
    )
    p.add_argument("--out", type=Path, default=document, help=f"the document to write (default: {document.name})")
    p.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if the document differs from what the data gives"
    )


def write_document(command: str, text: str, out: Path, source: Path, check: bool, figures: Path) -> int:
    """A document rebuilt from a committed study (add_document_arguments): written to `out`
    (its figures were written to `figures`), or with `check` compared with it: exit 1 and the
    start of the difference where it differs from what `source` gives, writing nothing."""
    import difflib

    if not check:
        out.write_text(text)
        print(f"wrote {out} and its figures in {figures}")
        return 0
    old = out.read_text() if out.exists() else ""
    if old == text:
        print(f"{out}: up to date with {source}")
        return 0
    diff = difflib.unified_diff(old.splitlines(), text.splitlines(), str(out), "rebuilt", lineterm="", n=1)
    print("\n".join(list(diff)[:60]))
    print(f"{out}: differs from what {source} gives; rebuild it with `sweep {command}`", file=sys.stderr)
    return 1
