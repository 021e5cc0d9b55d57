"""The local backend of `sweep tune`: worker processes, each looping over the study's trials.

Each worker is a spawned Python process with `threads` torch threads running
launcher.tune.study.work (ask, train the trial's seeds, tell). The parent shows the study's
progress (trials done of [tune] trials, the best value so far, an ETA), prints a line per
trial, records its processes in local.json (for `sweep status` and `sweep cancel`) and
holds the results folder's lock shared with its workers, as `sweep run` does.

Stopping: the workers run in their own process group, so Ctrl-C, SIGTERM and SIGHUP reach
the parent only. The first makes it send SIGTERM to the workers: each one's run stops at
the end of its epoch with a checkpoint, its trial is marked failed ("interrupted") and a
continuation with the same params is enqueued, which the next `sweep tune` runs first
(continuing the runs from their checkpoints). A second Ctrl-C interrupts the epochs (the
runs keep their last checkpoint), a third kills the workers (their trials are then found
dead at the next start and retried once).

A worker that dies (killed, out of memory) gets its trial marked failed ("worker died") and
retried once, at once, by the parent, and is replaced while the study needs more trials.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from agents.stops import POOL_SIGNALS, RUN_SIGNALS, StopRequests

from ..local import KILL_LEVEL, drain, join_workers
from ..results import LocalLock, now, process_start, write_local
from ..sweepfile import Sweep, SweepError
from . import study as S

REFRESH_S = 1.0


@dataclass
class LocalTuneReport:
    complete: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    interrupted: list[int] = field(default_factory=list)
    recovered: list[dict] = field(default_factory=list)  # trials of dead workers
    errors: list[str] = field(default_factory=list)
    stopped: bool = False
    seconds: float = 0.0


# ----------------------------------------------------------------------------- the worker process
def _worker_main(index: int, sweep: Sweep, folder: str, threads: int, parent: int, events) -> None:
    os.setpgrp()  # the terminal's Ctrl-C goes to the parent only; it decides
    stop = StopRequests(RUN_SIGNALS)  # for its whole life (a second Ctrl-C interrupts only a training run)
    stop.install()
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    folder_path = Path(folder)
    LocalLock(folder_path).hold_shared()
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    import torch

    torch.set_num_threads(threads)
    here = S.Identity.here(label=f"local worker {index}")
    events.put(("ready", index, os.getpid(), process_start(os.getpid())))
    try:
        rep = S.work(
            sweep,
            folder_path,
            here,
            stop,
            lambda e: events.put(("event", index, e)),
            index=index,
            should_stop=lambda: os.getppid() != parent,
        )
    except BaseException as e:  # a broken study or folder: the parent stops the tuning
        events.put(("error", index, f"{type(e).__name__}: {e}".splitlines()[0], traceback.format_exc()))
        raise SystemExit(1)
    events.put(("exit", index, dataclasses.asdict(rep)))


# ----------------------------------------------------------------------------- the parent
@dataclass
class _Slot:
    index: int
    process: Any
    pid: int | None = None
    start: str | None = None
    trial: int | None = None
    exited: bool = False
    closed: bool = False


def run_local(
    sweep: Sweep,
    folder: Path,
    workers: int,
    threads: int = 1,
    progress: bool = True,
    out: TextIO | None = None,
    stop: StopRequests | None = None,
) -> LocalTuneReport:
    out = out or sys.stdout
    lock = LocalLock(folder)
    if not lock.acquire_exclusive():
        raise SweepError(
            f"{folder}: a local sweep of {sweep.name!r} is already running "
            f"(see `sweep status {sweep.file}`; `sweep cancel {sweep.file}` stops it)"
        )
    lock.share()
    try:
        return _Pool(sweep, folder, workers, threads, progress, out).run(stop)
    finally:
        lock.release()


class _Pool:
    def __init__(self, sweep: Sweep, folder: Path, workers: int, threads: int, progress: bool, out: TextIO):
        self.sweep, self.spec, self.folder, self.threads, self.out = sweep, sweep.tune, folder, threads, out
        self.nworkers = max(1, workers)
        self.ctx = mp.get_context("spawn")
        self.events = self.ctx.Queue()
        self.report = LocalTuneReport()
        self.slots: list[_Slot] = []
        self.progress = progress
        self.study = S.load_study(sweep, folder)
        self.here = S.Identity.here(label="local parent")
        self.bar = None
        self.stopping = False
        self.t0 = time.monotonic()
        self.done_at_start = self._done()

    # -------------------------------------------------------------- loop
    def run(self, stop: StopRequests | None = None) -> LocalTuneReport:
        self._open_bar()
        handled = 0
        with StopRequests(POOL_SIGNALS) if stop is None else contextlib.nullcontext(stop) as stop:
            self.slots = [self._start_worker(i) for i in range(self.nworkers)]
            self._record()
            last = 0.0
            while not all(s.closed for s in self.slots):
                self._handle_events(timeout=0.2)
                if stop.count > handled:
                    handled = stop.count
                    self._stop(handled)
                self._reap()
                if time.monotonic() - last > REFRESH_S:
                    self._refresh()
                    last = time.monotonic()
            join_workers([s.process for s in self.slots], stop)
        self._refresh()
        if self.bar is not None:
            self.bar.close()
        self.report.stopped = self.report.stopped or handled > 0
        self.report.seconds = time.monotonic() - self.t0
        self._record(ended=True)
        return self.report

    def _start_worker(self, index: int) -> _Slot:
        p = self.ctx.Process(
            target=_worker_main,
            name=f"tune-worker-{index}",
            args=(index, self.sweep, str(self.folder), self.threads, os.getpid(), self.events),
        )
        p.start()
        return _Slot(index, p)

    def _record(self, ended: bool = False) -> None:
        info = {
            "pid": os.getpid(),
            "pid_start": process_start(os.getpid()),
            "sweep": self.sweep.name,
            "tune": True,
            "trials": self.spec.trials,
            "workers": [{"pid": s.pid or s.process.pid, "start": s.start} for s in self.slots if not s.closed],
        }
        if ended:
            info["ended"] = now()
        write_local(self.folder, info)

    def _handle_events(self, timeout: float) -> None:
        drain(self.events, timeout, self._handle)

    def _handle(self, event: tuple) -> None:
        kind, index = event[0], event[1]
        slot = self.slots[index]
        if kind == "ready":
            slot.pid, slot.start = event[2], event[3]
            self._record()
        elif kind == "event":
            self._trial_event(slot, event[2])
        elif kind == "exit":
            slot.exited = True
            rep = event[2]
            if rep.get("note") and not rep.get("done"):
                self._write(f"local worker {index}: {rep['note']}")
        elif kind == "error":
            slot.exited = True
            self.report.errors.append(event[2])
            self.report.stopped = True
            self._write(f"local worker {index} failed: {event[2]}\n{event[3]}")
            self._stop(1)

    def _trial_event(self, slot: _Slot, e: dict) -> None:
        kind = e["event"]
        if kind == "started":
            slot.trial = e["trial"]
        elif kind in ("complete", "failed", "interrupted", "lost"):
            slot.trial = None
            getattr(self.report, {"lost": "failed"}.get(kind, kind)).append(e["trial"])
        elif kind == "recovered":
            self.report.recovered.append(e)
        self._write(describe(e, self._progress_text() if kind in ("complete", "failed") else ""))

    def _reap(self) -> None:
        """A worker that died: its trial is marked failed and retried once; a replacement
        starts while the study needs trials."""
        for i, slot in enumerate(self.slots):
            if slot.closed or slot.process.exitcode is None:
                continue
            self._handle_events(timeout=0.05)  # its last messages may be on their way
            slot.closed = True
            if slot.exited:
                continue
            code = slot.process.exitcode
            where = f" in trial {slot.trial}" if slot.trial is not None else ""
            self._write(f"local worker {slot.index} died (exit code {code}){where}")
            for e in S.recover(self.study, self.sweep, self.folder, self.here):
                self.report.recovered.append(e)
                self._write(describe(e))
            if slot.pid is None:  # died before it was ready: a broken setup
                self._write("a worker process died at start; stopping")
                self.report.stopped = True
                self._stop(1)
            elif not self.report.stopped and self._work_left():
                self.slots[i] = self._start_worker(i)
            self._record()

    def _work_left(self) -> bool:
        trials = self.study.get_trials(deepcopy=False)
        return any(t.state.name == "WAITING" for t in trials) or S.counted(trials) < self.spec.trials

    def _stop(self, level: int) -> None:
        """The stop request number `level`; requests that came within one poll count at once,
        so every level stops the study handing out trials."""
        live = [s for s in self.slots if not s.closed and s.process.is_alive()]
        if level == 1:
            if not self.stopping:
                self._write(
                    f"stopping: {sum(1 for s in live if s.trial is not None)} running trial(s) save their "
                    "runs' checkpoints at the end of the epoch and continue at the next `sweep tune` "
                    "(Ctrl-C again to stop at once, keeping the last checkpoints)"
                )
            sig = signal.SIGTERM
        elif level < KILL_LEVEL:
            self._write("stopping at once: the runs keep their last checkpoint")
            sig = signal.SIGINT
        else:
            self._write("killing the workers")
            sig = signal.SIGKILL
        self.stopping = self.report.stopped = True
        for s in live:
            try:
                os.kill(s.process.pid, sig)
            except ProcessLookupError:
                pass

    # -------------------------------------------------------------- progress
    def _done(self) -> int:
        return sum(
            1
            for t in self.study.get_trials(deepcopy=False)
            if t.state.name == "COMPLETE" or (t.state.name == "FAIL" and not S.not_a_result(t))
        )

    def _progress_text(self) -> str:
        trials = self.study.get_trials(deepcopy=False)
        done = sum(
            1 for t in trials if t.state.name == "COMPLETE" or (t.state.name == "FAIL" and not S.not_a_result(t))
        )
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

    def _open_bar(self) -> None:
        if not self.progress:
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

    def _refresh(self) -> None:
        if self.bar is None:
            return
        trials = self.study.get_trials(deepcopy=False)
        self.bar.n = sum(
            1 for t in trials if t.state.name == "COMPLETE" or (t.state.name == "FAIL" and not S.not_a_result(t))
        )
        best = best_trial(trials, self.spec.direction)
        running = sum(1 for t in trials if t.state.name == "RUNNING")
        self.bar.set_postfix_str(
            (f"best {best.value:.1f} (trial {best.number}), " if best else "") + f"{running} running", refresh=False
        )
        self.bar.refresh()

    def _write(self, msg: str) -> None:
        if self.bar is not None:
            from tqdm import tqdm

            tqdm.write(msg, file=self.out)
        else:
            print(msg, file=self.out, flush=True)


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
