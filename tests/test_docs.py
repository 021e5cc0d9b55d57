"""The README stays a page a newcomer reads in five minutes, with its two commands, every
relative link of the README and of docs/ names a file or folder of the repository, and every
Markdown table of the pages and the documents of evidence has its header's columns."""

import re
from pathlib import Path
from urllib.parse import unquote

ROOT = Path(__file__).resolve().parents[1]
README_MAX_LINES = 200
# The two commands of "Two commands on a fresh machine", exactly as a newcomer copies them.
INSTALL_AND_QUICK_START = (
    "python3 -m venv .venv && .venv/bin/pip install torch==2.13.0 && .venv/bin/pip install -e '.[test]'"
    " && .venv/bin/sweep run sweeps/quickstart.toml && .venv/bin/sweep report results/quickstart"
)
RUN_THE_TESTS = ".venv/bin/python -m pytest"

FENCE = re.compile(r"^```.*?^```", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")


def readme_problems(text: str) -> list[str]:
    """What keeps `text` (a README) from being the short page with the two commands."""
    problems = []
    if (n := len(text.splitlines())) > README_MAX_LINES:
        problems.append(f"{n} lines, more than {README_MAX_LINES}")
    parts = text.split("\n## Two commands on a fresh machine\n", 1)
    section = parts[1].split("\n## ", 1)[0] if len(parts) == 2 else ""
    if not section:
        problems.append('no section "## Two commands on a fresh machine"')
    for command in (INSTALL_AND_QUICK_START, RUN_THE_TESTS):
        if f"```bash\n{command}\n```" not in section:
            problems.append(f"its section lacks the command, as a bash block of its own: {command}")
    return problems


def links(text: str) -> list[str]:
    """The targets of the Markdown links and images of `text`, outside code."""
    return LINK.findall(CODE_SPAN.sub("", FENCE.sub("", text)))


def broken_links(page: Path, root: Path = ROOT) -> list[str]:
    """The relative links of `page` (http(s) and pure #anchors aside, #fragments stripped)
    that name nothing inside `root`."""
    broken = []
    for target in links(page.read_text()):
        path = unquote(target.split("#", 1)[0])
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I) or not path:  # http(s), mailto:, #anchor
            continue
        resolved = (page.parent / path).resolve()
        if not resolved.exists() or not resolved.is_relative_to(root.resolve()):
            broken.append(target)
    return broken


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


UNESCAPED_BAR = re.compile(r"(?<!\\)\|")


def ragged_tables(text: str) -> list[str]:
    """The rows of `text`'s Markdown tables (outside fenced code) with another number of cells
    than their header: a bar in a cell, code spans included, splits it unless escaped (GFM)."""
    ragged, width = [], None
    for line in FENCE.sub("", text).splitlines():
        if not line.startswith("|"):
            width = None
            continue
        cells = len(UNESCAPED_BAR.split(line.strip())) - 2
        if width is None:
            width = cells
        elif cells != width:
            ragged.append(line)
    return ragged


def test_every_markdown_table_has_its_headers_columns():
    documents = [*pages(), *sorted(ROOT.glob("*.md"))]
    assert sum(line.startswith("| ---") for page in documents for line in page.read_text().splitlines()) > 10
    ragged = {page.relative_to(ROOT).as_posix(): ragged_tables(page.read_text()) for page in documents}
    assert {page: rows for page, rows in ragged.items() if rows} == {}


def test_a_bar_in_a_cell_is_caught():
    table = "| a | b |\n| --- | --- |\n| `|x|` | 1 |\n| `\\|x\\|` | 2 |\n\ntext\n| c |\n| --- |\n"
    assert ragged_tables(table) == ["| `|x|` | 1 |"]


def test_the_readme_is_short_and_keeps_its_two_commands():
    assert readme_problems((ROOT / "README.md").read_text()) == []


def test_a_long_readme_or_one_without_its_commands_is_caught():
    good = (ROOT / "README.md").read_text()
    too_long = len(good.splitlines()) + README_MAX_LINES
    assert readme_problems(good + "\n" * README_MAX_LINES) == [f"{too_long} lines, more than {README_MAX_LINES}"]
    assert len(readme_problems(good.replace(RUN_THE_TESTS, ".venv/bin/python -m pytest -x"))) == 1
    assert len(readme_problems(good.replace("## Two commands on a fresh machine", "## Install"))) == 3


def test_every_relative_link_of_the_readme_and_the_docs_resolves():
    assert ROOT / "docs" / "README.md" in pages()
    assert sum(len(links(page.read_text())) for page in pages()) > 0  # the pages do link
    broken = {page.relative_to(ROOT).as_posix(): broken_links(page) for page in pages()}
    assert {page: targets for page, targets in broken.items() if targets} == {}


def test_a_link_to_nothing_is_caught(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "REPRODUCTION.md").write_text("")
    page = tmp_path / "docs" / "page.md"
    page.write_text(
        "[ok](../REPRODUCTION.md#c1) ![ok](.) [web](https://example.org/x) [anchor](#here)\n"
        "[moved](REPRODUCTION.md) ![gone](figures/missing.png) [outside](../..)\n"
        "`[code](nothing.md)`\n```\n[fenced](nothing.md)\n```\n"
    )
    assert broken_links(page, tmp_path) == ["REPRODUCTION.md", "figures/missing.png", "../.."]


def test_the_readmes_quick_start_numbers_are_the_committed_runs(quickstart_cells):
    """Every number of the README's quick start paragraph, recomputed from the committed runs its
    runs are cells of, as the README's own snippet computes them (share of exploration actions at
    the bounds, mean score)."""
    runs, (folder,) = quickstart_cells.runs, quickstart_cells.runs["sweep"].unique()
    assert (runs.status == "finished").all()
    m = quickstart_cells.metrics.dropna(subset=["kl"]).merge(runs[["run", "algorithm", "delta"]])
    bounds = m.groupby(["algorithm", "delta"])["bound_fraction"].mean().map("{:.3f}".format)
    score = runs.groupby(["algorithm", "delta"])["score"].mean().map("{:.1f}".format)
    text = " ".join((ROOT / "README.md").read_text().split())
    assert f'analysis.load("results/reproduction/{folder}")' in text
    for phrase in (
        f"over training: {bounds['oac', 0.1]} for delta 0.1, {bounds['oac', 1000.0]} for delta 1000)",
        f"({score['oac', 0.1]} to {score['oac', 1000.0]})",
        f"stays inside ({bounds['ngoac', 0.1]}, {bounds['ngoac', 1000.0]})",
        f"({score['ngoac', 0.1]}, {score['ngoac', 1000.0]})",
    ):
        assert phrase in text, phrase
