"""The one stop type: stop requests (signals) counted. A run (agents.train) ends at the end
of its epoch once one came; a pool of workers (launcher.local) stops handing out work and
escalates with their count; a search worker (launcher.tune) and a SLURM job note them
between runs. Nothing here imports torch, so a pool's parent holds one without importing
the training code."""

from __future__ import annotations

import signal
import threading

# SLURM sends SIGUSR2 before a time limit and at a preemption (the sweep's [slurm] signal)
RUN_SIGNALS = (signal.SIGTERM, signal.SIGINT) + ((signal.SIGUSR2,) if hasattr(signal, "SIGUSR2") else ())
# what a terminal or `sweep cancel` sends to the parent of a pool
POOL_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopRequests:
    """Signals counted, never lost: `count` of them came, the last was `signal`, and
    `requested` once one did (or `request()` was called).

    interrupt: while true, a SIGINT after an earlier request raises KeyboardInterrupt (the
    second Ctrl-C of a run trained alone stops the epoch at once); otherwise every signal
    is only counted (a pool acts on the count; a worker whose parent decides).
    linger: for the `sweep` commands: once a request was counted, the block's end leaves
    the signals ignored rather than restoring the previous handlers, since the process only
    shuts down from there and a Ctrl-C held down must not end in a traceback. Library
    callers (a notebook) get their handlers back.

    Used as a context (handlers installed for the block, on the main thread only: signals
    reach no other) or installed for good (`install`, a worker process's whole life)."""

    def __init__(self, signals: tuple[int, ...] = RUN_SIGNALS, interrupt: bool = False, linger: bool = False):
        self.signals, self.interrupt, self.linger = signals, interrupt, linger
        self.count = 0
        self.signal: int | None = None
        self.previous: dict = {}

    @property
    def requested(self) -> bool:
        return self.count > 0

    def request(self, signum: int | None = None) -> None:
        self.count += 1
        self.signal = signum

    def _handle(self, signum, frame) -> None:
        if signum == signal.SIGINT and self.interrupt and self.requested:
            raise KeyboardInterrupt
        self.request(signum)

    def install(self) -> None:
        if threading.current_thread() is threading.main_thread():
            self.previous = {s: signal.signal(s, self._handle) for s in self.signals}

    def __enter__(self) -> "StopRequests":
        self.install()
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self.previous.items():
            signal.signal(s, signal.SIG_IGN if self.linger and self.requested else h)
        self.previous = {}
