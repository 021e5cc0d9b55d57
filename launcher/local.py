"""The local backend: a pool of worker processes, each training one run at a time.

Each worker is a fresh (spawned) Python process with `threads` torch threads (default 1:
two 1-thread runs side by side give more total throughput than one 2-thread run on a
2-core machine) that calls agents.train.train(cfg, run_dir). The parent hands out the
runs, shows one progress bar for the sweep (epochs of the runs to do, ETA, runs done)
above one bar per active run (its epoch and last evaluation return, read from its
metrics file), and records its processes in local.json for `sweep status` and `sweep
cancel`.

Stopping: the workers run in their own process group, so Ctrl-C (SIGINT), SIGTERM and
SIGHUP reach the parent only (agents.stops.StopRequests counts them). Every one of them makes the parent
hand out no more runs, however quickly they come. The first sends SIGTERM to the workers:
train stops at the end of the current epoch, saves its checkpoint and returns
"interrupted"; every interrupted run continues from its checkpoint at the next `sweep
run`. A second Ctrl-C interrupts the epochs (the runs keep their last checkpoint), a third
kills the workers: their runs are recorded interrupted too (they continue from their last
checkpoint, or start over where they had none), never failed.

A run that raises is recorded as failed by train (status.json, traceback.txt) and the
others go on; a worker that dies (killed, out of memory) gets its run recorded as failed
and is replaced.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import queue
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from agents import schema
from agents.stops import POOL_SIGNALS, StopRequests

from .results import LOCK, LocalLock, now, process_start, read_status, write_local
from .sweepfile import Run, Sweep, SweepError

NO_SPACE = "no space"  # a worker's word for a run interrupted by a full disk
KILL_LEVEL = 3  # the stop request that kills the workers
RESIGNAL_S = 2.0  # while stopping, SIGTERM the busy workers again this often (a run just starting)
REFRESH_S = 1.0  # progress bars
RUN_FORMAT = "  {desc} {n_fmt}/{total_fmt} epochs{postfix}"
IDLE_FORMAT = "  {desc}"


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def drain(events, timeout: float, handle) -> None:
    """Wait up to `timeout` for one event from the workers, then handle it and every event
    already queued behind it."""
    try:
        event = events.get(timeout=timeout)
    except queue.Empty:
        return
    while True:
        handle(event)
        try:
            event = events.get_nowait()
        except queue.Empty:
            return


def join_workers(processes, stop: StopRequests, timeout: float = 10.0) -> None:
    """Idle workers exit; a kill request (or the timeout) kills the rest. Inside the
    pool's StopRequests, so a Ctrl-C during the shutdown is one more request, not a traceback."""
    deadline = time.monotonic() + timeout
    for p in processes:
        while p.is_alive() and stop.count < KILL_LEVEL and time.monotonic() < deadline:
            p.join(timeout=0.1)
        if p.is_alive():
            p.kill()
            p.join()


@dataclass
class LocalReport:
    """What one local `sweep run` did."""

    finished: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    interrupted: list[str] = field(default_factory=list)  # stopped with a checkpoint
    not_started: list[str] = field(default_factory=list)
    stopped: bool = False  # by a signal, `sweep cancel` or a full disk
    no_space: str | None = None  # the full file system, if one stopped the sweep
    seconds: float = 0.0


# ----------------------------------------------------------------------------- the worker process
def _worker_main(index: int, inbox, events, lock_path: str, threads: int, parent: int) -> None:
    os.setpgrp()  # the terminal's Ctrl-C goes to the parent only; it decides
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: None)  # train installs its own while it trains
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    LocalLock(Path(lock_path).parent).hold_shared()
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    import torch

    from agents.train import NoSpaceLeft, train

    torch.set_num_threads(threads)
    events.put(("ready", index, os.getpid(), process_start(os.getpid())))
    while True:
        try:
            task = inbox.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # the parent died: stop
                return
            continue
        if task is None:
            return
        run_id, cfg, run_dir = task
        try:
            status = train(cfg, Path(run_dir), progress=False)
            events.put(("done", index, run_id, status["status"], status.get("score"), None))
        except NoSpaceLeft as e:
            events.put(("done", index, run_id, NO_SPACE, None, str(e)))
        except KeyboardInterrupt:
            events.put(("done", index, run_id, "interrupted", None, None))
            return
        except BaseException as e:  # recorded by train in the run dir (but for errors before it starts)
            events.put(("done", index, run_id, "failed", None, f"{type(e).__name__}: {e}".splitlines()[0]))


# ----------------------------------------------------------------------------- the parent
@dataclass
class _Slot:
    index: int
    process: Any
    inbox: Any
    pid: int | None = None
    start: str | None = None
    run: Run | None = None
    started: float = 0.0
    first_epoch: int = 0
    epoch: int = 0
    last_eval: float | None = None
    metrics_mtime: float = 0.0
    closed: bool = False


def run_local(
    sweep: Sweep,
    folder: Path,
    runs: list[Run],
    workers: int | None = None,
    threads: int = 1,
    progress: bool = True,
    out: TextIO | None = None,
    stop: StopRequests | None = None,
) -> LocalReport:
    """Train `runs` of `sweep` into `folder` with `workers` processes; returns when all are
    done or the sweep was stopped. `stop`: the caller's StopRequests (requests counted
    before the pool starts stop it at once); without it the pool counts its own."""
    out = out or sys.stdout
    lock = LocalLock(folder)
    if not lock.acquire_exclusive():
        raise SweepError(
            f"{folder}: a local sweep of {sweep.name!r} is already running "
            f"(see `sweep status {sweep.file}`; `sweep cancel {sweep.file}` stops it)"
        )
    lock.share()
    try:
        return _Pool(sweep, folder, runs, workers or default_workers(), threads, progress, out).run(stop)
    finally:
        lock.release()


class _Pool:
    def __init__(
        self, sweep: Sweep, folder: Path, runs: list[Run], workers: int, threads: int, progress: bool, out: TextIO
    ):
        self.sweep, self.folder, self.threads, self.out = sweep, folder, threads, out
        self.todo = deque(runs)
        self.total = len(runs)
        self.nworkers = max(1, min(workers, len(runs)))
        self.ctx = mp.get_context("spawn")
        self.events = self.ctx.Queue()
        self.report = LocalReport(not_started=[])
        self.slots: list[_Slot] = []
        self.progress = progress
        first = {r.run_id: int(read_status(folder / r.run_id).get("epoch") or 0) for r in runs}
        self.first_epoch = first
        self.epochs_total = sum(max(r.config.epochs - first[r.run_id], 0) for r in runs)
        self.epochs_done = 0
        self.killing = False  # the user asked for the workers to be killed
        self.bar = None

    # -------------------------------------------------------------- loop
    def run(self, stop: StopRequests | None = None) -> LocalReport:
        t0 = time.monotonic()
        self._open_bars()
        handled, last_signal = 0, 0.0
        with StopRequests(POOL_SIGNALS) if stop is None else contextlib.nullcontext(stop) as stop:
            self.slots = [self._start_worker(i) for i in range(self.nworkers)]
            self._record()
            last_refresh = 0.0
            while not all(s.closed for s in self.slots):
                self._handle_events(timeout=0.2)
                if stop.count > handled:
                    handled = stop.count
                    self._stop(handled)
                    last_signal = time.monotonic()
                if handled and time.monotonic() - last_signal > RESIGNAL_S:
                    self._signal_busy(signal.SIGTERM)
                    last_signal = time.monotonic()
                self._reap()
                if time.monotonic() - last_refresh > REFRESH_S:
                    self._refresh()
                    last_refresh = time.monotonic()
            join_workers([s.process for s in self.slots], stop)
        self._close_bars()
        self.report.not_started = [r.run_id for r in self.todo]
        self.report.stopped = self.report.stopped or handled > 0
        self.report.seconds = time.monotonic() - t0
        self._record(ended=True)
        return self.report

    def _start_worker(self, index: int) -> _Slot:
        inbox = self.ctx.Queue()
        p = self.ctx.Process(
            target=_worker_main,
            name=f"sweep-worker-{index}",
            args=(index, inbox, self.events, str(self.folder / LOCK), self.threads, os.getpid()),
        )
        p.start()
        return _Slot(index, p, inbox)

    def _record(self, ended: bool = False) -> None:
        """local.json, what `sweep status` and `sweep cancel` know of the pool (the lock says
        whether it runs); on a full disk it stays as it was."""
        info = {
            "pid": os.getpid(),
            "pid_start": process_start(os.getpid()),
            "sweep": self.sweep.name,
            "workers": [{"pid": s.pid or s.process.pid, "start": s.start} for s in self.slots],
            "runs": self.total,
        }
        if ended:
            info["ended"] = now()
        try:
            write_local(self.folder, info)
        except OSError as e:
            if not schema.no_space(e):
                raise

    def _handle_events(self, timeout: float) -> None:
        drain(self.events, timeout, self._handle)

    def _handle(self, event: tuple) -> None:
        kind, index = event[0], event[1]
        slot = self.slots[index]
        if kind == "ready":
            slot.pid, slot.start = event[2], event[3]
            self._record()
        elif kind == "done":
            _, _, run_id, status, score, error = event
            self._finish(slot, status, score, error)
        self._dispatch(slot)

    def _dispatch(self, slot: _Slot) -> None:
        if slot.closed or slot.run is not None:
            return
        if self.todo and not self.report.stopped:
            run = self.todo.popleft()
            slot.run, slot.started = run, time.monotonic()
            slot.first_epoch = slot.epoch = self.first_epoch[run.run_id]
            slot.last_eval, slot.metrics_mtime = None, 0.0
            slot.inbox.put((run.run_id, run.config, str(self.folder / run.run_id)))
            bar = self._slot_bar(slot)
            if bar is not None:
                bar.reset(total=run.config.epochs)
                bar.bar_format, bar.n = RUN_FORMAT, slot.epoch
                bar.set_description_str(run.run_id, refresh=False)
        else:
            slot.inbox.put(None)
            slot.closed = True

    def _finish(self, slot: _Slot, status: str, score: float | None, error: str | None) -> None:
        run, slot.run = slot.run, None
        if run is None:
            return
        self._read_progress(slot, run)
        self.epochs_done += slot.epoch - slot.first_epoch
        seconds = time.monotonic() - slot.started
        where = self._cell(run)
        if status == "finished":
            self.report.finished.append(run.run_id)
            msg = f"finished {run.run_id}{where}: score {_fmt(score)} ({seconds:.0f} s)"
        elif status == NO_SPACE:
            self.report.interrupted.append(run.run_id)
            msg = f"stopped {run.run_id}{where}: {error}"
            self._out_of_space()
        elif status == "interrupted":
            self.report.interrupted.append(run.run_id)
            msg = f"stopped {run.run_id}{where} at epoch {slot.epoch} ({error or 'checkpoint saved'})"
        else:
            self.report.failed.append(run.run_id)
            st = read_status(self.folder / run.run_id)
            reason = st.get("reason") if st.get("status") == "failed" else error
            tb = st.get("traceback") if st.get("status") == "failed" else None
            msg = f"FAILED {run.run_id}{where}: {reason or error}" + (f" (traceback: {tb})" if tb else "")
        done = len(self.report.finished) + len(self.report.failed) + len(self.report.interrupted)
        self._write(f"[{done}/{self.total}] {msg}")

    def _cell(self, run: Run) -> str:
        fields = [f"{k}={getattr(run.config, k)}" for k in self.sweep.varying if k != "seed"]
        return f" ({', '.join(fields)})" if fields else ""

    def _reap(self) -> None:
        """A worker that died: record its run as failed, start another if runs are left."""
        for i, slot in enumerate(self.slots):
            if slot.process.is_alive() or slot.process.exitcode is None:
                continue
            if slot.run is not None:
                self._handle_events(timeout=0.05)  # its last message may be on its way
            if slot.run is not None:
                self._record_dead(slot)
            if slot.pid is None and not slot.closed:  # died before it was ready: a broken setup
                self._write(f"a worker process died at start (exit code {slot.process.exitcode}); stopping")
                self.report.stopped = True
                for s in self.slots:
                    self._dispatch(s)
            if not slot.closed:
                slot.closed = True
                if self.todo and not self.report.stopped:
                    self.slots[i] = self._start_worker(i)
                    self._record()

    def _record_dead(self, slot: _Slot) -> None:
        """A worker died with a run: killed by the user's stop, the run is interrupted (its
        last checkpoint stays); otherwise (out of memory, killed from outside) it failed."""
        run_dir = self.folder / slot.run.run_id
        st = read_status(run_dir)
        code = slot.process.exitcode
        if self.killing:
            state = "interrupted"
            reason = (
                "killed by a stop request: continues from its last checkpoint"
                if (run_dir / schema.CHECKPOINT).exists()
                else "killed by a stop request before its first checkpoint: starts over"
            )
        else:
            state, reason = "failed", f"the worker process died (exit code {code})"
        if st.get("status") in (None, "running"):
            try:
                schema.write_json(
                    run_dir / schema.STATUS,
                    {
                        "status": state,
                        "reason": reason,
                        "traceback": None,
                        "epoch": st.get("epoch", 0),
                        "score": st.get("score") if state == "interrupted" else None,
                        "updated": now(),
                    },
                )
            except OSError as e:  # a full disk: status reads a running run without a process as stale
                if not schema.no_space(e):
                    raise
        self._finish(slot, state, None, reason)

    def _out_of_space(self) -> None:
        """A run found the disk full: the others would too. Hand out no more runs and stop
        the running ones at the end of their epoch (their checkpoints may fail the same way:
        then they too are interrupted at their last one)."""
        if self.report.no_space is None:
            self.report.no_space = str(schema.mount_point(self.folder))
        if not self.report.stopped:
            self.report.stopped = True
            for s in self.slots:
                self._dispatch(s)
            self._signal_busy(signal.SIGTERM)

    def _stop(self, level: int) -> None:
        """The stop request number `level`; requests that came within one poll count at once,
        so every level first stops the hand-out of runs."""
        busy = [s for s in self.slots if s.run is not None]
        if not self.report.stopped:
            self.report.stopped = True
            for s in self.slots:
                self._dispatch(s)  # idle workers get no more runs
        if level == 1:
            self._write(
                f"stopping: {len(busy)} running run(s) save a checkpoint at the end of their epoch "
                "(Ctrl-C again to stop at once, keeping the last checkpoints)"
            )
            self._signal_busy(signal.SIGTERM)
        elif level < KILL_LEVEL:
            self._write("stopping at once: the runs keep their last checkpoint")
            self._signal_busy(signal.SIGINT)
        elif not self.killing:
            self.killing = True
            self._write("killing the workers: their runs keep their last checkpoint")
            self._signal_busy(signal.SIGKILL)

    def _signal_busy(self, sig: int) -> None:
        for s in self.slots:
            if s.run is not None and s.process.is_alive():
                try:
                    os.kill(s.process.pid, sig)
                except ProcessLookupError:
                    pass

    # -------------------------------------------------------------- progress
    def _open_bars(self) -> None:
        if not self.progress:
            return
        from tqdm import tqdm

        disable = None  # tqdm's choice: off where stderr is no terminal
        self.bar = tqdm(
            total=self.epochs_total,
            desc=f"sweep {self.sweep.name}",
            unit="epoch",
            position=0,
            dynamic_ncols=True,
            disable=disable,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} epochs [{elapsed}<{remaining}]{postfix}",
        )
        self._slot_bars = [
            tqdm(total=1, position=i + 1, leave=False, dynamic_ncols=True, disable=disable, bar_format=IDLE_FORMAT)
            for i in range(self.nworkers)
        ]
        self._postfix()

    def _close_bars(self) -> None:
        if self.bar is None:
            return
        self._refresh()
        for b in self._slot_bars:
            b.close()
        self.bar.close()

    def _read_progress(self, slot: _Slot, run: Run) -> None:
        path = self.folder / run.run_id / schema.METRICS
        try:
            mtime = path.stat().st_mtime
        except FileNotFoundError:
            return
        if mtime == slot.metrics_mtime:
            return
        slot.metrics_mtime = mtime
        try:
            import pyarrow.parquet as pq

            t = pq.read_table(path, columns=["epoch", "eval_return"]).to_pydict()
        except Exception:  # being replaced: next time
            return
        if t["epoch"]:
            slot.epoch = max(slot.epoch, int(t["epoch"][-1]))
        evals = [v for v in t["eval_return"] if v is not None]
        slot.last_eval = evals[-1] if evals else slot.last_eval

    def _refresh(self) -> None:
        for slot in self.slots:
            if slot.run is not None:
                self._read_progress(slot, slot.run)
            bar = self._slot_bar(slot)
            if bar is None:
                continue
            if slot.run is None:
                bar.bar_format = IDLE_FORMAT
                bar.set_description_str("(idle)" if not slot.closed else "", refresh=False)
            else:
                bar.n = slot.epoch
                bar.set_postfix_str(f"eval {_fmt(slot.last_eval)}", refresh=False)
            bar.refresh()
        if self.bar is not None:
            self.bar.n = self.epochs_done + sum(s.epoch - s.first_epoch for s in self.slots if s.run is not None)
            self._postfix()
            self.bar.refresh()

    def _slot_bar(self, slot: _Slot):
        return self._slot_bars[slot.index] if self.bar is not None else None

    def _postfix(self) -> None:
        done = len(self.report.finished)
        extra = f", {len(self.report.failed)} failed" if self.report.failed else ""
        self.bar.set_postfix_str(f"{done}/{self.total} runs done{extra}", refresh=False)

    def _write(self, msg: str) -> None:
        if self.bar is not None:
            from tqdm import tqdm

            tqdm.write(msg, file=self.out)
        else:
            print(msg, file=self.out, flush=True)


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"
