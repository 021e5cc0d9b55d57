"""The run folder around the training loop: its lock, its status, its config.json, its errors.

A run directory holds config.json, metrics.parquet, histograms.parquet, status.json,
checkpoint.pt, policy.pt and the lock file: agents/schema.py is their contract (the files,
their fields, atomic writes). Here is what the training (agents.train) does with the folder
besides training: hold its lock (run_lock: one trainer at a time), read the status a run
left (existing_status, finished_status, checkpoint_epoch), write config.json with the run's
provenance (write_config, machine), refuse a folder of another run (check_same_config), drop
a final run's checkpoint (drop_checkpoint), write torch files whole (save_torch), and check
`--out` as a run directory of its own (out_dir); the errors RunDirError, RunBusy, NoSpaceLeft.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import pickle
import platform
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import torch

from agents import schema
from agents.config import RunConfig, identity
from agents.stops import StopRequests

LOCK_WAIT_S = 2.0  # how long a second trainer waits for the run folder's lock before it is refused


class RunDirError(ValueError):
    """The run directory belongs to another config, its checkpoint cannot be continued from,
    or another process trains it."""


class RunBusy(RunDirError):
    """Stopped while waiting for the process that trains the run (train(..., wait=True))."""


class NoSpaceLeft(OSError):
    """The run folder's file system is full (or over quota). Not the run's failure: it is
    recorded interrupted at its last checkpoint and continues once space is freed."""

    def __init__(self, run_dir: Path, epoch: int):
        self.run_dir, self.epoch = Path(run_dir), epoch
        self.device = schema.mount_point(run_dir)
        super().__init__(
            f"no space left on {self.device} ({run_dir}): the run is interrupted at its last "
            f"checkpoint (epoch {epoch}); free space and run again"
        )


@contextlib.contextmanager
def run_lock(run_dir: Path, wait: StopRequests | None = None):
    """Hold the run folder's exclusive lock (flock on schema.RUN_LOCK) while it trains, so
    a second trainer (another `sweep train --out` on it, a requeued SLURM job overlapping
    the one still running) is refused instead of writing the same files. The kernel drops
    the lock when the process dies, however it dies. flock holds on one machine, and across
    machines on the shared file systems that support it (NFSv4, Lustre mounted with flock).
    With `wait`, a second trainer waits for the first instead, until `wait` has a stop
    request (RunBusy)."""
    import fcntl

    run_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(run_dir / schema.RUN_LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        deadline = time.monotonic() + LOCK_WAIT_S  # a trainer that is just exiting lets go soon
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if wait is not None and wait.requested:
                    raise RunBusy(f"{run_dir}: stopped while waiting for {_holder(fd)}, which trains it") from None
                if wait is None and time.monotonic() > deadline:
                    raise RunDirError(
                        f"{run_dir}: is being trained by {_holder(fd)}; two trainers would write the "
                        "same files: wait for it to end, or stop it (`sweep cancel`)"
                    ) from None
                time.sleep(0.1)
        try:  # who holds it, for the message above; informational, so a full disk may skip it
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} since {now()}\n".encode(), 0)
        except OSError:
            pass
        yield
    finally:
        os.close(fd)  # releases the lock


def _holder(fd: int) -> str:
    """Who holds the run's lock, as its holder wrote it in the lock file."""
    return os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"


def existing_status(run_dir: Path) -> dict:
    """status.json of `run_dir` ({} where there is none); RunDirError where it is unreadable."""
    path = run_dir / schema.STATUS
    if not path.exists():
        return {}
    try:
        status = schema.read_json(path)
        if not isinstance(status, dict):
            raise schema.RunFileError(f"{path}: not an object")
        return status
    except schema.RunFileError as e:
        raise RunDirError(
            f"{e}; move it away and train again: the run continues from its checkpoint (a sweep's run: "
            "`sweep run FILE --retry-failed` does both, keeping it in _damaged/)"
        ) from None


def checkpoint_epoch(run_dir: Path) -> int:
    """The epoch a restart continues from, as status.json says (0 if it cannot say)."""
    try:
        return int(existing_status(run_dir).get("epoch") or 0)
    except (schema.RunFileError, ValueError, TypeError):
        return 0


def finished_status(run_dir: Path, cfg: RunConfig) -> dict | None:
    """status.json again for a run that holds policy.pt (written only once the run is final)
    and its metrics up to policy.pt's epoch: finished, or pruned where that epoch is before
    the last; None where the files do not show it final."""
    try:
        rows = schema.read_table(run_dir / schema.METRICS, schema.METRICS_SCHEMA).to_pylist()
        epoch = int(torch.load(run_dir / schema.POLICY, map_location="cpu", weights_only=True)["epoch"])
    except (schema.RunFileError, OSError, RuntimeError, pickle.UnpicklingError, KeyError, TypeError, ValueError):
        return None  # unreadable (torch's own errors of a damaged file are RuntimeError and UnpicklingError)
    if not 0 < epoch <= cfg.epochs or [r["epoch"] for r in rows] != list(range(1, epoch + 1)):
        return None
    pruned = epoch < cfg.epochs
    status = {
        "status": "pruned" if pruned else "finished",
        "reason": f"{schema.STATUS} rebuilt from the run's files" + (f" (pruned at epoch {epoch})" if pruned else ""),
        "traceback": None,
        "epoch": epoch,
        "score": None if pruned else schema.score(r["eval_return"] for r in rows),
        "updated": now(),
    }
    schema.write_json(run_dir / schema.STATUS, status)
    return status


def drop_checkpoint(run_dir: Path, cfg: RunConfig) -> None:
    """A finished (or pruned) run's checkpoint goes, unless cfg.keep_checkpoint; only where policy.pt
    holds the agent (a run finished before policy.pt existed has it only in its checkpoint)."""
    if not cfg.keep_checkpoint and (run_dir / schema.POLICY).exists():
        (run_dir / schema.CHECKPOINT).unlink(missing_ok=True)


def check_same_config(run_dir: Path, cfg: RunConfig) -> None:
    """RunDirError unless `run_dir`'s config.json (if any) is a run of `cfg` (the same identity)."""
    path = run_dir / schema.CONFIG
    if path.exists():
        try:
            stored = schema.read_json(path)
            stored = stored.get("config", {}) if isinstance(stored, dict) else {}
        except schema.RunFileError as e:
            raise RunDirError(
                f"{e}; move the run directory away to train the run again (a sweep's run: "
                "`sweep run FILE --retry-failed` moves it to _damaged/)"
            ) from None
        mine, theirs = identity(cfg.to_dict(), type(cfg)), identity(stored, type(cfg))
        if mine != theirs:
            diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
            raise RunDirError(
                f"{run_dir}: holds a run of another config (differs in {', '.join(diff)}); use another run directory"
            )


def write_config(run_dir: Path, cfg: RunConfig, device: torch.device) -> None:
    """config.json (schema.CONFIG): the config, and what made the run (commit, device, machine, versions)."""
    import gymnasium
    import mujoco

    schema.write_json(
        run_dir / schema.CONFIG,
        {
            "config": cfg.to_dict(),
            "run_id": run_dir.name,
            "git_commit": _git_commit(),
            "device": str(device),
            "machine": machine(),
            "versions": {
                "python": platform.python_version(),
                "torch": torch.__version__,
                "numpy": np.__version__,
                "gymnasium": gymnasium.__version__,
                "mujoco": mujoco.__version__,
            },
            "created": now(),
        },
    )


def machine() -> dict:
    """What made the run, beside the versions: runs repeat bit for bit only on the same kind of
    CPU, so a document can say which machine made which run. Recorded by the process that last
    (re)started the run."""
    return {
        "cpu_model": _cpu_model(),
        "logical_cores": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "host": socket.gethostname(),
    }


def _cpu_model() -> str:
    try:  # Linux: the kernel's name of the CPU ("AMD EPYC 7B13"); platform.processor() says only "x86_64"
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5
        )
        return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def now() -> str:
    """The time of the run files' stamps ("updated", "created"): UTC, ISO 8601, in seconds."""
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def save_torch(obj, f) -> None:
    """torch.save into the open file `f`. torch's zip writer turns the file's OSError (a
    full disk) into RuntimeError("unexpected pos ..."): the OSError is what is raised."""
    errors = []

    class Writes:
        def write(self, data):
            try:
                return f.write(data)
            except OSError as e:
                errors.append(e)
                raise

        def flush(self):
            return f.flush()

    try:
        torch.save(obj, Writes())
    except RuntimeError:
        if errors:
            raise errors[0] from None
        raise


_FOLDER_FILES = (schema.SWEEP_MANIFEST, schema.REFERENCE, schema.STUDY)


def out_dir(out: str) -> Path:
    """--out as a run directory: not empty (that would be the current folder), not a file, and
    not a folder of runs (a sweep folder, a results root, a reference folder or a study),
    whose runs the analysis would no longer tell apart from this one."""
    path = Path(out)
    why = (
        "an empty path (it would write the run into the current folder)"
        if not out.strip()
        else ("not a directory" if path.exists() and not path.is_dir() else _holds_runs(path))
    )
    if why:
        raise RunDirError(f"--out {out!r}: {why}; name a run directory of its own")
    return path


def _holds_runs(d: Path) -> str | None:
    if not d.is_dir():
        return None
    for name in _FOLDER_FILES:
        if (d / name).is_file():
            return f"a folder of runs, not a run directory (it holds {name})"
    for sub in sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith((".", "_"))):
        if schema.is_run_dir(sub):
            return f"a folder of runs, not a run directory (it holds the run directory {sub.name})"
        for name in _FOLDER_FILES:
            if (sub / name).is_file():
                return f"a folder of runs, not a run directory (it holds {sub.name}/{name})"
    return None
