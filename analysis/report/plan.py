"""The report's core (Report): its plan, one item per table or figure, run in order into the
sections of the folder; the index page (index.md, and index.html for a browser) and the
summary printed at the end; and resolve_target, the results folder of a sweep file. The
sections' items come from GridSections (grids) and StatisticsSections (statistics); the
writers from pages.
"""

from __future__ import annotations

import datetime
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from agents.schema import RunFileError

from .. import tables
from ..load import Results
from ..names import fmt_value, sort_key_algorithm, sort_key_env
from ..thesis import ERRATUM_7
from .grids import GridSections
from .pages import Skip, html_page, slugify, status_table
from .statistics import StatisticsSections


# --include-unfinished: the statuses that tables and figures count then.
UNFINISHED = ("finished", "running", "interrupted")


def resolve_target(target: str | Path, results: str | Path = "results", name: str | None = None) -> Path:
    """A results folder as given, or <results>/<name>/ of a sweep TOML file (its `name` key,
    or `name`: a `--set name=...` override)."""
    p = Path(target)
    if p.suffix == ".toml" and name:
        return Path(results) / name
    if p.suffix == ".toml":
        try:
            with open(p, "rb") as f:
                name = tomllib.load(f).get("name")
        except FileNotFoundError:
            raise RunFileError(f"{p}: no such sweep file") from None
        except tomllib.TOMLDecodeError as e:
            raise RunFileError(f"{p}: not valid TOML ({e})") from None
        if not name or not isinstance(name, str):
            raise RunFileError(f"{p}: no `name` key (the sweep's results folder is {Path(results)}/<name>/)")
        return Path(results) / name
    return p


# ----------------------------------------------------------------------------- the report
@dataclass
class _Item:
    name: str
    section: str
    make: Callable[[], str]


@dataclass
class Report(GridSections, StatisticsSections):
    """The report of `res` in the folder `out`: build() plans it (the sections' _plan_* methods
    add an item per table or figure, or say what they skip), makes the items and writes the
    index page; summary_text() is what `sweep report` prints."""

    res: Results
    out: Path
    thesis: Results | None = None
    statuses: tuple = tables.FINISHED
    std: bool = False
    seeds: bool = False
    figures: bool = True
    items: list = field(default_factory=list)
    sections: dict = field(default_factory=dict)
    skipped: list = field(default_factory=list)
    files: list = field(default_factory=list)
    n_tables: int = 0
    n_figures: int = 0

    def add(self, name: str, section: str, make: Callable[[], str]) -> None:
        self.items.append(_Item(name, section, make))

    def skip(self, name: str, reason: str) -> None:
        self.skipped.append((name, reason))

    # -- plan and run
    def build(self, progress: bool = True) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        self._plan()
        try:
            from tqdm import tqdm

            it = tqdm(self.items, desc="report", unit="item", disable=not progress, file=sys.stderr)
        except ImportError:  # pragma: no cover
            it = self.items
        for item in it:
            try:
                md = item.make()
            except Skip as e:
                self.skip(item.name, str(e))
                continue
            self.sections.setdefault(item.section, []).append(md)
        index = self.out / "index.md"
        text = self._index()
        index.write_text(text)
        page = self.out / "index.html"
        page.write_text(html_page(text, title=f"Report: {Path(self.res.path).name}"))
        self.files += [index, page]
        return index

    def _plan(self) -> None:
        res = self.res
        if self.thesis is not None and res.reference and Path(res.path).resolve() == Path(self.thesis.path).resolve():
            self.skip("comparison with the thesis", "the results are the thesis reference itself")
            self.thesis = None
        for sweep in sorted(res.runs["sweep"].unique()):
            self._plan_sweep(sweep, res.select(sweep=sweep))

    def _plan_sweep(self, sweep: str, sres: Results) -> None:
        runs = sres.runs
        sec = "Thesis reference" if sres.reference else f"Sweep `{sweep}`"
        slug = slugify(sweep)
        fractions = sorted(runs["online_fraction"].dropna().unique()) if "online_fraction" in runs else []
        splits = [None] if len(fractions) <= 1 else fractions
        envs = sorted(runs["env"].dropna().unique(), key=sort_key_env)
        algs = sorted(runs["algorithm"].dropna().unique(), key=sort_key_algorithm)
        for frac in splits:
            fr = runs if frac is None else runs[runs["online_fraction"] == frac]
            suffix = "" if frac is None else f", α = {fmt_value(frac)}"
            fslug = slug if frac is None else f"{slug}-alpha{fmt_value(frac)}"
            units = self._plan_grid_tables(sweep, sec, fr, envs, algs, fslug, suffix)
            self._plan_best_pairs(sweep, sec, units, fslug, suffix)
            self._plan_sensitivity(sweep, sec, sres, units, fslug, suffix)
            if not sres.reference:
                self._plan_effects(sweep, sec, sres, units, fslug, suffix)
            if self.figures:
                self._plan_grid_figures(sweep, sec, sres, units, fslug, suffix)
        if not self.figures:
            self.skip(f"{sweep}: figures", "--tables-only")
        elif sres.reference:
            self.skip(
                f"{sweep}: reward curves, action histograms, benchmark and replay figures",
                "the thesis reference holds only its tables (no per-epoch metrics, no histograms)",
            )
        else:
            self._plan_benchmark(sweep, sec, sres, envs, slug)
            self._plan_replay(sweep, sec, sres, slug)
        if not sres.reference:
            self._plan_statistics(sweep, sec, sres, slug)

    # -- index and summary
    def _index(self) -> str:
        res = self.res
        now = datetime.datetime.now().isoformat(timespec="seconds")
        counted = "finished runs" if self.statuses == tables.FINISHED else "finished, running and interrupted runs"
        lines = [
            f"# Report: {res.path}",
            "",
            f"Written by `sweep report` on {now}: {self.n_tables} tables, {self.n_figures} figures. "
            f"Tables and figures count {counted}; failed runs never count. Scores are the mean of "
            "the last five evaluations of a run; a cell marked † has fewer seeds than planned.",
            "",
            "## Runs",
            "",
            status_table(res),
            "",
        ]
        broken = {b.line for b in res.broken}
        problems = [p for p in res.problems if p not in broken]
        if problems:
            lines += [f"{len(problems)} runs or files need attention:", ""]
            lines += [f"- `{p}`" for p in problems[:50]]
            if len(problems) > 50:
                lines.append(f"- ... and {len(problems) - 50} more")
            lines.append("")
        if res.broken:
            lines += [
                "## Unreadable run files",
                "",
                f"{len(res.broken)} run files could not be read; their runs go without them (a finished run "
                "without its metrics is *damaged* and counts in no table).",
                "",
                tables.md_row(["file", "what is wrong", "what to do"]),
                tables.md_row(["---"] * 3),
            ]
            lines += [tables.md_row([f"`{b.file}`", b.error, b.remedy]) for b in res.broken]
            lines.append("")
        if self.thesis is not None:
            lines += [
                "## Comparison with the thesis",
                "",
                f"> {ERRATUM_7}",
                "",
                "Each grid and best-pair table below is followed by the thesis's table in the same "
                "layout and, for grids, the difference reproduced − thesis.",
                "",
            ]
        for title, parts in self.sections.items():
            lines += [f"## {title}", ""] + parts
        if self.skipped:
            lines += ["## Skipped", ""] + [f"- {n}: {r}" for n, r in self.skipped] + [""]
        return "\n".join(lines)

    def summary_text(self) -> str:
        lines = [self.res.summary(max_problems=10)]
        if self.thesis is not None:
            lines.append("Note: " + re.sub(r"\*\*", "", ERRATUM_7))
        lines.append(
            f"wrote {self.n_tables} tables and {self.n_figures} figures to {self.out} (index: {self.out / 'index.md'}, "
            f"in a browser: {self.out / 'index.html'})"
        )
        if self.skipped:
            lines.append(f"skipped {len(self.skipped)}:")
            lines += [f"  {n}: {r}" for n, r in self.skipped]
        return "\n".join(lines)
