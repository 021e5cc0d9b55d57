"""analysis.load: a run, a sweep, a root of sweeps; scores, statuses, problems; bad input."""

import subprocess
import sys

import pandas as pd
import pytest

import analysis
from agents import schema
from analysis import RunFileError

import analysis_data as ad


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return ad.small_results(tmp_path_factory.mktemp("results"))


def test_import_does_not_load_torch():
    code = "import sys, analysis, analysis.report; assert 'torch' not in sys.modules, 'torch imported'; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_root_loads_every_sweep_with_known_scores(root):
    res = analysis.load(root)
    runs = res.runs
    assert set(runs["sweep"]) == {"grid", "benchmark", "replay"}
    assert runs["run"].is_unique
    # every config field is a column, with the RunConfig names
    for col in ("env", "algorithm", "seed", "preset", "beta_ub", "delta", "lambda_", "online_fraction", "epochs"):
        assert col in runs.columns
    fin = runs[(runs["status"] == "finished") & (runs["sweep"] == "grid")]
    for r in fin.itertuples():
        value = r.lambda_ if r.algorithm == "oac_reptrick" else r.delta
        assert r.score == pytest.approx(ad.known_score(r.algorithm, r.env, r.beta_ub, value, r.seed))
        assert r.evals == 6 and r.epoch == 30
    # metrics: one row per epoch and run, a categorical run key shared with runs
    assert isinstance(res.metrics["run"].dtype, pd.CategoricalDtype)
    assert set(res.metrics["run"].unique()) <= set(runs["run"])
    assert list(res.metrics.columns) == ["run"] + schema.METRICS_SCHEMA.names
    one = res.metrics[res.metrics["run"] == fin["run"].iloc[0]]
    assert list(one["epoch"]) == list(range(1, 31))


def test_unfinished_failed_and_pending_runs_are_named(root):
    res = analysis.load(root / "grid")
    st = res.runs.set_index("run_id")["status"]
    failed = ad.run_id(ad.make_config("oac", "cartpole", 1, 8, 10))
    running = ad.run_id(ad.make_config("oac", "ant", 1, 0, 0.1))
    absent = ad.run_id(ad.make_config("ngoac", "ant", 1, 8, 10))
    assert (st[failed], st[running], st[absent]) == ("failed", "running", "pending")
    text = "\n".join(res.problems)
    assert f"{failed}: failed at epoch 12 of 30: CUDA out of memory" in text
    assert f"{running}: running at epoch 17 of 30 (unfinished)" in text
    assert f"{absent}: pending (not started)" in text
    assert len(res.problems) == 3
    summary = res.summary()
    assert "1 pending, 1 running, 45 finished, 1 failed" in summary and "CUDA out of memory" in summary


def test_single_run_dir_and_select(root):
    rid = ad.run_id(ad.make_config("ngoac", "cartpole", 0, 8, 10))
    res = analysis.load(root / "grid" / rid)
    assert list(res.runs["run_id"]) == [rid] and res.runs["sweep"].iloc[0] == "grid"
    assert len(res.metrics) == 30
    whole = analysis.load(root)
    sel = whole.select(sweep="grid", algorithm=["oac", "ngoac"], env="cartpole")
    assert set(sel.runs["algorithm"]) == {"oac", "ngoac"} and len(sel.runs) == 16
    assert set(sel.metrics["run"].unique()) <= set(sel.runs["run"])
    failed = ad.run_id(ad.make_config("oac", "cartpole", 1, 8, 10))
    assert sel.problems == [p for p in whole.problems if failed in p] and len(sel.problems) == 1
    with pytest.raises(KeyError, match="no column 'nope'"):
        whole.select(nope=1)


def test_histograms_load_on_demand(root):
    res = analysis.load(root / "grid")
    assert "histograms" not in res.__dict__
    h = res.histograms
    assert list(h.columns) == ["run"] + schema.HISTOGRAM_SCHEMA.names
    assert set(h["source"]) == set(schema.HIST_SOURCES)
    sub = res.select(algorithm="oac", env="cartpole")
    assert set(sub.histograms["run"].unique()) <= set(sub.runs["run"])


def test_root_skips_the_thesis_reference(tmp_path):
    ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0], [1.0], [0]))
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "reference.json").write_text("{}")
    res = analysis.load(tmp_path)
    assert set(res.runs["sweep"]) == {"s"}


def test_root_skips_a_committed_study_which_loads_by_its_own_path(tmp_path):
    ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0], [1.0], [0]))
    study = tmp_path / "reproduction"
    ad.make_sweep(study, "c2", ad.grid("ngoac", ["cartpole"], [0, 4], [1.0], [0, 1]))
    assert set(analysis.load(tmp_path).runs["sweep"]) == {"s", "reproduction/c2"}  # unmarked: mixed in
    (study / "study.json").write_text("{}")
    assert set(analysis.load(tmp_path).runs["sweep"]) == {"s"}
    own = analysis.load(study)
    assert set(own.runs["sweep"]) == {"c2"} and len(own.runs) == 4 and not own.reference


def test_a_metrics_file_from_before_a_column_was_added_still_reads(tmp_path):
    """agents.schema.ADDED_COLUMNS: a run file without a column added later reads it as nulls."""
    from agents import schema

    ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0], [1.0], [0]))
    run = next(p for p in (tmp_path / "s").iterdir() if p.is_dir())
    table = schema.read_table(run / schema.METRICS, schema.METRICS_SCHEMA)
    import pyarrow.parquet as pq

    pq.write_table(table.drop_columns(sorted(schema.ADDED_COLUMNS)), run / schema.METRICS)
    again = schema.read_table(run / schema.METRICS, schema.METRICS_SCHEMA)
    assert again.schema == schema.METRICS_SCHEMA and again.column("binding_fraction").null_count == len(again)
    assert analysis.load(tmp_path).metrics["binding_fraction"].isna().all()
    pq.write_table(table.drop_columns(["kl"]), run / schema.METRICS)  # a column of the first schema: an error
    with pytest.raises(RunFileError, match="kl"):
        schema.read_table(run / schema.METRICS, schema.METRICS_SCHEMA)


def test_the_commit_and_machine_that_made_a_run_are_columns_and_older_runs_read_without_them(tmp_path):
    ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0, 1], [1.0], [0]))
    new, old = sorted(p for p in (tmp_path / "s").iterdir() if p.is_dir())
    meta = schema.read_json(new / schema.CONFIG)
    machine = {"cpu_model": "AMD EPYC 7B13", "logical_cores": 2, "torch_threads": 1, "host": "box-1"}
    schema.write_json(new / schema.CONFIG, {**meta, "machine": machine})
    from analysis.load import PROVENANCE_COLUMNS, RUN_COLUMNS

    runs = analysis.load(tmp_path).runs
    assert list(runs.columns[: len(RUN_COLUMNS)]) == RUN_COLUMNS and set(PROVENANCE_COLUMNS) <= set(RUN_COLUMNS)
    runs = runs.set_index("run_id")
    assert runs.loc[new.name, list(machine)].to_dict() == machine
    assert runs.loc[new.name, "git_commit"] == "0" * 40
    assert runs.loc[old.name, list(machine)].isna().all()  # written before the machine was recorded


# ----------------------------------------------------------------------------- bad input
def test_missing_empty_and_foreign_folders(tmp_path):
    with pytest.raises(RunFileError, match="no such results folder"):
        analysis.load(tmp_path / "nope")
    with pytest.raises(RunFileError, match="no runs found"):
        analysis.load(tmp_path)
    (tmp_path / "photos").mkdir()
    (tmp_path / "photos" / "cat.jpg").write_bytes(b"\xff\xd8")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(RunFileError, match=f"{tmp_path}: no runs found"):
        analysis.load(tmp_path)
    with pytest.raises(RunFileError, match="not a folder"):
        analysis.load(tmp_path / "notes.txt")


def _one_sweep(tmp_path, n=3):
    return ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0], [0.1, 1.0, 10.0], [0]))


def test_corrupt_parquet_names_the_file(tmp_path):
    sweep = _one_sweep(tmp_path)
    bad = sorted(sweep.iterdir())[1] / schema.METRICS
    bad.write_bytes(b"PAR1 this is not parquet")
    with pytest.raises(RunFileError, match=f"{bad}: corrupt Parquet file"):
        analysis.load(sweep)
    res = analysis.load(sweep, strict=False)  # lenient: the run stays, without metrics, and is damaged
    assert any(str(bad) in p and "left out" in p for p in res.problems)
    assert [(b.run, b.file) for b in res.broken] == [(f"s/{bad.parent.name}", bad)]
    assert res.runs.set_index("run_id").loc[bad.parent.name, "status"] == "damaged"
    key = res.runs.set_index("run_id").loc[bad.parent.name, "run"]
    assert key not in set(res.metrics["run"]) and res.metrics["run"].nunique() == 2
    # its score falls back on the one status.json recorded
    assert res.runs.set_index("run_id").loc[bad.parent.name, "score"] == pytest.approx(
        schema.read_json(bad.parent / schema.STATUS)["score"]
    )


def test_foreign_parquet_columns_name_the_file(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    sweep = _one_sweep(tmp_path)
    bad = sorted(sweep.iterdir())[0] / schema.HISTOGRAMS
    pq.write_table(pa.table({"foo": [1, 2]}), bad)
    res = analysis.load(sweep)
    with pytest.raises(RunFileError, match=f"{bad}: columns .* missing"):
        res.histograms
    bad_m = sorted(sweep.iterdir())[2] / schema.METRICS
    pq.write_table(pa.table({"epoch": ["a", "b"]}), bad_m)
    with pytest.raises(RunFileError, match=str(bad_m)):
        analysis.load(sweep)


def test_corrupt_json_names_the_file(tmp_path):
    sweep = _one_sweep(tmp_path)
    run = sorted(p for p in sweep.iterdir() if p.is_dir())[0]
    (run / schema.STATUS).write_text("{not json")
    with pytest.raises(RunFileError, match=f"{run / schema.STATUS}: corrupt JSON"):
        analysis.load(sweep)
    (run / schema.STATUS).write_text('{"status": "exploded"}')
    with pytest.raises(RunFileError, match="status 'exploded' is not one of"):
        analysis.load(sweep)
    (run / schema.STATUS).unlink()
    assert analysis.load(sweep).runs.set_index("run_id").loc[run.name, "status"] == "unknown"
    (sweep / schema.SWEEP_MANIFEST).write_text("[]")
    with pytest.raises(RunFileError, match="not a sweep manifest"):
        analysis.load(sweep)


def test_a_pruned_run_has_its_curve_but_no_score_and_is_named(tmp_path):
    """Pruned (stopped early by a search): neither a failure nor a score."""
    sweep = tmp_path / "search"
    cfg = ad.make_config("oac", "cartpole", 1, 8, 10)
    kept = ad.write_run(sweep, cfg, score=300.0)
    pruned = ad.write_run(
        sweep,
        {**cfg, "seed": cfg["seed"] + 1},
        score=100.0,
        status="pruned",
        epochs_done=12,
        reason="pruned by the median pruner",
    )
    res = analysis.load(sweep)
    runs = res.runs.set_index("path")
    assert runs.loc[str(pruned), "status"] == "pruned" and pd.isna(runs.loc[str(pruned), "score"])
    assert runs.loc[str(pruned), "epoch"] == 12 and runs.loc[str(kept), "score"] == pytest.approx(300.0, abs=50)
    assert set(res.metrics.loc[res.metrics["run"].str.endswith(pruned.name), "epoch"]) == set(range(1, 13))
    assert f"{pruned}: pruned at epoch 12 of 30 by its search (no score)" in res.problems
    assert "1 finished, 1 pruned" in res.summary()
