"""The trial book of a [tune] study: what its trials say, and what counts.

Trial user attributes:
    worker      {host, pid, start, job_id, restart, label}: who runs (ran) it
    run_ids     its runs, one per seed; seeds: the seeds
    scores      the runs' scores (a complete trial; its value is their mean)
    outcome     why it failed: "interrupted", "worker died", "run failed: <reason>"
    continues   the number of the interrupted trial it continues (same params, same runs)
    retry_of    the number of the trial whose worker died, that it retries (once)

What counts toward [tune] trials (counted): complete, running and waiting trials, and
trials whose run failed. Interrupted trials do not count; their continuations do (the
interruption itself: launcher.tune.worker).

A dead worker (killed, out of memory, node lost): its trial stays RUNNING. `recover`
finds it, from the worker recorded in the trial: a process on this host that is gone, a
SLURM job that is no longer running (or runs a later attempt), and marks it FAIL with
outcome "worker died"; it enqueues a retry (user attribute retry_of) once: a trial that
is itself a retry, or continues one, is not retried again (its unfinished runs are marked
failed), and never counts as a result. A worker on another host without a SLURM job
cannot be checked from here, and its trial is left alone. The recovery, like the trials'
runs added to `sweep.json` (add_runs), holds the study lock (launcher.tune.storage).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents import schema
from agents.config import ConfigError, make_config

from ..results import now, process_start, read_manifest, read_status, write_manifest
from ..fields import Run, varying
from ..sweepfile import Sweep
from .storage import load_study, spec_of, study_lock

MAX_DEATHS = 3  # a worker stops after this many dead-worker failures (and at least `trials`)
UNCLAIMED_S = 120  # a RUNNING trial without a worker attribute this old: its asker died
SLURM_ALIVE = {"RUNNING", "COMPLETING", "CONFIGURING", "SUSPENDED", "SIGNALING", "STAGE_OUT", "RESIZING"}


# ----------------------------------------------------------------------------- counting
def trial_states():
    """Optuna's TrialState (optuna imported when needed)."""
    from optuna.trial import TrialState

    return TrialState


def not_a_result(t) -> bool:
    """A failed trial replaced by its continuation or retry (or lost with its worker)."""
    outcome = str(t.user_attrs.get("outcome") or "")
    return t.state.name == "FAIL" and outcome.startswith(("interrupted", "worker died"))


def counted(trials) -> int:
    """The trials that count toward [tune] trials: complete, running, waiting (enqueued),
    and failed ones whose run failed (a result too: these params fail)."""
    return sum(
        1
        for t in trials
        if t.state.name in ("COMPLETE", "RUNNING", "WAITING", "PRUNED")
        or (t.state.name == "FAIL" and not not_a_result(t))
    )


def successors(trials, number: int) -> list:
    return [t for t in trials if t.user_attrs.get("continues") == number or t.user_attrs.get("retry_of") == number]


# ----------------------------------------------------------------------------- workers
@dataclass(frozen=True)
class Identity:
    """Who runs a trial, recorded in it, to tell later whether it is still alive."""

    host: str
    pid: int
    start: str | None
    job_id: str | None  # SLURM: array_task (as squeue shows it) or the job id
    restart: int  # SLURM_RESTART_COUNT: the attempt of a requeued job
    label: str

    @classmethod
    def here(cls, label: str = "") -> "Identity":
        env = os.environ
        job = (
            f"{env['SLURM_ARRAY_JOB_ID']}_{env['SLURM_ARRAY_TASK_ID']}"
            if env.get("SLURM_ARRAY_JOB_ID") and env.get("SLURM_ARRAY_TASK_ID")
            else env.get("SLURM_JOB_ID")
        )
        pid = os.getpid()
        return cls(
            socket.gethostname(),
            pid,
            process_start(pid),
            job,
            int(env.get("SLURM_RESTART_COUNT") or 0),
            label or (f"job {job}" if job else f"pid {pid}"),
        )

    def attr(self) -> dict:
        return dataclasses.asdict(self)


def worker_gone(w: dict | None, here: Identity, job_states: dict[str, str]) -> bool | None:
    """True: the worker recorded in a trial is gone; False: alive; None: cannot tell from here."""
    if not isinstance(w, dict):
        return None
    job = w.get("job_id")
    same_host = w.get("host") == here.host
    if job and job == here.job_id:  # this job: an earlier attempt is gone; in this attempt, ask the process
        if int(w.get("restart") or 0) != here.restart:
            return True
        return _process_gone(w) if same_host else None
    if job:
        state = job_states.get(job)
        if state in (None, "UNKNOWN"):  # neither sacct nor squeue knows it (no accounting, another user)
            return _process_gone(w) if same_host else None
        if state not in SLURM_ALIVE:
            return True  # finished, failed, cancelled, or pending again after a requeue: no process runs it
        if same_host:
            return _process_gone(w)
        restarts = _slurm_restarts(job)
        return None if restarts is None else restarts != int(w.get("restart") or 0)
    if same_host:
        return _process_gone(w)
    return None


def _process_gone(w: dict) -> bool:
    pid = w.get("pid")
    return not pid or process_start(int(pid)) != w.get("start")


def _slurm_restarts(job: str) -> int | None:
    import re
    import subprocess

    try:
        out = subprocess.run(["scontrol", "show", "job", "-o", job], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    m = re.search(r"\bRestarts=(\d+)", out)
    return int(m.group(1)) if m else None


def worker_job_states(jobs: set[str]) -> dict[str, str]:
    if not jobs or not (shutil.which("sacct") or shutil.which("squeue")):
        return {}
    from ..slurm import query_states

    states = query_states(sorted({j.split("_")[0] for j in jobs}))
    return {j: states.get(j, "UNKNOWN") for j in jobs}


# ----------------------------------------------------------------------------- recovery
def recover(study, sweep: Sweep, folder: Path, here: Identity) -> list[dict]:
    """Mark the RUNNING trials whose worker is gone FAIL ("worker died") and enqueue each
    one's params once (retry_of); returns one event per trial handled."""
    TrialState = trial_states()
    running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    if not running:
        return []
    jobs = {
        t.user_attrs.get("worker", {}).get("job_id") for t in running if isinstance(t.user_attrs.get("worker"), dict)
    }
    states = worker_job_states({j for j in jobs if j and j != here.job_id})
    stale = []
    for t in running:
        w = t.user_attrs.get("worker")
        if w is None:
            if t.datetime_start and time.time() - t.datetime_start.timestamp() > UNCLAIMED_S:
                stale.append(t)
        elif worker_gone(w, here, states):
            stale.append(t)
    if not stale:
        return []
    from optuna.exceptions import UpdateFinishedTrialError

    events = []
    with study_lock(folder):
        trials = study.get_trials(deepcopy=False)
        by_number = {t.number: t for t in trials}
        for old in stale:
            t = by_number.get(old.number)
            if t is None or t.state != TrialState.RUNNING or t.user_attrs.get("worker") != old.user_attrs.get("worker"):
                continue  # told, or handled by someone else meanwhile
            after = successors(trials, t.number)
            trial_id = study.trial_id(t.number)
            try:  # a trial asked by another process: through the storage (study.tell would run our sampler on it)
                study.storage.set_trial_user_attr(trial_id, "outcome", "interrupted" if after else "worker died")
                study.storage.set_trial_state_values(trial_id, TrialState.FAIL)
            except UpdateFinishedTrialError:  # its worker was alive after all, and told it meanwhile
                continue
            w = t.user_attrs.get("worker") or {}
            event = {
                "event": "recovered",
                "trial": t.number,
                "worker": w.get("label") or w.get("host") or "?",
                "params": dict(t.params),
            }
            if after:
                event.update(action="continued", by=after[0].number)
            elif t.user_attrs.get("retry_of") is not None:
                event.update(action="not retried", retry_of=t.user_attrs["retry_of"])
                _fail_runs(
                    folder,
                    t,
                    f"the worker of trial {t.number} (a retry of trial "
                    f"{t.user_attrs['retry_of']}) died; not retried again",
                )
            else:
                study.enqueue_trial(dict(t.params), user_attrs={"retry_of": t.number})
                event.update(action="retried", by=successors(study.get_trials(deepcopy=False), t.number)[0].number)
            events.append(event)
            trials = study.get_trials(deepcopy=False)
    return events


def _fail_runs(folder: Path, trial, reason: str) -> None:
    for rid in trial.user_attrs.get("run_ids") or []:
        run_dir = folder / rid
        st = read_status(run_dir)
        if st.get("status") in (None, "running", "interrupted") and run_dir.is_dir():
            schema.write_json(
                run_dir / schema.STATUS,
                {
                    "status": "failed",
                    "reason": reason,
                    "traceback": None,
                    "epoch": st.get("epoch", 0),
                    "score": None,
                    "updated": now(),
                },
            )


# ----------------------------------------------------------------------------- the manifest
def add_runs(sweep: Sweep, folder: Path, runs: list[Run]) -> None:
    """Add a trial's runs to sweep.json's planned runs (under the study lock: workers race)."""
    with study_lock(folder):
        manifest = read_manifest(folder) or {}
        old = [r for r in manifest.get("runs", []) if isinstance(r, dict) and "run_id" in r]
        known = {r["run_id"] for r in old}
        new = [{"run_id": r.run_id, "config": r.config.to_dict()} for r in runs if r.run_id not in known]
        if manifest and not new:
            return
        write_manifest(sweep, folder, runs=old + new)


def planned(sweep: Sweep, folder: Path) -> Sweep:
    """The sweep with the runs its trials planned (sweep.json), then those known before any
    trial (the sweep file's runs) that are not among them, as its runs."""
    manifest = read_manifest(folder) or {}
    runs: dict[str, Run] = {}
    for r in manifest.get("runs", []):
        try:
            runs.setdefault(r["run_id"], Run(r["run_id"], make_config(r["config"])))
        except (ConfigError, KeyError, TypeError):
            continue
    for r in sweep.runs:
        runs.setdefault(r.run_id, r)
    out = list(runs.values())
    return dataclasses.replace(sweep, runs=tuple(out), varying=varying(out))


def read_trials(sweep: Sweep, folder: Path) -> list:
    """The study's trials (Optuna's FrozenTrials), read once, without creating a study:
    none before the first `sweep tune`."""
    study = load_study(sweep, folder, create=False)
    return [] if study is None else study.get_trials(deepcopy=False)


def trial_run_ids(trials) -> set[str]:
    """The run ids that the trials ran (their user attribute run_ids): what `sweep adopt`
    counts as planned besides the sweep file's runs when sweep.json was lost."""
    return {rid for t in trials for rid in t.user_attrs.get("run_ids") or []}


def start(sweep: Sweep, folder: Path):
    """Claim the folder (sweep.json, with the runs known so far), open the study and
    enqueue the sweep file's points that it does not hold yet; returns the study."""
    folder.mkdir(parents=True, exist_ok=True)
    with study_lock(folder):
        old = [r for r in (read_manifest(folder) or {}).get("runs", []) if isinstance(r, dict) and "run_id" in r]
        known = {r["run_id"] for r in old}
        write_manifest(
            sweep,
            folder,
            runs=old
            + [{"run_id": r.run_id, "config": r.config.to_dict()} for r in sweep.runs if r.run_id not in known],
        )
    study = load_study(sweep, folder)
    points = spec_of(sweep).points
    if points:
        with study_lock(folder):
            for point in points:
                study.enqueue_trial(point, skip_if_exists=True)
    return study


def run_jobs(trials) -> dict[str, tuple[str, str | None]]:
    """{run_id: (SLURM job id, state)} for the runs of the trials that SLURM workers ran;
    the state only for RUNNING trials (the job may have moved on to other trials)."""
    owner: dict[str, Any] = {}
    for t in trials:
        w = t.user_attrs.get("worker")
        if isinstance(w, dict) and w.get("job_id"):
            for rid in t.user_attrs.get("run_ids") or []:
                owner[rid] = t
    if not owner:
        return {}
    states = worker_job_states({t.user_attrs["worker"]["job_id"] for t in owner.values() if t.state.name == "RUNNING"})
    out = {}
    for rid, t in owner.items():
        job = t.user_attrs["worker"]["job_id"]
        out[rid] = (job, states.get(job) if t.state.name == "RUNNING" else None)
    return out
