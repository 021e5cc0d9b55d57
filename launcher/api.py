"""plan, run, status and cancel a sweep: what the `sweep` subcommands call.

    sweep = load_sweep("sweeps/quickstart.toml")     # validated, expanded; SweepError if not
    plan(sweep)                                      # DataFrame: run_id, varying fields, state
    print(plan_text(sweep))                          # what `sweep plan` prints
    status(sweep)                                    # DataFrame: one row per planned run, all columns
    run(sweep, backend="local", workers=2)           # trains what is not finished yet
    print(status_text(sweep))                        # what `sweep status` prints
    cancel(sweep)                                    # stops the local sweep or the SLURM jobs
    print(adopt(sweep))                              # restores a lost or unreadable sweep.json

A grid and a search (a [tune] sweep) differ in where their runs come from: launcher.plans
(plan_of) chooses the sweep's plan once, and this module asks it. Each command reads the
results folder once (snapshot: the owner checked, the runs' table, the local sweep, a
search's trials) and works from that.

Every run is identified by agents.config.run_id (its resolved config), so `run` on the same
file again skips the finished runs, continues the interrupted ones from their checkpoints,
leaves the failed and damaged ones (unless retry_failed) and, after an axis value was
added, runs only the new runs. retry_failed also trains the damaged runs again (a finished
run is never overwritten; a damaged one's files go aside first, results.make_trainable).
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from agents import schema

from . import slurm
from .backends import check_launch
from .local import LocalReport, StopRequests, run_local
from .plans import plan_of
from .results import (
    DAMAGED,
    DEFAULT_RESULTS,
    Snapshot,
    already_running,
    check_owner,
    command,
    local_sweep_running,
    make_trainable,
    process_start,
    read_local,
    read_manifest,
    set_aside,
    sweep_dir,
    write_manifest,
)
from .sweepfile import Sweep, SweepError

WIDE = 40  # tables longer than this print their head and tail (--all prints every row)


def snapshot(sweep: Sweep, results: str | Path = DEFAULT_RESULTS) -> Snapshot:
    """The sweep's results folder, read once (results.Snapshot), after the owner check:
    what status, plan and their texts show. A [tune] sweep's planned runs are those its
    trials planned so far (sweep.json)."""
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    return plan_of(sweep).snapshot(folder)


def status(sweep: Sweep, results: str | Path = DEFAULT_RESULTS):
    """One row per planned run (see results.run_states), with SLURM job ids and states."""
    return snapshot(sweep, results).table


def plan(sweep: Sweep, results: str | Path = DEFAULT_RESULTS):
    """The planned runs: run_id, the fields that vary between runs, and their state."""
    snap = snapshot(sweep, results)
    return snap.table[["run_id", *snap.sweep.varying, "state"]]


# ----------------------------------------------------------------------------- run
@dataclass
class RunSummary:
    backend: str
    planned: int
    finished_before: int
    todo: list[str] = field(default_factory=list)  # the runs launched
    left_to_jobs: list[str] = field(default_factory=list)  # queued or running on SLURM already
    failed_left: int = 0  # failed runs not retried
    damaged_left: int = 0  # damaged runs not retried
    set_aside: list[str] = field(default_factory=list)  # what retry_failed moved aside, one line each
    local: LocalReport | None = None
    submissions: list[dict] = field(default_factory=list)  # SLURM arrays submitted


def run(
    sweep: Sweep,
    backend: str = "local",
    workers: int | None = None,
    results: str | Path = DEFAULT_RESULTS,
    retry_failed: bool = False,
    threads: int = 1,
    progress: bool = True,
    out: TextIO | None = None,
    array_size: int | None = None,
    stop: StopRequests | None = None,
) -> RunSummary:
    """Launch the runs of `sweep` that are not finished: pending and interrupted ones, or
    with retry_failed only the failed and damaged ones, whose unreadable files are first
    moved aside (results.make_trainable; one line each to `out`). Local: returns when they
    are done (or the sweep was stopped; `stop`, the caller's StopRequests, see
    launcher.local). SLURM: returns once the job arrays are submitted."""
    plan_of(sweep).check_run()
    check_launch(backend, workers, threads)
    snap = snapshot(sweep, results)
    folder, table = snap.folder, snap.table
    if snap.local_running:
        raise already_running(sweep, folder)
    wanted = ("failed", "damaged") if retry_failed else ("pending", "interrupted")
    active = table["job_state"].isin(slurm.ACTIVE_STATES)
    by_id = {r.run_id: r for r in sweep.runs}
    # Seed by seed, each in the file's order: a sweep stopped part way (a study over several
    # sittings) holds every cell at the same number of seeds, give or take one.
    todo_ids = sorted(table.loc[table["state"].isin(wanted) & ~active, "run_id"], key=lambda i: by_id[i].config.seed)
    summary = RunSummary(
        backend,
        len(sweep.runs),
        int((table["state"] == "finished").sum()),
        left_to_jobs=list(table.loc[table["state"].isin(wanted) & active, "run_id"]),
        failed_left=0 if retry_failed else int((table["state"] == "failed").sum()),
        damaged_left=0 if retry_failed else int((table["state"] == "damaged").sum()),
    )
    write_manifest(sweep, folder)
    runs = [by_id[i] for i in todo_ids]
    summary.todo = todo_ids
    for r in runs if retry_failed else []:
        line = make_trainable(folder, r.run_id, r.config.epochs)
        if line:
            summary.set_aside.append(line)
            print(line, file=out or sys.stdout, flush=True)
    if not runs:
        return summary
    if backend == "local":
        summary.local = run_local(sweep, folder, runs, workers, threads, progress, out, stop)
    else:
        summary.submissions = slurm.submit(sweep, folder, runs, array_size)
    return summary


def wait(
    sweep: Sweep,
    results: str | Path = DEFAULT_RESULTS,
    poll_s: float = 5.0,
    timeout_s: float | None = None,
    out: TextIO | None = None,
):
    """Wait until no run of the sweep is queued or running on SLURM; returns status()."""

    def look():
        table = status(sweep, results)
        busy = table["job_state"].isin(slurm.ACTIVE_STATES) | (table["state"] == "running")
        return table, _counts(table), busy.any()

    return slurm.wait_until_idle(look, f"sweep {sweep.name}: runs", poll_s, timeout_s, out or sys.stdout)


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
            targets = [
                w["pid"] for w in info.get("workers", []) if w.get("pid") and process_start(w["pid"]) == w.get("start")
            ]
        for pid in targets:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        t0 = time.monotonic()
        while local_sweep_running(folder) and time.monotonic() - t0 < wait_s:
            time.sleep(0.2)
        if local_sweep_running(folder):
            done.append(
                f"local sweep (pid {', '.join(map(str, targets)) or '?'}): sent SIGTERM; still stopping "
                f"after {wait_s:.0f} s (its runs save a checkpoint at the end of their epoch)"
            )
        else:
            done.append(f"local sweep (pid {', '.join(map(str, targets))}): stopped; its runs saved checkpoints")
    arrays = slurm.cancel(folder) if (folder / slurm.SLURM_JOBS).exists() and slurm.available() else []
    if arrays:
        done.append(
            f"SLURM: cancelled job array(s) {', '.join(arrays)}; running jobs save a checkpoint and are not requeued"
        )
    return done


# ----------------------------------------------------------------------------- adopt
def adopt(sweep: Sweep, results: str | Path = DEFAULT_RESULTS) -> str:
    """Make `sweep` the owner of its results folder again after its sweep.json was lost or
    became unreadable: every run folder in it must be one of the sweep's planned runs (by
    name, and by the config in its config.json where that is readable; a [tune] sweep's
    planned runs are also those its study's trials ran), else nothing is written. An
    unreadable sweep.json is moved to _damaged/ (set_aside), then sweep.json is written for
    the sweep file as it is now. No run is touched: `sweep run` then skips the finished ones.
    Returns what was done, as text; SweepError where the folder is not this sweep's."""
    from agents.config import ConfigError, make_config, run_id

    folder = sweep_dir(sweep, results)
    path = folder / schema.SWEEP_MANIFEST
    if not folder.is_dir():
        raise SweepError(
            f"{sweep.file}: {folder} does not exist: nothing to adopt (`{command(sweep, folder, 'run')}` creates it)"
        )
    try:
        manifest = read_manifest(folder)
    except SweepError:
        manifest = False  # unreadable
    if manifest:
        check_owner(sweep, folder)  # another sweep file's folder: refused
        return f"{path}: already belongs to {sweep.file}; nothing to do"
    sweep_plan = plan_of(sweep)
    planned = {r.run_id: r.config.to_dict() for r in sweep.runs}
    trial_runs = sweep_plan.adopted_runs(folder, set(planned))
    foreign, kept, unplanned = [], [], []
    for p in sorted(folder.iterdir()):
        if p.name.startswith((".", "_")) or not p.is_dir():  # _damaged/, .submitit/, files: not runs
            continue
        if not (schema.is_run_dir(p) or p.name in planned or p.name in trial_runs):
            continue  # not a run folder: left alone
        cfg = None
        try:
            meta = schema.read_json(p / schema.CONFIG)
            cfg = make_config(meta["config"])
        except (schema.RunFileError, ConfigError, KeyError, TypeError):
            pass  # unreadable: the name decides (`sweep status` then shows the run damaged)
        if cfg is not None and run_id(cfg) != p.name:
            foreign.append(f"{p.name} (its config.json is of run {run_id(cfg)})")
        elif p.name in planned:
            kept.append(p.name)
        elif p.name in trial_runs and cfg is not None:
            planned[p.name] = cfg.to_dict()
            kept.append(p.name)
        elif p.name in trial_runs:
            unplanned.append(p.name)
        else:
            foreign.append(p.name)
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise SweepError(
            f"{sweep.file}: {folder} holds {len(foreign)} run folder(s) that are not runs of this sweep "
            f"file ({shown}): it is not (only) this sweep's folder; move them out, or use another "
            "--results or another name; nothing was written"
        )
    lines = []
    if manifest is False:
        lines.append(f"{path}: unreadable, moved to {set_aside(folder, schema.SWEEP_MANIFEST)}")
    write_manifest(sweep, folder, sweep_plan.manifest_runs(planned))
    todo = len(planned) - len(kept)
    lines.append(
        f"{path}: rewritten for {sweep.file}: {len(kept)} run folders are its runs and are kept"
        + (f" ({todo} of its {len(planned)} planned runs have no folder yet)" if todo else "")
    )
    if unplanned:
        lines.append(
            f"{len(unplanned)} run folder(s) of its trials have no readable {schema.CONFIG} and stay out of "
            f"the plan: {', '.join(unplanned)}"
        )
    lines.append(
        f"`{command(sweep, folder, 'status')}` shows them; `{command(sweep, folder, 'run')}` trains "
        "what is not finished"
    )
    return "\n".join(lines)


# ----------------------------------------------------------------------------- text
def _counts(table) -> str:
    n = table["state"].value_counts()
    interrupted = int(n.get("interrupted", 0))
    pending = int(n.get("pending", 0)) + interrupted
    parts = [
        f"{int(n.get('finished', 0))} finished",
        *([f"{int(n['pruned'])} pruned"] if n.get("pruned", 0) else []),
        f"{int(n.get('running', 0))} running",
        f"{pending} pending"
        + (f" ({interrupted} interrupted: continue from their checkpoints)" if interrupted else ""),
        f"{int(n.get('failed', 0))} failed",
    ]
    if n.get("damaged", 0):
        parts.append(f"{int(n['damaged'])} damaged")
    return f"{len(table)} runs: " + ", ".join(parts)


def _local_line(snap: Snapshot) -> str | None:
    """The local sweep's line of `sweep status` (results.local_sweep): running, orphaned
    workers, or dead; nothing for a sweep that ended or none."""
    sweep, folder = snap.sweep, snap.folder
    state, info = snap.local
    where = f"pid {info.get('pid')} on {info.get('host')}"
    if state == "running":
        return f"local: running ({where}, {len(info.get('workers', []))} workers)"
    if state == "orphaned":
        return (
            f"local: the sweep process ({where}) is dead; its workers still hold the lock, finishing their "
            f"runs (`{command(sweep, folder, 'cancel')}` stops them)"
        )
    if state == "dead":
        pid = info.get("pid")
        reused = isinstance(pid, int) and process_start(pid) is not None and info.get("host") == socket.gethostname()
        return (
            f"local: dead ({where}{', a pid now of another process' if reused else ''}, since "
            f"{info.get('updated', '?')}): it stopped without finishing (killed, or the machine went down); "
            f"`{command(sweep, folder, 'run')}` continues its runs"
        )
    return None


def _unreadable_note(row) -> str:
    """What --retry-failed does with a failed run whose files cannot be read (row["repair"])."""
    if row["repair"] == "restore":
        return f"; --retry-failed moves the unreadable {schema.STATUS} aside and rebuilds it (the run had finished)"
    if row["repair"] == "continue":
        return f"; --retry-failed moves the unreadable {schema.STATUS} aside and continues it from its checkpoint"
    if row["repair"] == "restart":
        return "; --retry-failed moves its folder aside and trains it again from the start"
    return ""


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
    return "\n".join(
        lines[: head + 1] + [f"  ... {len(view) - head - tail} more runs (--all prints every run) ..."] + lines[-tail:]
    )


def _size(mb: float) -> str:
    return f"{mb / 1000:.1f} GB" if mb >= 1000 else f"{mb:.1f} MB"


def plan_text(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, show_all: bool = False) -> str:
    """What `sweep plan` prints: the expanded runs, their varying fields, what is done."""
    snap = snapshot(sweep, results)
    sweep_plan = plan_of(sweep)
    lines = [sweep_plan.plan_head(snap), f"results: {snap.folder}"]
    if sweep.description:
        lines.insert(1, sweep.description)
    lines += sweep_plan.plan_lines(snap, show_all)
    lines.append("")
    lines.append(_table(snap.table, ["run_id", *snap.sweep.varying, "state"], show_all))
    return "\n".join(lines)


def status_text(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, show_all: bool = False) -> str:
    """What `sweep status` prints: counts, the sweep's disk use, a table of the runs (with
    each one's disk_mb), the failures with their reasons and tracebacks, the local sweep's
    processes and the SLURM jobs (a search: its trials, and the workers that ran them)."""
    snap = snapshot(sweep, results)
    sweep_plan = plan_of(sweep)
    folder, table = snap.folder, snap.table
    lines = [
        f"sweep {sweep.name} ({sweep.file}): {_counts(table)}",
        f"results: {folder} ({_size(table['disk_mb'].sum())} on disk)",
    ]
    local = _local_line(snap)
    if local:
        lines.append(local)
    lines += sweep_plan.status_lines(snap)
    columns = ["run_id", *snap.sweep.varying, "state", "epoch", "epochs", "score", "disk_mb"]
    columns += ["job_id", "job_state"] if table["job_id"].notna().any() else []
    columns += ["note"]
    lines += ["", _table(table, columns, show_all)]
    failed = table[table["state"] == "failed"]
    if len(failed):
        lines += ["", f"failed runs ({len(failed)}; {sweep_plan.failed_hint(snap)}):"]
        for _, row in failed.iterrows():
            where = f"traceback: {row['traceback']}" if row["traceback"] else "no traceback"
            if isinstance(row["job_id"], str):
                where += f"; job {row['job_id']} log: {slurm.job_log(folder, row['job_id'])}"
            lines.append(f"  {row['run_id']}: {row['reason']} ({where}{_unreadable_note(row)})")
    damaged = table[table["state"] == "damaged"]
    if len(damaged):
        retry = command(sweep, folder, "run", "--retry-failed")
        lines += [
            "",
            f"damaged runs ({len(damaged)}: finished or interrupted, but a file is unreadable; "
            f"`{retry}` moves each one's folder to {folder / DAMAGED}/ and trains it again from the start):",
        ]
        lines += [f"  {row['run_id']}: {row['reason']}" for _, row in damaged.iterrows()]
    lines += sweep_plan.status_tail(snap, show_all)
    return "\n".join(lines)
