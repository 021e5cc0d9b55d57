"""The SLURM backend of `sweep tune`: a job array of workers, each asking the study for trials.

Each array task is one worker (TuneJob): launcher.tune.worker.work in the job, with the
resources of the sweep file's [slurm] table, logging one line per trial to its stdout
(`.submitit/<job id>/<job id>_0_log.out`). The submission is recorded in slurm_jobs.json
like a grid's (its "jobs" are named tune-worker-<i>), so `sweep status` shows the jobs and
`sweep cancel` cancels them.

Requeue: SLURM's SIGUSR2 before the time limit (and a preemption's SIGTERM) makes the
worker's run stop at the end of its epoch with a checkpoint; its trial is marked failed
("interrupted") and a continuation with the same params is enqueued; then the job is
requeued through submitit's handler (launcher.slurm.SlurmJob, the one job wrapper), counting against
[slurm] max_num_timeout. The requeued worker (or another one) takes the continuation first,
and train continues the runs from their checkpoints. A worker whose job was cancelled
(`sweep cancel`) is not requeued: the continuation waits for the next `sweep tune`.
A job killed outright (no signal in time, a lost node) leaves its trial RUNNING; the other
workers, the requeued attempt or the next `sweep tune` see that its job no longer runs it
and retry the trial once.
"""

from __future__ import annotations

import dataclasses
import signal
from pathlib import Path


from agents import schema

from ..results import now
from ..slurm import (
    ACTIVE_STATES,
    SLURM_JOBS,
    SlurmJob,
    check_available,
    job_states,
    make_executor,
    read_jobs,
    submit_array,
)
from ..sweepfile import Sweep
from . import book, worker

WORKER_PREFIX = "tune-worker-"


class TuneJob(SlurmJob):
    """One worker of a study as a SLURM job: it asks the study for trials until the study has
    them, and is requeued at its time limit to go on."""

    stop_signals = (signal.SIGUSR2, signal.SIGTERM)

    def __init__(self, folder: str | Path, sweep: Sweep):
        super().__init__(folder)
        self.sweep = sweep

    def who(self, index: int) -> str:
        return f"tune worker {index}"

    def work(self, stop, index: int) -> tuple[dict, bool]:
        here = book.Identity.here()
        print(f"{here.label}: tune worker {index} of {self.sweep.name} (attempt {here.restart})", flush=True)
        from .local import describe

        rep = worker.work(
            self.sweep, Path(self.folder), here, stop, lambda e: print(describe(e), flush=True), index=index
        )
        print(
            f"{here.label}: {len(rep.complete)} trials complete, {len(rep.pruned)} pruned, {len(rep.failed)} failed, "
            f"{len(rep.interrupted)} interrupted" + (f"; {rep.note}" if rep.note else ""),
            flush=True,
        )
        return dataclasses.asdict(rep), rep.stopped and not rep.done


def active_workers(folder: Path) -> dict[str, tuple[str, str]]:
    """The tune workers still queued or running: {name: (job id, state)}."""
    if not (folder / SLURM_JOBS).exists():
        return {}
    return {k: v for k, v in job_states(folder).items() if k.startswith(WORKER_PREFIX) and v[1] in ACTIVE_STATES}


def submit(sweep: Sweep, folder: Path, workers: int) -> dict:
    """Submit `workers` workers as one job array; record and return the submission."""
    check_available()
    res = sweep.slurm
    executor = make_executor(folder, res, name=f"tune-{sweep.name}")
    jobs = submit_array(executor, sweep.file, "", TuneJob(folder, sweep), list(range(workers)))
    sub = {
        "array_id": jobs[0].job_id.split("_")[0],
        "submitted": now(),
        "cancelled": False,
        "tune": True,
        "time_min": res.time_min,
        "jobs": {f"{WORKER_PREFIX}{i}": j.job_id for i, j in enumerate(jobs)},
    }
    record = read_jobs(folder)
    record["submissions"].append(sub)
    schema.write_json(folder / SLURM_JOBS, record)
    return sub
