"""`sweep tune`: the [tune] section (every bad input: one clear error naming the file and the
field), a tiny study to completion on the local backend (trial values, the runs seen by
status, report's loader and the manifest), the grid sampler reproducing a [grid], a study
interrupted (Ctrl-C) and continued from its checkpoints, a worker killed mid-trial whose
trial is marked failed and retried once, and a tiny study on the real SLURM cluster
(skipped where sbatch is absent or no slurmctld answers)."""

import os
import signal
import statistics
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from agents import schema
from agents.stops import StopRequests
from calls import count_calls
from launcher import SweepError, load_sweep, status, status_text
from launcher.cli import main as sweep
from launcher.tune import book, storage, worker
from launcher.tune import tune, trials, trials_text, wait
from slurm_cluster import needs_slurm
from stops import press_ctrl_c, start
import tiny_run

SPACE = """[tune.space]
delta = { low = 0.1, high = 1000, log = true }
beta_ub = { low = 0, high = 64 }
"""


def tune_file(
    path: Path,
    name: str,
    tune_table: str,
    space: str = SPACE,
    epochs: int = 4,
    eval_interval: int = 2,
    checkpoint_interval: int = 0,
    extra: str = "",
) -> Path:
    base = tiny_run.base_toml(
        algorithm="ngoac", epochs=epochs, eval_interval=eval_interval, checkpoint_interval=checkpoint_interval
    )
    path.write_text(
        f'name = "{name}"\ndescription = "a tiny study"\n[base]\n{base}\n[tune]\n{tune_table}\n{space}\n{extra}\n'
    )
    return path


def metrics(run_dir) -> pd.DataFrame:
    return pd.read_parquet(Path(run_dir) / schema.METRICS)


def by_number(table: pd.DataFrame) -> dict:
    return {int(r.number): r for r in table.itertuples()}


# ----------------------------------------------------------------------------- bad input
BAD = {  # name: ([tune] table, [tune.space] and what follows, what the one error must say)
    "unknown key": ("trials = 3\ntrails = 3", SPACE, ["tune", "'trails'", "did you mean 'trials'"]),
    "seed is ambiguous": ("trials = 3\nseed = 1", SPACE, ["'seed'", "sampler_seed", "seeds"]),
    "unknown sampler": ("trials = 3\nsampler = 'tpee'", SPACE, ["tune.sampler", "'tpee'", "did you mean 'tpe'"]),
    "zero trials": ("trials = 0", SPACE, ["tune.trials = 0", ">= 1"]),
    "trials not a number": ("trials = 'ten'", SPACE, ["tune.trials = 'ten'", "integer"]),
    "no trials": ("seeds = 1", SPACE, ["tune.trials", "missing"]),
    "zero seeds": ("trials = 3\nseeds = 0", SPACE, ["tune.seeds = 0", "at least one seed"]),
    "bad direction": ("trials = 3\ndirection = 'max'", SPACE, ["tune.direction", "'max'", "maximize"]),
    "bad storage": ("trials = 3\nstorage = 'sqlite.db'", SPACE, ["tune.storage", "'sqlite.db'", "RDB URL"]),
    "low above high": (
        "trials = 3",
        "[tune.space]\ndelta = { low = 10, high = 1 }",
        ["tune.space.delta", "low = 10", "below high = 1"],
    ),
    "log with low 0": (
        "trials = 3",
        "[tune.space]\nbeta_ub = { low = 0, high = 64, log = true }",
        ["tune.space.beta_ub.low", "log range needs low > 0"],
    ),
    "delta bound <= 0": (
        "trials = 3",
        "[tune.space]\ndelta = { low = 0, high = 10 }",
        ["tune.space.delta.low", "'delta'", "0.0", "> 0"],
    ),
    "beta_ub bound < 0": (
        "trials = 3",
        "[tune.space]\nbeta_ub = { low = -1, high = 8 }",
        ["tune.space.beta_ub.low", "'beta_ub'", ">= 0"],
    ),
    "lambda bound < 0": (
        "trials = 3",
        "[tune.space]\nlambda = { low = -0.5, high = 1 }",
        ["tune.space.lambda.low", "'lambda_'", ">= 0"],
    ),
    "unknown field": (
        "trials = 3",
        "[tune.space]\ndetla = { low = 1, high = 10 }",
        ["tune.space", "'detla'", "did you mean 'delta'"],
    ),
    "unknown param key": (
        "trials = 3",
        "[tune.space]\ndelta = { low = 1, hihg = 10 }",
        ["tune.space.delta", "'hihg'", "did you mean 'high'"],
    ),
    "float bounds of an int field": (
        "trials = 3",
        "[tune.space]\nn_mc = { low = 1.5, high = 8 }",
        ["tune.space.n_mc.low", "1.5", "integer"],
    ),
    "range of a string field": (
        "trials = 3",
        "[tune.space]\nalgorithm = { low = 1, high = 2 }",
        ["tune.space.algorithm", "choices"],
    ),
    "bad choice": (
        "trials = 3",
        "[tune.space]\nalgorithm = { choices = ['oac', 'ngoak'] }",
        ["tune.space.algorithm.choices[1]", "'ngoak'", "did you mean 'ngoac'"],
    ),
    "repeated choice": ("trials = 3", "[tune.space]\nn_mc = [8, 8]", ["tune.space.n_mc[1]", "twice"]),
    "a list field": ("trials = 3", "[tune.space]\nhidden = { choices = [16, 32] }", ["'hidden'", "cannot be searched"]),
    "seeds in the space": ("trials = 3", "[tune.space]\nseeds = [1, 2]", ["tune.space", "'seeds'", "not a parameter"]),
    "fixed value in the space": ("trials = 3", "[tune.space]\ndelta = 3", ["tune.space.delta = 3", "[base]"]),
    "empty space": ("trials = 3", "[tune.space]", ["tune.space is empty"]),
    "no space": ("trials = 3", "", ["no [tune.space]"]),
    "log and step": (
        "trials = 3",
        "[tune.space]\ndelta = { low = 1, high = 9, log = true, step = 2 }",
        ["tune.space.delta", "log and step"],
    ),
    "step not dividing": (
        "trials = 3",
        "[tune.space]\nbeta_ub = { low = 0, high = 10, step = 3 }",
        ["tune.space.beta_ub", "multiple of step"],
    ),
    "a bound breaks a joint rule": (
        "trials = 3",
        "[tune.space]\nbatch_size = { low = 32, high = 4096 }",
        ["tune.space.batch_size.high", "4096", "buffer_size = 2000"],
    ),
    "a corner is no valid run": (
        "trials = 3",
        "[tune.space]\nbatch_size = { low = 32, high = 1024 }\nbuffer_size = { low = 512, high = 4096 }",
        ["tune.space: the trial batch_size=1024, buffer_size=512", "larger than the replay"],
    ),
    "grid larger than trials": (
        "trials = 5\nsampler = 'grid'",
        "[tune.space]\ndelta = [1, 10]\nbeta_ub = [0, 4]",
        ["tune.trials = 5", "only 4 points"],
    ),
    "grid table with tpe": ("trials = 3", "[grid]\ndelta = [1, 10]", ["[grid]", "grid sampler", "[tune.space]"]),
    "grid and space": ("sampler = 'grid'", "[tune.space]\ndelta = [1]\n[grid]\nbeta_ub = [0]", ["both give the grid"]),
    "sub-grids": ("sampler = 'grid'", "[[grid]]\ndelta = [1]\n[[grid]]\ndelta = [2]", ["single [grid]"]),
    "grid seeds and tune seeds": (
        "sampler = 'grid'\nseeds = 2",
        "[grid]\ndelta = [1, 10]\nseeds = 2",
        ["tune.seeds and grid.seeds"],
    ),
    "grid space as ranges": (
        "sampler = 'grid'",
        "[tune.space]\ndelta = { low = 1, high = 10 }",
        ["tune.space.delta", "lists of values"],
    ),
    "bad grid value": ("sampler = 'grid'", "[grid]\ndelta = [1, 0]", ["grid.delta[1]", "'delta'", "> 0"]),
    "enqueued point outside": (
        "trials = 3\nenqueue = [{ delta = 2000, beta_ub = 4 }]",
        SPACE,
        ["tune.enqueue[0].delta", "2000", "outside the range"],
    ),
    "enqueued point partial": (
        "trials = 3\nenqueue = [{ delta = 10 }]",
        SPACE,
        ["tune.enqueue[0]", "'beta_ub'", "every parameter"],
    ),
    "startup with grid": (
        "sampler = 'grid'\nstartup_trials = 3",
        "[grid]\ndelta = [1, 10]",
        ["tune.startup_trials", "tpe and cmaes"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_tune_section_gives_one_clear_error_and_launches_nothing(case, tmp_path, capsys):
    table, space, expected = BAD[case]
    path = tune_file(tmp_path / "bad.toml", "bad", table, space)
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    msg = str(e.value)
    assert msg.startswith(str(path)), msg
    for part in expected:
        assert part in msg, (part, msg)
    assert "\n" not in msg
    results = tmp_path / "results"
    assert sweep(["tune", str(path), "--results", str(results)]) == 2
    assert capsys.readouterr().err.strip() == f"sweep tune: {msg}"
    assert not results.exists()


def test_seeds_in_base_are_refused_and_a_grid_file_is_no_tune_file(tmp_path, capsys):
    path = tmp_path / "b.toml"
    path.write_text('name = "b"\n[base]\nseeds = 2\n[tune]\ntrials = 2\n' + SPACE)
    with pytest.raises(SweepError, match=r"b.toml: base: 'seeds': the seeds of a tune sweep are \[tune\] seeds"):
        load_sweep(path)
    grid = tmp_path / "g.toml"
    grid.write_text('name = "g"\n[grid]\nseeds = 1\n')
    assert sweep(["tune", str(grid), "--results", str(tmp_path / "r")]) == 2
    assert "no [tune] section" in capsys.readouterr().err
    tuned = tune_file(tmp_path / "t.toml", "t", "trials = 2")
    assert sweep(["run", str(tuned), "--results", str(tmp_path / "r")]) == 2
    assert "a [tune] sweep" in capsys.readouterr().err and not (tmp_path / "r").exists()


def test_cmaes_needs_its_package_and_says_so_before_anything_runs(tmp_path):
    pytest.importorskip("optuna")
    import importlib.util

    if importlib.util.find_spec("cmaes") is not None:
        pytest.skip("cmaes is installed here")
    s = load_sweep(tune_file(tmp_path / "c.toml", "c", "trials = 2\nsampler = 'cmaes'"))
    with pytest.raises(SweepError, match=r"c.toml: tune.sampler = 'cmaes' needs the Python package cmaes"):
        tune(s, results=tmp_path / "results", progress=False)
    assert not (tmp_path / "results").exists()


def test_the_space_becomes_optuna_distributions(tmp_path):
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    s = load_sweep(
        tune_file(
            tmp_path / "d.toml",
            "d",
            "trials = 4\nseeds = [3, 5]",
            SPACE + "n_mc = { choices = [8, 16] }\nreptrick_steps = { low = 1, high = 3 }\n"
            "lambda = { low = 0.01, high = 10, log = true }\n",
        )
    )
    d = s.tune.distributions()
    assert d["delta"] == FloatDistribution(0.1, 1000.0, log=True) and d["beta_ub"] == FloatDistribution(0.0, 64.0)
    assert d["n_mc"] == CategoricalDistribution([8, 16]) and d["reptrick_steps"] == IntDistribution(1, 3)
    assert d["lambda_"] == FloatDistribution(0.01, 10.0, log=True)  # `lambda` names the field lambda_
    assert s.tune.seeds == (3, 5) and s.runs == ()  # nothing known before the trials
    cfg = s.tune.config({"delta": 2.0, "beta_ub": 1.5, "n_mc": 16, "reptrick_steps": 2, "lambda_": 0.5}, 5)
    assert (cfg.delta, cfg.beta_ub, cfg.n_mc, cfg.seed, cfg.num_envs, cfg.preset) == (2.0, 1.5, 16, 5, 4, "laptop")


# ----------------------------------------------------------------------------- a tiny study, locally
@pytest.fixture(scope="module")
def study_done(tmp_path_factory):
    """3 TPE trials x 2 seeds with 2 local workers, the thesis's best pair enqueued first."""
    base = tmp_path_factory.mktemp("tune")
    path = tune_file(base / "tiny.toml", "tiny", "trials = 3\nseeds = 2\nenqueue = [{ delta = 10, beta_ub = 64 }]")
    s = load_sweep(path)
    t0 = time.monotonic()
    summary = tune(s, "local", workers=2, results=base / "results", progress=False)
    return s, base / "results", summary, time.monotonic() - t0


def test_a_tiny_study_runs_to_completion_locally(study_done):
    s, results, summary, seconds = study_done
    folder = results / "tiny"
    assert summary.complete == 3 and summary.failed == summary.not_results == summary.running == summary.waiting == 0
    assert sorted(summary.local.complete) == [0, 1, 2] and not summary.local.stopped
    table = trials(s, results)
    assert list(table["state"]) == ["COMPLETE"] * 3
    first = table.iloc[0]
    assert (first["delta"], first["beta_ub"]) == (10.0, 64.0)  # the enqueued point is the first trial
    assert len({(r.delta, r.beta_ub) for r in table.itertuples()}) == 3
    for row in table.itertuples():  # a trial's value: the mean score of its seeds' runs
        assert len(row.runs) == 2
        scores = [schema.read_json(folder / rid / schema.STATUS)["score"] for rid in row.runs]
        assert row.value == pytest.approx(statistics.fmean(scores))
        configs = [schema.read_json(folder / rid / schema.CONFIG)["config"] for rid in row.runs]
        assert [c["seed"] for c in configs] == [0, 1]
        assert all(
            c["delta"] == pytest.approx(row.delta) and c["beta_ub"] == pytest.approx(row.beta_ub) for c in configs
        )
        assert list(metrics(folder / row.runs[0])["epoch"]) == [1, 2, 3, 4]
    best = table.loc[table["value"].idxmax()]
    assert summary.best["number"] == best["number"] and summary.best["run_ids"] == best["runs"]
    assert (folder / storage.STUDY_JOURNAL).is_file()


def test_the_trials_runs_are_ordinary_runs_of_the_sweep(study_done, capsys):
    s, results, summary, _ = study_done
    folder = results / "tiny"
    run_ids = [rid for runs in trials(s, results)["runs"] for rid in runs]
    manifest = schema.read_json(folder / schema.SWEEP_MANIFEST)
    assert sorted(r["run_id"] for r in manifest["runs"]) == sorted(run_ids) and manifest["name"] == "tiny"
    table = status(s, results)
    assert sorted(table["run_id"]) == sorted(run_ids) and set(table["state"]) == {"finished"}
    assert {"delta", "beta_ub", "seed"} <= set(table.columns)
    text = status_text(s, results)
    assert "6 runs: 6 finished" in text and "study tiny (tpe sampler, 3 trials" in text and "3 complete" in text
    assert "best: trial" in text
    assert sweep(["status", str(s.file), "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert "COMPLETE" in out and "number" in out
    from analysis.load import load

    res = load(folder)
    assert sorted(res.runs["run_id"]) == sorted(run_ids) and set(res.runs["status"]) == {"finished"}


def test_tuning_again_continues_the_study_and_runs_nothing_when_it_is_done(study_done, capsys):
    s, results, _, _ = study_done
    stamps = {p: p.stat().st_mtime_ns for p in (results / "tiny").rglob("status.json")}
    assert sweep(["tune", str(s.file), "--results", str(results), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "the study has its 3 trials" in out and "best: trial" in out and "importance:" in out
    assert stamps == {p: p.stat().st_mtime_ns for p in (results / "tiny").rglob("status.json")}
    assert len(trials(s, results)) == 3


def test_a_lost_sweep_json_of_a_study_is_restored_by_sweep_adopt_from_its_trials(study_done, tmp_path, capsys):
    import shutil

    s, results, _, _ = study_done
    copy = tmp_path / "results"
    shutil.copytree(results, copy)
    (copy / "tiny" / schema.SWEEP_MANIFEST).unlink()
    assert sweep(["tune", str(s.file), "--results", str(copy), "--no-progress"]) == 2
    assert f"`sweep adopt {s.file} --results {copy}`" in capsys.readouterr().err
    stamps = {p: p.stat().st_mtime_ns for p in (copy / "tiny").rglob("status.json")}
    assert sweep(["adopt", str(s.file), "--results", str(copy)]) == 0
    assert "6 run folders are its runs and are kept" in capsys.readouterr().out
    run_ids = sorted(rid for runs in trials(s, copy)["runs"] for rid in runs)
    assert sorted(r["run_id"] for r in schema.read_json(copy / "tiny" / schema.SWEEP_MANIFEST)["runs"]) == run_ids
    assert "6 runs: 6 finished" in status_text(s, copy)
    assert sweep(["tune", str(s.file), "--results", str(copy), "--no-progress"]) == 0
    assert "the study has its 3 trials" in capsys.readouterr().out
    assert stamps == {p: p.stat().st_mtime_ns for p in (copy / "tiny").rglob("status.json")}


def test_a_torn_study_journal_is_set_aside_and_the_search_continues_with_every_finished_trial(
    study_done, tmp_path, capsys
):
    """A worker killed (or a disk filled) mid-append leaves the journal's last record cut short.
    Optuna skips a torn last line on read, but its next append glues a record onto it, and the
    journal is unreadable from then on (a JSONDecodeError out of `sweep tune`; optuna/optuna#5138).
    `sweep tune` finds it before appending, keeps a copy of it in _damaged/, continues from its
    intact records, and the trial whose last record was torn gets its value again from its runs,
    which are not trained again."""
    import shutil

    s, results, _, _ = study_done
    copy = tmp_path / "results"
    shutil.copytree(results, copy)
    journal = copy / "tiny" / storage.STUDY_JOURNAL
    torn = journal.read_bytes()[:-7]
    journal.write_bytes(torn)
    stamps = {p: p.stat().st_mtime_ns for p in (copy / "tiny").rglob("metrics.parquet")}
    assert "its end is torn" in status_text(s, copy) and journal.read_bytes() == torn  # status only reads
    assert sweep(["tune", str(s.file), "--results", str(copy), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "study.journal: its last record is torn" in out and "_damaged/study.journal-" in out
    (aside,) = (copy / "tiny" / "_damaged").glob("study.journal-*")
    assert aside.read_bytes() == torn  # set aside as it was, nothing lost
    before, after = trials(s, results), trials(s, copy)
    complete = after[after["state"] == "COMPLETE"]
    assert sorted(map(tuple, complete["runs"])) == sorted(map(tuple, before["runs"]))
    assert sorted(complete["value"]) == pytest.approx(sorted(before["value"]))
    assert stamps == {p: p.stat().st_mtime_ns for p in (copy / "tiny").rglob("metrics.parquet")}  # no run retrained
    assert sweep(["tune", str(s.file), "--results", str(copy), "--no-progress"]) == 0  # readable from then on
    assert "the study has its 3 trials" in capsys.readouterr().out and "its end is torn" not in status_text(s, copy)


def test_repair_journal_keeps_the_intact_records_before_the_first_bad_one(tmp_path):
    journal = tmp_path / "tiny" / storage.STUDY_JOURNAL
    journal.parent.mkdir()
    good = b'{"op_code": 0, "worker_id": "a"}\n{"op_code": 4, "worker_id": "a"}\n'
    journal.write_bytes(good)
    assert storage.intact_records(good) == len(good) and storage.repair_journal(journal) is None
    garbled = good + b'{"op_code": 5, "wor{"op_code": 6}\n{"op_code": 7}\n'  # a torn record glued to the next
    journal.write_bytes(garbled)
    said = storage.repair_journal(journal)
    assert "a record does not parse" in said and "after 2 intact records" in said
    assert journal.read_bytes() == good
    (aside,) = (tmp_path / "tiny" / "_damaged").glob("study.journal-*")
    assert aside.read_bytes() == garbled
    assert not (tmp_path / "tiny" / (storage.STUDY_JOURNAL + ".lock")).exists()  # Optuna's lock released


def test_the_grid_sampler_reproduces_a_grid(tmp_path):
    grid = "delta = [0.1, 10]\nbeta_ub = [0, 8]\nseeds = 1\n"
    as_tune = tune_file(tmp_path / "g.toml", "g", 'sampler = "grid"', space=f"[grid]\n{grid}")
    as_grid = tmp_path / "grid.toml"
    as_grid.write_text(
        f'name = "grid"\n[base]\n{tiny_run.base_toml(algorithm="ngoac", epochs=4, eval_interval=2)}\n[grid]\n{grid}'
    )
    s, g = load_sweep(as_tune), load_sweep(as_grid)
    assert s.tune.trials == 4 and s.tune.seeds == (0,)
    assert sorted(r.run_id for r in s.runs) == sorted(r.run_id for r in g.runs)  # known before any trial
    same = tune_file(
        tmp_path / "g2.toml", "g2", 'sampler = "grid"', space="[tune.space]\ndelta = [0.1, 10]\nbeta_ub = [0, 8]"
    )
    assert sorted(r.run_id for r in load_sweep(same).runs) == sorted(r.run_id for r in g.runs)
    summary = tune(s, workers=2, results=tmp_path / "results", progress=False)
    assert summary.complete == 4
    table = trials(s, results=tmp_path / "results")
    assert sorted(zip(table["delta"], table["beta_ub"])) == [(0.1, 0.0), (0.1, 8.0), (10.0, 0.0), (10.0, 8.0)]
    assert sorted(rid for runs in table["runs"] for rid in runs) == sorted(r.run_id for r in g.runs)
    assert set(status(s, tmp_path / "results")["state"]) == {"finished"}


def test_the_grid_sampler_covers_its_grid_once_though_a_trial_was_interrupted(tmp_path):
    s = load_sweep(
        tune_file(
            tmp_path / "gi.toml", "gi", 'sampler = "grid"', space="[tune.space]\ndelta = [0.1, 10]\nbeta_ub = [0, 8]"
        )
    )
    folder = tmp_path / "results" / "gi"
    study = book.start(s, folder)
    dists, here, rep, events = s.tune.distributions(), book.Identity.here("test"), worker.WorkerReport(), []
    while (got := worker.ask_trial(study, s, folder, here, dists)) != "done":  # the worker loop, without training
        trial, runs = got
        if trial.number == 0:
            worker.finish_trial(study, s, folder, trial, "interrupted", None, runs[0].run_id, rep, events.append)
        else:
            worker.finish_trial(study, s, folder, trial, "complete", 1.0, [1.0], rep, events.append)
    t = study.get_trials()
    assert len(t) == 5 and t[0].state.name == "FAIL" and t[1].user_attrs["continues"] == 0
    assert t[1].params == t[0].params and events[0]["event"] == "interrupted" and events[0]["by"] == 1
    done = sorted((x.params["delta"], x.params["beta_ub"]) for x in t if x.state.name == "COMPLETE")
    assert done == [(0.1, 0.0), (0.1, 8.0), (10.0, 0.0), (10.0, 8.0)]  # every point once
    assert book.counted(t) == 4


def test_a_trial_marked_failed_while_its_worker_tells_it_stays_failed(tmp_path, monkeypatch):
    from optuna.trial import TrialState

    s = load_sweep(tune_file(tmp_path / "race.toml", "race", "trials = 2"))
    folder = tmp_path / "results" / "race"
    study = book.start(s, folder)
    trial = study.ask(s.tune.distributions())

    def judged_dead_meanwhile(*args):  # another process's recover, between tell's check and its write
        study.storage.set_trial_state_values(study.trial_id(trial.number), TrialState.FAIL)

    monkeypatch.setattr(study.sampler, "after_trial", judged_dead_meanwhile)
    rep, events = worker.WorkerReport(), []
    worker.finish_trial(study, s, folder, trial, "complete", 1.0, [1.0], rep, events.append)
    assert study.get_trials()[0].state.name == "FAIL" and rep.lost == [0] and events[0]["event"] == "lost"


# ----------------------------------------------------------------------------- interrupted, dead workers
def start_tune(path: Path, results: Path) -> subprocess.Popen:
    return start("tune", path, results)


def wait_for_running_epoch(s, results: Path, epoch: int, proc=None, timeout: float = 60) -> pd.Series:
    """The first run that is running at `epoch` or later; fails if the local tune process
    `proc` ends first, or after `timeout` seconds."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        table = status(s, results)
        running = table[(table["state"] == "running") & (table["epoch"] >= epoch)]
        if len(running):
            return running.iloc[0]
        if proc is not None:
            assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.2)
    raise AssertionError(f"no run got to epoch {epoch}:\n{status_text(s, results)}")


def test_a_study_interrupted_by_ctrl_c_continues_its_trial_from_the_checkpoints(tmp_path):
    path = tune_file(tmp_path / "i.toml", "i", "trials = 2", epochs=150, eval_interval=5)
    s = load_sweep(path)
    results = tmp_path / "results"
    proc = start_tune(path, results)
    row = wait_for_running_epoch(s, results, 10, proc)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 3
    out = proc.stdout.read()
    assert "stopping" in out and f"continue with `sweep tune {path}" in out and "trial 0 stopped" in out
    t = by_number(trials(s, results))
    assert t[0].state == "FAIL" and t[0].note == "interrupted: continued by 1"
    assert (
        t[1].state == "WAITING"
        and t[1].note == "continues 0"
        and (t[1].delta, t[1].beta_ub) == (t[0].delta, t[0].beta_ub)
    )
    (cut,) = status(s, results).itertuples()
    assert cut.run_id == row["run_id"] and cut.state == "interrupted" and 10 <= cut.epoch < 150
    before = metrics(cut.run_dir)

    summary = tune(s, workers=1, results=results, progress=False)
    assert summary.local.complete == [1, 2] and summary.complete == 2 and summary.not_results == 1
    t = by_number(trials(s, results))
    assert [t[i].state for i in range(3)] == ["FAIL", "COMPLETE", "COMPLETE"]
    assert t[1].runs == [cut.run_id] and summary.best["number"] in (1, 2)  # never the interrupted one
    after = metrics(cut.run_dir)
    assert list(after["epoch"]) == list(range(1, 151))  # no epoch missing or repeated
    kept = before[before["epoch"] <= cut.epoch]  # continued, not started over
    assert after.head(len(kept))["wall_seconds"].tolist() == kept["wall_seconds"].tolist()


@pytest.mark.parametrize("signals", [2, 3], ids=["double", "triple"])
def test_quick_repeated_ctrl_c_stops_the_study_handing_out_trials(tmp_path, signals):
    """Signals 10 ms apart (within one poll of the pool) still stop the study: no trial
    starts after them and no traceback is printed."""
    path = tune_file(tmp_path / "q.toml", "q", "trials = 3", epochs=400, eval_interval=5)
    s = load_sweep(path)
    results = tmp_path / "results"
    proc = start_tune(path, results)
    wait_for_running_epoch(s, results, 5, proc)
    press_ctrl_c(proc, signals)
    assert proc.returncode == 3
    assert len(status(s, results)) == 1  # one trial's run, none after the stop
    assert {t.state for t in trials(s, results).itertuples()} <= {"FAIL", "WAITING"}  # interrupted, to continue


def test_a_killed_worker_gets_its_trial_failed_and_retried_once(tmp_path):
    path = tune_file(tmp_path / "k.toml", "k", "trials = 1", epochs=150, eval_interval=5, checkpoint_interval=10)
    s = load_sweep(path)
    results = tmp_path / "results"
    proc = start_tune(path, results)
    row = wait_for_running_epoch(s, results, 15, proc)
    (pool_worker,) = schema.read_json(results / "k" / "local.json")["workers"]
    os.kill(pool_worker["pid"], signal.SIGKILL)  # e.g. the kernel's out-of-memory killer
    assert proc.wait(timeout=90) == 0
    out = proc.stdout.read()
    assert "local worker 0 died (exit code -9) in trial 0" in out and "retried as trial 1" in out
    t = by_number(trials(s, results))
    assert t[0].state == "FAIL" and t[0].note == "worker died: retried as 1"
    assert t[1].state == "COMPLETE" and t[1].note == "retry of 0" and t[1].runs == t[0].runs == [row["run_id"]]
    log = metrics(row["run_dir"])
    assert list(log["epoch"]) == list(range(1, 151))  # the retry continued from the last checkpoint
    assert status(s, results)["state"].tolist() == ["finished"]


def dead_worker() -> dict:
    """A worker record of a process that is gone."""
    p = subprocess.Popen(["true"])
    p.wait()
    return {
        "host": book.Identity.here().host,
        "pid": p.pid,
        "start": "gone",
        "job_id": None,
        "restart": 0,
        "label": "local worker 9",
    }


def test_a_search_has_a_search_plan_and_status_reads_its_study_once(tmp_path, monkeypatch):
    import launcher.api
    from launcher.plans import plan_of
    from launcher.tune.plan import SearchPlan

    s = load_sweep(tune_file(tmp_path / "once.toml", "once", "trials = 2"))
    folder = tmp_path / "results" / "once"
    book.start(s, folder)
    assert isinstance(plan_of(s), SearchPlan)
    owners = count_calls(monkeypatch, launcher.api, "check_owner")
    opens = count_calls(monkeypatch, storage, "open_storage")
    for read in (status_text, launcher.api.plan_text):
        owners.clear()
        opens.clear()
        assert "study once" in read(s, tmp_path / "results")  # the trials' text, from the same read
        assert (len(owners), len(opens)) == (1, 1), read.__name__
    opens.clear()  # a worker: the study read once gives its sampler's seed, then its trials
    worker.work(s, folder, book.Identity.here("test"), StopRequests(()), lambda e: None, should_stop=lambda: True)
    assert len(opens) == 1


def test_a_dead_workers_trial_is_retried_exactly_once(tmp_path):
    s = load_sweep(tune_file(tmp_path / "r.toml", "r", "trials = 2"))
    folder = tmp_path / "results" / "r"
    study = book.start(s, folder)
    dists = s.tune.distributions()
    here = book.Identity.here("test")
    first = study.ask(dists)
    first.set_user_attr("worker", dead_worker())
    alive = study.ask(dists)
    alive.set_user_attr("worker", here.attr())  # this process: alive
    (e,) = book.recover(study, s, folder, here)
    assert (e["trial"], e["action"], e["by"]) == (0, "retried", 2)
    assert book.recover(study, s, folder, here) == []  # found once, retried once
    t = study.get_trials()
    assert [x.state.name for x in t] == ["FAIL", "RUNNING", "WAITING"]
    assert t[2].user_attrs == {"retry_of": 0} and t[2].system_attrs["fixed_params"] == first.params
    assert book.counted(t) == 2  # the dead trial is no result; its retry counts instead

    retry = study.ask(dists)  # the retry: same params; its worker dies too
    assert retry.number == 2 and retry.params == first.params
    retry.set_user_attr("worker", dead_worker())
    run = storage.spec_of(s).runs(retry.params)[0]
    retry.set_user_attr("run_ids", [run.run_id])
    (folder / run.run_id).mkdir()
    schema.write_json(folder / run.run_id / schema.STATUS, {"status": "running", "epoch": 3})
    (e,) = book.recover(study, s, folder, here)
    assert (e["trial"], e["action"], e["retry_of"]) == (2, "not retried", 0)
    t = study.get_trials()
    assert [x.state.name for x in t] == ["FAIL", "RUNNING", "FAIL"] and book.counted(t) == 1  # a new trial fills it
    st = schema.read_json(folder / run.run_id / schema.STATUS)
    assert st["status"] == "failed" and "not retried again" in st["reason"]
    assert "worker died: not retried" in trials_text(s, tmp_path / "results")


def test_which_workers_are_gone():
    here = book.Identity("node1", os.getpid(), book.process_start(os.getpid()), "50_1", 2, "job 50_1")
    me = here.attr()
    assert book.worker_gone(me, here, {}) is False
    assert book.worker_gone({**me, "restart": 1}, here, {}) is True  # an earlier attempt of this job
    other = {**me, "job_id": "50_2", "host": "node2"}
    assert book.worker_gone(other, here, {"50_2": "PENDING"}) is True  # requeued: no process runs it
    assert book.worker_gone(other, here, {"50_2": "FAILED"}) is True
    assert book.worker_gone(other, here, {}) is None  # SLURM does not say
    assert book.worker_gone(other, here, {"50_2": "UNKNOWN"}) is None
    assert book.worker_gone({**other, "job_id": None}, here, {}) is None  # another host: cannot tell
    assert book.worker_gone({**me, "job_id": None, "pid": dead_worker()["pid"], "start": "x"}, here, {}) is True


# ----------------------------------------------------------------------------- the real SLURM cluster


@needs_slurm
def test_a_tiny_study_runs_to_completion_on_slurm(tmp_path):
    path = tune_file(tmp_path / "st.toml", "st", "trials = 3\nseeds = 1", extra="[slurm]\ntime_min = 5")
    s = load_sweep(path)
    results = tmp_path / "results"
    summary = tune(s, "slurm", workers=2, results=results)
    sub = summary.submission
    assert sub and sorted(sub["jobs"]) == ["tune-worker-0", "tune-worker-1"]
    table = wait(s, results, poll_s=1, timeout_s=150)
    assert list(table["state"]) == ["COMPLETE"] * 3, status_text(s, results)
    assert set(table["worker"]) <= {f"job {j}" for j in sub["jobs"].values()}
    runs = status(s, results)
    assert list(runs["state"]) == ["finished"] * 3 and set(runs["job_id"]) <= set(sub["jobs"].values())
    expected = f"SLURM workers: job array(s) {sub['array_id']}: 2 COMPLETED"
    deadline = time.monotonic() + 30  # sacct settles a moment after squeue lets the jobs go
    while expected not in (text := status_text(s, results)) and time.monotonic() < deadline:
        time.sleep(1)
    assert expected in text and "3 complete" in text, text
    logs = "".join(p.read_text() for p in (results / "st" / ".submitit").rglob("*_log.out"))
    assert logs.count(": value ") == 3
    again = tune(s, "slurm", results=results)  # the study has its trials: nothing submitted
    assert again.submission is None and "has its 3 trials" in again.note


@needs_slurm
def test_on_slurm_a_cancelled_trial_continues_and_a_killed_workers_trial_is_retried(tmp_path):
    from launcher import cancel

    path = tune_file(
        tmp_path / "sk.toml",
        "sk",
        "trials = 1",
        epochs=1000,
        eval_interval=5,
        checkpoint_interval=10,
        extra="[slurm]\ntime_min = 5",
    )
    s = load_sweep(path)
    results = tmp_path / "results"
    first = tune(s, "slurm", workers=1, results=results).submission
    cut = wait_for_running_epoch(s, results, 10, timeout=90)
    assert cancel(s, results)  # SIGTERM: the run saves a checkpoint; the job is not requeued
    wait(s, results, poll_s=0.5, timeout_s=60)
    t = by_number(trials(s, results))
    assert t[0].state == "FAIL" and t[0].note == "interrupted: continued by 1" and t[1].state == "WAITING"
    log = slurm_log(results / "sk", first)
    assert "trial 0 stopped" in log and "the sweep was cancelled: not requeued" in log

    second = tune(s, "slurm", results=results).submission  # the continuation runs in a new worker
    assert second and second["array_id"] != first["array_id"]
    row = wait_for_running_epoch(s, results, int(cut["epoch"]) + 30, timeout=90)
    assert row["run_id"] == cut["run_id"]
    running = study_of(s, results).get_trials()[1]
    assert running.state.name == "RUNNING" and running.user_attrs["worker"]["job_id"] in second["jobs"].values()
    os.kill(running.user_attrs["worker"]["pid"], signal.SIGKILL)  # the job's worker dies (out of memory, say)
    wait(s, results, poll_s=0.5, timeout_s=60)
    assert by_number(trials(s, results))[1].state == "RUNNING"  # what a dead worker leaves

    third = tune(s, "slurm", results=results)  # finds the dead worker's trial: failed, retried once
    assert [(e["trial"], e["action"], e["by"]) for e in third.recovered] == [(1, "retried", 2)]
    table = wait(s, results, poll_s=0.5, timeout_s=90)
    t = by_number(table)
    assert [t[i].state for i in range(3)] == ["FAIL", "FAIL", "COMPLETE"], status_text(s, results)
    assert t[1].note == "continues 0; worker died: retried as 2" and t[2].note == "retry of 1"
    assert t[0].runs == t[1].runs == t[2].runs == [cut["run_id"]]
    assert list(metrics(cut["run_dir"])["epoch"]) == list(range(1, 1001))  # one run, continued twice
    assert tune_summary_of(s, results).complete == 1


def slurm_log(folder: Path, submission: dict) -> str:
    from launcher.slurm import job_log

    return "".join(job_log(folder, j, "out").read_text() for j in submission["jobs"].values())


def tune_summary_of(s, results):
    from launcher.tune import tune_summary

    return tune_summary(s, results)


def study_of(s, results):
    return storage.load_study(s, results / s.name, create=False)


def test_optuna_dashboard_reads_the_study_journal(study_done):
    """`optuna-dashboard results/<name>/study.journal` (docs/search.md): its WSGI app, given the
    journal's path as the command line gives it, lists the study and its trials."""
    import io
    import json

    optuna_dashboard = pytest.importorskip("optuna_dashboard", reason="optuna-dashboard is not installed")
    s, results, summary, _ = study_done
    journal = results / s.name / "study.journal"
    app = optuna_dashboard.wsgi(str(journal))

    def get(path: str):
        status = []
        environ = {
            "REQUEST_METHOD": "GET",
            "PATH_INFO": path,
            "QUERY_STRING": "",
            "SERVER_NAME": "test",
            "SERVER_PORT": "80",
            "wsgi.input": io.BytesIO(),
            "wsgi.url_scheme": "http",
            "wsgi.errors": io.StringIO(),
        }
        body = b"".join(app(environ, lambda code, headers, exc_info=None: status.append(code)))
        assert status[0].startswith("200"), status
        return json.loads(body)

    (study,) = [x for x in get("/api/studies")["study_summaries"] if x["study_name"] == s.name]
    trials = get(f"/api/studies/{study['study_id']}")["trials"]
    assert len(trials) == 3 and {t["state"] for t in trials} == {"Complete"}
