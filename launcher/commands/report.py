"""Every table and figure that a sweep's results allow, in one folder with an index page
(analysis.report): grid and best-pair tables (Markdown, LaTeX, CSV), reward curves,
sensitivity plots and the fANOVA importance of the hyperparameters, action histograms, the
benchmark with its statistics over seeds (IQM, probability of improvement, performance
profiles) and the prioritized-replay study (PNG, PDF). index.md lists them and what was
skipped and why.

FILE_OR_RESULTS_DIR is a results folder (a run, a sweep folder, a root of sweeps, or the
thesis reference results/thesis), or a sweep file: its folder is DIR/<name> for --results
DIR (default: results/<name>, relative to the current directory), as in the other commands.

A run file that cannot be read does not stop the report: every readable run is reported,
and the unreadable files are listed (file, what is wrong, what to do) in index.md and on
stderr; --strict stops at the first one instead. Exit 0 written; 1 no run could be read, or
--strict met an unreadable file (one line naming it); 2 bad input: a sweep file that cannot
be read, a folder that does not exist or holds no runs, --thesis DIR without reference.json,
--results with a results folder (nothing is written)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import RESULTS, add_overrides, add_results, error


THESIS = "the thesis reference"  # --thesis without DIR: analysis.THESIS_DIR (not imported for --help)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "target",
        metavar="FILE_OR_RESULTS_DIR",
        help="a results folder (run, sweep, root of sweeps, or results/thesis) or a sweep "
        "file (TOML: its `name` gives DIR/<name>/, see --results)",
    )
    add_results(p, default=None, when="with a sweep file: ")
    add_overrides(p)  # of these only name=... changes which folder is reported
    p.add_argument(
        "--out", metavar="DIR", type=Path, help="where to write the report (default: the results folder's report/)"
    )
    p.add_argument(
        "--thesis",
        metavar="DIR",
        nargs="?",
        const=THESIS,
        default=None,
        help="put the thesis's numbers beside the reproduced ones, with the difference (DIR "
        "defaults to results/thesis of this checkout; give FILE_OR_RESULTS_DIR before --thesis)",
    )
    p.add_argument(
        "--include-unfinished",
        action="store_true",
        help="count running and interrupted runs (their scores so far); failed runs never count",
    )
    p.add_argument("--std", action="store_true", help="grid tables show mean ± standard deviation over seeds")
    p.add_argument("--seeds", action="store_true", help="grid tables show the number of seeds of every cell")
    p.add_argument("--tables-only", action="store_true", help="write the tables, no figures")
    p.add_argument(
        "--strict",
        action="store_true",
        help="stop with an error (exit 1) at the first corrupt or foreign run file, instead of "
        "reporting the readable runs and listing the unreadable files",
    )
    p.add_argument(
        "--lenient",
        action="store_true",
        help="the default now (kept for old scripts): list corrupt or foreign run files and go on without them",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    from agents.schema import RunFileError
    from analysis.load import REFERENCE, THESIS_DIR, NotAResultsFolder, load
    from analysis.report import UNFINISHED, Report, resolve_target
    from analysis.tables import FINISHED

    def bad_input(text) -> int:
        return error("report", f"error: {text}")

    target = Path(args.target)
    if args.results is not None:
        if target.suffix != ".toml":
            return bad_input(
                f"--results {args.results}: goes with a sweep file, whose folder is DIR/<name>; "
                f"{target} is a results folder: give it alone"
            )
        if args.results.exists() and not args.results.is_dir():
            return bad_input(f"--results {args.results}: not a folder (the results root holds one folder per sweep)")
    thesis_dir = None if args.thesis is None else THESIS_DIR if args.thesis == THESIS else Path(args.thesis)
    if thesis_dir is not None and not (thesis_dir / REFERENCE).is_file():
        return bad_input(f"{thesis_dir}: not a reference folder (no {REFERENCE})")
    try:
        path = resolve_target(target, args.results or RESULTS, _overridden_name(args.overrides))
    except RunFileError as e:  # the sweep file
        return bad_input(e)
    try:
        res = load(path, strict=args.strict)
        readable = res.runs["status"].isin(["running", "interrupted", "finished", "pruned", "failed"])
        if res.broken and not readable.any():
            raise RunFileError(
                f"{path}: no run of it could be read: {len(res.broken)} run files are unreadable, the "
                f"first: {res.broken[0].line}"
            )
        thesis = None if thesis_dir is None else load(thesis_dir)
    except NotAResultsFolder as e:
        return bad_input(e)
    except (RunFileError, ValueError) as e:  # unreadable files: the data, not the input
        print(f"sweep report: error: {e}", file=sys.stderr)
        return 1
    statuses = UNFINISHED if args.include_unfinished else FINISHED
    rep = Report(
        res,
        Path(args.out or path / "report"),
        thesis,
        statuses,
        std=args.std,
        seeds=args.seeds,
        figures=not args.tables_only,
    )
    rep.build(progress=not args.no_progress)
    print(rep.summary_text())
    if res.broken:
        print(
            f"sweep report: warning: {len(res.broken)} run files are unreadable and left out (listed in "
            f"{rep.out / 'index.md'}):",
            file=sys.stderr,
        )
        for b in res.broken:
            print(f"  {b.file}: {b.error}; {b.remedy}", file=sys.stderr)
    return 0


def _overridden_name(overrides: list[str]) -> str | None:
    """The sweep's name set by `--set name=...` (a TOML string or a bare word), if any."""
    for text in overrides:
        key, _, value = text.partition("=")
        if key.strip() == "name":
            return value.strip().strip('"').strip("'")
    return None
