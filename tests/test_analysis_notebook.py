"""The notebook analysis/notebooks/explore_results.ipynb runs, cell by cell, in a real Jupyter
kernel (nbclient, kernel "python3"): on a small generated results folder, and on the committed
reproduction study, its default, whose outputs are committed with it and must not drift."""

from pathlib import Path

import pytest

import analysis_data as ad

NOTEBOOK = Path(__file__).resolve().parents[1] / "analysis" / "notebooks" / "explore_results.ipynb"


def kernel_or_fail():
    pytest.importorskip("nbformat")
    pytest.importorskip("nbclient")
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        KernelSpecManager().get_kernel_spec("python3")
    except NoSuchKernel:
        pytest.fail("no Jupyter kernel 'python3': run `.venv/bin/python -m ipykernel install --sys-prefix`")


def test_notebook_runs_on_generated_results(tmp_path):
    from analysis.documents import notebook

    kernel_or_fail()
    root = ad.small_results(tmp_path / "results")
    nb = notebook.execute(NOTEBOOK, env={"NGOAC_RESULTS": str(root)})  # raises naming a cell that fails
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "67 runs in 3 sweep(s)" in text and "6 grid tables" in text
    assert "grid: sensitivity of 6 grids" in text  # fANOVA importance and robustness
    assert "benchmark: statistics over 1 environment(s) ['cartpole']" in text  # IQM, P(NGOAC > X), profiles
    md = "".join(o["data"].get("text/markdown", "") for o in outputs if "data" in o)
    assert "Sensitivity of the thesis's grids" in md and "the thesis's tables support the claim" in md
    kinds = [k for o in outputs for k in o.get("data", {})]
    assert kinds.count("image/png") >= 15 and "text/markdown" in kinds


def test_the_committed_notebook_shows_the_outputs_the_committed_study_gives():
    """Committed with its outputs (a preview shows every table and figure); `sweep notebook
    --check` executes it on the committed study and compares its text outputs, figures left out."""
    import nbformat

    from analysis.documents import notebook
    from launcher.cli import main as sweep

    kernel_or_fail()
    committed = nbformat.read(NOTEBOOK, as_version=4)
    outputs = [o for c in committed.cells if c.cell_type == "code" for o in c.outputs]
    kinds = [k for o in outputs for k in o.get("data", {})]
    assert kinds.count("image/png") >= 10 and "text/markdown" in kinds  # figures and tables to preview
    assert sweep(["notebook", "--check"]) == 0
    edited = nbformat.read(NOTEBOOK, as_version=4)  # a drifted number is found
    cell = next(
        c for c in edited.cells if c.cell_type == "code" and any(o.get("output_type") == "stream" for o in c.outputs)
    )
    stream = next(o for o in cell.outputs if o.get("output_type") == "stream")
    stream["text"] = stream["text"].replace("runs", "runs (edited)", 1)
    assert notebook.differences(edited, committed)
