"""The text of the documents of evidence (REPRODUCTION.md, PRUNING.md): numbers, intervals and
Markdown tables as the documents write them, and Doc, the document being written with its
figures. Nothing here reads run files or computes a statistic (analysis.intervals does).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from .. import tables

ROOT = Path(__file__).resolve().parents[2]  # the checkout: the documents and results/ live here


# ----------------------------------------------------------------------------- numbers
def fmt(v, d: int = 1) -> str:
    """A number with d decimals for the documents (a dash for a missing one)."""
    return "–" if v is None or pd.isna(v) else f"{v:.{d}f}"


def plural(n: int, noun: str) -> str:
    """A count and its noun, the noun in the plural unless the count is one: "1 seed", "3 seeds"."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def fmt_ci(m, lo, hi, d: int = 1) -> str:
    """A mean and its interval, "m [lo, hi]"."""
    if pd.isna(m):
        return "–"
    return f"{m:.{d}f}" if pd.isna(lo) else f"{m:.{d}f} [{lo:.{d}f}, {hi:.{d}f}]"


def fmt_effect(effect, d: int = 1) -> str:
    """An effect (analysis.inference.Effect) and its 95 % interval as fmt_ci writes them, and
    "m [unbounded]" where its interval holds values of any size (Effect.unbounded), which a
    bare m would hide: a bare m is an effect without an interval, over one seed."""
    if effect.unbounded:
        return f"{fmt(effect.estimate, d)} [unbounded]"
    return fmt_ci(*effect.ci(), d)


def sign(effect: dict) -> str:
    """'falls', 'rises' or 'no clear change' for an effect with its interval (a dict with
    effect, low and high, as intervals.delta_effect returns)."""
    if pd.isna(effect["effect"]):
        return "unknown (no data)"
    if effect["high"] < 0:
        return "falls"
    if effect["low"] > 0:
        return "rises"
    return "no clear change"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of the rows under the header (the documents' tables)."""
    return "\n".join(tables.md_row(r) for r in [header, ["---"] * len(header), *rows]) + "\n"


# ----------------------------------------------------------------------------- the document
@dataclass
class Doc:
    """The document being written, and its figures."""

    figures_dir: Path
    document: Path
    write_figures: bool = True
    parts: list[str] = field(default_factory=list)
    verdicts: list[tuple[str, str, str]] = field(default_factory=list)

    def add(self, text: str) -> None:
        self.parts.append(text.rstrip("\n") + "\n")

    def figure(self, make, name: str, caption: str) -> None:
        """Link figures/NAME.png, relative to the document, and write it from `make()` (a
        matplotlib Figure) when writing figures."""
        path = self.figures_dir / f"{name}.png"
        if self.write_figures:
            path.parent.mkdir(parents=True, exist_ok=True)
            make().savefig(path, dpi=110, format="png")
        self.add(f"![{caption}]({relative(path, self.document.parent)})\n\n*{caption}*\n")

    def verdict(self, claim: str, verdict: str, why: str, partial: str = "", named: bool = False) -> None:
        """The claim's verdict, with `partial` (a sentence saying which of its sweeps are
        unfinished, e.g. reproduction's Study.partial) where it is preliminary; `named`: the
        text names the claim (a section with more than one verdict)."""
        self.verdicts.append((claim, verdict + (" (preliminary)" if partial else ""), why))
        self.add(f"**Verdict{' on ' + claim if named else ''}: {verdict}.** {why}{partial}\n")


def relative(path: Path, start: Path) -> str:
    """`path` relative to `start`, through symbolic links as given (not resolved)."""
    return Path(os.path.relpath(os.path.abspath(path), os.path.abspath(start))).as_posix()
