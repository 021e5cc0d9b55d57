"""A sweep's results folder, `results/<sweep name>/`, and the state of its runs.

    sweep.json        the plan (agents.schema.SWEEP_MANIFEST): name, file (and its absolute
                      path), sha256 of its content (and of every earlier version used), the
                      runs with their resolved configs; rewritten by every `sweep run`
    <run_id>/         one run directory per run (agents.schema), written by agents.train
    local.json        the local sweep's processes (parent and workers), for status and cancel
    .local.lock       held (flock) by every process of a running local sweep
    slurm_jobs.json,  the SLURM backend's (launcher.slurm): its submissions and submitit's
    .submitit/        files; this module knows a run's job only as a Job the backend reports
    _damaged/         what `sweep run --retry-failed` and `sweep adopt` moved out of the way
                      (set_aside): <run_id>-<UTC time>/ (a damaged run's folder, or the
                      unreadable files of one) and sweep.json-<UTC time> (an unreadable
                      plan); nothing is deleted, and analysis.load and the ownership check
                      skip it (a leading underscore)

A folder belongs to one sweep file: a different file with the same name is refused; the
same file edited (an axis value added), or a copy of a version already used (the folder
copied to another machine), is not. A sweep.json that was lost or became unreadable is
restored by `sweep adopt FILE` (launcher.api.adopt), which checks that every run folder is
one of FILE's planned runs. Nothing here imports torch.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import os
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, NamedTuple

from agents import schema

from .sweepfile import Sweep, SweepError

DEFAULT_RESULTS = Path("results")
LOCAL = "local.json"
LOCK = ".local.lock"
DAMAGED = "_damaged"

# What `sweep status` calls a run: status.json's status, or pending (nothing written yet,
# or a stale "running" without a checkpoint); a stale "running" with a checkpoint is
# interrupted (it continues from the checkpoint). Damaged: status.json says finished or
# interrupted, but a run file is unreadable (schema.check_run_files), so the run can be
# neither used nor continued; `sweep run --retry-failed` sets its folder aside (_damaged/)
# and trains it again from the start. A status.json that cannot be read makes a run failed,
# with the reason. Pruned: stopped early for good by its search's pruner (final, like
# finished, but without a score).
STATES = ("finished", "pruned", "running", "interrupted", "pending", "failed", "damaged")


def sweep_dir(sweep: Sweep, results: str | Path = DEFAULT_RESULTS) -> Path:
    results = Path(results)
    if results.exists() and not results.is_dir():
        raise SweepError(f"--results {results}: not a folder (the results root holds one folder per sweep)")
    return results / sweep.name


def now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def command(sweep: Sweep, folder: Path, verb: str, *flags: str) -> str:
    """The command line `sweep VERB FILE [--results DIR] [FLAGS]` for this sweep's folder,
    for the messages that say what to do."""
    where = "" if folder.parent == DEFAULT_RESULTS else f" --results {folder.parent}"
    return " ".join([f"sweep {verb} {sweep.file}{where}", *flags])


# ----------------------------------------------------------------------------- ownership
def _file_key(path: Path) -> str:
    """The sweep file as recorded: relative to the working directory if below it (so a
    results folder copied between machines still matches), else absolute."""
    path = path.resolve()
    try:
        return str(path.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def read_manifest(folder: Path) -> dict | None:
    """sweep.json, or None where there is none; SweepError naming the file where it cannot
    be read or is not a plan (an object with a name)."""
    path = folder / schema.SWEEP_MANIFEST
    if not path.exists():
        return None
    try:
        manifest = schema.read_json(path)
    except schema.RunFileError as e:
        raise SweepError(str(e)) from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("name"), str):
        raise SweepError(f"{path}: not a sweep manifest (needs an object with name, file and runs)")
    return manifest


def check_owner(sweep: Sweep, folder: Path) -> None:
    """Refuse a results folder that belongs to another sweep file (the same name in two
    files), one whose sweep.json is unreadable or lost (`sweep adopt` restores it), and one
    whose runs other --set overrides made, unless this sweep holds all of them (it grows)."""
    if folder.exists() and not folder.is_dir():
        raise SweepError(f"{sweep.file}: the results folder {folder} is not a directory")
    adopt = (
        f"`{command(sweep, folder, 'adopt')}` checks that its runs are this sweep's and rewrites it, "
        "keeping the finished runs"
    )
    # The files first, then sweep.json: a starting `sweep run` writes sweep.json before any
    # other file, so files seen here without a sweep.json seen after them are foreign.
    files = folder.is_dir() and any(not p.name.startswith(".") for p in folder.iterdir())
    try:
        manifest = read_manifest(folder)
    except SweepError as e:
        raise SweepError(f"{e}; if {folder} holds this sweep's runs, {adopt}") from None
    if manifest is None:
        if files:
            raise SweepError(
                f"{sweep.file}: {folder} already holds files but no {schema.SWEEP_MANIFEST}: "
                "it is not this sweep's results folder (use another --results or another name), "
                f"or its {schema.SWEEP_MANIFEST} was lost: then {adopt}"
            )
        return
    known = {manifest.get("sha256")} | {h.get("sha256") for h in manifest.get("history", []) if isinstance(h, dict)}
    same_file = _file_key(sweep.file) == manifest.get("file") or str(sweep.file.resolve()) == manifest.get("path")
    if manifest.get("name") != sweep.name or not (same_file or sweep.sha256 in known):
        raise SweepError(
            f"{sweep.file}: the results folder {folder} belongs to another sweep file "
            f"({manifest.get('file')!r}, name {manifest.get('name')!r}); a sweep's results are never mixed "
            "with another's: give this sweep another name, or use --results DIR"
        )
    recorded, asked = _run_overrides(manifest.get("overrides", [])), _run_overrides(sweep.overrides)
    if manifest.get("runs") and recorded != asked and not _grows(manifest, sweep):
        raise SweepError(
            f"{sweep.file}: the results folder {folder} holds the runs of this file with "
            f"{_listed(recorded)}, and this command has {_listed(asked)}: their runs differ, and a "
            "folder holds one sweep's; repeat the folder's --set, or use another --results DIR"
        )


def _grows(manifest: dict, sweep: Sweep) -> bool:
    """Whether every run the folder's plan holds is a run of `sweep` (seeds 0-1 first with
    --set grid.seeds=2, then the file's 5): the sweep grows the folder's, as when a value is
    added to an axis of the file, and the folder's finished runs stay its own."""
    planned = {r.get("run_id") for r in manifest.get("runs", []) if isinstance(r, dict)}
    return planned <= {r.run_id for r in sweep.runs}


def _run_overrides(overrides) -> list[str]:
    """The --set overrides that may change runs ([slurm]'s never do), as a sorted list."""
    return sorted(o for o in overrides if not o.startswith("slurm."))


def _listed(overrides: list[str]) -> str:
    return " ".join(f"--set {o}" for o in overrides) if overrides else "no --set"


def write_manifest(sweep: Sweep, folder: Path, runs: list[dict] | None = None) -> None:
    """The plan, as the analysis reads it: the runs of the sweep file as it is now, or
    `runs` ({run_id, config} dicts: a [tune] sweep's runs, planned by its trials)."""
    old = read_manifest(folder) or {}
    if runs is None:
        runs = [{"run_id": r.run_id, "config": r.config.to_dict()} for r in sweep.runs]
    history = [h for h in old.get("history", []) if isinstance(h, dict)]
    if not any(h.get("sha256") == sweep.sha256 for h in history):
        history.append({"sha256": sweep.sha256, "runs": len(runs), "first_used": now()})
    schema.write_json(
        folder / schema.SWEEP_MANIFEST,
        {
            "name": sweep.name,
            "file": _file_key(sweep.file),
            "path": str(sweep.file.resolve()),
            "description": sweep.description,
            "sha256": sweep.sha256,
            "overrides": list(sweep.overrides),  # the effective sweep: the file with these --set
            "history": history,
            "updated": now(),
            "runs": runs,
        },
    )


# ----------------------------------------------------------------------------- the local sweep's lock
class LocalLock:
    """flock on results/<name>/.local.lock. Every process of a running local sweep holds it
    shared; whoever gets it exclusively knows that no local sweep of this folder runs."""

    def __init__(self, folder: Path):
        self.path = folder / LOCK
        self.fd: int | None = None

    def acquire_exclusive(self) -> bool:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            self.release()
            return False

    def share(self) -> None:
        """Turn the exclusive lock into a shared one (the workers then take theirs)."""
        assert self.fd is not None
        fcntl.flock(self.fd, fcntl.LOCK_SH)

    def hold_shared(self) -> None:
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self.fd, fcntl.LOCK_SH)

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def already_running(sweep: Sweep, folder: Path) -> SweepError:
    """The error for a second local sweep (or search) on a folder whose lock is held."""
    return SweepError(
        f"{folder}: a local sweep of {sweep.name!r} is already running "
        f"(`sweep status {sweep.file}` shows it, `sweep cancel {sweep.file}` stops it)"
    )


def local_sweep_running(folder: Path) -> bool:
    """Whether a process of a local sweep holds the folder's lock (LocalLock)."""
    if not (folder / LOCK).exists():
        return False
    probe = LocalLock(folder)
    if probe.acquire_exclusive():
        probe.release()
        return False
    return True


def read_local(folder: Path) -> dict:
    path = folder / LOCAL
    try:
        return schema.read_json(path) if path.exists() else {}
    except schema.RunFileError:
        return {}


def write_local(folder: Path, info: dict[str, Any]) -> None:
    schema.write_json(folder / LOCAL, {"host": socket.gethostname(), **info, "updated": now()})


def local_sweep(folder: Path) -> tuple[str | None, dict]:
    """The local sweep that local.json records, and what became of it:

    running    a process holds the lock and the recorded parent is alive
    orphaned   workers still hold the lock (finishing their runs), but the parent is gone
    dead       no process holds the lock, yet local.json records no end: the sweep was
               killed (SIGKILL, out of memory) or its machine went down; its pid is gone,
               or belongs to another process now (the start time differs)
    ended      the last local sweep ended (local.json records when)
    None       no local sweep was recorded here

    and local.json's content. A parent on another host cannot be checked from here: the
    lock alone tells (running or dead)."""
    info = read_local(folder)
    if local_sweep_running(folder):
        pid, here = info.get("pid"), info.get("host") == socket.gethostname()
        if here and isinstance(pid, int) and process_start(pid) != info.get("pid_start"):
            return "orphaned", info
        return "running", info
    if not info:
        return None, info
    return ("ended" if info.get("ended") else "dead"), info


def process_start(pid: int) -> str | None:
    """A process's start time (Linux /proc), to tell a recorded pid from a reused one."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        try:
            os.kill(pid, 0)
            return "alive"
        except OSError:
            return None


# ----------------------------------------------------------------------------- run states
def read_status(run_dir: Path) -> dict:
    """status.json ({} where there is none). One that cannot be read, or is no object, reads
    as {"status": "failed", "reason": what is wrong (naming the file), "unreadable": True}."""
    path = run_dir / schema.STATUS
    if not path.exists():
        return {}
    try:
        status = schema.read_json(path)
        if isinstance(status, dict):
            return status
        reason = f"{path}: not an object"
    except schema.RunFileError as e:
        reason = str(e)
    return {"status": "failed", "reason": reason, "unreadable": True}


def damaged_path(folder: Path, name: str) -> Path:
    """Where `name` of `folder` goes when it is set aside: folder/_damaged/<name>-<UTC time>
    (with -2, -3, ... where that exists already)."""
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    dest = folder / DAMAGED / f"{name}-{stamp}"
    n = 1
    while dest.exists():
        n += 1
        dest = folder / DAMAGED / f"{name}-{stamp}-{n}"
    return dest


def set_aside(folder: Path, name: str, files: Iterable[str] | None = None) -> Path:
    """Move damaged files out of the way, never deleting them: the run directory
    folder/<name> whole (files None), or only `files` of it, into
    folder/_damaged/<name>-<UTC time>/; a file of the sweep folder itself (sweep.json) to
    folder/_damaged/<name>-<UTC time>. Returns where they went."""
    dest = damaged_path(folder, name)
    if files is None:
        schema.move(folder / name, dest)
    else:
        for f in files:
            if (folder / name / f).exists():
                schema.move(folder / name / f, dest / f)
    return dest


def damage_of(run_dir: Path, state: str, epochs: int, status: dict) -> list[str]:
    """The unreadable files of a run (schema.check_run_files) in a state whose files count:
    a finished run must hold config.json and all its epochs' metrics (a pruned one those of
    the epochs it trained, as its `status` (status.json, as read) says); a failed or interrupted one, what it holds,
    must be readable (a continuation reads it)."""
    if state == "pruned":  # (pruned before it started, at epoch 0: no metrics)
        return schema.check_run_files(run_dir, int(status.get("epoch") or 0) or None)
    if state == "finished":
        return schema.check_run_files(run_dir, epochs)
    if state in ("failed", "interrupted") and run_dir.is_dir():
        return schema.check_run_files(run_dir)
    return []


def retry_plan(run_dir: Path, status_unreadable: bool, broken: list[str]) -> str | None:
    """What `sweep run --retry-failed` does with a run's unreadable files: "restart" (the
    folder goes aside whole and the run starts over), "restore" (only status.json goes
    aside; the run holds policy.pt, so it had finished, and train rebuilds its status from
    its files), "continue" (only status.json goes aside; the run continues from its
    checkpoint), None (nothing is unreadable)."""
    if not broken and not status_unreadable:
        return None
    if broken:
        return "restart"
    if (run_dir / schema.POLICY).exists():
        return "restore"
    return "continue" if (run_dir / schema.CHECKPOINT).exists() else "restart"


def make_trainable(folder: Path, run_id: str, epochs: int) -> str | None:
    """Before `sweep run --retry-failed` trains a run again: move what is unreadable aside
    (set_aside), so that training can start. A run with an unreadable data file (config.json,
    metrics.parquet, histograms.parquet; also a finished one: a finished run is never
    overwritten, but a damaged one is trained again from the start) goes aside whole. A run
    whose only damage is an unreadable status.json keeps the rest: it continues from its
    checkpoint, or, finished (policy.pt), gets its status rebuilt (without either it would
    start over: it goes aside whole). Returns one
    line saying what went where, or None where nothing is unreadable."""
    run_dir = folder / run_id
    st = read_status(run_dir)
    unreadable = bool(st.get("unreadable"))
    state = "failed" if unreadable else st.get("status")
    broken = damage_of(run_dir, state, epochs, st)
    plan = retry_plan(run_dir, unreadable, broken)
    if plan is None:
        return None
    if plan == "restart":
        dest = set_aside(folder, run_id)
        if state == "finished":
            return (
                f"{run_id}: damaged, moved to {dest}: a finished run is never overwritten, but "
                "--retry-failed trains a damaged one again from the start"
            )
        return f"{run_id}: unreadable files, moved to {dest}; it starts over"
    dest = set_aside(folder, run_id, [schema.STATUS])
    if plan == "restore":
        return f"{run_id}: unreadable {schema.STATUS} moved to {dest}; it had finished: its status is rebuilt"
    return f"{run_id}: unreadable {schema.STATUS} moved to {dest}; it continues from its checkpoint"


class Job(NamedTuple):
    """A run's latest job, as the backend that queued it reports it (launcher.slurm): its
    id, its state in the scheduler's words (shown as is), whether it may still train the
    run (queued, running, requeued) and whether it runs now."""

    id: str
    state: str | None
    active: bool
    running: bool


def run_states(sweep: Sweep, folder: Path, jobs: dict[str, Job] | None = None):
    """One row per planned run: run_id, the varying fields, state (STATES), epoch, epochs,
    score, disk_mb (the size of its files), reason, traceback, note, job_id, job_state,
    run_dir, repair (retry_plan). `jobs` maps run ids to their latest Job; a run marked running whose process is gone (no local sweep holds the lock, its job is
    not active) is stale: interrupted or pending. A finished or interrupted run with an
    unreadable file is damaged, its reason the files (damage_of); a failed one's reason is
    its own, then the unreadable files."""
    import pandas as pd

    jobs = jobs or {}
    local_alive = local_sweep_running(folder)
    rows = []
    for run in sweep.runs:
        run_dir = folder / run.run_id
        st = read_status(run_dir)
        state, note = st.get("status") or "pending", ""
        job = jobs.get(run.run_id, Job(None, None, False, False))
        job_id, job_state, job_active = job.id, job.state, job.active
        if state == "running" and not local_alive and not job.running:
            state = "interrupted" if (run_dir / schema.CHECKPOINT).exists() else "pending"
            note = "" if job_active else "stale: its process is gone"
        elif state not in (*schema.STATUSES, "pending"):
            st = {**st, "reason": f"{run_dir / schema.STATUS}: status {state!r} is not one of {schema.STATUSES}"}
            state, note = "failed", f"unknown status {state!r}"
        broken = damage_of(run_dir, state, run.config.epochs, st) if not job_active else []
        reason = st.get("reason") if state in ("failed", "pruned") else None
        repair = retry_plan(run_dir, bool(st.get("unreadable")), broken)
        if broken and state in ("finished", "pruned", "interrupted"):
            state, reason, note = "damaged", "; ".join(broken), "files unreadable: --retry-failed trains it again"
        elif broken:
            reason = "; ".join([reason or "failed", *broken])
        if state in ("pending", "interrupted") and job_active:
            note = f"{'requeued' if state == 'interrupted' else 'queued'} ({job_state})"
        elif state == "interrupted":
            note = note or "continues from its checkpoint"
        elif state == "pruned":
            note = "its trial was pruned before it started" if not st.get("epoch") else "stopped by its search's pruner"
        epoch = st.get("epoch") or 0
        if state == "running":  # status.json is written at checkpoints; the metrics at every evaluation
            epoch = max(epoch, _metrics_rows(run_dir))
        row = {"run_id": run.run_id}
        row.update(
            {k: _show(getattr(run.config, k, None)) for k in sweep.varying}
        )  # None: a plug-in's field, not this run's
        row.update(
            state=state,
            epoch=epoch,
            epochs=run.config.epochs,
            score=st.get("score"),
            disk_mb=disk_mb(run_dir),
            reason=reason,
            traceback=st.get("traceback") if state == "failed" else None,
            note=note,
            job_id=job_id,
            job_state=job_state,
            run_dir=str(run_dir),
            repair=repair,
        )
        rows.append(row)
    columns = [
        "run_id",
        *sweep.varying,
        "state",
        "epoch",
        "epochs",
        "score",
        "disk_mb",
        "reason",
        "traceback",
        "note",
        "job_id",
        "job_state",
        "run_dir",
        "repair",
    ]
    return pd.DataFrame(rows, columns=columns)


@dataclass(frozen=True)
class Snapshot:
    """A results folder's state, read once, for what `sweep status` and `sweep plan` print
    and what `sweep run` decides: the sweep as planned (a search: with the runs its trials
    planned so far), the runs' table (run_states), the local sweep (local_sweep: its state
    and local.json) and, for a search, the table of its trials (None for a grid)."""

    sweep: Sweep
    folder: Path
    table: Any  # a DataFrame (pandas loads lazily)
    local: tuple[str | None, dict]
    trials: Any = None

    @property
    def local_running(self) -> bool:
        """A process of a local sweep holds the folder's lock (its parent alive or not)."""
        return self.local[0] in ("running", "orphaned")


def read_snapshot(sweep: Sweep, folder: Path, jobs: dict[str, Job], trials: Any = None) -> Snapshot:
    """The Snapshot of `sweep`'s planned runs in `folder`, their latest `jobs` as the backend
    reports them; the plan (launcher.plans) knows which runs and jobs."""
    return Snapshot(sweep, folder, run_states(sweep, folder, jobs), local_sweep(folder), trials)


def disk_mb(run_dir: Path) -> float:
    """The size of a run directory's files in MB (10^6 bytes; 0 where it has none yet). A run
    directory has no folders, so one scandir sees all, a checkpoint being written included."""
    size = 0
    try:
        with os.scandir(run_dir) as entries:
            for e in entries:
                try:
                    if e.is_file(follow_symlinks=False):
                        size += e.stat(follow_symlinks=False).st_size
                except FileNotFoundError:  # a temporary file renamed meanwhile
                    pass
    except (FileNotFoundError, NotADirectoryError):
        pass
    return size / 1e6


def _metrics_rows(run_dir: Path) -> int:
    """The epochs in a run's metrics file (one row each, 1..n)."""
    try:
        import pyarrow.parquet as pq

        return int(pq.read_metadata(run_dir / schema.METRICS).num_rows)
    except Exception:  # absent, or being replaced
        return 0


def _show(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
