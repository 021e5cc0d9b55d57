"""Rebuild analysis/notebooks/explore_results.ipynb with its outputs: executed in a real Jupyter
kernel on the committed reproduction study and written back (analysis.documents.notebook), so a preview
shows every table and figure. --check executes it without writing and exits 1 if its text
outputs (figures left out) differ from the committed ones (the test suite runs it); a cell
that fails exits 1 too. Needs nbclient, nbformat and ipykernel (the `notebook` extra)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    from analysis.documents.notebook import NOTEBOOK

    p.add_argument("--notebook", type=Path, default=NOTEBOOK, help="the notebook (default: the shipped one)")
    p.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if the text outputs differ from the committed ones"
    )


def main(args: argparse.Namespace) -> int:
    from analysis.documents import notebook

    try:
        import nbformat

        executed = notebook.execute(args.notebook)
    except ImportError as e:
        print(f"sweep notebook: error: needs {e.name} (pip install -e '.[notebook]')", file=sys.stderr)
        return 2
    except Exception as e:  # nbclient's CellExecutionError, a missing kernel: say which and stop
        print(f"sweep notebook: error: {type(e).__name__}: {str(e).strip()[-2000:]}", file=sys.stderr)
        return 1
    if not args.check:
        nbformat.write(executed, args.notebook)
        print(f"wrote {args.notebook} with its outputs")
        return 0
    diffs = notebook.differences(nbformat.read(args.notebook, as_version=4), executed)
    if not diffs:
        print(f"{args.notebook}: its outputs are up to date")
        return 0
    print("\n".join(diffs))
    print(
        f"{args.notebook}: outputs differ from what the code and data give; rebuild it with `sweep notebook`",
        file=sys.stderr,
    )
    return 1
