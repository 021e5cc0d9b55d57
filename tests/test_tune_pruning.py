"""Pruning in `sweep tune`: [tune] pruner, checked before anything runs; trials pruned on
their evaluations as they are written (runs stopped at the end of their epoch, recorded
pruned, the study's trials PRUNED); a search with a clearly bad region prunes there and
still finds the good one."""

from pathlib import Path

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
