"""What every section of a report writes with, and the page writers.

Writers (a base of Report): a table as Markdown, LaTeX and CSV, a figure as PNG and PDF, and
the check that a figure has something to plot (Skip, an output the data does not allow, says
why not). The pages: index.html from index.md (html_page), the index's table of runs
(status_table), Markdown and LaTeX of a table of strings, and file names (slugify).
"""

from __future__ import annotations

import re

import pandas as pd

from .. import figures, tables
from ..load import STATUSES, Results


class Skip(Exception):
    """An output the data does not allow; the message says why."""


class Writers:
    """Methods of Report (analysis.report.plan) that write into its folder `out`, counting its
    files, tables and figures, and that check what a figure counts (its `statuses`)."""

    def _write_table(self, table, stem: str, heading: str | None = None, level: int = 4) -> str:
        d = self.out / "tables"
        d.mkdir(parents=True, exist_ok=True)
        kw = dict(std=self.std, seeds=self.seeds) if isinstance(table, tables.GridTable) else {}
        md = tables.to_markdown(table, **kw)
        (d / f"{stem}.md").write_text(f"{table.title}\n\n{md}")
        (d / f"{stem}.tex").write_text(tables.to_latex(table, label=f"tab:{stem}", **kw))
        tables.to_csv(table, d / f"{stem}.csv")
        self.files += [d / f"{stem}.{x}" for x in ("md", "tex", "csv")]
        self.n_tables += 1
        links = " · ".join(f"[{x}](tables/{stem}.{x})" for x in ("md", "tex", "csv"))
        return f"{'#' * level} {heading or table.title}\n\n{md}\n{links}\n\n"

    def _write_frame(
        self, frame: pd.DataFrame, stem: str, heading: str, *, csv: pd.DataFrame | None = None, level: int = 4
    ) -> str:
        """A table of strings (index: first column) as Markdown and LaTeX, and `csv` (its numbers;
        default the table itself) as CSV, with the index as first column where it has a name."""
        d = self.out / "tables"
        d.mkdir(parents=True, exist_ok=True)
        md = _frame_markdown(frame)
        (d / f"{stem}.md").write_text(f"{heading}\n\n{md}")
        (d / f"{stem}.tex").write_text(_frame_latex(frame, heading, f"tab:{stem}"))
        numbers = csv if csv is not None else frame
        numbers.to_csv(d / f"{stem}.csv", index=numbers.index.name is not None, float_format="%.10g")
        self.files += [d / f"{stem}.{x}" for x in ("md", "tex", "csv")]
        self.n_tables += 1
        links = " · ".join(f"[{x}](tables/{stem}.{x})" for x in ("md", "tex", "csv"))
        return f"{'#' * level} {heading}\n\n{md}\n{links}\n\n"

    def _write_figure(self, fig, stem: str, heading: str) -> str:
        files = figures.save_figure(fig, self.out / "figures" / stem)
        self.files += files
        self.n_figures += 1
        return f"#### {heading}\n\n![{heading}](figures/{stem}.png)\n\n[PDF](figures/{stem}.pdf)\n"

    def _to_plot(
        self, runs: pd.DataFrame, metrics: pd.DataFrame | None = None, y: str = "eval_return", scored: bool = False
    ) -> pd.DataFrame:
        """The runs a figure counts (self.statuses), or Skip in plain words where there is
        nothing to plot: checked before matplotlib is called, so no skip reason is its error.
        metrics: the runs also need a `y` value; scored: a score."""
        counted = runs[runs["status"].isin(list(self.statuses))]
        what = "finished" if self.statuses == tables.FINISHED else "finished, running or interrupted"
        if counted.empty:
            raise Skip(f"nothing to plot: no {what} run yet{_not_counted(runs, self.statuses)}")
        if scored and not counted["score"].notna().any():
            raise Skip(f"nothing to plot: no {what} run has a score yet (no evaluation)")
        if metrics is not None:
            m = metrics[metrics["run"].isin(list(counted["run"]))]
            if not m[y].notna().any():
                raise Skip(
                    "nothing to plot: no evaluation yet"
                    if y == "eval_return"
                    else f"nothing to plot: no {y} values yet"
                )
        return counted

    def _metrics_of(self, sres: Results, runs: pd.DataFrame) -> pd.DataFrame:
        if sres.reference:
            raise Skip("the thesis reference holds only the grid tables (no per-epoch metrics)")
        m = sres.metrics
        m = m[m["run"].isin(list(runs["run"]))]
        if m.empty:
            raise Skip("no per-epoch metrics (metrics.parquet) yet")
        return m


# The page's look, inline: the folder stays self-contained (no network, no JavaScript).
HTML_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.5rem; text-align: right; }
th:first-child, td:first-child { text-align: left; }
img { max-width: 100%; height: auto; }
code { background: #f4f4f4; padding: 0 0.2rem; }
blockquote { border-left: 3px solid #ccc; margin-left: 0; padding-left: 1rem; color: #444; }
"""


def html_page(markdown_text: str, title: str) -> str:
    """index.md as a page for a browser (Python-Markdown with its tables extension): the same
    tables, figures and links, all relative, so the folder reads as it is after a copy."""
    import html

    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{HTML_STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def _not_counted(runs: pd.DataFrame, statuses) -> str:
    """ " (4 unfinished, 1 failed)": the runs a figure does not count, by kind."""
    st = runs.loc[~runs["status"].isin(list(statuses)), "status"]
    kinds = {"failed": "failed", "damaged": "damaged"}
    counts = st.map(lambda s: kinds.get(s, "unfinished")).value_counts()
    parts = [f"{int(counts[k])} {k}" for k in ("unfinished", "failed", "damaged") if k in counts]
    return f" ({', '.join(parts)})" if parts else ""


def status_table(res: Results) -> str:
    """The index's table of runs: per sweep, how many runs (the thesis: cells) of each status."""
    counts = res.runs.groupby(["sweep", "status"]).size().unstack(fill_value=0)
    cols = [s for s in STATUSES if s in counts.columns]
    head = ["sweep", "runs" if not res.reference else "cells"] + cols
    rows = [
        [f"`{s}`", str(int(counts.loc[s].sum()))] + [str(int(counts.loc[s, c])) for c in cols] for s in counts.index
    ]
    return "\n".join(tables.md_row(r) for r in [head, ["---"] + ["---:"] * (len(head) - 1)] + rows)


def _frame_markdown(frame: pd.DataFrame) -> str:
    head = [frame.index.name or ""] + [str(c) for c in frame.columns]
    rows = [[str(i)] + [str(v) for v in r] for i, r in zip(frame.index, frame.values)]
    lines = [tables.md_row(head), tables.md_row(["---"] + ["---:"] * len(frame.columns))] + [
        tables.md_row(r) for r in rows
    ]
    return "\n".join(lines) + "\n"


def _frame_latex(frame: pd.DataFrame, caption: str, label: str) -> str:
    out = [
        r"\begin{table}[htbp]",
        r"\centering",
        r"\begin{tabular}{l" + "r" * len(frame.columns) + "}",
        r"\toprule",
        " & ".join(tables.tex(c) for c in [frame.index.name or ""] + list(frame.columns)) + r" \\",
        r"\midrule",
    ]
    out += [" & ".join(tables.tex(v) for v in [i] + list(r)) + r" \\" for i, r in zip(frame.index, frame.values)]
    out += [
        r"\bottomrule",
        r"\end{tabular}",
        rf"\caption{{{tables.tex(caption)}}}",
        rf"\label{{{label}}}",
        r"\end{table}",
    ]
    return "\n".join(out) + "\n"


def slugify(s: str) -> str:
    """`s` as a piece of a file name: runs of other characters than letters, digits and dots
    become one '-'."""
    return re.sub(r"[^A-Za-z0-9.]+", "-", str(s)).strip("-") or "results"
