"""The SLURM backend of `sweep tune`: a job array of workers, each asking the study for trials.

Each array task is one worker (TuneJob): launcher.tune.study.work in the job, with the
resources of the sweep file's [slurm] table, logging one line per trial to its stdout
(`.submitit/<job id>/<job id>_0_log.out`). The submission is recorded in slurm_jobs.json
like a grid's (its "jobs" are named tune-worker-<i>), so `sweep status` shows the jobs and
`sweep cancel` cancels them.

Requeue: SLURM's SIGUSR2 before the time limit (and a preemption's SIGTERM) makes the
worker's run stop at the end of its epoch with a checkpoint; its trial is marked failed
("interrupted") and a continuation with the same params is enqueued; then the job is
requeued through submitit's handler (as launcher.slurm.SweepJob does), counting against
[slurm] max_num_timeout. The requeued worker (or another one) takes the continuation first,
and train continues the runs from their checkpoints. A worker whose job was cancelled
(`sweep cancel`) is not requeued: the continuation waits for the next `sweep tune`.
A job killed outright (no signal in time, a lost node) leaves its trial RUNNING; the other
workers, the requeued attempt or the next `sweep tune` see that its job no longer runs it
and retry the trial once.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from agents.stops import StopRequests

from ..results import now
from ..slurm import ACTIVE_STATES, SLURM_JOBS, SUBMITIT, _cancelled, available, job_states, read_jobs
from ..sweepfile import Sweep, SweepError
from . import study as S

WORKER_PREFIX = "tune-worker-"


class TuneJob:
    """One worker of a study as a SLURM job (what submitit pickles)."""

    def __init__(self, folder: str | Path, sweep: Sweep):
        self.folder = str(Path(folder).resolve())
        self.sweep = sweep

    def __call__(self, index: int) -> dict:
        # submitit's USR2 handler checkpoints, requeues and exits at once; the worker notes
        # the signal instead, stops its trial cleanly, then hands over to that handler
        requeue = signal.getsignal(signal.SIGUSR2)
        stop = StopRequests((signal.SIGUSR2, signal.SIGTERM))
        stop.install()
        import dataclasses

        import torch

        torch.set_num_threads(int(os.environ.get("SLURM_CPUS_PER_TASK", "1")))
        folder = Path(self.folder)
        here = S.Identity.here()
        print(f"{here.label}: tune worker {index} of {self.sweep.name} (attempt {here.restart})", flush=True)
        from .local import describe

        rep = S.work(self.sweep, folder, here, stop, lambda e: print(describe(e), flush=True), index=index)
        print(
            f"{here.label}: {len(rep.complete)} trials complete, {len(rep.failed)} failed, "
            f"{len(rep.interrupted)} interrupted" + (f"; {rep.note}" if rep.note else ""),
            flush=True,
        )
        if rep.stopped and not rep.done:
            if _cancelled(folder):
                print(f"{here.label}: the sweep was cancelled: not requeued", flush=True)
            elif callable(requeue):
                requeue(signal.SIGUSR2, None)  # checkpoint() + scontrol requeue + exit; raises if out of requeues
        signal.signal(signal.SIGUSR2, signal.SIG_IGN)  # done: a late signal must not kill the exiting job
        return dataclasses.asdict(rep)

    def checkpoint(self, index: int):
        import submitit

        return submitit.helpers.DelayedSubmission(self, index)


def active_workers(folder: Path) -> dict[str, tuple[str, str]]:
    """The tune workers still queued or running: {name: (job id, state)}."""
    if not (folder / SLURM_JOBS).exists():
        return {}
    return {k: v for k, v in job_states(folder).items() if k.startswith(WORKER_PREFIX) and v[1] in ACTIVE_STATES}


def submit(sweep: Sweep, folder: Path, workers: int) -> dict:
    """Submit `workers` workers as one job array; record and return the submission."""
    if not available():
        raise SweepError(
            "the slurm backend needs SLURM's sbatch and srun on PATH (none found here); use --backend local"
        )
    import submitit

    from agents import schema

    res = sweep.slurm
    executor = submitit.AutoExecutor(
        folder=folder / SUBMITIT / "%j", cluster="slurm", slurm_max_num_timeout=res.max_num_timeout
    )
    executor.update_parameters(name=f"tune-{sweep.name}", **res.executor_parameters())
    try:
        jobs = executor.map_array(TuneJob(folder, sweep), list(range(workers)))
    except (
        submitit.core.utils.FailedJobError,
        submitit.core.utils.FailedSubmissionError,
        subprocess.SubprocessError,
        OSError,
    ) as e:
        lines = [line.removeprefix("sbatch: error: ") for line in str(e).splitlines() if line.strip()]
        raise SweepError(f"{sweep.file}: [slurm]: sbatch refused the job array: {'; '.join(lines)}") from None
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
