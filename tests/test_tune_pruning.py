"""Pruning in `sweep tune`: [tune] pruner, checked before anything runs; trials pruned on
their evaluations as they are written (runs stopped at the end of their epoch, recorded
pruned, the study's trials PRUNED); a search with a clearly bad region prunes there and
still finds the good one."""

from pathlib import Path

import pandas as pd
import pytest

from launcher import SweepError, load_sweep
from launcher.cli import main as sweep
import tiny_run

SPACE = """[tune.space]
delta = { low = 0.1, high = 1000, log = true }
beta_ub = { low = 0, high = 64 }
"""


def tune_file(path: Path, tune_table: str, space: str = SPACE, name: str = "pruned", **base) -> Path:
    fields = dict(algorithm="oac", epochs=8, eval_interval=2, checkpoint_interval=0, **base)
    path.write_text(f'name = "{name}"\n[base]\n{tiny_run.base_toml(**fields)}\n[tune]\n{tune_table}\n{space}\n')
    return path


# ----------------------------------------------------------------------------- bad input
BAD = {  # name: ([tune] table, [tune.space], what the one error must say)
    "unknown pruner": ('trials = 3\npruner = "medain"', SPACE, ["tune.pruner = 'medain'", "did you mean 'median'"]),
    "no name": ("trials = 3\npruner = { n_startup_trials = 2 }", SPACE, ["tune.pruner: no name", "median"]),
    "unknown argument": (
        'trials = 3\npruner = { name = "median", n_startup_trial = 2 }',
        SPACE,
        ["tune.pruner.n_startup_trial", "did you mean 'n_startup_trials'", "n_warmup_steps"],
    ),
    "another pruner's argument": (
        'trials = 3\npruner = { name = "median", p_threshold = 0.1 }',
        SPACE,
        ["tune.pruner.p_threshold", "the median pruner takes n_startup_trials"],
    ),
    "negative warm-up": (
        'trials = 3\npruner = { name = "median", n_warmup_steps = -1 }',
        SPACE,
        ["tune.pruner.n_warmup_steps = -1", "an integer >= 0"],
    ),
    "p above 1": (
        'trials = 3\npruner = { name = "wilcoxon", p_threshold = 1.5 }',
        SPACE,
        ["tune.pruner.p_threshold = 1.5", "between 0 and 1"],
    ),
    "reduction factor 1": (
        'trials = 3\npruner = { name = "hyperband", reduction_factor = 1 }',
        SPACE,
        ["tune.pruner.reduction_factor = 1", ">= 2"],
    ),
    "epochs searched": (
        'trials = 3\npruner = "median"',
        SPACE + "epochs = { choices = [4, 8] }\n",
        ["tune.pruner = 'median' with epochs in the space", "set epochs in [base]"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_pruner_gives_one_clear_error_and_launches_nothing(case, tmp_path, capsys):
    table, space, expected = BAD[case]
    path = tune_file(tmp_path / "bad.toml", table, space)
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    msg = str(e.value)
    assert msg.startswith(str(path)) and "\n" not in msg, msg
    for part in expected:
        assert part in msg, (part, msg)
    results = tmp_path / "results"
    assert sweep(["tune", str(path), "--results", str(results)]) == 2
    assert capsys.readouterr().err.strip() == f"sweep tune: {msg}"
    assert not results.exists()


def test_the_pruner_and_its_arguments_are_read_and_none_is_the_default(tmp_path):
    plain = load_sweep(tune_file(tmp_path / "plain.toml", "trials = 3")).tune
    assert plain.pruner == "none" and plain.pruner_options == () and "pruner" not in plain.describe()
    table = (
        'trials = 3\nseeds = 2\npruner = { name = "successive_halving", min_resource = "auto", reduction_factor = 3 }'
    )
    spec = load_sweep(tune_file(tmp_path / "sh.toml", table)).tune
    assert spec.pruner == "successive_halving"
    assert dict(spec.pruner_options) == {"min_resource": "auto", "reduction_factor": 3}
    assert "successive_halving pruner" in spec.describe() and spec.trial_steps == 2 * 8


# ----------------------------------------------------------------------------- a search that prunes
def landscape(self) -> float:
    """An evaluation with a clearly bad region: delta > 1 learns 100 times slower. In place
    of agents.train's evaluation (the training itself is real), so that which trials the
    pruner must stop is known."""
    return float(self.epoch * (100.0 if self.cfg.delta <= 1 else 1.0) + self.cfg.seed)


def search(tmp_path, monkeypatch, pruner: str, trials: int = 8):
    """A TPE search over delta x beta_ub whose first two trials are good points, in this
    process (the worker loop of one local worker): the sweep, its folder, the worker's events."""
    from agents.stops import StopRequests
    from agents.train import Training
    from launcher.tune import book, worker

    monkeypatch.setattr(Training, "evaluate", landscape)
    table = (
        f"trials = {trials}\nseeds = 2\nstartup_trials = 2\npruner = {pruner}\n"
        "enqueue = [{ delta = 0.1, beta_ub = 4 }, { delta = 0.5, beta_ub = 16 }]"
    )
    s = load_sweep(tune_file(tmp_path / "search.toml", table))
    folder = tmp_path / "results" / s.name
    book.start(s, folder)
    events = []
    rep = worker.work(s, folder, book.Identity.here("test"), StopRequests(()), events.append)
    assert rep.done and not rep.failed and not rep.interrupted
    return s, folder, events


def test_the_median_pruner_stops_the_bad_region_at_its_first_evaluation_and_keeps_the_good(tmp_path, monkeypatch):
    from agents import schema
    from launcher.tune import trials

    s, folder, events = search(tmp_path, monkeypatch, '{ name = "median", n_startup_trials = 2 }')
    table = trials(s, tmp_path / "results")
    bad, good = table[table["delta"] > 1], table[table["delta"] <= 1]
    assert len(bad) >= 2 and len(good) >= 2  # the search visits both regions
    assert set(bad["state"]) == {"PRUNED"} and set(good["state"]) == {"COMPLETE"}
    assert set(good["value"]) == {500.5}  # mean over seeds 0, 1 of the mean of 200, 400, 600, 800 (+ seed)
    assert [e["trial"] for e in events if e["event"] == "pruned"] == sorted(bad["number"])
    for t in bad.itertuples():
        first, second = (folder / rid for rid in t.runs)
        st = schema.read_json(first / schema.STATUS)
        assert (st["status"], st["epoch"], st["score"]) == ("pruned", 2, None)  # at its first evaluation
        assert "median pruner at epoch 2" in st["reason"] and len(pd.read_parquet(first / schema.METRICS)) == 2
        st = schema.read_json(second / schema.STATUS)  # the next seed: not trained
        assert (st["status"], st["epoch"]) == ("pruned", 0) and f"trial {t.number} was pruned" in st["reason"]
        assert not (second / schema.METRICS).exists()
    for t in good.itertuples():
        assert all(schema.read_json(folder / rid / schema.STATUS)["status"] == "finished" for rid in t.runs)
    best = table.loc[table["value"].idxmax()]
    assert best["state"] == "COMPLETE" and best["delta"] <= 1  # the good region is found


def test_the_wilcoxon_pruner_stops_a_bad_trial_after_its_first_seed(tmp_path, monkeypatch):
    """Wilcoxon pairs the trial's evaluations with the best trial's: with all four of seed 0
    lower (one-sided p = 1/16 < 0.1) the verdict comes at that run's last epoch, so the run
    is finished, with its score, and the seeds after it are pruned."""
    from agents import schema
    from launcher.tune import trials

    s, folder, events = search(tmp_path, monkeypatch, '"wilcoxon"', trials=5)
    table = trials(s, tmp_path / "results")
    bad, good = table[table["delta"] > 1], table[table["delta"] <= 1]
    assert len(bad) >= 1 and set(bad["state"]) == {"PRUNED"} and set(good["state"]) == {"COMPLETE"}
    for t in bad.itertuples():
        first, second = (schema.read_json(folder / rid / schema.STATUS) for rid in t.runs)
        assert first["status"] == "finished" and first["score"] == 500.0 / 100  # its own score stays
        assert second["status"] == "pruned" and second["epoch"] == 0


def test_status_tune_and_the_analysis_know_pruned_trials_and_runs(tmp_path, monkeypatch, capsys):
    import analysis
    from agents import schema
    from launcher import status, status_text

    s, folder, _ = search(tmp_path, monkeypatch, '{ name = "median", n_startup_trials = 2 }')
    results = tmp_path / "results"
    table = status(s, results)
    n_pruned = int((table["state"] == "pruned").sum())
    assert n_pruned >= 4 and set(table["state"]) == {"finished", "pruned"}
    assert table.loc[table["state"] == "pruned", "reason"].str.contains("pruned").all()
    notes = {"stopped by its search's pruner", "its trial was pruned before it started"}
    assert set(table.loc[table["state"] == "pruned", "note"]) == notes  # the median pruner: at seed 0, then seed 1
    text = status_text(s, results)
    assert f"{len(table)} runs: {len(table) - n_pruned} finished, {n_pruned} pruned, 0 running" in text
    assert "median pruner" in text and f"{n_pruned // 2} pruned, 0 running" in text  # the study: 2 runs a trial
    stamps = {p: p.stat().st_mtime_ns for p in folder.rglob(schema.STATUS)}
    assert sweep(["tune", str(s.file), "--results", str(results), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"the study has its {s.tune.trials} trials" in out and f"{n_pruned // 2} pruned" in out
    assert stamps == {p: p.stat().st_mtime_ns for p in folder.rglob(schema.STATUS)}  # nothing trained again
    res = analysis.load(folder)
    pruned = res.runs[res.runs["status"] == "pruned"]
    assert len(pruned) == n_pruned and pruned["score"].isna().all() and not res.broken
    assert res.runs.loc[res.runs["status"] == "finished", "score"].notna().all()


@pytest.mark.parametrize(
    "table, kind, attributes",
    [
        ('"none"', "NopPruner", {}),
        ('{ name = "median", n_warmup_steps = 200 }', "MedianPruner", {"_n_warmup_steps": 200}),
        ('{ name = "successive_halving", reduction_factor = 3 }', "SuccessiveHalvingPruner", {"_reduction_factor": 3}),
        ('"hyperband"', "HyperbandPruner", {"_max_resource": 2 * 8}),  # a whole trial's steps
        ('{ name = "hyperband", max_resource = 6 }', "HyperbandPruner", {"_max_resource": 6}),
        ('{ name = "wilcoxon", p_threshold = 0.05 }', "WilcoxonPruner", {"_p_threshold": 0.05}),
    ],
)
def test_each_pruner_is_optunas_with_the_files_arguments(tmp_path, table, kind, attributes):
    from launcher.tune import storage

    s = load_sweep(tune_file(tmp_path / "p.toml", f"trials = 3\nseeds = 2\npruner = {table}"))
    pruner = storage.make_pruner(s.tune)
    assert type(pruner).__name__ == kind
    for name, value in attributes.items():  # (Optuna keeps its arguments private: read, not relied on elsewhere)
        assert getattr(pruner, name) == value


# ----------------------------------------------------------------------------- the replay (analysis.documents.pruning)
@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    """The pruning study's three searches in small (a grid of 8 points, 2 seeds, 8 epochs),
    on the landscape, each by one worker in this process: its results folder and pruners."""
    with pytest.MonkeyPatch.context() as monkeypatch:
        return _tiny_study(tmp_path_factory.mktemp("study"), monkeypatch)


def _tiny_study(tmp_path, monkeypatch):
    from agents.stops import StopRequests
    from agents.train import Training
    from launcher.tune import book, storage, worker

    monkeypatch.setattr(Training, "evaluate", lambda self: landscape(self) + self.cfg.beta_ub / 10)
    results, pruners = tmp_path / "pruning", {}
    for name, pruner in (
        ("none", '"none"'),
        ("median", '{ name = "median", n_startup_trials = 2 }'),
        ("wilcoxon", '"wilcoxon"'),
    ):
        grid = "[grid]\ndelta = [0.1, 1, 100, 1000]\nbeta_ub = [4, 16]\nseeds = 2\n"
        s = load_sweep(
            tune_file(tmp_path / f"{name}.toml", f'sampler = "grid"\npruner = {pruner}', grid, f"pruning-{name}")
        )
        book.start(s, results / s.name)
        worker.work(s, results / s.name, book.Identity.here("test"), StopRequests(()), lambda e: None)
        pruners[s.name] = lambda spec=s.tune: storage.make_pruner(spec)
    return results, pruners


def test_the_replay_from_the_unpruned_curves_gives_each_live_search_exactly(tiny_study):
    from analysis.documents import pruning

    results, pruners = tiny_study
    study = pruning.Study.load(results, pruners)
    assert len(study.curves) == 8 and study.epochs == 8 and study.seeds == (0, 1) and len(study.order) == 8
    for name in pruning.SEARCHES:
        live = study.live[name]
        assert any(o.state == "pruned" for o in live.values()), name  # the bad region is pruned
        assert all(o.state == "complete" for p, o in live.items() if p[0] <= 1), name
        assert pruning.replay(study.curves, study.order, pruners[name], study.epochs) == live, name
    reversed_order = pruning.replay(study.curves, study.order[::-1], pruners["pruning-median"], study.epochs)
    assert reversed_order != study.live["pruning-median"]  # the order matters: the replay follows it


def test_the_replays_are_written_and_the_document_is_rebuilt_and_checked(tiny_study, tmp_path, monkeypatch, capsys):
    import argparse

    import matplotlib

    matplotlib.use("Agg")
    from analysis.documents import pruning
    from launcher.commands import pruning as pruning_command

    import shutil

    results = tmp_path / "pruning"
    shutil.copytree(tiny_study[0], results)
    pruners = tiny_study[1]
    study = pruning.Study.load(results, pruners)
    pruning.write_replays(study, n=3)
    again = pruning.Study.load(results, pruners)
    assert len(again.replays) == 3 * len(pruning.SEARCHES) and list(again.replays.columns) == pruning.REPLAY_COLUMNS
    first = pruning.replay_rows(again, "pruning-median", which=range(1))
    assert first.to_dict("records")[0] == again.replays.iloc[0].to_dict()  # the file is what the replay gives
    doc = tmp_path / "PRUNING.md"
    text = pruning.render(again, results / pruning.FIGURES, doc)
    assert "gives exactly the live search's verdicts" in text and "## Over 3 random orders" in text
    assert (results / pruning.FIGURES / "pruned-curves.png").is_file()
    doc.write_text(text)
    monkeypatch.setattr(pruning_command, "pruners", lambda: pruners)
    p = argparse.ArgumentParser()
    pruning_command.add_arguments(p)
    argv = ["--results", str(results), "--out", str(doc), "--check"]
    assert pruning_command.main(p.parse_args(argv)) == 0
    doc.write_text(text.replace("## The three searches", "## Edited"))
    assert pruning_command.main(p.parse_args(argv)) == 1 and "differs" in capsys.readouterr().err


# ----------------------------------------------------------------------------- the committed study
def test_the_committed_pruning_document_is_what_the_committed_study_gives():
    """PRUNING.md against results/pruning/ (rebuilt by `sweep pruning`), and the committed
    replays against the replay itself, on their first orders (all of them take minutes)."""
    import re

    import matplotlib

    matplotlib.use("Agg")

    from analysis.documents import pruning
    from launcher.commands.pruning import pruners

    study = pruning.Study.load(pruning.RESULTS_DIR, pruners())
    text = pruning.render(study, pruning.RESULTS_DIR / pruning.FIGURES, pruning.DOCUMENT, write_figures=False)
    committed = pruning.DOCUMENT.read_text()
    assert text == committed, "PRUNING.md differs from the committed data: rebuild it with `sweep pruning`"
    for link in re.findall(r"!\[[^]]*\]\(([^)]+)\)", committed):
        assert (pruning.DOCUMENT.parent / link).is_file(), link
    assert study.replays is not None and study.replays["order"].nunique() == pruning.REPLAYS
    for name in pruning.SEARCHES:
        again = pruning.replay_rows(study, name, which=range(2))
        kept = study.replays[study.replays["pruner"] == again["pruner"].iloc[0]].head(2).reset_index(drop=True)
        pd.testing.assert_frame_equal(again, kept, check_dtype=False)


def test_the_wilcoxon_pruner_needs_scipy_and_says_so_before_anything_runs(tmp_path, monkeypatch):
    import importlib.util

    from launcher.tune import tune

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "scipy" else real(name, *a))
    s = load_sweep(tune_file(tmp_path / "w.toml", 'trials = 2\npruner = "wilcoxon"'))
    with pytest.raises(SweepError, match=r"w.toml: tune.pruner = 'wilcoxon' needs the Python package scipy"):
        tune(s, results=tmp_path / "results", progress=False)
    assert not (tmp_path / "results").exists()
