"""The study of a [tune] sweep: its storage, its sampler, its trials, and the worker loop.

The study is an Optuna study named after the sweep, in `results/<name>/study.journal`
(Optuna's JournalFileBackend: an append-only log guarded by a symlink lock, which works on
NFS and the other shared file systems of clusters, where SQLite's locking does not) or in
the RDB that [tune] storage names.

A worker (a local process or a SLURM job) loops: mark the trials of dead workers failed
(`recover`), ask the study for a trial (an enqueued one first), train its runs one seed
after the other (`agents.train.train`, into the sweep folder like a grid's runs, named by
run_id, and added to `sweep.json`), tell the mean score. It stops when the study has its
trials (complete, running or waiting ones, and trials whose run failed), when it is
signalled, or when its parent is gone.

Trial user attributes:
    worker      {host, pid, start, job_id, restart, label}: who runs (ran) it
    run_ids     its runs, one per seed; seeds: the seeds
    scores      the runs' scores (a complete trial; its value is their mean)
    outcome     why it failed: "interrupted", "worker died", "run failed: <reason>"
    continues   the number of the interrupted trial it continues (same params, same runs)
    retry_of    the number of the trial whose worker died, that it retries (once)

Interruption (SIGTERM, SIGUSR2 before a SLURM time limit, Ctrl-C): train saves a checkpoint
at the end of the epoch and returns "interrupted". The trial is not told as a result:
an enqueued continuation (same params: the same run ids, so train continues from the
checkpoints, and the seeds already finished are not trained again) is added, and the
trial is marked FAIL with outcome "interrupted". Interrupted trials do not count toward
[tune] trials; the continuations do. A continuation of a continuation is fine (a long trial
over several SLURM time limits).

A dead worker (killed, out of memory, node lost): its trial stays RUNNING. `recover`
finds it, from the worker recorded in the trial: a process on this host that is gone, a
SLURM job that is no longer running (or runs a later attempt), and marks it FAIL with
outcome "worker died"; it enqueues a retry (user attribute retry_of) once: a trial that
is itself a retry, or continues one, is not retried again (its unfinished runs are marked
failed), and never counts as a result. A worker on another host without a SLURM job
cannot be checked from here, and its trial is left alone.

The sections that change what counts (ask with the check of the budget, the continuation
of an interrupted trial, the recovery) hold a lock, `results/<name>/.tune.lock` (Optuna's
JournalFileSymlinkLock: NFS-safe; one left by a killed process is broken after
LOCK_GRACE_S), so concurrent workers neither overshoot the trials nor retry a trial twice.
Two trials with the same params (the grid sampler under races, a categorical space) share
their runs: a per-run flock (`.tune-runs/<run_id>.lock`) makes the second wait for the
first, and then it finds them finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import os
import shutil
import socket
import statistics
import time
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from agents import schema
from agents.config import ConfigError, make_config
from agents.stops import StopRequests

from ..results import now, process_start, read_manifest, read_status, write_manifest
from ..fields import Run, SweepError, run_label, varying
from ..sweepfile import Sweep
from .spec import JOURNAL, TuneSpec

STUDY_JOURNAL = "study.journal"
LOCK = ".tune"  # the symlink lock is LOCK + ".lock"
RUN_LOCKS = ".tune-runs"
LOCK_GRACE_S = 60
MAX_DEATHS = 3  # a worker stops after this many dead-worker failures (and at least `trials`)
UNCLAIMED_S = 120  # a RUNNING trial without a worker attribute this old: its asker died
SLURM_ALIVE = {"RUNNING", "COMPLETING", "CONFIGURING", "SUSPENDED", "SIGNALING", "STAGE_OUT", "RESIZING"}


def quiet_optuna() -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def spec_of(sweep: Sweep) -> TuneSpec:
    if sweep.tune is None:
        raise SweepError(f"{sweep.file}: no [tune] section: a grid sweep runs with `sweep run {sweep.file}`")
    return sweep.tune


# ----------------------------------------------------------------------------- storage, sampler
def storage_label(sweep: Sweep, folder: Path) -> str:
    spec = spec_of(sweep)
    return str(folder / STUDY_JOURNAL) if spec.storage == JOURNAL else _hide_password(spec.storage)


def _hide_password(url: str) -> str:
    head, sep, tail = url.partition("://")
    if "@" in tail and ":" in tail.split("@", 1)[0]:
        user = tail.split("@", 1)[0].split(":", 1)[0]
        return f"{head}{sep}{user}:***@{tail.split('@', 1)[1]}"
    return url


def open_storage(sweep: Sweep, folder: Path, create: bool = True):
    """The study's storage; None where create is False and there is no study yet."""
    spec = spec_of(sweep)
    if spec.storage == JOURNAL:
        path = folder / STUDY_JOURNAL
        if not create and not path.exists():
            return None
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        folder.mkdir(parents=True, exist_ok=True)
        try:
            return JournalStorage(JournalFileBackend(str(path)))
        except (ValueError, OSError) as e:
            raise SweepError(f"{path}: cannot read the study journal ({e})") from None
    try:
        from optuna.storages import RDBStorage

        return RDBStorage(spec.storage, skip_compatibility_check=False)
    except ImportError as e:
        raise SweepError(
            f"{sweep.file}: tune.storage = {_hide_password(spec.storage)!r}: an RDB storage needs "
            f"{e.name or 'sqlalchemy'} and the database's driver (not installed)"
        ) from None
    except Exception as e:  # sqlalchemy's errors: a bad URL, no server
        raise SweepError(
            f"{sweep.file}: tune.storage = {_hide_password(spec.storage)!r}: cannot open it "
            f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
        ) from None


def make_sampler(spec: TuneSpec, seed: int | None = None):
    import optuna

    seed = spec.sampler_seed if seed is None else seed
    if spec.sampler == "grid":
        return _GridSampler({p.name: list(p.choices) for p in spec.params}, seed=spec.sampler_seed)
    if spec.sampler == "cmaes":
        check_sampler(spec)
        kw = {} if spec.startup_trials is None else {"n_startup_trials": spec.startup_trials}
        return optuna.samplers.CmaEsSampler(seed=seed, **kw)
    kw = {} if spec.startup_trials is None else {"n_startup_trials": spec.startup_trials}
    return optuna.samplers.TPESampler(seed=seed, constant_liar=True, **kw)


def check_sampler(spec: TuneSpec) -> None:
    """What the sampler needs beyond optuna: CMA-ES needs the package cmaes."""
    if spec.sampler == "cmaes":
        import importlib.util

        if importlib.util.find_spec("cmaes") is None:
            raise SweepError(
                f"{spec.file}: tune.sampler = 'cmaes' needs the Python package cmaes, which is not "
                'installed here (pip install cmaes); or use sampler = "tpe"'
            )


def _grid_sampler_class():
    import optuna

    class GridSampler(optuna.samplers.GridSampler):
        """Optuna's grid sampler, but that does not call study.stop() when the grid is done
        (which raises outside study.optimize): the workers stop at [tune] trials."""

        def after_trial(self, study, trial, state, values) -> None:
            pass

    return GridSampler


def _GridSampler(space, seed):
    return _grid_sampler_class()(space, seed=seed)


@functools.cache
def _study_class():
    import optuna

    class TuneStudy(optuna.Study):
        """Optuna's Study that keeps the storage our code opened (open_storage): marking the
        trial of a dead worker, which this process did not ask, takes the storage's public
        methods, and a Study keeps its storage private."""

        def __init__(self, name: str, storage, sampler):
            super().__init__(study_name=name, storage=storage, sampler=sampler)
            self.storage = storage
            self.study_id = storage.get_study_id_from_name(name)

        def trial_id(self, number: int) -> int:
            """The storage's id of the trial `number` (what its methods take)."""
            return self.storage.get_trial_id_from_study_id_trial_number(self.study_id, number)

        def read_trial(self, number: int):
            """The trial `number` as the storage has it now (a FrozenTrial)."""
            return self.storage.get_trial(self.trial_id(number))

    return TuneStudy


def load_study(sweep: Sweep, folder: Path, create: bool = True):
    """The sweep's study (created on first use), a TuneStudy; None where create is False
    and there is none."""
    import optuna

    quiet_optuna()
    spec = spec_of(sweep)
    storage = open_storage(sweep, folder, create)
    if storage is None:
        return None
    if create:  # made once with its direction; then opened as every worker opens it
        optuna.create_study(study_name=sweep.name, storage=storage, direction=spec.direction, load_if_exists=True)
    try:
        study = _study_class()(sweep.name, storage, make_sampler(spec))
    except KeyError:  # no study of this name in the storage (create is False)
        return None
    if study.direction.name.lower() != spec.direction:
        raise SweepError(
            f"{sweep.file}: tune.direction = {spec.direction!r}, but the study in "
            f"{storage_label(sweep, folder)} was made to {study.direction.name.lower()}; "
            "a study keeps its direction (give the sweep another name for a new study)"
        )
    return study


def worker_seed(spec: TuneSpec, n_trials: int, index: int, restart: int = 0) -> int:
    """The sampler's seed in one worker: [tune] sampler_seed for the first worker of a new
    study (a study run by one worker is reproducible), else derived from it, the trials
    so far and the worker, so that workers and continued studies do not repeat samples."""
    if n_trials == 0 and index == 0 and restart == 0:
        return spec.sampler_seed
    return zlib.crc32(f"{spec.sampler_seed}/{n_trials}/{index}/{restart}".encode()) & 0x7FFFFFFF


# ----------------------------------------------------------------------------- locks
@contextlib.contextmanager
def study_lock(folder: Path) -> Iterator[None]:
    from optuna.storages.journal import JournalFileSymlinkLock

    folder.mkdir(parents=True, exist_ok=True)
    lock = JournalFileSymlinkLock(str(folder / LOCK), grace_period=LOCK_GRACE_S)
    lock.acquire()
    try:
        yield
    finally:
        try:
            lock.release()
        except RuntimeError:  # broken by another process after the grace period
            pass


@contextlib.contextmanager
def run_lock(folder: Path, run_id: str, stop: StopRequests) -> Iterator[bool]:
    """Hold the run's flock while training it; True once held, False if stopped while
    another trial (same params) trains the run. Without flock support: no lock."""
    path = folder / RUN_LOCKS / f"{run_id}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    got = False
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                got = True
                break
            except BlockingIOError:
                if stop.requested:
                    break
                time.sleep(0.5)
            except OSError:  # no locks on this file system
                got = True
                break
        yield got
    finally:
        os.close(fd)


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


# ----------------------------------------------------------------------------- counting
def _states():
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


# ----------------------------------------------------------------------------- recovery
def recover(study, sweep: Sweep, folder: Path, here: Identity) -> list[dict]:
    """Mark the RUNNING trials whose worker is gone FAIL ("worker died") and enqueue each
    one's params once (retry_of); returns one event per trial handled."""
    TrialState = _states()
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


# ----------------------------------------------------------------------------- the worker loop
@contextlib.contextmanager
def _training(stop: StopRequests):
    """While a run trains, a second Ctrl-C stops at once; the worker's requests are handed
    to agents.train (train(..., stop=)), so a signal between two epochs, runs or trials is
    never lost."""
    stop.interrupt = True
    try:
        yield stop
    finally:
        stop.interrupt = False


@dataclass
class WorkerReport:
    complete: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    interrupted: list[int] = field(default_factory=list)
    lost: list[int] = field(default_factory=list)  # told after another process had marked it failed
    stopped: bool = False  # by a signal or its parent's death
    done: bool = False  # the study has its trials
    note: str = ""


def work(
    sweep: Sweep,
    folder: Path,
    here: Identity,
    stop: StopRequests,
    emit: Callable[[dict], None],
    index: int = 0,
    should_stop: Callable[[], bool] = lambda: False,
) -> WorkerReport:
    """The worker loop (module docstring). Trains in this process; returns when the study
    has its trials or the worker is stopped."""
    from agents.train import train

    spec = spec_of(sweep)
    study = load_study(sweep, folder)
    # the sampler's seed depends on the trials so far: the study is read once, then given its seeded sampler
    study.sampler = make_sampler(spec, worker_seed(spec, len(study.get_trials(deepcopy=False)), index, here.restart))
    dists = spec.distributions()
    rep = WorkerReport()
    while True:
        if stop.requested or should_stop():
            rep.stopped = True
            break
        for e in recover(study, sweep, folder, here):
            emit(e)
        got = _ask(study, sweep, folder, here, dists)
        if got == "again":
            continue
        if isinstance(got, str):
            rep.done, rep.note = got == "done", got
            break
        trial, runs = got
        emit(
            {
                "event": "started",
                "trial": trial.number,
                "params": dict(trial.params),
                "run_ids": [r.run_id for r in runs],
                "worker": here.label,
                "continues": trial.user_attrs.get("continues"),
                "retry_of": trial.user_attrs.get("retry_of"),
            }
        )
        outcome, value, detail = _train_trial(train, sweep, folder, runs, stop)
        _finish(study, sweep, folder, trial, outcome, value, detail, rep, emit)
        if outcome == "interrupted":
            rep.stopped = True
            break
    return rep


def _ask(study, sweep: Sweep, folder: Path, here: Identity, dists: dict):
    """Under the study lock: a waiting (enqueued) trial, else a new one if the study has
    fewer than [tune] trials; "done" when it has them; "again" after a sampled config that
    is no valid run (recorded as a failed trial)."""
    spec = spec_of(sweep)
    with study_lock(folder):
        trials = study.get_trials(deepcopy=False)
        waiting = any(t.state.name == "WAITING" for t in trials)
        deaths = sum(1 for t in trials if t.state.name == "FAIL" and t.user_attrs.get("outcome") == "worker died")
        if not waiting:
            if counted(trials) >= spec.trials:
                return "done"
            if deaths >= max(MAX_DEATHS, spec.trials):
                return (
                    f"stopped: the workers of {deaths} trials died (killed, out of memory?); no more trials are started"
                )
        trial = study.ask(dists)
        trial.set_user_attr("worker", here.attr())
        try:
            runs = spec.runs(dict(trial.params))
        except SweepError as e:
            trial.set_user_attr("outcome", f"run failed: {e}")
            study.tell(trial, state=_states().FAIL)
            return "again"
        trial.set_user_attr("run_ids", [r.run_id for r in runs])
        trial.set_user_attr("seeds", list(spec.seeds))
    add_runs(sweep, folder, runs)
    return trial, runs


def _train_trial(train, sweep: Sweep, folder: Path, runs: list[Run], stop: StopRequests):
    """Train the trial's runs, one seed after the other: ("complete", mean, scores),
    ("interrupted", None, run_id) or ("failed", None, reason)."""
    scores = []
    for run in runs:
        if stop.requested:
            return "interrupted", None, run.run_id
        run_dir = folder / run.run_id
        try:
            with run_lock(folder, run.run_id, stop) as held:
                if not held:
                    return "interrupted", None, run.run_id
                with _training(stop):
                    label = run_label(run.config, (*sweep.tune.names, "seed"))
                    status = train(run.config, run_dir, progress=False, stop=stop, label=label)
        except KeyboardInterrupt:
            return "interrupted", None, run.run_id
        except Exception as e:  # recorded by train in the run directory (but for errors before it starts)
            st = read_status(run_dir)
            reason = st.get("reason") if st.get("status") == "failed" else f"{type(e).__name__}: {e}".splitlines()[0]
            return "failed", None, f"{run.run_id}: {reason}"
        if status["status"] == "interrupted":
            return "interrupted", None, run.run_id
        if status["status"] != "finished" or status.get("score") is None:
            return "failed", None, f"{run.run_id}: {status['status']} without a score"
        scores.append(float(status["score"]))
    return "complete", statistics.fmean(scores), scores


def _finish(study, sweep: Sweep, folder: Path, trial, outcome: str, value, detail, rep: WorkerReport, emit) -> None:
    TrialState = _states()
    base = {"trial": trial.number, "params": dict(trial.params)}
    if outcome == "complete":
        trial.set_user_attr("scores", detail)
        state, _ = _tell(study, trial, value=value)
        if state == TrialState.COMPLETE:
            rep.complete.append(trial.number)
            emit({"event": "complete", "value": value, "scores": detail, **base})
        else:
            rep.lost.append(trial.number)
            emit({"event": "lost", "value": value, **base})
        return
    if outcome == "failed":
        trial.set_user_attr("outcome", f"run failed: {detail}")
        _tell(study, trial, state=TrialState.FAIL)
        rep.failed.append(trial.number)
        emit({"event": "failed", "reason": detail, **base})
        return
    # interrupted: a continuation with the same params (and runs) replaces it
    with study_lock(folder):
        t = study.read_trial(trial.number)
        if t.state != TrialState.RUNNING:
            rep.lost.append(trial.number)
            emit({"event": "lost", "value": None, **base})
            return
        after = successors(study.get_trials(deepcopy=False), trial.number)
        if not after:
            attrs = {"continues": trial.number}
            if t.user_attrs.get("retry_of") is not None:
                attrs["retry_of"] = t.user_attrs["retry_of"]
            study.enqueue_trial(dict(trial.params), user_attrs=attrs)
            after = successors(study.get_trials(deepcopy=False), trial.number)
        trial.set_user_attr("outcome", "interrupted")
        _tell(study, trial, state=TrialState.FAIL)
    rep.interrupted.append(trial.number)
    emit({"event": "interrupted", "run_id": detail, "by": after[0].number if after else None, **base})


def _tell(study, trial, value=None, state=None):
    """Tell; a trial that another process already marked failed (recover judged its worker
    dead) stays failed. Returns its state and values as stored."""
    from optuna.exceptions import UpdateFinishedTrialError

    try:
        if state is None:
            study.tell(trial, value, skip_if_finished=True)  # finished before: skipped
        else:
            study.tell(trial, state=state, skip_if_finished=True)
    except UpdateFinishedTrialError:  # marked failed between tell's check and its write: it stays so
        pass
    t = study.read_trial(trial.number)
    return t.state, t.values
