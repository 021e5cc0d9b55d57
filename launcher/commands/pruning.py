"""Rebuild PRUNING.md, what pruning saves on a real search, and its figure (under the study's
folder, figures/) from the pruning study's committed run files (analysis.documents.pruning). The
pruners are built from the study's sweep files as `sweep tune` builds them. --replay first
replays each pruner over the random orders of the points into the study's replays.csv
(minutes); --check writes nothing and exits 1 if the document differs from what the data
gives (the test suite runs it). A study folder that does not exist is bad input (exit 2); a
file that cannot be read, or an unpruned search that is not complete, exits 1."""

from __future__ import annotations

import argparse
import sys

from . import add_document_arguments, error, write_document


def add_arguments(p: argparse.ArgumentParser) -> None:
    from analysis.documents.pruning import DOCUMENT, RESULTS_DIR, ROOT

    add_document_arguments(p, RESULTS_DIR, DOCUMENT, ROOT)
    p.add_argument("--replay", action="store_true", help="replay the pruners over random orders first (minutes)")


def pruners() -> dict:
    """Each pruned search's pruner factory, from its sweep file in sweeps/pruning/."""
    from analysis.documents.pruning import SEARCHES, sweep_file
    from launcher import load_sweep
    from launcher.tune.storage import make_pruner

    return {name: (lambda spec=load_sweep(sweep_file(name)).tune: make_pruner(spec)) for name in SEARCHES}


def main(args: argparse.Namespace) -> int:
    from agents.schema import RunFileError
    from analysis.load import NotAResultsFolder
    from analysis.documents.pruning import FIGURES, Study, render, write_replays
    from launcher import SweepError

    try:
        study = Study.load(args.results, pruners())
        if args.replay and not args.check:
            print(f"wrote {write_replays(study)}")
        text = render(study, args.results / FIGURES, document=args.out, write_figures=not args.check)
    except (NotAResultsFolder, SweepError) as e:
        return error("pruning", f"error: {e}")
    except (RunFileError, ValueError) as e:
        print(f"sweep pruning: error: {e}", file=sys.stderr)
        return 1
    return write_document("pruning", text, args.out, args.results, args.check, args.results / FIGURES)
