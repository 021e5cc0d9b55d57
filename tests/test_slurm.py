"""The SLURM backend against a real single-node SLURM cluster (`.ci/run` starts one with
../shared/slurm/start-slurm.sh): a job array to finished Parquet results, a failing run
reported by status, a job killed by its time limit that is requeued and continues from
its checkpoint, and a partly finished (cancelled) sweep resumed. Skipped where sbatch is
absent or no cluster answers."""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest

from agents import schema
from agents.train import train
from launcher import cancel, load_sweep, run, status, status_text, wait
from launcher import slurm
from slurm_cluster import ON_SLURM
import tiny_run


pytestmark = ON_SLURM


def write_sweep(path: Path, name: str, grid: str, slurm_table: str = "time_min = 5", **base) -> Path:
    lines = [f'name = "{name}"', "[base]", tiny_run.base_toml(**{"epochs": 6, "eval_interval": 2, **base})]
    path.write_text("\n".join(lines + [grid, "[slurm]", slurm_table]) + "\n")
    return path


def metrics(run_dir) -> pd.DataFrame:
    return pd.read_parquet(Path(run_dir) / schema.METRICS)


def job_stdout(folder: Path, job_id: str) -> str:
    return slurm.job_log(folder, job_id, "out").read_text()


def epochs_for(seconds: float) -> int:
    """How many epochs of the tiny config train in about `seconds` on this machine now."""
    cfg = tiny_run.config(epochs=300, eval_interval=50)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        train(cfg, Path(d), progress=False)
        per_epoch = (time.perf_counter() - t0) / 300
    return max(300, int(seconds / per_epoch))


def assert_contiguous(m: pd.DataFrame, epochs: int) -> None:
    assert list(m["epoch"]) == list(range(1, epochs + 1))  # no epoch missing or repeated
    assert (m["env_steps"].diff().dropna() == 16).all()
    assert m["wall_seconds"].is_monotonic_increasing


# ----------------------------------------------------------------------------- a job array
@pytest.fixture(scope="module")
def array(tmp_path_factory):
    """OAC, NGOAC and a run that fails (Pendulum-v1 diverging at lr 1e30) as job arrays of at
    most 2 tasks, so the sweep is split into two submissions."""
    base = tmp_path_factory.mktemp("slurm")
    path = write_sweep(
        base / "array.toml",
        "array",
        '[[grid]]\nalgorithm = ["oac", "ngoac"]\n[[grid]]\nenv = "Pendulum-v1"\nlr_critic = 1e30',
        "time_min = 5\narray_parallelism = 2",
    )
    s = load_sweep(path)
    results = base / "results"
    summary = run(s, "slurm", results=results, array_size=2)
    table = wait(s, results, poll_s=1, timeout_s=150)
    return s, results, summary, table


def test_a_job_array_runs_the_sweep_to_finished_parquet_results(array):
    s, results, summary, table = array
    assert slurm.max_array_size() == 1001  # this cluster's MaxArraySize (Slurm's default)
    assert [len(sub["jobs"]) for sub in summary.submissions] == [2, 1]  # split at the array size
    first = summary.submissions[0]
    assert sorted(first["jobs"].values()) == [f"{first['array_id']}_0", f"{first['array_id']}_1"]
    recorded = slurm.read_jobs(results / "array")["submissions"]
    assert [sub["array_id"] for sub in recorded] == [sub["array_id"] for sub in summary.submissions]
    good = table[table["run_id"].str.contains("-cartpole-")]
    assert list(good["state"]) == ["finished", "finished"] and set(good["job_state"]) == {"COMPLETED"}
    for run_dir in good["run_dir"]:
        assert_contiguous(metrics(run_dir), 6)
        assert "python" in schema.read_json(Path(run_dir) / schema.CONFIG)["versions"]
    # the jobs ran this interpreter, the project's venv python (submitit's default)
    scripts = list((results / "array" / ".submitit").rglob("*_submission.sh"))
    assert scripts and all(f"{sys.executable} -u -m submitit.core._submit" in p.read_text() for p in scripts)
    # running the file again submits nothing
    again = run(s, "slurm", results=results)
    assert again.todo == [] and again.submissions == []


def test_a_failing_run_is_reported_by_status_with_its_reason_job_and_traceback(array):
    s, results, _, table = array
    row = table.set_index("run_id").loc[next(r.run_id for r in s.runs if r.config.env == "Pendulum-v1")]
    assert row["state"] == "failed" and row["job_state"] == "FAILED"
    assert row["reason"].startswith("Diverged: diverged at epoch 3: ") and "loss is NaN" in row["reason"]
    text = status_text(s, results)
    assert "3 runs: 2 finished, 0 running, 0 pending, 1 failed" in text
    assert "SLURM: job arrays" in text and row["job_id"] in text
    assert f"traceback: {row['traceback']}" in text and Path(row["traceback"]).is_file()
    assert str(slurm.job_log(results / "array", row["job_id"])) in text


# ----------------------------------------------------------------------------- time limit and requeue
def test_a_job_killed_by_its_time_limit_is_requeued_and_continues_from_its_checkpoint(tmp_path):
    # With a 1-minute limit SLURM sends the warning USR2 at its first time-limit check (every
    # 30 s), so no attempt trains for more than ~30 s: a ~40 s run needs at least two.
    epochs = epochs_for(40)
    path = write_sweep(
        tmp_path / "rq.toml",
        "rq",
        "[grid]\nalgorithm = 'oac'",
        "time_min = 1\nmax_num_timeout = 8",
        epochs=epochs,
        eval_interval=50,
    )
    s = load_sweep(path)
    results = tmp_path / "results"
    (sub,) = run(s, "slurm", results=results).submissions
    table = wait(s, results, poll_s=2, timeout_s=300)
    (row,) = table.itertuples()
    assert row.state == "finished" and row.job_state == "COMPLETED", status_text(s, results)
    assert_contiguous(metrics(row.run_dir), epochs)
    log = job_stdout(results / "rq", row.job_id)
    resumed = [int(line.rsplit(" ", 1)[1]) for line in log.splitlines() if "continues from its checkpoint" in line]
    assert resumed and all(0 < e < epochs for e in resumed) and resumed == sorted(resumed), log
    # SLURM checks time limits every 30 s, so an attempt may be signalled before it trains (the
    # check falls just after its start): it is requeued without a checkpoint of its own to add.
    # Every attempt says how it starts; all but the last were requeued
    requeues = log.count(": starts at epoch 0") + len(resumed) - 1
    err = slurm.job_log(results / "rq", row.job_id).read_text()
    assert err.count("this job is timed-out") == requeues
    # submitit logs "Requeued job" after `scontrol requeue`: on a loaded machine SLURM's KillWait can
    # end an attempt between the two, so the log may miss a line; sacct below counts the requeues
    assert 1 <= log.count("Requeued job") <= requeues
    attempts = subprocess.run(
        ["sacct", "--duplicates", "-X", "-n", "-P", "-o", "State", "-j", sub["array_id"]],
        capture_output=True,
        text=True,
    ).stdout.split()
    assert attempts.count("REQUEUED") == requeues and attempts[-1] == "COMPLETED"


# ----------------------------------------------------------------------------- resume
def test_a_partly_finished_cancelled_sweep_resumes_where_it_stopped(tmp_path):
    long = epochs_for(25)
    path = write_sweep(
        tmp_path / "resume.toml", "resume", f"[grid]\nalgorithm = 'sac'\nepochs = [6, {long}]", eval_interval=10
    )
    s = load_sweep(path)
    results = tmp_path / "results"
    run(s, "slurm", results=results)
    t0 = time.monotonic()
    while True:  # the short run finished, the long one well on its way: cancel the sweep
        table = status(s, results)
        if table["state"].iloc[0] == "finished" and table["epoch"].iloc[1] >= 50:
            break
        assert time.monotonic() - t0 < 120, status_text(s, results)
        time.sleep(0.5)
    assert cancel(s, results)
    table = wait(s, results, poll_s=1, timeout_s=60)
    t0 = time.monotonic()
    while table["job_state"].iloc[1] == "UNKNOWN" and time.monotonic() - t0 < 30:
        time.sleep(1)  # slurmdbd may record the cancelled job a moment after squeue dropped it
        table = status(s, results)
    short, cut = table.itertuples()
    assert short.state == "finished" and cut.state == "interrupted" and 50 <= cut.epoch < long
    assert cut.job_state == "CANCELLED"
    assert "the sweep was cancelled: not requeued" in job_stdout(results / "resume", cut.job_id)
    finished_stamp = (Path(short.run_dir) / schema.STATUS).stat().st_mtime_ns

    path.write_text(path.read_text().replace(f"epochs = [6, {long}]", f"epochs = [6, {long}, 8]"))  # one more run
    grown = load_sweep(path)
    summary = run(grown, "slurm", results=results)
    new = next(r.run_id for r in grown.runs if r.config.epochs == 8)
    assert summary.todo == [cut.run_id, new]  # not the finished one
    table = wait(grown, results, poll_s=1, timeout_s=150)
    assert list(table["state"]) == ["finished"] * 3, status_text(grown, results)
    assert (Path(short.run_dir) / schema.STATUS).stat().st_mtime_ns == finished_stamp
    assert f"continues from its checkpoint at epoch {cut.epoch}" in job_stdout(
        results / "resume", table.set_index("run_id").loc[cut.run_id, "job_id"]
    )
    assert_contiguous(metrics(cut.run_dir), long)
