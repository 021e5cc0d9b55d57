"""The notebook analysis/notebooks/explore_results.ipynb, executed and committed with its
outputs, so that a preview (GitHub, JupyterLab) shows every table and figure without training
anything: by default it reads the committed reproduction study (results/reproduction/).

    execute(NOTEBOOK)          # the notebook run in a real kernel (nbclient), outputs filled in
                               # (the repository's own path in them made relative)
    text_outputs(nb)           # per code cell, its outputs as text (figures left out)

`sweep notebook` rebuilds the committed file; `sweep notebook --check` (the test suite runs
it) executes it and fails where its text outputs differ from the committed ones, so the
notebook cannot drift from the code or the data. Needs nbclient, nbformat and ipykernel (the
`notebook` extra; the test extra has them).
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the checkout
NOTEBOOK = ROOT / "analysis" / "notebooks" / "explore_results.ipynb"
TIMEOUT_S = 600  # per cell
# What an output shows as text: its stream, or the text forms of its data. Images differ in
# their last bytes between matplotlib builds, so a check compares the text alone.
TEXT_KINDS = ("text/plain", "text/markdown", "text/html")


def execute(path: Path = NOTEBOOK, env: dict[str, str] | None = None):
    """The notebook at `path`, executed from its own folder in the kernel "python3"; a cell that
    raises stops it (nbclient's CellExecutionError names the cell)."""
    import os

    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    saved = {k: os.environ.get(k) for k in (env or {})}
    os.environ.update(env or {})
    try:
        nbclient.NotebookClient(
            nb, kernel_name="python3", timeout=TIMEOUT_S, resources={"metadata": {"path": str(path.parent)}}
        ).execute()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    for cell in nb.cells:  # paths as the repository names them, whatever folder it was cloned into
        for out in cell.get("outputs", []):
            if "text" in out:
                out["text"] = _relative(out["text"])
            for kind in TEXT_KINDS:
                if kind in out.get("data", {}):
                    out["data"][kind] = _relative(_text(out["data"][kind]))
    return nb


def _relative(text: str) -> str:
    return text.replace(f"{ROOT}/", "")


def text_outputs(nb) -> list[list[str]]:
    """Per code cell, the text of each of its outputs (figures left out)."""
    cells = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        texts = []
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream":
                texts.append(out.get("text", ""))
            elif out.get("output_type") == "error":
                texts.append(f"error: {out.get('ename')}: {out.get('evalue')}")
            else:
                data = out.get("data", {})
                texts += [_text(data[k]) for k in TEXT_KINDS if k in data]
        cells.append(texts)
    return cells


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def differences(committed, executed) -> list[str]:
    """Where the text outputs of two versions of the notebook differ, one line per cell."""
    a, b = text_outputs(committed), text_outputs(executed)
    if len(a) != len(b):
        return [f"{len(a)} code cells committed, {len(b)} executed"]
    return [
        f"code cell {i + 1}: its text outputs differ (first: {_first(x, y)})"
        for i, (x, y) in enumerate(zip(a, b))
        if x != y
    ]


def _first(x: list[str], y: list[str]) -> str:
    import difflib

    diff = [
        line
        for line in difflib.unified_diff("".join(x).splitlines(), "".join(y).splitlines(), lineterm="", n=0)
        if line[:1] in "+-" and not line.startswith(("+++", "---"))
    ]
    return " | ".join(diff[:2])[:300] or "a different number of outputs"
