"""The SLURM backend against a real single-node SLURM cluster (`.ci/run` starts one with
../shared/slurm/start-slurm.sh): a job array to finished Parquet results, a failing run
reported by status, a job signalled as at its time limit (SIGUSR2, sent by the test at
checkpoints it has seen) requeued twice and continuing from its checkpoints, and a partly
finished (cancelled) sweep resumed. No test waits on SLURM's own timers. Skipped where sbatch is
absent or no cluster answers."""

import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from agents import schema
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


def signal_time_limit(job_id: str) -> None:
    """Send the job what SLURM sends `signal_delay_s` before its time limit: SIGUSR2 to its
    steps (submitit's own test hook, `SlurmJob._interrupt(timeout=True)`, does the same)."""
    subprocess.run(["scancel", "--signal=USR2", job_id], check=True)


def wait_for_status(run_dir: Path, wanted, what: str, timeout_s: float = 240) -> dict:
    """The run's status.json once `wanted(status)` holds (it is rewritten at every checkpoint)."""
    st, t0 = {}, time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            st = schema.read_json(run_dir / schema.STATUS)
        except schema.RunFileError:  # not written yet
            st = {}
        if st and wanted(st):
            return st
        time.sleep(0.1)
    raise AssertionError(f"{run_dir}: {what} not seen in {timeout_s} s; status.json: {st}")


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
# A run signalled as at its time limit. The test sends SIGUSR2 itself, at checkpoints it
# has seen, instead of waiting for SLURM's: slurmctld checks time limits every 30 s, so with
# a 1-minute limit the warning fell anywhere in an attempt, even before submitit had
# installed its handler while Python started (which kills the job), and an attempt slowed
# by load could reach its hard limit before it had requeued itself. Signalled at a
# checkpoint, every attempt is signalled while it trains, and the counts are exact.
RQ_EPOCHS = 800  # hundreds of epochs left after each signal: the run cannot finish before it lands
RQ_CHECKPOINTS = 25  # epochs between checkpoints (the status.json the test watches)


def test_a_job_signalled_at_its_time_limit_is_requeued_twice_and_continues_from_its_checkpoints(tmp_path):
    path = write_sweep(
        tmp_path / "rq.toml",
        "rq",
        "[grid]\nalgorithm = 'oac'",
        "time_min = 5\nmax_num_timeout = 3",  # under 10 minutes, submitit counts every USR2 a timeout
        epochs=RQ_EPOCHS,
        eval_interval=50,
        checkpoint_interval=RQ_CHECKPOINTS,
    )
    s = load_sweep(path)
    results = tmp_path / "results"
    (sub,) = run(s, "slurm", results=results).submissions
    (job_id,) = sub["jobs"].values()
    (run_dir,) = [results / "rq" / r.run_id for r in s.runs]
    script = next((results / "rq" / ".submitit").rglob("*_submission.sh")).read_text()
    assert "#SBATCH --signal=USR2@90" in script  # SLURM is asked for the warning 90 s before the limit

    signalled, stopped = [], {"pid": None, "epoch": 0}
    for _ in range(2):  # twice: signal an attempt once it has written a checkpoint of its own
        seen = wait_for_status(
            run_dir,
            lambda st: st["status"] == "running" and st["pid"] != stopped["pid"] and st["epoch"] > stopped["epoch"],
            f"a checkpoint past epoch {stopped['epoch']}",
        )
        signal_time_limit(job_id)
        signalled.append(seen["epoch"])
        stopped = wait_for_status(
            run_dir, lambda st: st["status"] == "interrupted" and st["pid"] == seen["pid"], "the attempt's stop"
        )
    table = wait(s, results, poll_s=1, timeout_s=300)
    (row,) = table.itertuples()
    assert row.state == "finished" and row.job_state == "COMPLETED", status_text(s, results)
    assert_contiguous(metrics(row.run_dir), RQ_EPOCHS)
    log = job_stdout(results / "rq", row.job_id)
    resumed = [int(line.rsplit(" ", 1)[1]) for line in log.splitlines() if "continues from its checkpoint" in line]
    # each signalled attempt stopped a little past the checkpoint seen, and the next continued there
    assert len(resumed) == 2 and all(seen <= e < RQ_EPOCHS for seen, e in zip(signalled, resumed)), (signalled, log)
    assert resumed[0] < signalled[1] <= resumed[1] == stopped["epoch"]
    assert log.count(": starts at epoch 0") == 1
    err = slurm.job_log(results / "rq", row.job_id).read_text()
    assert err.count("this job is timed-out") == 2
    # submitit logs "Requeued job" after `scontrol requeue`, whose SIGTERM may end the attempt first
    assert 1 <= log.count("Requeued job") <= 2
    attempts = subprocess.run(
        ["sacct", "--duplicates", "-X", "-n", "-P", "-o", "State", "-j", sub["array_id"]],
        capture_output=True,
        text=True,
    ).stdout.split()
    assert attempts == ["REQUEUED", "REQUEUED", "COMPLETED"]


# ----------------------------------------------------------------------------- resume
RESUME_EPOCHS = 1000  # the long run: hundreds of epochs left when the test cancels it at epoch 50


def test_a_partly_finished_cancelled_sweep_resumes_where_it_stopped(tmp_path):
    long = RESUME_EPOCHS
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
