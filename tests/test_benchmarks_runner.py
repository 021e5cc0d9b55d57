"""The benchmark runner (tests/benchmarks/run_all.py), on a fake benchmark: a --quick smoke
run must never overwrite the measured BENCHMARKS.md; the SB3 comparison's reading of few seeds;
and the time-share benchmark's clock, which counts each moment once, in its innermost phase (a
compiled run's first update apart)."""

import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "benchmarks"))
import ant_reference  # noqa: E402
import bench_time_shares  # noqa: E402
import run_all  # noqa: E402

FAKE = """\
import argparse
p = argparse.ArgumentParser()
p.add_argument("--markdown")
p.add_argument("--quick", action="store_true")
a = p.parse_args()
open(a.markdown, "w").write("## 1. Fake\\n\\n" + ("smoke" if a.quick else "measured") + "\\n")
"""


@pytest.fixture
def fake_suite(tmp_path, monkeypatch):
    (tmp_path / "fake.py").write_text(FAKE)
    out = tmp_path / "BENCHMARKS.md"
    out.write_text("# Benchmarks\n\n## 1. Fake\n\nmeasured before\n")
    monkeypatch.setattr(run_all, "HERE", tmp_path)
    monkeypatch.setattr(run_all, "BENCHMARKS", {"fake": ("fake.py", "## 1.")})
    monkeypatch.setattr(run_all, "OUT", out)
    return out


def test_a_quick_run_leaves_the_measured_file_alone(fake_suite, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["run_all.py", "--quick"])
    run_all.main()
    assert fake_suite.read_text() == "# Benchmarks\n\n## 1. Fake\n\nmeasured before\n"
    wrote = Path(capsys.readouterr().out.strip().splitlines()[-1].removeprefix("wrote "))
    assert wrote != fake_suite and "smoke" in wrote.read_text()


def test_a_measured_run_writes_its_sections(fake_suite, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["run_all.py"])
    run_all.main()
    assert "measured\n" in fake_suite.read_text() and "measured before" not in fake_suite.read_text()


def test_the_phase_clock_counts_each_moment_once_in_its_innermost_phase(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(bench_time_shares.time, "perf_counter", lambda: now[0])

    def spend(seconds, then=None):
        now[0] += seconds
        if then is not None:
            then()
        now[0] += seconds

    clock = bench_time_shares.PhaseClock()
    step = clock.wrap("physics", lambda: spend(1.0))
    update = clock.wrap("updates", lambda: spend(2.0, then=step))  # 4 s of its own around 2 s of physics
    evaluate = clock.wrap("evaluation", lambda: spend(3.0, then=step))  # physics inside counts as evaluation
    now[0] += 0.5
    update()
    evaluate()
    clock.stop()
    assert clock.seconds == dict(
        setup=0.0, physics=2.0, exploration=0.0, updates=4.0, compile=0.0, evaluation=8.0, writes=0.0, other=0.5
    )


def test_a_compiled_runs_first_update_is_counted_as_compiling_and_the_others_as_updates(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(bench_time_shares.time, "perf_counter", lambda: now[0])
    clock = bench_time_shares.PhaseClock()

    def update(learner):  # a learner's first update takes 10 s, any other 1 s
        now[0] += 1.0 if learner.updated else 10.0
        learner.updated = True

    timed = clock.wrap(bench_time_shares.update_phases(), update)
    compiled = SimpleNamespace(cfg=SimpleNamespace(compile=True), updated=False)
    for _ in range(3):
        timed(compiled)
    eager = SimpleNamespace(cfg=SimpleNamespace(compile=False), updated=False)
    timed(eager)  # eager updates never compile, the first included
    clock.stop()
    assert (clock.seconds["compile"], clock.seconds["updates"]) == (10.0, 12.0)


def test_the_sb3_comparison_gives_each_sides_mean_their_ratio_and_whether_the_seeds_overlap():
    rows = [["ours", 0, 100.0, 10.0], ["ours", 1, 300.0, 20.0], ["SB3", 0, 200.0, 30.0], ["SB3", 1, 600.0, 50.0]]
    text = ant_reference.side_by_side(rows, {"last": 2, "after": 3})
    assert "(2 a side)" in text
    assert "last: ours 200, SB3 400, 0.50x (the seeds overlap)" in text
    assert "after: ours 15, SB3 40, 0.38x (every seed of ours below every seed of SB3's)" in text
    assert ant_reference.side_by_side(rows[:2], {"last": 2}) == ""  # nothing to compare with


def test_the_sb3_verdict_on_speed_per_step_is_the_ratios_reading_against_a_tenth():
    def rows(ours, sb3):
        return [["ours", i, v] for i, v in enumerate(ours)] + [["SB3", i, v] for i, v in enumerate(sb3)]

    same = ant_reference.speed_verdict(rows([400, 401, 399], [400, 402, 398]), 2)
    assert "1.00x [" in same and "**ours learns Ant as fast per step as SB3's** (within a tenth)" in same
    slower = ant_reference.speed_verdict(rows([300, 301, 299], [400, 402, 398]), 2)
    assert "0.75x [" in slower and "**ours learns Ant slower per step than SB3's**" in slower
    noisy = ant_reference.speed_verdict(rows([406, 300, 500], [437, 300, 560]), 2)
    assert "not settled by these seeds" in noisy and "unpaired" in noisy
    assert ant_reference.speed_verdict(rows([400], [400, 402]), 2) == ""  # one seed: no interval
