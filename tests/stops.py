"""Stop requests as a user sends them to a `sweep run` or `sweep tune` process."""

import signal
import subprocess
import sys
from pathlib import Path
import time

from agents.stops import StopRequests


def start(command: str, path: Path, results: Path) -> subprocess.Popen:
    """`sweep COMMAND FILE` (run or tune) with one local worker, its output to a pipe."""
    return subprocess.Popen(
        [sys.executable, "-m", "launcher.cli", command, str(path), "--results", str(results), "--workers", "1"]
        + ["--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def press_ctrl_c(proc: subprocess.Popen, times: int, gap_s: float = 0.01, held: bool = False) -> str:
    """SIGINT `times` times, `gap_s` apart (10 ms: within one poll of the pool), and with
    `held` on every 50 ms until the process exits (a Ctrl-C held down). Returns what the
    process printed, after checking that none of it is a traceback."""
    for _ in range(times):
        proc.send_signal(signal.SIGINT)
        time.sleep(gap_s)
    while held and proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
    proc.wait(timeout=60)
    out = proc.stdout.read()
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    return out


class StopAfter(StopRequests):
    """Stop requests as train reads them (once per epoch): none for `epochs` epochs, then one."""

    def __init__(self, epochs: int):
        super().__init__()
        self.left = epochs

    @property
    def requested(self) -> bool:
        self.left -= 1
        return self.left < 0
