"""A researcher's own exploration strategy, with no edit to the platform (issue 34): the example
plug-in (examples/capped_oac) found through the entry point group or a sweep file's
"module:attribute", validated by `sweep plan`, trained beside OAC and NGOAC, and in the report's
grid table; and a broken plug-in's one clear error."""

import json
import math
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
import torch

import analysis
import tiny_run
from agents import exploration, schema
from agents.config import ConfigError, preset, run_id
from launcher import SweepError, load_sweep
from launcher.cli import main as sweep
from slurm_cluster import needs_slurm


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "capped_oac"


@pytest.fixture
def registry(monkeypatch):
    """The example importable (sys.path, inherited by spawned workers), and the registry as it was
    after the test: a plug-in registered here is forgotten."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    saved = dict(schema.REGISTRY), dict(schema.STRATEGY_NAMES), dict(schema.GRID_PARAM)
    yield
    for live, old in zip((schema.REGISTRY, schema.STRATEGY_NAMES, schema.GRID_PARAM), saved):
        live.clear()
        live.update(old)
    for name in [m for m in sys.modules if m == "broken_plugin" or m.startswith("capped_oac")]:
        del sys.modules[name]


def sweep_text(tail: str, strategies: str = '["capped_oac:STRATEGY"]') -> str:
    base = tiny_run.base_toml(epochs=4, eval_interval=2, beta_ub=4)
    return f'strategies = {strategies}\nname = "plug"\n[base]\n{base}\n{tail}'


GRID = (
    '[[grid]]\nalgorithm = ["oac", "ngoac"]\ndelta = [1]\nseeds = 1\n'
    '[[grid]]\nalgorithm = "capped_oac"\ncap = [0.1, 0.5]\nseeds = 1\n'
)


def test_the_example_runs_beside_oac_and_ngoac_and_reaches_the_report(tmp_path, registry):
    path = tmp_path / "plug.toml"
    path.write_text(sweep_text(GRID))
    results = tmp_path / "results"
    assert sweep(["run", str(path), "--results", str(results), "--workers", "2", "--no-progress"]) == 0
    res = analysis.load(results / "plug")
    assert sorted(res.runs["status"]) == ["finished"] * 4
    capped = res.runs[res.runs["algorithm"] == "capped_oac"]
    assert sorted(capped["cap"]) == [0.1, 0.5] and "plugin" not in res.runs.columns
    m = res.metrics.merge(capped[["run"]], on="run").dropna(subset=["kl"])
    assert len(m) and m["kl"].notna().all() and (m["binding_fraction"] >= 0).all()
    assert set(res.histograms.merge(capped[["run"]], on="run")["source"]) == {"exploration", "evaluation"}
    assert sweep(["report", str(results / "plug"), "--tables-only"]) == 0
    report = (results / "plug" / "report" / "index.md").read_text()
    # its grid table (beta_ub x cap), titled by the name the plug-in declares, and not skipped
    assert "Mean rewards of Capped-OAC in the Cartpole environment" in report, report
    assert "grid table Capped-OAC" not in report


def test_the_entry_point_route_finds_the_installed_plugin(registry, monkeypatch):
    ep = EntryPoint("capped_oac", "capped_oac:STRATEGY", schema.PLUGIN_GROUP)
    monkeypatch.setattr(
        "importlib.metadata.entry_points", lambda group=None: [ep] if group == schema.PLUGIN_GROUP else []
    )
    cfg = preset("laptop", algorithm="capped_oac", cap=0.5)
    assert (cfg.cap, cfg.exploration().cap, schema.STRATEGY_NAMES["capped_oac"]) == (0.5, 0.5, "Capped-OAC")
    # its parameter at its default names no run apart, as a field added to the platform does not
    assert run_id(preset("laptop", algorithm="capped_oac")) == run_id(
        preset("laptop", algorithm="capped_oac", cap=0.25)
    )
    assert run_id(cfg) != run_id(preset("laptop", algorithm="capped_oac"))
    mu, sigma = torch.zeros(5, 2), torch.full((5, 2), 0.5)
    capped = preset("laptop", algorithm="capped_oac", cap=0.1, beta_ub=1.0).exploration()
    e = exploration.explore(mu, sigma, lambda a: (a.sum(-1), a.sum(-1)), capped)
    assert torch.allclose(e.mu.tanh() - mu.tanh(), torch.full((5, 2), 0.1)) and e.binds.all()


def test_built_in_strategies_load_no_plugin_and_keep_their_run_ids():
    """A sweep of built-ins asks no entry point for a plug-in; its ids are as before (a committed id)."""
    cfg = preset("study", algorithm="oac", delta=0.1, beta_ub=4, epochs=1000)
    assert type(cfg).__name__ == "RunConfig" and "plugin" not in cfg.to_dict()
    assert run_id(cfg) == "oac-cartpole-s0-f20fb72839"


def test_a_typo_in_a_plugins_parameter_gets_the_did_you_mean_error(tmp_path, registry):
    path = tmp_path / "typo.toml"
    path.write_text(sweep_text(GRID.replace("cap = ", "cpa = ")))
    with pytest.raises(SweepError, match=r"grid\[1\]: unknown field 'cpa' \(did you mean 'cap'\?\)"):
        load_sweep(path)
    path.write_text(sweep_text(GRID.replace("cap = [0.1, 0.5]", "cap = [0.1, 'big']")))
    with pytest.raises(SweepError, match=r"grid\[1\]\.cap\[1\]: field 'cap': expected float, got 'big'"):
        load_sweep(path)
    path.write_text(sweep_text(GRID.replace('"capped_oac"', '"capped_oak"')))
    with pytest.raises(SweepError, match="did you mean 'capped_oac'"):
        load_sweep(path)


BROKEN = """
import math
from agents.schema import Parameter, Strategy
from agents.exploration import diagnostics

def raises(mu_t, sigma_t, q_fn, cfg, noise):
    raise ZeroDivisionError("oops")

def wrong_shape(mu_t, sigma_t, q_fn, cfg, noise):
    return diagnostics(mu_t[:1], sigma_t[:1], mu_t[:1], sigma_t[:1], 0.0, 0)

def nan(mu_t, sigma_t, q_fn, cfg, noise):
    return diagnostics(mu_t * math.nan, sigma_t, mu_t, sigma_t, 0.0, 0)

RAISES = Strategy("raises", "Raises", "broken_plugin:raises")
WRONG_SHAPE = Strategy("wrong_shape", "Wrong shape", "broken_plugin:wrong_shape")
NAN = Strategy("nan", "NaN", "broken_plugin:nan")
NO_FUNCTION = Strategy("no_function", "No function", "broken_plugin:missing")

CALLS = []

def good_then_wrong(mu_t, sigma_t, q_fn, cfg, noise):  # right at its first call, of the wrong shape after it
    CALLS.append(len(mu_t))
    n = len(mu_t) if len(CALLS) == 1 else 1
    return diagnostics(mu_t[:n], sigma_t[:n], mu_t[:n], sigma_t[:n], 0.0, 0)

GOOD_THEN_WRONG = Strategy("good_then_wrong", "Good, then wrong", "broken_plugin:good_then_wrong")
"""


@pytest.mark.parametrize(
    "source, expected",
    [
        ("no_such_module:STRATEGY", "cannot import 'no_such_module'"),
        ("broken_plugin:MISSING", "module 'broken_plugin' has no 'MISSING'"),
        ("broken_plugin", 'expected "module:attribute"'),
        ("broken_plugin:math", "is not an agents.schema.Strategy"),
    ],
)
def test_a_plugin_that_cannot_be_loaded_is_refused_before_anything_is_planned(source, expected, tmp_path, registry):
    (tmp_path / "broken_plugin.py").write_text(BROKEN)
    sys.path.insert(0, str(tmp_path))
    try:
        path = tmp_path / "bad.toml"
        path.write_text(sweep_text(GRID, strategies=f'["{source}"]'))
        with pytest.raises(SweepError) as e:
            load_sweep(path)
        assert f"strategies[0]: plug-in {source!r}" in str(e.value) and expected in str(e.value), str(e.value)
        assert sweep(["run", str(path), "--results", str(tmp_path / "results")]) == 2
        assert not (tmp_path / "results").exists()
    finally:
        sys.path.remove(str(tmp_path))


@pytest.mark.parametrize(
    "name, expected",
    [
        ("raises", "strategy 'raises' (broken_plugin:RAISES) raised ZeroDivisionError: oops"),
        (
            "wrong_shape",
            "strategy 'wrong_shape' (broken_plugin:WRONG_SHAPE): returned mu of shape (1, 1), expected (4, 1)",
        ),
        ("nan", "strategy 'nan' (broken_plugin:NAN): returned mu with NaN or inf"),
        ("no_function", "module 'broken_plugin' has no 'missing'"),
    ],
)
def test_a_broken_plugin_fails_its_run_at_the_first_step_naming_it(name, expected, tmp_path, registry):
    """The run fails, recorded with the error (status.json, traceback.txt), at the first
    exploration step (after warm-up); nothing is lost: `--retry-failed` trains it again."""
    (tmp_path / "broken_plugin.py").write_text(BROKEN)
    sys.path.insert(0, str(tmp_path))
    try:
        path = tmp_path / "bad.toml"
        path.write_text(sweep_text(f'[grid]\nalgorithm = "{name}"\nseeds = 1\n', f'["broken_plugin:{name.upper()}"]'))
        results = tmp_path / "results"
        assert sweep(["run", str(path), "--results", str(results), "--workers", "1", "--no-progress"]) == 1
        res = analysis.load(results / "plug")
        (run,) = res.runs.itertuples()
        assert run.status == "failed" and expected in run.reason, run.reason
        assert run.epoch == tiny_run.FIELDS["warmup_epochs"]  # the epochs before its first step are kept
    finally:
        sys.path.remove(str(tmp_path))


def test_the_first_result_is_checked_once(registry, tmp_path):
    """Only a plug-in's first result is held to the contract (a few whole-tensor operations, once):
    a strategy right at its first call and of the wrong shape after it is not stopped later."""
    (tmp_path / "broken_plugin.py").write_text(BROKEN)
    sys.path.insert(0, str(tmp_path))
    try:
        schema.load_strategy("broken_plugin:GOOD_THEN_WRONG")
        cfg = preset("laptop", algorithm="good_then_wrong").exploration()
        mu, sigma = torch.zeros(3, 1), torch.ones(3, 1)
        shapes = [
            tuple(exploration.explore(mu, sigma, lambda a: (a.sum(-1), a.sum(-1)), cfg).mu.shape) for _ in range(3)
        ]
        assert shapes == [(3, 1), (1, 1), (1, 1)] and sys.modules["broken_plugin"].CALLS == [3, 3, 3]
        schema.load_strategy("capped_oac:STRATEGY")
        with pytest.raises(ConfigError, match="unknown algorithm"):
            preset("laptop", algorithm="capped_oak")
        assert not math.isnan(preset("laptop", algorithm="capped_oac").exploration().cap)
    finally:
        sys.path.remove(str(tmp_path))


# ----------------------------------------------------------------------------- sweep train and sweep tune
def test_sweep_train_takes_a_plugins_parameters_as_flags(tmp_path, registry, capsys):
    """`--strategy MODULE:ATTR` registers a plug-in that is not installed, and with `--algorithm`
    naming it its parameters are flags (`--cap`), typed and described in the help; the run
    records them and the plug-in as a sweep's run does."""
    out = tmp_path / "run"
    flags = ["--strategy", "capped_oac:STRATEGY", "--algorithm", "capped_oac"]
    tiny = tiny_run.flags(epochs=4, eval_interval=2, beta_ub=4)
    assert sweep(["train", *flags, "--cap", "0.1", *tiny, "--out", str(out), "--no-progress"]) == 0
    meta = schema.read_json(out / schema.CONFIG)
    assert meta["config"]["cap"] == 0.1 and meta["config"]["algorithm"] == "capped_oac"
    assert meta["config"][schema.PLUGIN_KEY]["source"] == "capped_oac:STRATEGY"
    assert meta["config"][schema.PLUGIN_KEY]["title"] == "Capped-OAC"
    assert schema.read_json(out / schema.STATUS)["status"] == "finished"
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        sweep(["train", *flags, "--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "capped_oac's parameters (the plug-in strategy Capped-OAC, capped_oac:STRATEGY): --cap FLOAT" in text
    assert "largest shift of the exploration action from the target's, per dimension (default: 0.25)" in text
    with pytest.raises(SystemExit):  # without a plug-in: no plug-in's flags
        sweep(["train", "--algorithm", "oac", "--help"])
    assert "--cap FLOAT" not in capsys.readouterr().out


def test_sweep_train_finds_an_installed_plugin_by_its_name(tmp_path, registry, monkeypatch, capsys):
    ep = EntryPoint("capped_oac", "capped_oac:STRATEGY", schema.PLUGIN_GROUP)
    monkeypatch.setattr(
        "importlib.metadata.entry_points", lambda group=None: [ep] if group == schema.PLUGIN_GROUP else []
    )
    with pytest.raises(SystemExit) as e:
        sweep(["train", "--algorithm", "capped_oac", "--help"])
    assert e.value.code == 0 and "--cap FLOAT" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags, expected",
    [
        (["--strategy", "capped_oac:STRATEGY", "--algorithm", "capped_oac", "--cpa", "0.1"],
         "sweep train: error: unrecognized arguments: --cpa 0.1"),
        (["--strategy", "capped_oac:STRATEGY", "--algorithm", "oac", "--cap", "0.1"],
         "sweep train: error: unrecognized arguments: --cap 0.1"),
        (["--algorithm", "capped_oac", "--cap", "0.1"],  # not installed, not named by --strategy
         "sweep train: error: unrecognized arguments: --cap 0.1 (--algorithm capped_oac: unknown algorithm; "
         "choose one of sac, oac, ngoac, oac_reptrick, sac_bangbang; a plug-in strategy that is not installed is "
         "named by its declaration, --strategy MODULE:ATTR)"),
        (["--strategy", "no_such_module:STRATEGY", "--algorithm", "capped_oac"],
         "sweep train: error: --strategy no_such_module:STRATEGY: plug-in 'no_such_module:STRATEGY': cannot import"),
    ],
)  # fmt: skip
def test_sweep_train_refuses_a_wrong_plugin_flag_naming_it(flags, expected, tmp_path, registry, capsys):
    with pytest.raises(SystemExit) as e:
        sweep(["train", *flags, "--out", str(tmp_path / "never")])
    assert e.value.code == 2 and expected in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_sweep_train_checks_a_plugins_values_as_a_fields(tmp_path, registry, capsys):
    flags = ["--strategy", "capped_oac:STRATEGY", "--algorithm", "capped_oac"]
    assert sweep(["train", *flags, "--cap", "big", "--out", str(tmp_path / "never")]) == 2
    assert capsys.readouterr().err.strip() == "sweep train: --cap: expected float, got 'big'"
    assert sweep(["train", "--algorithm", "capped_oak", "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown algorithm" in err and "--strategy MODULE:ATTR" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "never").exists()


def tune_text(space: str, base: str = "") -> str:
    tiny = tiny_run.base_toml(algorithm="capped_oac", epochs=4, eval_interval=2, beta_ub=4)
    return (
        f'strategies = ["capped_oac:STRATEGY"]\nname = "plugtune"\n[base]\n{tiny}{base}\n'
        f"[tune]\ntrials = 2\nseeds = 1\nstartup_trials = 2\n[tune.space]\n{space}\n"
    )


def test_a_tune_search_over_a_plugins_parameter_runs_its_trials(tmp_path, registry):
    """Its local worker (a spawned process, where the plug-in was never registered) finds it again."""
    from launcher.tune import trials

    path = tmp_path / "plugtune.toml"
    path.write_text(tune_text("cap = { low = 0.05, high = 0.5 }"))
    results = tmp_path / "results"
    assert sweep(["tune", str(path), "--results", str(results), "--workers", "1", "--no-progress"]) == 0
    table = trials(load_sweep(path), results)
    assert list(table["state"]) == ["COMPLETE"] * 2 and table["cap"].between(0.05, 0.5).all()
    for row in table.itertuples():
        (rid,) = row.runs
        config = schema.read_json(results / "plugtune" / rid / schema.CONFIG)["config"]
        assert config["cap"] == pytest.approx(row.cap) and config["algorithm"] == "capped_oac"
        assert config[schema.PLUGIN_KEY]["source"] == "capped_oac:STRATEGY"
        assert schema.read_json(results / "plugtune" / rid / schema.STATUS)["status"] == "finished"


def test_a_typo_in_a_plugins_parameter_in_tune_gets_the_did_you_mean_error(tmp_path, registry, capsys):
    path = tmp_path / "typo.toml"
    path.write_text(tune_text("cpa = { low = 0.05, high = 0.5 }"))
    msg = f"{path}: tune.space: unknown field 'cpa' (did you mean 'cap'?)"
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    assert str(e.value) == msg
    assert sweep(["tune", str(path), "--results", str(tmp_path / "results")]) == 2
    assert capsys.readouterr().err.strip() == f"sweep tune: {msg}" and not (tmp_path / "results").exists()
    path.write_text(tune_text("cap = { low = 0.05, high = 'big' }"))
    with pytest.raises(SweepError, match=r"tune\.space\.cap\.high = 'big': expected a finite number"):
        load_sweep(path)
    # [base] and enqueue write it too; a search of a field beside it keeps it fixed
    path.write_text(tune_text("delta = { low = 0.1, high = 10 }", base="cap = 0.4\n"))
    spec = load_sweep(path).tune
    assert spec.config({"delta": 1.0}, 0).cap == 0.4 and [name for name, _ in spec.plugins] == ["capped_oac"]
    assert json.loads(dict(spec.plugins)["capped_oac"]) == schema.REGISTRY["capped_oac"].describe()  # config.json's
    path.write_text(
        tune_text("cap = { low = 0.05, high = 0.5 }").replace("[tune.space]", "enqueue = [{ cpa = 0.1 }]\n[tune.space]")
    )
    with pytest.raises(SweepError, match=r"tune\.enqueue\[0\]: unknown field 'cpa' \(did you mean 'cap'\?\)"):
        load_sweep(path)


def test_a_tune_search_whose_trials_fail_exits_1(tmp_path, registry, capsys):
    """docs/commands.md: `sweep tune` exits 1 when runs failed, as `sweep run` does; a search
    whose every trial raised says so in its summary and in its exit code."""
    (tmp_path / "broken_plugin.py").write_text(BROKEN)
    sys.path.insert(0, str(tmp_path))
    try:
        path = tmp_path / "badtune.toml"
        path.write_text(
            tune_text("delta = { low = 0.1, high = 10 }")
            .replace("capped_oac:STRATEGY", "broken_plugin:RAISES")
            .replace('algorithm = "capped_oac"', 'algorithm = "raises"')
        )
        results = tmp_path / "results"
        assert sweep(["tune", str(path), "--results", str(results), "--workers", "1", "--no-progress"]) == 1
        out = capsys.readouterr().out
        assert "0 trials complete, 2 failed" in out and "raised ZeroDivisionError: oops" in out
    finally:
        sys.path.remove(str(tmp_path))


@needs_slurm
def test_a_tune_search_on_slurm_whose_trials_fail_exits_1_after_the_wait(tmp_path, registry, capsys):
    """The same on SLURM with --wait: the workers' trials raised, so the command that waited for them
    exits 1 (docs/commands.md), as `sweep run --backend slurm --wait` does for failed runs."""
    (tmp_path / "broken_plugin.py").write_text(BROKEN)
    path = tmp_path / "badtune.toml"
    path.write_text(
        tune_text("delta = { low = 0.1, high = 10 }")
        .replace("capped_oac:STRATEGY", "broken_plugin:RAISES")
        .replace('algorithm = "capped_oac"', 'algorithm = "raises"')
        + f'[slurm]\ntime_min = 5\nsetup = ["export PYTHONPATH={tmp_path}:$PYTHONPATH"]\n'
    )
    sys.path.insert(0, str(tmp_path))
    try:
        results = tmp_path / "results"
        assert sweep(["tune", str(path), "--results", str(results), "--backend", "slurm", "--wait"]) == 1
        out = capsys.readouterr().out
        assert "(0 complete, 2 failed)" in out, out
    finally:
        sys.path.remove(str(tmp_path))
