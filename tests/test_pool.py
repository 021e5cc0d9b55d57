"""The local pool (launcher.local), once, with trivial tasks (tests/pool_tasks.py): stop
levels, a dying worker, a raising unit, a second pool of the same folder. The end-to-end
tests of its two tasks are in test_launcher.py (the grid) and test_tune.py (the search)."""

import io
import signal
from types import SimpleNamespace

import pytest
from pool_tasks import Recorder

from agents.stops import StopRequests
from launcher.local import run_pool
from launcher.results import LOCK, LocalLock, local_sweep_running
from launcher.sweepfile import SweepError

SWEEP = SimpleNamespace(name="trivial", file="trivial.toml")  # what the pool reads of a sweep


def run(task, folder, workers=1, stop=None):
    out = io.StringIO()
    pool = run_pool(task, SWEEP, folder, workers, progress=False, out=out, stop=stop or task.stop)
    return pool, out.getvalue()


def test_every_unit_is_done_and_the_workers_end(tmp_path):
    units = [("sleep", 0.01) for _ in range(5)]
    task = Recorder(units, StopRequests())
    pool, out = run(task, tmp_path, workers=2)
    assert [r for _, r in task.of("done")] == units and not pool.stopped and out == ""
    assert all(s.closed and not s.process.is_alive() for s in pool.slots)
    assert not local_sweep_running(tmp_path) and (tmp_path / LOCK).exists()


def test_a_raising_unit_is_reported_and_the_others_go_on(tmp_path):
    task = Recorder([("sleep", 0), ("raise", "boom\nsecond line"), ("sleep", 0)], StopRequests())
    pool, _ = run(task, tmp_path)
    assert task.of("raised") == [(("raise", "boom\nsecond line"), "ValueError: boom")]
    assert [u for u, _ in task.of("done")] == [("sleep", 0), ("sleep", 0)] and not pool.stopped
    assert task.of("died") == []  # the same worker went on


def test_a_worker_that_dies_is_replaced_and_its_unit_reported(tmp_path):
    task = Recorder([("die", None), ("sleep", 0), ("sleep", 0)], StopRequests())
    pool, _ = run(task, tmp_path)
    assert task.of("died") == [(("die", None), -signal.SIGKILL, False)]
    assert len(task.of("done")) == 2 and not pool.stopped


@pytest.mark.parametrize(
    "presses, wait_for, line, ended",
    [
        (1, 1, "stopping: 1 busy worker(s)", ("done", ("wait", 1), (1, signal.SIGTERM))),
        (2, 1, "stopping at once", ("done", ("wait", 1), (1, signal.SIGINT))),  # within one poll: level 2 at once
        (3, None, "killing the workers", ("died", ("wait", None), -signal.SIGKILL, True)),
    ],
    ids=["once", "quick-double", "three-times"],
)
def test_every_stop_level_stops_the_hand_out(tmp_path, presses, wait_for, line, ended):
    """The first request SIGTERMs the busy workers, the second SIGINTs them, the third kills
    them; at every level the units left are never handed out."""
    task = Recorder([("wait", wait_for), ("sleep", 0), ("sleep", 0)], StopRequests(), presses=presses)
    pool, out = run(task, tmp_path)
    assert pool.stopped and line in out
    assert task.of("handed") == [(("wait", wait_for),)] and len(task.units) == 2
    assert [e for e in task.log if e[0] in ("done", "raised", "died")] == [ended]


def test_stop_requests_apart_escalate_one_level_each(tmp_path):
    stop = StopRequests()
    task = Recorder([("wait", None), ("sleep", 0)], stop, presses=3, gap_s=1.0)  # each seen in its own poll
    pool, out = run(task, tmp_path)
    lines = out.splitlines()
    assert [x.split(":")[0] for x in lines] == ["stopping", "stopping at once", "killing the workers"], out
    assert task.of("died") == [(("wait", None), -signal.SIGKILL, True)] and len(task.units) == 1


def test_a_request_before_the_pool_starts_hands_out_nothing(tmp_path):
    stop = StopRequests()
    stop.request()
    task = Recorder([("sleep", 0)], stop)
    pool, _ = run(task, tmp_path)
    assert pool.stopped and task.log == [] and len(task.units) == 1


def test_a_second_pool_of_the_same_folder_is_refused(tmp_path):
    running = LocalLock(tmp_path)
    running.hold_shared()  # as the processes of a running pool do
    try:
        with pytest.raises(SweepError, match="a local sweep of 'trivial' is already running"):
            run(Recorder([("sleep", 0)], StopRequests()), tmp_path)
    finally:
        running.release()
