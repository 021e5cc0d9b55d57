"""Rebuild REPRODUCTION.md, the thesis's claims C1 to C5 against the reproduction study, and
its figures (under the study's folder, figures/) from the study's committed run files
(analysis.documents.reproduction). --check writes nothing and exits 1 if the document differs from
what the data gives (the test suite runs it). A study or thesis folder that does not exist
is bad input (exit 2); a study none of whose runs has finished, or a file that cannot be
read, exits 1."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import add_document_arguments, error, write_document


def add_arguments(p: argparse.ArgumentParser) -> None:
    from analysis.load import THESIS_DIR
    from analysis.documents.reproduction import DOCUMENT, RESULTS_DIR, ROOT

    add_document_arguments(p, RESULTS_DIR, DOCUMENT, ROOT)
    p.add_argument("--thesis", type=Path, default=THESIS_DIR, help="the thesis's reference folder")


def main(args: argparse.Namespace) -> int:
    from agents.schema import RunFileError
    from analysis.load import NotAResultsFolder
    from analysis.documents.reproduction import FIGURES, Study, render

    try:
        study = Study.load(args.results, args.thesis)
        text = render(study, args.results / FIGURES, document=args.out, write_figures=not args.check)
    except NotAResultsFolder as e:
        return error("reproduction", f"error: {e}")
    except (RunFileError, ValueError) as e:
        print(f"sweep reproduction: error: {e}", file=sys.stderr)
        return 1
    return write_document("reproduction", text, args.out, args.results, args.check, args.results / FIGURES)
