"""The local backend of `sweep tune`: the search task on launcher.local's pool.

A unit of the task is a search worker's loop, launcher.tune.worker.work (ask, train the
trial's seeds, tell, until the study has its trials), one per worker process with
`threads` torch threads. The parent shows the study's progress (trials done of [tune]
trials, the best value so far, an ETA) and prints a line per trial; the pool holds the
results folder's lock and records the processes in local.json, as for `sweep run`.

Stopping (the pool's levels): at the first Ctrl-C each worker's run stops at the end of its
epoch with a checkpoint, its trial is marked failed ("interrupted") and a continuation with
the same params is enqueued, which the next `sweep tune` runs first (continuing the runs
from their checkpoints). A second Ctrl-C interrupts the epochs (the runs keep their last
checkpoint), a third kills the workers (their trials are then found dead and retried once).

A worker that dies (killed, out of memory) gets its trial marked failed ("worker died") and
retried once, at once, by the parent (launcher.tune.book.recover), and is replaced while the
study needs more trials. A worker whose loop raises (a broken study or folder) stops the
tuning.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from agents.stops import StopRequests

from ..local import Pool, Slot, Task, TorchWorker, run_pool
from ..sweepfile import Sweep
from .book import Identity, counted, not_a_result, recover
from .storage import load_study
from .worker import work

WORK = "work"  # the unit of a search worker: run the study's trials until it has them


@dataclass
class LocalTuneReport:
    complete: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    interrupted: list[int] = field(default_factory=list)
    pruned: list[int] = field(default_factory=list)
    recovered: list[dict] = field(default_factory=list)  # trials of dead workers
    errors: list[str] = field(default_factory=list)
    stopped: bool = False
    seconds: float = 0.0


def run_local(
    sweep: Sweep,
    folder: Path,
    workers: int,
    threads: int = 1,
    progress: bool = True,
    out: TextIO | None = None,
    stop: StopRequests | None = None,
) -> LocalTuneReport:
    task = SearchTask(sweep, folder, workers)
    pool = run_pool(task, sweep, folder, workers, threads, progress, out, stop)
    task.report.stopped, task.report.seconds = pool.stopped, pool.seconds
    return task.report


class SearchWorker(TorchWorker):
    def __init__(self, sweep: Sweep, folder: Path):
        self.sweep, self.folder = sweep, folder

    def start(self, index: int, threads: int) -> None:
        super().start(index, threads)
        self.index, self.parent = index, os.getppid()
        self.here = Identity.here(label=f"local worker {index}")

    def do(self, unit: str, emit, stop: StopRequests) -> dict:
        """The worker loop: its report (launcher.tune.worker.WorkerReport) as a dict."""
        rep = work(
            self.sweep,
            self.folder,
            self.here,
            stop,
            emit,
            index=self.index,
            should_stop=lambda: os.getppid() != self.parent,
        )
        return dataclasses.asdict(rep)


class SearchTask(Task):
    name = "tune-worker"

    def __init__(self, sweep: Sweep, folder: Path, workers: int):
        super().__init__([WORK] * max(1, workers), SearchWorker(sweep, folder))
        self.sweep, self.spec, self.folder = sweep, sweep.tune, folder
        self.report = LocalTuneReport()
        self.study = load_study(sweep, folder)
        self.here = Identity.here(label="local parent")
        self.bar = None
        self.t0 = time.monotonic()
        self.done_at_start = self.done_trials(self.study.get_trials(deepcopy=False))

    def record(self) -> dict:
        return {"tune": True, "trials": self.spec.trials}

    def stopping(self, busy: int) -> str:
        return (
            f"stopping: {busy} running trial(s) save their runs' checkpoints at the end of the epoch and "
            "continue at the next `sweep tune` (Ctrl-C again to stop at once, keeping the last checkpoints)"
        )

    def event(self, pool: Pool, slot: Slot, e: dict) -> None:
        kind = e["event"]
        if kind == "started":
            slot.state = e["trial"]
        elif kind in ("complete", "pruned", "failed", "interrupted", "lost"):
            slot.state = None
            getattr(self.report, {"lost": "failed"}.get(kind, kind)).append(e["trial"])
        elif kind == "recovered":
            self.report.recovered.append(e)
        pool.write(describe(e, self.progress_text() if kind in ("complete", "pruned", "failed") else ""))

    def done(self, pool: Pool, slot: Slot, rep: dict) -> None:
        if rep.get("note") and not rep.get("done"):
            pool.write(f"local worker {slot.index}: {rep['note']}")

    def raised(self, pool: Pool, slot: Slot, error: str, trace: str) -> None:
        """A broken study or folder: the others would fail too."""
        self.report.errors.append(error)
        pool.write(f"local worker {slot.index} failed: {error}\n{trace}")
        pool.halt()

    def died(self, pool: Pool, slot: Slot, killed: bool) -> None:
        """Its trial is marked failed and retried once; a replacement starts while the
        study needs trials."""
        where = f" in trial {slot.state}" if slot.state is not None else ""
        pool.write(f"local worker {slot.index} died (exit code {slot.process.exitcode}){where}")
        for e in recover(self.study, self.sweep, self.folder, self.here):
            self.report.recovered.append(e)
            pool.write(describe(e))
        trials = self.study.get_trials(deepcopy=False)
        if any(t.state.name == "WAITING" for t in trials) or counted(trials) < self.spec.trials:
            self.units.append(WORK)

    # -------------------------------------------------------------- progress
    @staticmethod
    def done_trials(trials) -> int:
        return sum(
            1
            for t in trials
            if t.state.name in ("COMPLETE", "PRUNED") or (t.state.name == "FAIL" and not not_a_result(t))
        )

    def progress_text(self) -> str:
        trials = self.study.get_trials(deepcopy=False)
        done = self.done_trials(trials)
        parts = [f"{done}/{self.spec.trials} trials done"]
        best = best_trial(trials, self.spec.direction)
        if best is not None:
            parts.append(f"best {best.value:.1f} (trial {best.number})")
        new = done - self.done_at_start
        left = self.spec.trials - done
        if new > 0 and left > 0:
            eta = (time.monotonic() - self.t0) / new * left
            parts.append(f"ETA {_duration(eta)}")
        return ", ".join(parts)

    def open(self, pool: Pool) -> None:
        if not pool.progress:
            return
        from tqdm import tqdm

        self.bar = tqdm(
            total=self.spec.trials,
            initial=self.done_at_start,
            desc=f"tune {self.sweep.name}",
            unit="trial",
            dynamic_ncols=True,
            disable=None,
            bar_format="{desc}: {n_fmt}/{total_fmt} trials |{bar}| [{elapsed}<{remaining}]{postfix}",
        )

    def refresh(self, pool: Pool) -> None:
        if self.bar is None:
            return
        trials = self.study.get_trials(deepcopy=False)
        self.bar.n = self.done_trials(trials)
        best = best_trial(trials, self.spec.direction)
        running = sum(1 for t in trials if t.state.name == "RUNNING")
        self.bar.set_postfix_str(
            (f"best {best.value:.1f} (trial {best.number}), " if best else "") + f"{running} running", refresh=False
        )
        self.bar.refresh()

    def close(self, pool: Pool) -> None:
        self.refresh(pool)
        if self.bar is not None:
            self.bar.close()


# ----------------------------------------------------------------------------- text
def best_trial(trials, direction: str):
    done = [t for t in trials if t.state.name == "COMPLETE" and t.value is not None]
    if not done:
        return None
    return (max if direction == "maximize" else min)(done, key=lambda t: t.value)


def params_text(params: dict) -> str:
    return ", ".join(f"{k}={_fmt_value(v)}" for k, v in params.items())


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _duration(s: float) -> str:
    s = int(s)
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


def describe(e: dict, progress: str = "") -> str:
    """One line for a worker's event."""
    kind, n = e["event"], e.get("trial")
    params = params_text(e.get("params") or {})
    tail = f" | {progress}" if progress else ""
    if kind == "started":
        how = (f", continues trial {e['continues']}" if e.get("continues") is not None else "") + (
            f", retry of trial {e['retry_of']}" if e.get("retry_of") is not None and e.get("continues") is None else ""
        )
        return f"trial {n} started on {e.get('worker')} ({params}; {_runs(e)}{how})"
    if kind == "complete":
        return f"trial {n}: value {e['value']:.2f} ({params}){tail}"
    if kind == "failed":
        return f"trial {n} FAILED ({params}): {e.get('reason')}{tail}"
    if kind == "pruned":
        return f"trial {n} pruned ({params}): {e.get('reason')}{tail}"
    if kind == "interrupted":
        by = f"; trial {e['by']} continues it (same runs, from their checkpoints)" if e.get("by") is not None else ""
        return f"trial {n} stopped: its runs saved checkpoints{by}"
    if kind == "lost":
        return (
            f"trial {n}: marked failed by another process while it ran (its worker was taken for dead); "
            "its value is not recorded"
        )
    if kind == "recovered":
        what = {
            "retried": f"marked failed, retried as trial {e.get('by')}",
            "continued": f"marked failed; trial {e.get('by')} continues it",
            "not retried": f"marked failed; not retried (it was the retry of trial {e.get('retry_of')})",
        }
        return f"trial {n}: its worker ({e.get('worker')}) died: {what.get(e.get('action'), e.get('action'))}"
    return str(e)


def _runs(e: dict) -> str:
    n = len(e.get("run_ids") or [])
    return f"{n} run" + ("" if n == 1 else "s")
