"""The notebook analysis/notebooks/explore_results.ipynb runs, cell by cell, in a real Jupyter
kernel (nbclient, kernel "python3") on a small generated results folder."""

from pathlib import Path

import pytest

import analysis_data as ad

NOTEBOOK = Path(__file__).resolve().parents[1] / "analysis" / "notebooks" / "explore_results.ipynb"


def test_notebook_runs_on_generated_results(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        KernelSpecManager().get_kernel_spec("python3")
    except NoSuchKernel:
        pytest.fail("no Jupyter kernel 'python3': run `.venv/bin/python -m ipykernel install --sys-prefix`")
    root = ad.small_results(tmp_path / "results")
    monkeypatch.setenv("NGOAC_RESULTS", str(root))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"
    client = nbclient.NotebookClient(
        nb, kernel_name="python3", timeout=120, resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError naming the cell if any cell fails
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
