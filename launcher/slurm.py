"""The SLURM backend: one job per run, in job arrays, through submitit.

Submitting: the runs go into job arrays (`executor.map_array`), split into several arrays
when a sweep has more runs than the cluster's MaxArraySize, each with the resources of
the sweep file's [slurm] table; `array_parallelism` is shared out between the arrays so
that at most that many tasks of the sweep run at once. Every submission is recorded in
`results/<name>/slurm_jobs.json` (array job id, each run's job id), so that `sweep
status` and `sweep cancel` find the jobs from another shell.

Requeue: SLURM sends SIGUSR2 `signal_delay_s` before a job's time limit (submitit's
`--signal`). submitit's handler for it would checkpoint and requeue at once, but during
training agents.train's own handler is installed instead: the signal makes train finish
the epoch, save its checkpoint and return status "interrupted". SweepJob then calls the
handler that submitit had installed (saved before training), so that submitit does what it
does for any checkpointable job: it calls SweepJob.checkpoint (the same call again: train
continues from the run's checkpoint), decides timeout or preemption, counts timeouts
against `max_num_timeout`, `scontrol requeue`s the job (array task) and exits. The
requeued job calls SweepJob again, and train continues from the checkpoint.

`sweep cancel` marks the submissions cancelled in slurm_jobs.json before `scancel`: a job
that stops on scancel's SIGTERM saves its checkpoint and is not requeued.
"""

from __future__ import annotations

import getpass
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import submitit

from agents import schema
from agents.stops import StopRequests

from .fields import run_label
from .results import Job, now
from .sweepfile import Run, SlurmResources, Sweep, SweepError

# sacct/squeue states of a job that is still queued or running (it may still run the run)
ACTIVE_STATES = {
    "PENDING",
    "RUNNING",
    "REQUEUED",
    "REQUEUE_HOLD",
    "REQUEUE_FED",
    "SUSPENDED",
    "CONFIGURING",
    "COMPLETING",
    "RESIZING",
    "SIGNALING",
    "STAGE_OUT",
    "RESV_DEL_HOLD",
}
DEFAULT_MAX_ARRAY_SIZE = 1001
SLURM_JOBS = "slurm_jobs.json"  # in a sweep folder: the job arrays submitted for it, each run's job id
SUBMITIT = ".submitit"  # in a sweep folder: submitit's job files and logs


def available() -> bool:
    return shutil.which("sbatch") is not None and shutil.which("srun") is not None


# ----------------------------------------------------------------------------- the job
class SlurmJob(submitit.helpers.Checkpointable):
    """The one SLURM job wrapper (what submitit pickles: a grid's run, a search's worker).
    Checkpointable: at SLURM's signal (SIGUSR2 before the time limit, at a preemption) the
    work ends cleanly (a run saves its checkpoint), and the job is requeued with the same
    arguments to continue (submitit's checkpoint()), unless its sweep was cancelled.

    Subclasses do their work in `work(stop, *args)` -> (result, unfinished) and name it in
    `who(*args)`; `stop` counts `stop_signals` (outside train, which counts its own)."""

    stop_signals: tuple[int, ...] = (signal.SIGUSR2,)

    def __init__(self, folder: str | Path):
        self.folder = str(Path(folder).resolve())

    def __call__(self, *args):
        # submitit's USR2 handler checkpoints, requeues and exits at once: the job counts the
        # signal instead, ends its work cleanly, then hands over to that handler
        requeue = signal.getsignal(signal.SIGUSR2)
        stop = StopRequests(self.stop_signals)
        stop.install()
        import torch

        torch.set_num_threads(int(os.environ.get("SLURM_CPUS_PER_TASK", "1")))
        result, unfinished = self.work(stop, *args)
        if unfinished:
            if _cancelled(Path(self.folder)):
                print(f"{self.who(*args)}: the sweep was cancelled: not requeued", flush=True)
            elif callable(requeue):
                requeue(signal.SIGUSR2, None)  # checkpoint() + scontrol requeue + exit; raises if out of requeues
        signal.signal(signal.SIGUSR2, signal.SIG_IGN)  # done: a late signal must not kill the exiting job
        return result

    def work(self, stop: StopRequests, *args) -> tuple[Any, bool]:
        raise NotImplementedError

    def who(self, *args) -> str:
        raise NotImplementedError


class SweepJob(SlurmJob):
    """One run of a grid sweep as a SLURM job."""

    def __init__(self, folder: str | Path, varying: tuple[str, ...] = ()):
        super().__init__(folder)
        self.varying = tuple(varying)  # the sweep's varying fields: the runs' names in their live views

    def who(self, run_id: str, config: dict) -> str:
        return run_id

    def work(self, stop: StopRequests, run_id: str, config: dict) -> tuple[dict | None, bool]:
        from agents.config import make_config
        from agents.train import train

        run_dir = Path(self.folder) / run_id
        if (run_dir / schema.CHECKPOINT).exists():
            print(f"{run_id}: continues from its checkpoint at epoch {_status(run_dir).get('epoch')}", flush=True)
        else:
            print(f"{run_id}: starts at epoch 0", flush=True)
        cfg = make_config(config)
        label = run_label(cfg, getattr(self, "varying", ()))  # a job pickled before `varying` existed has none
        status = None if stop.requested else train(cfg, run_dir, progress=False, label=label)
        print(
            f"{run_id}: {status['status']} at epoch {status['epoch']}"
            if status
            else f"{run_id}: signalled before training started",
            flush=True,
        )
        return status, status is None or status["status"] == "interrupted"


def _status(run_dir: Path) -> dict:
    try:
        return schema.read_json(run_dir / schema.STATUS)
    except schema.RunFileError:
        return {}


def _cancelled(folder: Path) -> bool:
    mine = os.environ.get("SLURM_ARRAY_JOB_ID") or os.environ.get("SLURM_JOB_ID")
    return any(s.get("cancelled") and s.get("array_id") == mine for s in read_jobs(folder)["submissions"])


# ----------------------------------------------------------------------------- submitting
def read_jobs(folder: Path) -> dict:
    path = folder / SLURM_JOBS
    try:
        jobs = schema.read_json(path) if path.exists() else {}
    except schema.RunFileError:
        jobs = {}
    jobs.setdefault("submissions", [])
    return jobs


def max_array_size() -> int:
    """The cluster's MaxArraySize (an array's task ids must stay below it)."""
    try:
        out = subprocess.run(["scontrol", "show", "config"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return DEFAULT_MAX_ARRAY_SIZE
    m = re.search(r"^MaxArraySize\s*=\s*(\d+)", out, re.M)
    return int(m.group(1)) if m else DEFAULT_MAX_ARRAY_SIZE


def submit(sweep: Sweep, folder: Path, runs: list[Run], array_size: int | None = None) -> list[dict]:
    """Submit `runs` as job arrays; record and return the submissions."""
    check_available()
    size = array_size or max_array_size()
    chunks = [runs[i : i + size] for i in range(0, len(runs), size)]
    res = sweep.slurm
    params = res.executor_parameters()
    params["slurm_array_parallelism"] = max(1, res.array_parallelism // len(chunks))
    executor = make_executor(folder, res, name=sweep.name, **params)
    job = SweepJob(folder, sweep.varying)
    record = read_jobs(folder)
    submitted = []
    for chunk in chunks:
        done = f" ({len(submitted)} earlier arrays were submitted)" if submitted else ""
        jobs = submit_array(
            executor, sweep.file, done, job, [r.run_id for r in chunk], [r.config.to_dict() for r in chunk]
        )
        sub = {
            "array_id": jobs[0].job_id.split("_")[0],
            "submitted": now(),
            "cancelled": False,
            "time_min": res.time_min,
            "jobs": {r.run_id: j.job_id for r, j in zip(chunk, jobs)},
        }
        record["submissions"].append(sub)
        schema.write_json(folder / SLURM_JOBS, record)  # after every array: a failure later keeps these
        submitted.append(sub)
    return submitted


def check_available() -> None:
    if not available():
        raise SweepError(
            "the slurm backend needs SLURM's sbatch and srun on PATH (none found here); use --backend local"
        )


def make_executor(folder: Path, res: SlurmResources, **params):
    """submitit's SLURM executor for a sweep folder: its files in .submitit/<job id>/."""
    executor = submitit.AutoExecutor(
        folder=folder / SUBMITIT / "%j", cluster="slurm", slurm_max_num_timeout=res.max_num_timeout
    )
    executor.update_parameters(**{**res.executor_parameters(), **params})
    return executor


def submit_array(executor, file: Path, note: str, job: SlurmJob, *arguments: list) -> list:
    """executor.map_array(job, *arguments); sbatch's refusal as one SweepError naming the file."""
    try:
        return executor.map_array(job, *arguments)
    except (
        submitit.core.utils.FailedJobError,
        submitit.core.utils.FailedSubmissionError,
        subprocess.SubprocessError,
        OSError,
    ) as e:
        lines = [line.removeprefix("sbatch: error: ") for line in str(e).splitlines() if line.strip()]
        raise SweepError(f"{file}: [slurm]: sbatch refused the job array: {'; '.join(lines)}{note}") from None


# ----------------------------------------------------------------------------- states, cancel
def job_ids(folder: Path) -> dict[str, str]:
    """Each run's latest job id."""
    out: dict[str, str] = {}
    for sub in read_jobs(folder)["submissions"]:
        out.update(sub.get("jobs", {}))
    return out


def job_states(folder: Path) -> dict[str, tuple[str, str]]:
    """{run_id: (job id, state)} for the runs with a recorded job; state from sacct (or
    squeue without accounting), UNKNOWN when neither knows the job."""
    ids = job_ids(folder)
    if not ids:
        return {}
    arrays = sorted({j.split("_")[0] for j in ids.values()})
    states = query_states(arrays)
    # sacct lags the controller: for a while after an array's tasks end it may list only
    # the array's own record ("12|COMPLETED"); that record stands for tasks nothing else knows
    return {run: (j, states.get(j, states.get(j.split("_")[0], "UNKNOWN"))) for run, j in ids.items()}


def as_jobs(states: dict[str, tuple[str, str | None]]) -> dict[str, Job]:
    """{run_id: (job id, sacct/squeue state)} as the results folder's Jobs."""
    return {run: Job(j, s, s in ACTIVE_STATES, s == "RUNNING") for run, (j, s) in states.items()}


def run_jobs(folder: Path) -> dict[str, Job]:
    """The latest job of each run that a job array of this sweep folder trained (none: {})."""
    return as_jobs(job_states(folder)) if (folder / SLURM_JOBS).exists() else {}


def query_states(arrays: list[str]) -> dict[str, str]:
    """{job id: state} of the jobs of these job arrays, as sacct and then squeue report them."""
    states: dict[str, str] = {}
    if shutil.which("sacct"):
        try:
            out = subprocess.run(
                ["sacct", "-X", "-n", "-P", "-o", "JobID,State", "-j", ",".join(arrays)],
                capture_output=True,
                text=True,
                timeout=60,
            )
            if out.returncode == 0:
                states.update(parse_states(out.stdout))
        except (OSError, subprocess.SubprocessError):
            pass
    # the controller's view is the freshest; --states=all keeps the jobs that ended in the
    # last MinJobAge seconds (300 s by default), which sacct may not list yet
    if shutil.which("squeue"):
        try:
            out = subprocess.run(
                ["squeue", "-h", "-r", "-t", "all", "-o", "%i|%T", "-u", getpass.getuser()],
                capture_output=True,
                text=True,
                timeout=60,
            )
            if out.returncode == 0:
                states.update({k: v for k, v in parse_states(out.stdout).items() if k.split("_")[0] in arrays})
        except (OSError, subprocess.SubprocessError):
            pass
    return states


def parse_states(text: str) -> dict[str, str]:
    """sacct/squeue `JobID|State` lines; pending array parts look like 12_[3-5,7%2]. (Public: the
    tests read SLURM's own lines through it, with no cluster.)"""
    out: dict[str, str] = {}
    for line in text.splitlines():
        if "|" not in line:
            continue
        jid, state = line.split("|", 1)
        state = state.split()[0] if state.split() else "UNKNOWN"
        m = re.fullmatch(r"(\d+)_\[([\d,\-]+)(?:%\d+)?\]", jid.strip())
        if m:
            for part in m.group(2).split(","):
                lo, _, hi = part.partition("-")
                for i in range(int(lo), int(hi or lo) + 1):
                    out[f"{m.group(1)}_{i}"] = state
        elif jid.strip() and "." not in jid:
            out[jid.strip()] = state
    return out


def wait_until_idle(
    look: Callable[[], tuple[Any, str, bool]], what: str, poll_s: float, timeout_s: float | None, out: TextIO
) -> Any:
    """Poll `look` every `poll_s` seconds until it says nothing is active; returns what it
    read last. `look()` -> (what it read, a line of counts, whether anything is active);
    a line that differs from the last one is printed with the time. TimeoutError, naming
    `what` is still active, after `timeout_s` (None: no limit). The one waiting loop of
    `sweep run --wait` (runs) and `sweep tune --wait` (tune workers)."""
    t0, last = time.monotonic(), None
    while True:
        seen, line, active = look()
        if line != last:
            print(f"{time.strftime('%H:%M:%S')} {line}", file=out, flush=True)
            last = line
        if not active:
            return seen
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            raise TimeoutError(f"{what} still active after {timeout_s:.0f} s")
        time.sleep(poll_s)


def job_log(folder: Path, job_id: str, stream: str = "err") -> Path:
    """The log submitit writes for a job: its stderr ("err") or stdout ("out")."""
    return folder / SUBMITIT / job_id / f"{job_id}_0_log.{stream}"


def cancel(folder: Path) -> list[str]:
    """Mark every submission cancelled (so no job requeues itself), then scancel the
    arrays that still have active jobs. Returns the array ids cancelled."""
    record = read_jobs(folder)
    if not record["submissions"]:
        return []
    states = job_states(folder)
    active = sorted({j.split("_")[0] for j, s in states.values() if s in ACTIVE_STATES})
    for sub in record["submissions"]:
        if sub.get("array_id") in active:
            sub["cancelled"] = now()
    schema.write_json(folder / SLURM_JOBS, record)
    if active:
        try:
            subprocess.run(["scancel", *active], capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.SubprocessError) as e:
            print(f"scancel failed: {e}", file=sys.stderr)
    return active
