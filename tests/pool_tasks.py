"""Trivial tasks for the pool (launcher.local), importable by its spawned workers (the spawn
start method hands them the parent's sys.path, tests/ included). No torch."""

import os
import signal
import threading
import time

from launcher.local import Task, Worker


class TrivialWorker(Worker):
    """A unit is (what, arg): ("sleep", seconds) returns the unit; ("raise", text) raises;
    ("die", None) kills its process; ("wait", n) emits "started", then returns (the stop
    requests it saw, the last signal) once `n` came (n=None: never, as a run that ignores them)."""

    def do(self, unit, emit, stop):
        what, arg = unit
        if what == "sleep":
            time.sleep(arg)
            return unit
        if what == "raise":
            raise ValueError(arg)
        if what == "die":
            os.kill(os.getpid(), signal.SIGKILL)
        emit("started")
        while arg is None or stop.count < arg:
            time.sleep(0.01)
        return stop.count, stop.signal


class Recorder(Task):
    """Logs what the pool tells it, in order; presses: stop requests the parent gets (within
    one poll: at once) when a unit emits "started", or (gap_s > 0) that far apart."""

    name = "trivial-worker"

    def __init__(self, units, stop=None, presses: int = 0, gap_s: float = 0.0):
        super().__init__(units, TrivialWorker())
        self.stop, self.presses, self.gap_s = stop, presses, gap_s
        self.log: list[tuple] = []

    def handed(self, pool, slot):
        self.log.append(("handed", slot.unit))

    def event(self, pool, slot, event):
        self.log.append(("event", slot.unit, event))
        if event == "started" and self.presses:
            if self.gap_s:
                threading.Thread(target=self.press, args=(self.presses,), daemon=True).start()
            else:  # here, between two polls of the pool
                self.press(self.presses)
            self.presses = 0

    def press(self, times: int) -> None:
        for _ in range(times):
            self.stop.request()
            time.sleep(self.gap_s)

    def done(self, pool, slot, result):
        self.log.append(("done", slot.unit, result))

    def raised(self, pool, slot, error, trace):
        self.log.append(("raised", slot.unit, error))

    def died(self, pool, slot, killed):
        self.log.append(("died", slot.unit, slot.process.exitcode, killed))

    def of(self, kind: str) -> list[tuple]:
        return [entry[1:] for entry in self.log if entry[0] == kind]
