"""plan, run, status and cancel a sweep: what the `sweep` subcommands call.

    sweep = load_sweep("sweeps/quickstart.toml")     # validated, expanded; SweepError if not
    plan(sweep)                                      # DataFrame: run_id, varying fields, state
    print(plan_text(sweep))                          # what `sweep plan` prints
    status(sweep)                                    # DataFrame: one row per planned run, all columns
    run(sweep, backend="local", workers=2)           # trains what is not finished yet
    print(status_text(sweep))                        # what `sweep status` prints
    cancel(sweep)                                    # stops the local sweep or the SLURM jobs

Every run is identified by agents.config.run_id (its resolved config), so `run` on the same
file again skips the finished runs, continues the interrupted ones from their checkpoints,
leaves the failed ones (unless retry_failed) and, after an axis value was added, runs only
the new runs.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from . import slurm
from .local import LocalReport, StopRequests, run_local
from .results import (DEFAULT_RESULTS, check_owner, local_sweep_running, process_start, read_local, run_states,
                      sweep_dir, write_manifest)
from .sweepfile import Sweep, SweepError

BACKENDS = ("local", "slurm")
WIDE = 40  # tables longer than this print their head and tail (--all prints every row)


def status(sweep: Sweep, results: str | Path = DEFAULT_RESULTS):
    """One row per planned run (see results.run_states), with SLURM job ids and states.
    A [tune] sweep's planned runs are those its trials planned so far (sweep.json)."""
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    if sweep.tune is not None:
        from .tune import study as tune_study
        return run_states(tune_study.planned(sweep, folder), folder, tune_study.run_jobs(sweep, folder))
    return run_states(sweep, folder, slurm.job_states(folder) if (folder / "slurm_jobs.json").exists() else None)


def _planned(sweep: Sweep, results: str | Path) -> Sweep:
    """The sweep as planned: a [tune] sweep with the runs of its trials."""
    if sweep.tune is None:
        return sweep
    from .tune.study import planned
    return planned(sweep, sweep_dir(sweep, results))


def plan(sweep: Sweep, results: str | Path = DEFAULT_RESULTS):
    """The planned runs: run_id, the fields that vary between runs, and their state."""
    table = status(sweep, results)
    return table[["run_id", *_planned(sweep, results).varying, "state"]]


# ----------------------------------------------------------------------------- run
@dataclass
class RunSummary:
    backend: str
    planned: int
    finished_before: int
    todo: list[str] = field(default_factory=list)           # the runs launched
    left_to_jobs: list[str] = field(default_factory=list)   # queued or running on SLURM already
    failed_left: int = 0                                    # failed runs not retried
    local: LocalReport | None = None
    submissions: list[dict] = field(default_factory=list)   # SLURM arrays submitted


def check_launch(backend: str, workers: int | None, threads: int) -> None:
    """The launch arguments of `sweep run` and `sweep tune`, checked before anything starts."""
    if backend not in BACKENDS:
        raise SweepError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "slurm" and not slurm.available():
        raise SweepError("the slurm backend needs SLURM's sbatch and srun on PATH (none found here); "
                         "use --backend local")
    if workers is not None and workers < 1:
        raise SweepError(f"--workers {workers}: need at least one worker")
    if threads < 1:
        raise SweepError(f"--threads {threads}: need at least one thread")


def run(sweep: Sweep, backend: str = "local", workers: int | None = None, results: str | Path = DEFAULT_RESULTS,
        retry_failed: bool = False, threads: int = 1, progress: bool = True, out: TextIO | None = None,
        array_size: int | None = None, stop: StopRequests | None = None) -> RunSummary:
    """Launch the runs of `sweep` that are not finished: pending and interrupted ones, or
    with retry_failed only the failed ones. Local: returns when they are done (or the sweep
    was stopped; `stop`, the caller's StopRequests, see launcher.local). SLURM: returns once
    the job arrays are submitted."""
    if sweep.tune is not None:
        raise SweepError(f"{sweep.file}: a [tune] sweep: its trials choose the runs; run it with "
                         f"`sweep tune {sweep.file}`")
    check_launch(backend, workers, threads)
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    if local_sweep_running(folder):
        raise SweepError(f"{folder}: a local sweep of {sweep.name!r} is already running "
                         f"(`sweep status {sweep.file}` shows it, `sweep cancel {sweep.file}` stops it)")
    table = status(sweep, results)
    wanted = ("failed",) if retry_failed else ("pending", "interrupted")
    active = table["job_state"].isin(slurm.ACTIVE_STATES)
    todo_ids = list(table.loc[table["state"].isin(wanted) & ~active, "run_id"])
    summary = RunSummary(backend, len(sweep.runs), int((table["state"] == "finished").sum()),
                         left_to_jobs=list(table.loc[table["state"].isin(wanted) & active, "run_id"]),
                         failed_left=0 if retry_failed else int((table["state"] == "failed").sum()))
    write_manifest(sweep, folder)
    by_id = {r.run_id: r for r in sweep.runs}
    runs = [by_id[i] for i in todo_ids]
    summary.todo = todo_ids
    if not runs:
        return summary
    if backend == "local":
        summary.local = run_local(sweep, folder, runs, workers, threads, progress, out, stop)
    else:
        summary.submissions = slurm.submit(sweep, folder, runs, array_size)
    return summary


def wait(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, poll_s: float = 5.0, timeout_s: float | None = None,
         out: TextIO | None = None):
    """Wait until no run of the sweep is queued or running on SLURM; returns status()."""
    out = out or sys.stdout
    t0, last = time.monotonic(), None
    while True:
        table = status(sweep, results)
        busy = table["job_state"].isin(slurm.ACTIVE_STATES) | (table["state"] == "running")
        counts = _counts(table)
        if counts != last:
            print(f"{time.strftime('%H:%M:%S')} {counts}", file=out, flush=True)
            last = counts
        if not busy.any():
            return table
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            raise TimeoutError(f"sweep {sweep.name}: runs still active after {timeout_s:.0f} s")
        time.sleep(poll_s)


# ----------------------------------------------------------------------------- cancel
def cancel(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, wait_s: float = 60.0) -> list[str]:
    """Stop what runs for the sweep: the local sweep (SIGTERM: every run saves a checkpoint
    at the end of its epoch) and its SLURM jobs (scancel; none requeues itself). Returns
    what was done, one line each."""
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    done = []
    if local_sweep_running(folder):
        info = read_local(folder)
        pids = [(info.get("pid"), info.get("pid_start"))]
        targets = [p for p, start in pids if p and process_start(p) == start]
        if not targets:  # the parent is gone but workers hold the lock: stop them directly
            targets = [w["pid"] for w in info.get("workers", []) if w.get("pid") and process_start(w["pid"]) == w.get("start")]
        for pid in targets:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        t0 = time.monotonic()
        while local_sweep_running(folder) and time.monotonic() - t0 < wait_s:
            time.sleep(0.2)
        if local_sweep_running(folder):
            done.append(f"local sweep (pid {', '.join(map(str, targets)) or '?'}): sent SIGTERM; still stopping "
                        f"after {wait_s:.0f} s (its runs save a checkpoint at the end of their epoch)")
        else:
            done.append(f"local sweep (pid {', '.join(map(str, targets))}): stopped; its runs saved checkpoints")
    arrays = slurm.cancel(folder) if (folder / "slurm_jobs.json").exists() and slurm.available() else []
    if arrays:
        done.append(f"SLURM: cancelled job array(s) {', '.join(arrays)}; running jobs save a checkpoint and "
                    "are not requeued")
    return done


# ----------------------------------------------------------------------------- text
def _counts(table) -> str:
    n = table["state"].value_counts()
    interrupted = int(n.get("interrupted", 0))
    pending = int(n.get("pending", 0)) + interrupted
    parts = [f"{int(n.get('finished', 0))} finished", f"{int(n.get('running', 0))} running",
             f"{pending} pending" + (f" ({interrupted} interrupted: continue from their checkpoints)"
                                     if interrupted else ""),
             f"{int(n.get('failed', 0))} failed"]
    return f"{len(table)} runs: " + ", ".join(parts)


def _table(table, columns: list[str], show_all: bool) -> str:
    view = table[columns].copy()
    if "score" in view:
        view["score"] = view["score"].map(lambda x: "" if x is None or x != x else f"{x:.1f}")
    if "disk_mb" in view:
        view["disk_mb"] = view["disk_mb"].map(lambda x: f"{x:.2f}")
    for c in ("job_id", "job_state", "note"):
        if c in view:
            view[c] = view[c].fillna("")
    if show_all or len(view) <= WIDE:
        return view.to_string(index=False)
    lines = view.to_string(index=False).splitlines()  # all rows: the columns align
    head, tail = WIDE // 2, 5
    return "\n".join(lines[:head + 1] + [f"  ... {len(view) - head - tail} more runs (--all prints every run) ..."]
                     + lines[-tail:])


def _size(mb: float) -> str:
    return f"{mb / 1000:.1f} GB" if mb >= 1000 else f"{mb:.1f} MB"


def _values(sweep: Sweep) -> list[str]:
    lines = []
    for k in sweep.varying:
        vals = []
        for r in sweep.runs:
            v = getattr(r.config, k)
            if v not in vals:
                vals.append(v)
        lines.append(f"  {k}: " + ", ".join(str(v) for v in vals))
    return lines


def plan_text(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, show_all: bool = False) -> str:
    """What `sweep plan` prints: the expanded runs, their varying fields, what is done."""
    table = status(sweep, results)
    folder = sweep_dir(sweep, results)
    sweep = _planned(sweep, results)
    todo = int(table["state"].isin(("pending", "interrupted")).sum())
    lines = [f"sweep {sweep.name} ({sweep.file}): {len(table)} runs, "
             f"{int((table['state'] == 'finished').sum())} already finished, {todo} to run"
             + (f", {int((table['state'] == 'failed').sum())} failed (--retry-failed reruns them)"
                if (table["state"] == "failed").any() else ""),
             f"results: {folder}"]
    if sweep.description:
        lines.insert(1, sweep.description)
    if sweep.varying and sweep.tune is None:
        lines.append("varying fields:")
        lines += _values(sweep)
    if sweep.tune is not None:
        from .tune.api import trials_text
        lines[0] = f"sweep {sweep.name} ({sweep.file}): a search ({sweep.tune.describe()}); " \
                   f"{len(table)} runs planned so far, {int((table['state'] == 'finished').sum())} finished"
        lines.append("search space:")
        lines += [f"  {p.describe()}" for p in sweep.tune.params]
        lines += ["", trials_text(sweep, results, show_all)]
    lines.append("")
    lines.append(_table(table, ["run_id", *sweep.varying, "state"], show_all))
    return "\n".join(lines)


def status_text(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, show_all: bool = False) -> str:
    """What `sweep status` prints: counts, the sweep's disk use, a table of the runs (with
    each one's disk_mb), the failures with their reasons and tracebacks, the local sweep's
    processes and the SLURM jobs."""
    folder = sweep_dir(sweep, results)
    table = status(sweep, results)
    sweep = _planned(sweep, results)
    lines = [f"sweep {sweep.name} ({sweep.file}): {_counts(table)}",
             f"results: {folder} ({_size(table['disk_mb'].sum())} on disk)"]
    if local_sweep_running(folder):
        info = read_local(folder)
        lines.append(f"local: running (pid {info.get('pid')} on {info.get('host')}, "
                     f"{len(info.get('workers', []))} workers)")
    has_jobs = table["job_id"].notna().any()
    if has_jobs and sweep.tune is None:  # a tune sweep's jobs are workers: its trials' text shows them
        states = table["job_state"].fillna("none").value_counts()
        arrays = sorted({str(j).split("_")[0] for j in table["job_id"].dropna()}, key=int)
        lines.append(f"SLURM: job arrays {', '.join(arrays)}: "
                     + ", ".join(f"{n} {s}" for s, n in states.items()))
    columns = ["run_id", *sweep.varying, "state", "epoch", "epochs", "score", "disk_mb"]
    columns += ["job_id", "job_state"] if has_jobs else []
    columns += ["note"]
    lines += ["", _table(table, columns, show_all)]
    failed = table[table["state"] == "failed"]
    if len(failed):
        rerun = ("a trial whose run failed is a result: these params fail" if sweep.tune is not None
                 else "`sweep run --retry-failed` reruns them")
        lines += ["", f"failed runs ({len(failed)}; {rerun}):"]
        for _, row in failed.iterrows():
            where = f"traceback: {row['traceback']}" if row["traceback"] else "no traceback"
            if isinstance(row["job_id"], str):
                where += f"; job {row['job_id']} log: {slurm.job_log(folder, row['job_id'])}"
            lines.append(f"  {row['run_id']}: {row['reason']} ({where})")
    if sweep.tune is not None:
        from .tune.api import trials_text
        lines += ["", trials_text(sweep, results, show_all)]
    return "\n".join(lines)
