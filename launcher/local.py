"""The local backend: one pool of worker processes that runs a Task, and the grid's task.

A Task is a kind of work: `units` to hand out, one per message to an idle worker, a picklable
`worker` that does one unit in the worker process, and what the parent makes of the
outcome (a line, a progress bar, a record). Two tasks run on the pool: GridTask (here, `sweep
run`: a unit is one run, trained by agents.train) and launcher.tune.local.SearchTask (`sweep
tune`: a unit is a search worker's loop, which pulls trials from the study until it has
them). The pool is tested once with trivial tasks (tests/test_pool.py).

The pool: each worker is a fresh (spawned) Python process in its own process group, so
Ctrl-C (SIGINT), SIGTERM and SIGHUP reach the parent only (agents.stops.StopRequests counts
them), with `threads` torch threads (default 1: two 1-thread runs side by side give more
total throughput than one 2-thread run on a 2-core machine). The parent holds the results
folder's lock shared with its workers (a second pool of the folder is refused: "already
running") and records its processes in local.json for `sweep status` and `sweep cancel`.

Stopping: every stop request makes the parent hand out no more units, however quickly they
come. The first sends SIGTERM to the busy workers: a run stops at the end of the current
epoch and saves its checkpoint. A second sends SIGINT: the epochs are interrupted (the runs
keep their last checkpoint). A third kills the workers (KILL_LEVEL). A worker that dies (a
kill, out of memory) is reported to its task with the unit it had and replaced while units
are left; a unit that raises is reported and the others go on.

The grid: the parent shows one progress bar for the sweep (epochs of the runs to do, ETA,
runs done) above one bar per active run (its epoch and last evaluation return, read from
its metrics file). Every interrupted run continues from its checkpoint at the next `sweep
run`; a run killed by the third Ctrl-C is recorded interrupted too (it continues from its
last checkpoint, or starts over where it had none), never failed. A run that raises is
recorded as failed by train (status.json, traceback.txt); a run whose worker died otherwise
is recorded failed. A full disk stops the hand-out with one line.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import queue
import signal
import socket
import sys
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TextIO

from agents import schema
from agents.stops import POOL_SIGNALS, RUN_SIGNALS, StopRequests

from .fields import run_label
from .results import LocalLock, already_running, now, process_start, read_status, write_local
from .sweepfile import Run, Sweep

NO_SPACE = "no space"  # a grid worker's word for a run interrupted by a full disk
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


# ----------------------------------------------------------------------------- the contract
class Worker:
    """What a worker process does; pickled into every worker, so it holds no parent state."""

    def start(self, index: int, threads: int) -> None:
        """Once, before the first unit (the heavy imports)."""

    def do(self, unit: Any, emit: Callable[[Any], None], stop: StopRequests) -> Any:
        """One unit of work; what it returns goes to Task.done. `emit` sends an event to
        Task.event while it runs; `stop` counts the signals the parent sent this worker."""
        raise NotImplementedError


@contextlib.contextmanager
def output_to(path: Path):
    """The process's stdout and stderr (file descriptors 1 and 2: C libraries' output too)
    appended to `path` while the block runs; left as they are where the log cannot be
    opened (a full disk must not stop the run here: train records it)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        log = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
    except OSError:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    os.dup2(log, 1)
    os.dup2(log, 2)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (log, *saved):
            os.close(fd)


class TorchWorker(Worker):
    def start(self, index: int, threads: int) -> None:
        import torch

        torch.set_num_threads(threads)


class Task:
    """A kind of work for the pool: `units`, handed out one per message to an idle worker
    (the grid: its runs; the search: one "work" unit per worker, a loop that pulls trials
    itself, put back by `died` while the study needs trials), and the parent's hooks. They
    run in the parent; `slot.unit` is the unit in hand while they do (cleared after done,
    raised and died)."""

    name = "worker"  # the worker processes are named f"{name}-{index}"

    def __init__(self, units, worker: Worker):
        self.units: deque = deque(units)  # what is left to hand out
        self.worker = worker

    def handed(self, pool: Pool, slot: Slot) -> None:
        """slot.unit was just handed out."""

    def event(self, pool: Pool, slot: Slot, event: Any) -> None:
        """The unit in hand emitted `event`."""

    def done(self, pool: Pool, slot: Slot, result: Any) -> None:
        """The unit in hand returned `result`."""

    def raised(self, pool: Pool, slot: Slot, error: str, trace: str) -> None:
        """The unit in hand raised (`error`: one line)."""

    def died(self, pool: Pool, slot: Slot, killed: bool) -> None:
        """The worker died with the unit in hand; `killed`: by the user's third stop request."""

    def stopping(self, busy: int) -> str:
        """The line for the first stop request, `busy` workers at work."""
        return f"stopping: {busy} busy worker(s) stop at the end of their epoch (Ctrl-C again to stop at once)"

    def record(self) -> dict:
        """Fields of local.json besides the processes."""
        return {}

    def open(self, pool: Pool) -> None:
        """Before the first worker starts (progress bars)."""

    def refresh(self, pool: Pool) -> None:
        """Every REFRESH_S."""

    def close(self, pool: Pool) -> None:
        """After the last worker ended."""


# ----------------------------------------------------------------------------- the worker process
def worker_main(worker: Worker, index: int, inbox, events, folder: str, threads: int) -> None:
    os.setpgrp()  # the terminal's Ctrl-C goes to the parent only; it decides
    # signals from the parent are counted for the worker's whole life, never lost (train
    # installs its own while it trains, unless it is handed this one)
    stop = StopRequests(RUN_SIGNALS)
    stop.install()
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    LocalLock(Path(folder)).hold_shared()
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    parent = os.getppid()
    worker.start(index, threads)
    events.put(("ready", index, os.getpid(), process_start(os.getpid())))
    while True:
        try:
            unit = inbox.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # the parent died: stop
                return
            continue
        if unit is None:
            return
        try:
            result = worker.do(unit, lambda e: events.put(("event", index, e)), stop)
        except BaseException as e:  # the task's to report; the worker goes on
            events.put(("raised", index, f"{type(e).__name__}: {e}".splitlines()[0], traceback.format_exc()))
        else:
            events.put(("done", index, result))


# ----------------------------------------------------------------------------- the parent
@dataclass
class Slot:
    """One worker process as the parent sees it."""

    index: int
    process: Any
    inbox: Any
    pid: int | None = None
    start: str | None = None
    unit: Any = None  # the unit in hand
    state: Any = None  # the task's, for the unit in hand (a progress bar's numbers, a trial)
    closed: bool = False  # told to exit, or gone


def run_pool(
    task: Task,
    sweep: Sweep,
    folder: Path,
    workers: int,
    threads: int = 1,
    progress: bool = True,
    out: TextIO | None = None,
    stop: StopRequests | None = None,
) -> Pool:
    """Run `task` with up to `workers` processes on the results `folder` of `sweep`; returns
    the pool when every worker ended. `stop`: the caller's StopRequests (requests counted
    before the pool starts stop it at once); without it the pool counts its own."""
    lock = LocalLock(folder)
    if not lock.acquire_exclusive():
        raise already_running(sweep, folder)
    lock.share()
    try:
        pool = Pool(task, sweep, folder, workers, threads, progress, out or sys.stdout)
        pool.run(stop)
        return pool
    finally:
        lock.release()


class Pool:
    def __init__(self, task: Task, sweep: Sweep, folder: Path, workers: int, threads: int, progress: bool, out: TextIO):
        self.task, self.sweep, self.folder = task, sweep, folder
        self.threads, self.progress, self.out = threads, progress, out
        self.nworkers = max(1, min(workers, len(task.units)))
        self.ctx = mp.get_context("spawn")
        self.events = self.ctx.Queue()
        self.slots: list[Slot] = []
        self.stopped = False  # no more units are handed out: a stop request, or the task said so
        self.requests = StopRequests()  # the stop requests, while it runs
        self.killing = False  # the user asked for the workers to be killed
        self.seconds = 0.0

    def run(self, stop: StopRequests | None = None) -> None:
        t0 = time.monotonic()
        self.task.open(self)
        handled, last_signal, last_refresh = 0, 0.0, 0.0
        with StopRequests(POOL_SIGNALS) if stop is None else contextlib.nullcontext(stop) as stop:
            self.requests = stop
            self.slots = [self.start_worker(i) for i in range(self.nworkers)]
            self.record()
            while not all(s.closed for s in self.slots):
                self.handle_events(timeout=0.2)
                if stop.count > handled:
                    handled = stop.count
                    self.stop(handled)
                    last_signal = time.monotonic()
                if handled and time.monotonic() - last_signal > RESIGNAL_S:
                    self.signal_busy(signal.SIGTERM)
                    last_signal = time.monotonic()
                self.reap()
                if time.monotonic() - last_refresh > REFRESH_S:
                    self.task.refresh(self)
                    last_refresh = time.monotonic()
            join_workers([s.process for s in self.slots], stop)
        self.task.close(self)
        self.stopped = self.stopped or handled > 0
        self.seconds = time.monotonic() - t0
        self.record(ended=True)

    def start_worker(self, index: int) -> Slot:
        inbox = self.ctx.Queue()
        p = self.ctx.Process(
            target=worker_main,
            name=f"{self.task.name}-{index}",
            args=(self.task.worker, index, inbox, self.events, str(self.folder), self.threads),
        )
        p.start()
        return Slot(index, p, inbox)

    def record(self, ended: bool = False) -> None:
        """local.json, what `sweep status` and `sweep cancel` know of the pool (the lock says
        whether it runs); on a full disk it stays as it was."""
        info = {
            "pid": os.getpid(),
            "pid_start": process_start(os.getpid()),
            "sweep": self.sweep.name,
            **self.task.record(),
            "workers": [{"pid": s.pid or s.process.pid, "start": s.start} for s in self.slots if not s.closed],
        }
        if ended:
            info["ended"] = now()
        try:
            write_local(self.folder, info)
        except OSError as e:
            if not schema.no_space(e):
                raise

    def handle_events(self, timeout: float) -> None:
        """Wait up to `timeout` for one event from the workers, then handle it and every
        event already queued behind it."""
        try:
            event = self.events.get(timeout=timeout)
        except queue.Empty:
            return
        while True:
            self.handle(event)
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                return

    def handle(self, event: tuple) -> None:
        kind, slot = event[0], self.slots[event[1]]
        if kind == "ready":
            slot.pid, slot.start = event[2], event[3]
            self.record()
        elif kind == "event":
            self.task.event(self, slot, event[2])
            return
        elif kind == "done":
            self.task.done(self, slot, event[2])
            slot.unit = slot.state = None
        elif kind == "raised":
            self.task.raised(self, slot, event[2], event[3])
            slot.unit = slot.state = None
        self.dispatch(slot)

    def dispatch(self, slot: Slot) -> None:
        """An idle worker gets the next unit, or is told to exit when none is left or the
        pool stops."""
        if slot.closed or slot.unit is not None:
            return
        # a request not handled yet stops the hand-out too (one that came before the start)
        if self.task.units and not (self.stopped or self.requests.requested):
            slot.unit = self.task.units.popleft()
            slot.inbox.put(slot.unit)
            self.task.handed(self, slot)
        else:
            slot.inbox.put(None)
            slot.closed = True

    def reap(self) -> None:
        """A worker that died: its task hears of the unit it had, and another starts while
        units are left."""
        for i, slot in enumerate(self.slots):
            if slot.closed or slot.process.exitcode is None:
                continue
            self.handle_events(timeout=0.05)  # its last messages may be on their way
            if slot.closed:  # it had been told to exit
                continue
            if slot.unit is not None:
                self.task.died(self, slot, self.killing)
                slot.unit = slot.state = None
            slot.closed = True
            if slot.pid is None:  # died before it was ready: a broken setup
                self.write(f"a worker process died at start (exit code {slot.process.exitcode}); stopping")
                self.halt()
            elif self.task.units and not self.stopped:
                self.slots[i] = self.start_worker(i)
            self.record()

    def halt(self) -> None:
        """Hand out no more units and stop the busy workers at the end of their epoch (the
        task found the others would fail too: a full disk, a broken study)."""
        if not self.stopped:
            self.stopped = True
            for s in self.slots:
                self.dispatch(s)
            self.signal_busy(signal.SIGTERM)

    def stop(self, level: int) -> None:
        """The stop request number `level`; requests that came within one poll count at once,
        so every level first stops the hand-out."""
        busy = sum(1 for s in self.slots if s.unit is not None)
        self.stopped = True
        for s in self.slots:
            self.dispatch(s)  # idle workers get no more units
        if level == 1:
            self.write(self.task.stopping(busy))
            self.signal_busy(signal.SIGTERM)
        elif level < KILL_LEVEL:
            self.write("stopping at once: the runs keep their last checkpoint")
            self.signal_busy(signal.SIGINT)
        elif not self.killing:
            self.killing = True
            self.write("killing the workers: their runs keep their last checkpoint")
            self.signal_busy(signal.SIGKILL)

    def signal_busy(self, sig: int) -> None:
        for s in self.slots:
            if s.unit is not None and s.process.is_alive():
                try:
                    os.kill(s.process.pid, sig)
                except ProcessLookupError:
                    pass

    def write(self, msg: str) -> None:
        if self.progress:  # above the progress bars
            from tqdm import tqdm

            tqdm.write(msg, file=self.out)
        else:
            print(msg, file=self.out, flush=True)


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


# ----------------------------------------------------------------------------- the grid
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
    done or the sweep was stopped (`stop`: see run_pool)."""
    task = GridTask(sweep, folder, runs)
    pool = run_pool(task, sweep, folder, workers or default_workers(), threads, progress, out, stop)
    task.report.not_started = [r.run_id for r in task.units]
    task.report.stopped, task.report.seconds = pool.stopped, pool.seconds
    return task.report


class GridWorker(TorchWorker):
    def __init__(self, folder: Path, varying: tuple[str, ...]):
        self.folder, self.varying = folder, varying

    def do(self, unit: Run, emit, stop) -> tuple[str, float | None, str | None]:
        """Train the run: (its status, its score, why it stopped)."""
        from agents.rundir import NoSpaceLeft
        from agents.train import train

        run_dir = self.folder / unit.run_id
        with output_to(run_dir / schema.RUN_LOG):
            print(f"{now()} {unit.run_id}: pid {os.getpid()} on {socket.gethostname()} trains it", flush=True)
            try:
                status = train(unit.config, run_dir, progress=False, label=run_label(unit.config, self.varying))
            except NoSpaceLeft as e:
                return NO_SPACE, None, str(e)
            except KeyboardInterrupt:
                print(f"{now()} {unit.run_id}: interrupted", flush=True)
                return "interrupted", None, None
            except BaseException:
                traceback.print_exc()  # the worker reports it to the parent too (Task.raised)
                raise
            print(f"{now()} {unit.run_id}: {status['status']} at epoch {status['epoch']}", flush=True)
        return status["status"], status.get("score"), None


@dataclass
class RunProgress:
    """A run in hand, as its bar shows it."""

    started: float
    first_epoch: int
    epoch: int
    last_eval: float | None = None
    metrics_mtime: float = 0.0


class GridTask(Task):
    name = "sweep-worker"

    def __init__(self, sweep: Sweep, folder: Path, runs: list[Run]):
        super().__init__(runs, GridWorker(folder, sweep.varying))
        self.sweep, self.folder = sweep, folder
        self.total = len(runs)
        self.report = LocalReport()
        self.first_epoch = {r.run_id: int(read_status(folder / r.run_id).get("epoch") or 0) for r in runs}
        self.epochs_total = sum(max(r.config.epochs - self.first_epoch[r.run_id], 0) for r in runs)
        self.epochs_done = 0
        self.bar = None
        self.slot_bars: list = []

    def record(self) -> dict:
        return {"runs": self.total}

    def stopping(self, busy: int) -> str:
        return (
            f"stopping: {busy} running run(s) save a checkpoint at the end of their epoch "
            "(Ctrl-C again to stop at once, keeping the last checkpoints)"
        )

    def handed(self, pool: Pool, slot: Slot) -> None:
        run = slot.unit
        first = self.first_epoch[run.run_id]
        slot.state = RunProgress(time.monotonic(), first, first)
        if self.bar is not None:
            bar = self.slot_bars[slot.index]
            bar.reset(total=run.config.epochs)
            bar.bar_format, bar.n = RUN_FORMAT, first
            bar.set_description_str(run.run_id, refresh=False)

    def done(self, pool: Pool, slot: Slot, result) -> None:
        status, score, error = result
        self.finish(pool, slot, status, score, error)

    def raised(self, pool: Pool, slot: Slot, error: str, trace: str) -> None:
        self.finish(pool, slot, "failed", None, error)  # recorded by train in the run dir (but before it starts)

    def died(self, pool: Pool, slot: Slot, killed: bool) -> None:
        """Killed by the user's stop, the run is interrupted (its last checkpoint stays);
        otherwise (out of memory, killed from outside) it failed."""
        run_dir = self.folder / slot.unit.run_id
        st = read_status(run_dir)
        if killed:
            state = "interrupted"
            reason = (
                "killed by a stop request: continues from its last checkpoint"
                if (run_dir / schema.CHECKPOINT).exists()
                else "killed by a stop request before its first checkpoint: starts over"
            )
        else:
            state, reason = "failed", f"the worker process died (exit code {slot.process.exitcode})"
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
        self.finish(pool, slot, state, None, reason)

    def finish(self, pool: Pool, slot: Slot, status: str, score: float | None, error: str | None) -> None:
        """One line for the run in hand, and its place in the report."""
        run, progress = slot.unit, slot.state
        self.read_progress(progress, run)
        self.epochs_done += progress.epoch - progress.first_epoch
        seconds = time.monotonic() - progress.started
        where = self.cell(run)
        if status == "finished":
            self.report.finished.append(run.run_id)
            msg = f"finished {run.run_id}{where}: score {fmt(score)} ({seconds:.0f} s)"
        elif status == NO_SPACE:
            self.report.interrupted.append(run.run_id)
            msg = f"stopped {run.run_id}{where}: {error}"
            # the other runs would find the disk full too (their checkpoints may fail the
            # same way: then they too are interrupted at their last one)
            if self.report.no_space is None:
                self.report.no_space = str(schema.mount_point(self.folder))
            pool.halt()
        elif status == "interrupted":
            self.report.interrupted.append(run.run_id)
            msg = f"stopped {run.run_id}{where} at epoch {progress.epoch} ({error or 'checkpoint saved'})"
        else:
            self.report.failed.append(run.run_id)
            st = read_status(self.folder / run.run_id)
            reason = st.get("reason") if st.get("status") == "failed" else error
            tb = st.get("traceback") if st.get("status") == "failed" else None
            msg = f"FAILED {run.run_id}{where}: {reason or error}" + (f" (traceback: {tb})" if tb else "")
        done = len(self.report.finished) + len(self.report.failed) + len(self.report.interrupted)
        pool.write(f"[{done}/{self.total}] {msg}")

    def cell(self, run: Run) -> str:
        fields = [f"{k}={getattr(run.config, k)}" for k in self.sweep.varying if k != "seed" and hasattr(run.config, k)]
        return f" ({', '.join(fields)})" if fields else ""

    # -------------------------------------------------------------- progress
    def open(self, pool: Pool) -> None:
        if not pool.progress:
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
        self.slot_bars = [
            tqdm(total=1, position=i + 1, leave=False, dynamic_ncols=True, disable=disable, bar_format=IDLE_FORMAT)
            for i in range(pool.nworkers)
        ]
        self.postfix()

    def close(self, pool: Pool) -> None:
        if self.bar is None:
            return
        self.refresh(pool)
        for b in self.slot_bars:
            b.close()
        self.bar.close()

    def read_progress(self, progress: RunProgress, run: Run) -> None:
        path = self.folder / run.run_id / schema.METRICS
        try:
            mtime = path.stat().st_mtime
        except FileNotFoundError:
            return
        if mtime == progress.metrics_mtime:
            return
        progress.metrics_mtime = mtime
        try:
            import pyarrow.parquet as pq

            t = pq.read_table(path, columns=["epoch", "eval_return"]).to_pydict()
        except Exception:  # being replaced: next time
            return
        if t["epoch"]:
            progress.epoch = max(progress.epoch, int(t["epoch"][-1]))
        evals = [v for v in t["eval_return"] if v is not None]
        progress.last_eval = evals[-1] if evals else progress.last_eval

    def refresh(self, pool: Pool) -> None:
        busy = [s for s in pool.slots if s.unit is not None]
        for slot in busy:
            self.read_progress(slot.state, slot.unit)
        if self.bar is None:
            return
        for slot in pool.slots:
            bar = self.slot_bars[slot.index]
            if slot.unit is None:
                bar.bar_format = IDLE_FORMAT
                bar.set_description_str("(idle)" if not slot.closed else "", refresh=False)
            else:
                bar.n = slot.state.epoch
                bar.set_postfix_str(f"eval {fmt(slot.state.last_eval)}", refresh=False)
            bar.refresh()
        self.bar.n = self.epochs_done + sum(s.state.epoch - s.state.first_epoch for s in busy)
        self.postfix()
        self.bar.refresh()

    def postfix(self) -> None:
        done = len(self.report.finished)
        extra = f", {len(self.report.failed)} failed" if self.report.failed else ""
        self.bar.set_postfix_str(f"{done}/{self.total} runs done{extra}", refresh=False)


def fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"
