"""A sweep's results folder, `results/<sweep name>/`, and the state of its runs.

    sweep.json        the plan (agents.schema.SWEEP_MANIFEST): name, file (and its absolute
                      path), sha256 of its content (and of every earlier version used), the
                      runs with their resolved configs; rewritten by every `sweep run`
    <run_id>/         one run directory per run (agents.schema), written by agents.train
    local.json        the local sweep's processes (parent and workers), for status and cancel
    .local.lock       held (flock) by every process of a running local sweep
    slurm_jobs.json   every SLURM submission: array job id, each run's job id, cancelled
    .submitit/        submitit's job pickles and logs

A folder belongs to one sweep file: a different file with the same name is refused; the
same file edited (an axis value added), or a copy of a version already used (the folder
copied to another machine), is not. Nothing here imports torch.
"""
from __future__ import annotations

import datetime as dt
import fcntl
import os
import socket
from pathlib import Path
from typing import Any

from agents import schema

from .sweepfile import Sweep, SweepError

DEFAULT_RESULTS = Path("results")
LOCAL = "local.json"
LOCK = ".local.lock"
SLURM_JOBS = "slurm_jobs.json"
SUBMITIT = ".submitit"

# What `sweep status` calls a run: status.json's status, or pending (nothing written yet,
# or a stale "running" without a checkpoint); a stale "running" with a checkpoint is
# interrupted (it continues from the checkpoint).
STATES = ("finished", "running", "interrupted", "pending", "failed")


def sweep_dir(sweep: Sweep, results: str | Path = DEFAULT_RESULTS) -> Path:
    results = Path(results)
    if results.exists() and not results.is_dir():
        raise SweepError(f"--results {results}: not a folder (the results root holds one folder per sweep)")
    return results / sweep.name


def now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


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
    path = folder / schema.SWEEP_MANIFEST
    if not path.exists():
        return None
    try:
        return schema.read_json(path)
    except schema.RunFileError as e:
        raise SweepError(str(e)) from None


def check_owner(sweep: Sweep, folder: Path) -> None:
    """Refuse a results folder that belongs to another sweep file (the same name in two files)."""
    if folder.exists() and not folder.is_dir():
        raise SweepError(f"{sweep.file}: the results folder {folder} is not a directory")
    manifest = read_manifest(folder)
    if manifest is None:
        if folder.is_dir() and any(not p.name.startswith(".") for p in folder.iterdir()):
            raise SweepError(f"{sweep.file}: {folder} already holds files but no {schema.SWEEP_MANIFEST}: "
                             "it is not this sweep's results folder; use another --results or another name")
        return
    known = {manifest.get("sha256")} | {h.get("sha256") for h in manifest.get("history", []) if isinstance(h, dict)}
    same_file = _file_key(sweep.file) == manifest.get("file") or str(sweep.file.resolve()) == manifest.get("path")
    if manifest.get("name") != sweep.name or not (same_file or sweep.sha256 in known):
        raise SweepError(
            f"{sweep.file}: the results folder {folder} belongs to another sweep file "
            f"({manifest.get('file')!r}, name {manifest.get('name')!r}); a sweep's results are never mixed "
            "with another's: give this sweep another name, or use --results DIR")


def write_manifest(sweep: Sweep, folder: Path, runs: list[dict] | None = None) -> None:
    """The plan, as the analysis reads it: the runs of the sweep file as it is now, or
    `runs` ({run_id, config} dicts: a [tune] sweep's runs, planned by its trials)."""
    old = read_manifest(folder) or {}
    if runs is None:
        runs = [{"run_id": r.run_id, "config": r.config.to_dict()} for r in sweep.runs]
    history = [h for h in old.get("history", []) if isinstance(h, dict)]
    if not any(h.get("sha256") == sweep.sha256 for h in history):
        history.append({"sha256": sweep.sha256, "runs": len(runs), "first_used": now()})
    schema.write_json(folder / schema.SWEEP_MANIFEST, {
        "name": sweep.name, "file": _file_key(sweep.file), "path": str(sweep.file.resolve()),
        "description": sweep.description,
        "sha256": sweep.sha256, "history": history, "updated": now(), "runs": runs})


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


def local_sweep_running(folder: Path) -> bool:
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
    path = run_dir / schema.STATUS
    if not path.exists():
        return {}
    try:
        status = schema.read_json(path)
        return status if isinstance(status, dict) else {"status": "failed", "reason": f"{path}: not an object"}
    except schema.RunFileError as e:
        return {"status": "failed", "reason": str(e)}


def run_states(sweep: Sweep, folder: Path, jobs: dict[str, tuple[str, str]] | None = None):
    """One row per planned run: run_id, the varying fields, state (STATES), epoch, epochs,
    score, disk_mb (the size of its files), reason, traceback, note, job_id, job_state,
    run_dir. `jobs` maps run ids to their latest SLURM (job id, state); a run marked running
    whose process is gone (no local sweep holds the lock, its job is not active) is stale:
    interrupted or pending."""
    import pandas as pd

    from .slurm import ACTIVE_STATES
    jobs = jobs or {}
    local_alive = local_sweep_running(folder)
    rows = []
    for run in sweep.runs:
        run_dir = folder / run.run_id
        st = read_status(run_dir)
        state, note = st.get("status") or "pending", ""
        job_id, job_state = jobs.get(run.run_id, (None, None))
        job_active = job_state in ACTIVE_STATES
        if state == "running" and not local_alive and job_state != "RUNNING":
            state = "interrupted" if (run_dir / schema.CHECKPOINT).exists() else "pending"
            note = "" if job_active else "stale: its process is gone"
        elif state not in STATES:
            state, note = "failed", f"unknown status {state!r}"
        if state in ("pending", "interrupted") and job_active:
            note = f"{'requeued' if state == 'interrupted' else 'queued'} ({job_state})"
        elif state == "interrupted":
            note = note or "continues from its checkpoint"
        epoch = st.get("epoch") or 0
        if state == "running":  # status.json is written at checkpoints; the metrics at every evaluation
            epoch = max(epoch, _metrics_rows(run_dir))
        row = {"run_id": run.run_id}
        row.update({k: _show(getattr(run.config, k)) for k in sweep.varying})
        row.update(state=state, epoch=epoch, epochs=run.config.epochs, score=st.get("score"),
                   disk_mb=disk_mb(run_dir),
                   reason=st.get("reason") if state == "failed" else None,
                   traceback=st.get("traceback") if state == "failed" else None,
                   note=note, job_id=job_id, job_state=job_state, run_dir=str(run_dir))
        rows.append(row)
    columns = ["run_id", *sweep.varying, "state", "epoch", "epochs", "score", "disk_mb", "reason", "traceback",
               "note", "job_id", "job_state", "run_dir"]
    return pd.DataFrame(rows, columns=columns)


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
