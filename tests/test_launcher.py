"""The launcher without SLURM: sweep files (expansion, identities, every bad input), the
shipped sweeps, plan / status output, and the local backend on tiny runs (finished
results, rerun skips, failures and --retry-failed, a new axis value, cancel and Ctrl-C
with continuation from the checkpoints)."""

import csv
import io
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from agents import schema
from agents.config import preset, run_id
from calls import count_calls
from launcher import SweepError, cancel, load_sweep, plan, plan_text, run, status, status_text
from launcher.cli import main as sweep
from launcher.results import DAMAGED, local_sweep_running, read_status
from stops import StopAfter, press_ctrl_c, start
import tiny_run

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "sweeps").rglob("*.toml"))


def sweep_file(path: Path, name: str, grid: str, epochs: int = 6, eval_interval: int = 2, extra: str = "") -> Path:
    path.write_text(
        f'name = "{name}"\n{extra}\n[base]\n{tiny_run.base_toml(epochs=epochs, eval_interval=eval_interval)}\n{grid}\n'
    )
    return path


def metrics(run_dir) -> pd.DataFrame:
    return pd.read_parquet(Path(run_dir) / schema.METRICS)


# ----------------------------------------------------------------------------- the shipped sweeps
EXPECTED_RUNS = {
    "thesis-oac-grid": 720,
    "thesis-ngoac-grid": 720,
    "thesis-reptrick-grid": 480,
    "thesis-benchmark": 375,
    "thesis-replay": 180,
    "quickstart": 8,
    "c2-grid": 240,
    "c4-benchmark": 50,
    "c5-replay": 20,
    "c2-grid-study2": 240,
    "c4-benchmark-study2": 50,
    "c5-replay-study2": 20,
    "ngoac-beta-max-study2": 90,
    "ant-sb3-reference": 3,
    "ant-calibration": 15,
    "ant-walk-calibration": 6,
    "ant-corners": 24,
    "ant-walk-corners": 27,  # 15 at beta_UB 16 and SAC, then the beta_UB 4 block
    "humanoid-geometry": 12,
    "baseline-candidates": 40,
    "baseline-confirmation": 20,
    "ngoac-beta-max": 90,
    "pruning-none": 48,  # a full grid searched: its runs are known before any trial
    "pruning-median": 48,
    "pruning-wilcoxon": 48,
}
# The preset of each folder of shipped sweep files (the quick start runs at the study2 preset: its
# runs are cells of c2-grid-study2), and of the sweeps that differ from their folder's: the reproduction
# study is being rerun at the calibrated `study` preset sweep by sweep (issue 18); Ant's reference
# check and its calibration run at SB3's settings (`laptop` with overrides); the Ant and Humanoid
# studies at `study`, whose MuJoCo entries are the candidate that calibration chose; the evidence
# sweeps' reruns at `study2`, the baseline confirmed on fresh seeds (issue 32), and the Ant
# calibration where SAC walks (issue 33) on `study2`'s Ant entry with its candidates' overrides.
SCALE = {"thesis": "thesis", "laptop": "laptop", "reproduction": "grid", "pruning": "grid", "sweeps": "study2"}
PRESET_OF = {
    "c2-grid": "study",
    "ngoac-beta-max": "study",
    "c4-benchmark": "study",
    "c5-replay": "study",
    "ant-sb3-reference": "laptop",
    "ant-calibration": "laptop",
    "ant-corners": "study",
    "humanoid-geometry": "study",
    "sac-falls": "study",
    "baseline-candidates": "study",
    "baseline-confirmation": "study",
    "c2-grid-study2": "study2",
    "ngoac-beta-max-study2": "study2",
    "c4-benchmark-study2": "study2",
    "c5-replay-study2": "study2",
    "ant-walk-calibration": "study2",
    "ant-walk-corners": "study3",
}


@pytest.mark.parametrize("path", SHIPPED, ids=[str(p.relative_to(ROOT / "sweeps")) for p in SHIPPED])
def test_every_shipped_sweep_file_loads_and_plans(path, tmp_path):
    s = load_sweep(path)
    text = plan_text(s, tmp_path)
    assert f"{len(s.runs)} runs" in text and len(s.runs) == EXPECTED_RUNS.get(s.name, len(s.runs))
    assert s.description
    assert not (tmp_path / s.name).exists()  # plan writes nothing
    assert {r.config.preset for r in s.runs} == {PRESET_OF.get(s.name, SCALE[path.parent.name])}


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps/reproduction").glob("*.toml")), ids=lambda p: p.stem)
def test_a_studys_shipped_sweep_file_still_plans_every_committed_run_of_it(path):
    """A sweep file edited after its study ran (a block added, as ant-walk-corners' beta_UB 4) keeps
    every committed finished run in its plan: a run that fell out of the plan would be neither
    resumed by `sweep run` nor read as the sweep's by the documents."""
    s = load_sweep(path)
    folder = ROOT / "results/reproduction" / s.name
    finished = {p.parent.name for p in folder.glob("*/status.json") if read_status(p.parent)["status"] == "finished"}
    if not finished:
        pytest.skip(f"{s.name}: no committed finished run")
    assert finished <= {r.run_id for r in s.runs}, sorted(finished - {r.run_id for r in s.runs})


def test_the_thesis_sweeps_cover_every_experiment():
    names = {load_sweep(p).name for p in SHIPPED}
    for study in ("oac-grid", "ngoac-grid", "reptrick-grid", "benchmark", "replay"):
        assert {f"thesis-{study}", f"laptop-{study}"} <= names
    oac = load_sweep(ROOT / "sweeps/thesis/oac-grid.toml")
    assert sorted({r.config.delta for r in oac.runs}) == [0.1, 1, 10, 100, 200, 1000]  # Table 5.1
    assert sorted({r.config.beta_ub for r in oac.runs}) == [0, 1, 2, 4, 8, 16, 32, 64]
    assert sorted({r.config.seed for r in oac.runs}) == [0, 1, 2, 3, 4]
    assert {r.config.num_envs for r in oac.runs if r.config.env == "ant"} == {4096}  # Table B.1
    rep = load_sweep(ROOT / "sweeps/thesis/reptrick-grid.toml")
    assert sorted({r.config.lambda_ for r in rep.runs}) == [0.01, 0.1, 1, 10]  # erratum 2
    replay = load_sweep(ROOT / "sweeps/thesis/replay.toml")
    assert len({r.config.online_fraction for r in replay.runs}) > 2
    assert {r.config.algorithm for r in replay.runs} == {"oac", "ngoac", "oac_reptrick"}


def test_the_benchmark_uses_the_best_pairs_of_tables_5_2_5_3_c_1():
    bench = load_sweep(ROOT / "sweeps/thesis/benchmark.toml")
    cells = {}
    for r in bench.runs:
        cells.setdefault((r.config.algorithm, r.config.env), set()).add(r.config.seed)
    assert set(cells) == {
        (a, e) for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang") for e in ("cartpole", "ant", "humanoid")
    }
    assert all(seeds == set(range(25)) for seeds in cells.values())
    with open(ROOT / "results/thesis/best_pairs.csv") as f:
        best = [row for row in csv.DictReader(f) if row["rank"] == "1"]
    for row in best:
        (cfg,) = {
            (r.config.beta_ub, r.config.delta if row["param"] == "delta" else r.config.lambda_)
            for r in bench.runs
            if (r.config.algorithm, r.config.env) == (row["algorithm"], row["env"])
        }
        assert cfg == (float(row["beta_ub"]), float(row["value"]))


# the study at `study` on seeds 0-9 (issue 18), and its rerun at `study2` on seeds 400-409, disjoint
# from every seed that chose or confirmed the baseline (issue 32, item 4)
@pytest.mark.parametrize("suffix, preset, first_seed", [("", "study", 0), ("-study2", "study2", 400)])
def test_the_reproduction_study_runs_what_issues_11_18_and_32_ask(suffix, preset, first_seed):
    def cells(name):
        runs = load_sweep(ROOT / f"sweeps/reproduction/{name}{suffix}.toml").runs
        assert {r.config.preset for r in runs} == {preset}
        return runs

    five, ten = set(range(first_seed, first_seed + 5)), set(range(first_seed, first_seed + 10))

    grid = cells("c2-grid")
    assert {(r.config.algorithm, r.config.delta, r.config.beta_ub, r.config.seed) for r in grid} == {
        (a, d, b, s)
        for a in ("oac", "ngoac")
        for d in (0.1, 1, 10, 100, 200, 1000)
        for b in (0, 4, 16, 64)
        for s in five  # issue 18: the thesis's 5 seeds
    }
    assert {r.config.beta_max for r in grid} == {1.0}  # Algorithm 3's NGOAC
    lifted = cells("ngoac-beta-max")
    assert {r.config.beta_max for r in lifted} == {1e3, math.inf} and {r.config.algorithm for r in lifted} == {"ngoac"}
    assert {r.config.delta for r in lifted} == {0.1, 1, 10, 100, 200, 1000}
    assert {r.config.seed for r in lifted} == five  # issue 18: 5 seeds
    assert {r.config.beta_ub for r in lifted} <= {r.config.beta_ub for r in grid}  # a column of the grid
    bench = cells("c4-benchmark")
    assert {r.config.algorithm for r in bench} == {"sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang"}
    assert {r.config.seed for r in bench} == ten  # issue 18: C4 at 10 seeds
    with open(ROOT / "results/thesis/best_pairs.csv") as f:
        best = {row["algorithm"]: row for row in csv.DictReader(f) if row["rank"] == "1" and row["env"] == "cartpole"}
    for r in bench + cells("c5-replay"):
        if r.config.algorithm in best:
            b = best[r.config.algorithm]
            value = r.config.delta if b["param"] == "delta" else r.config.lambda_
            assert (r.config.beta_ub, value) == (float(b["beta_ub"]), float(b["value"]))
    replay = cells("c5-replay")
    assert {(r.config.algorithm, r.config.online_fraction) for r in replay} == {
        (a, f) for a in ("oac", "ngoac") for f in (0.0, 0.5)
    } and {r.config.seed for r in replay} == five
    if preset == "study2":  # no seed that chose, diagnosed or confirmed the baseline
        chose = ("calibration", "sac-falls", "baseline-candidates", "baseline-confirmation")
        seeds = {r.config.seed for name in chose for r in load_sweep(ROOT / f"sweeps/reproduction/{name}.toml").runs}
        assert seeds >= set(range(10)) | set(range(300, 320)) and not seeds & (five | ten)


def test_quickstart_shows_oac_against_ngoac_across_delta(quickstart_cells):
    s = load_sweep(ROOT / "sweeps/quickstart.toml")
    assert {r.config.algorithm for r in s.runs} == {"oac", "ngoac"}
    assert {r.config.delta for r in s.runs} == {0.1, 1000} and {r.config.env for r in s.runs} == {"cartpole"}
    assert {r.config.seed for r in s.runs} == {400, 401}  # two seeds: a band of the mean in its curve figure
    (cells_of,) = quickstart_cells.runs["sweep"].unique()
    grid = load_sweep(ROOT / "sweeps" / "reproduction" / f"{cells_of}.toml")
    assert {r.run_id for r in s.runs} <= {r.run_id for r in grid.runs}  # cells of the study: read there
    assert {r.config.preset for r in s.runs} == {r.config.preset for r in grid.runs}
    assert "epochs" in (ROOT / "sweeps/quickstart.toml").read_text().split("[grid]")[0]  # not left to the preset


# ----------------------------------------------------------------------------- expansion and identity
def test_expansion_seeds_as_count_or_list_and_scalar_axes(tmp_path):
    s = load_sweep(
        sweep_file(
            tmp_path / "a.toml", "a", '[grid]\nalgorithm = ["oac", "ngoac"]\ndelta = [0.1, 10]\nbeta_ub = 4\nseeds = 3'
        )
    )
    assert len(s.runs) == 2 * 2 * 3 and set(s.varying) == {"algorithm", "delta", "seed"}
    assert {r.config.seed for r in s.runs} == {0, 1, 2} and {r.config.beta_ub for r in s.runs} == {4.0}
    s = load_sweep(sweep_file(tmp_path / "b.toml", "b", "[grid]\nseeds = [3, 7]"))
    assert [r.config.seed for r in s.runs] == [3, 7]
    (tmp_path / "c.toml").write_text('name = "c"\n[grid]\nlambda = [0.1, 1]\nhidden = [[16], [32, 32]]\n')
    s = load_sweep(tmp_path / "c.toml")
    assert {(r.config.lambda_, r.config.hidden) for r in s.runs} == {
        (0.1, (16,)),
        (0.1, (32, 32)),
        (1.0, (16,)),
        (1.0, (32, 32)),
    }


def test_sub_grids_are_unioned_without_duplicates(tmp_path):
    s = load_sweep(
        sweep_file(
            tmp_path / "u.toml",
            "u",
            """
[[grid]]
algorithm = ["sac", "sac_bangbang"]
[[grid]]
algorithm = "oac"
delta = [1, 10]
[[grid]]
algorithm = "oac"
delta = 10
""",
            extra="",
        )
    )
    assert [(r.config.algorithm, r.config.delta) for r in s.runs] == [
        ("sac", 1.0),
        ("sac_bangbang", 1.0),
        ("oac", 1.0),
        ("oac", 10.0),
    ]


def test_layers_preset_then_base_then_axes(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        'name = "s"\n[base]\npreset = "thesis"\nseeds = 2\ndelta = 5\n[[grid]]\nenv = ["cartpole", "ant"]\n'
        '[[grid]]\nenv = "humanoid"\nalgorithm = "oac"\ndelta = 7\nseeds = [9]\n'
    )
    s = load_sweep(path)
    assert len(s.runs) == 5  # base seeds for the first grid, its own for the second
    assert {(r.config.env, r.config.num_envs) for r in s.runs} == {
        ("cartpole", 512),
        ("ant", 4096),
        ("humanoid", 4096),
    }  # the preset's per env
    assert {(r.config.env, r.config.delta, r.config.seed) for r in s.runs if r.config.env != "ant"} == {
        ("cartpole", 5.0, 0),
        ("cartpole", 5.0, 1),
        ("humanoid", 7.0, 9),
    }


def test_run_ids_are_stable_and_derived_from_the_resolved_config(tmp_path):
    a = load_sweep(sweep_file(tmp_path / "a.toml", "x", "[grid]\ndelta = [0.1, 10]\nalgorithm = ['oac']"))
    b = load_sweep(sweep_file(tmp_path / "b.toml", "x", "[grid]\nalgorithm = 'oac'\ndelta = [10, 0.1]"))
    assert {r.run_id for r in a.runs} == {r.run_id for r in b.runs}
    assert [r.run_id for r in a.runs] == [r.run_id for r in load_sweep(tmp_path / "a.toml").runs]
    for r in a.runs:
        assert r.run_id == run_id(r.config)
    direct = tiny_run.config(algorithm="oac", delta=10.0, epochs=6)  # what the sweep file writes
    assert run_id(direct) in {r.run_id for r in a.runs}


# ----------------------------------------------------------------------------- bad input
BAD = {  # name: (file text after the name line, what the one error must say)
    "unknown field": ("[grid]\ndetla = [1]", ["grid", "'detla'", "did you mean 'delta'"]),
    "unknown base field": ("[base]\nbeta_up = 1\n[grid]\nseeds = 1", ["base", "'beta_up'", "did you mean 'beta_ub'"]),
    "wrong type": ("[grid]\ndelta = [1, 'ten']", ["grid.delta[1]", "'delta'", "'ten'", "float"]),
    "wrong type bool": ("[grid]\nepochs = [true]", ["grid.epochs[0]", "'epochs'", "True"]),
    # layer widths: the message says what is wrong with them, not that a list is (issue 34, item 4)
    "zero width": (
        "[base]\nhidden = [0, 64]\n[grid]\nseeds = 1",
        ["base", "'hidden'", "whole number >= 1", "(0 is not)"],
    ),
    "fractional width": ("[base]\nhidden = [64.5, 64]\n[grid]\nseeds = 1", ["'hidden'", "[64.5, 64]", "(64.5 is not)"]),
    "delta <= 0": ("[grid]\ndelta = [1, 0]", ["grid.delta[1]", "'delta'", "0.0", "> 0"]),
    "negative delta": ("[grid]\ndelta = -1", ["grid.delta", "'delta'", "-1.0"]),
    "lambda < 0": ("[grid]\nlambda = [0.1, -0.5]", ["grid.lambda[1]", "'lambda_'", "-0.5", ">= 0"]),
    "online fraction > 1": ("[grid]\nonline_fraction = [0.5, 1.5]", ["grid.online_fraction[1]", "1.5", "[0, 1]"]),
    "online fraction < 0": ("[grid]\nonline_fraction = [-0.1]", ["grid.online_fraction[0]", "-0.1"]),
    "zero seeds": ("[grid]\nseeds = 0", ["grid.seeds", "0", "at least one seed"]),
    "empty seed list": ("[grid]\nseeds = []", ["grid.seeds", "[]", "at least one value"]),
    "empty axis": ("[grid]\ndelta = []", ["grid.delta", "[]", "at least one value"]),
    "empty grid": ("[grid]", ["grid is empty"]),
    "empty sub-grid": ("[[grid]]\nseeds = 1\n[[grid]]", ["grid[1] is empty"]),
    "no grid": ("[base]\ndelta = 1", ["no [grid]"]),
    "seed and seeds": ("[grid]\nseeds = 2\nseed = [4]", ["grid", "'seeds'", "'seed'", "both set the field 'seed'"]),
    "lambda and lambda_": ("[grid]\nlambda = [1]\nlambda_ = [2]", ["'lambda'", "'lambda_'", "both set"]),
    "seed and seeds in base": ("[base]\nseed = 1\nseeds = 2\n[grid]\ndelta = 1", ["base", "both set the field 'seed'"]),
    "repeated value": ("[grid]\ndelta = [1, 1.0]", ["grid.delta[1]", "1.0", "twice"]),
    "unknown top-level key": ("[gird]\ndelta = [1]", ["'gird'", "did you mean 'grid'"]),
    "unknown slurm key": ("[grid]\nseeds = 1\n[slurm]\ntime = 60", ["slurm", "'time'", "did you mean 'time_min'"]),
    "bad slurm value": ("[grid]\nseeds = 1\n[slurm]\ntime_min = '1h'", ["slurm.time_min", "'1h'", "minutes"]),
    "unknown algorithm": (
        "[grid]\nalgorithm = ['oac', 'ngoak']",
        ["grid.algorithm[1]", "'ngoak'", "did you mean 'ngoac'"],
    ),
    "unknown env": ("[grid]\nenv = ['cartpole', 'cartpol']", ["grid.env[1]", "'cartpol'", "unknown environment"]),
    "discrete actions": (
        "[grid]\nenv = ['cartpole', 'CartPole-v1']",
        ["grid.env[1]", "'CartPole-v1'", "non-Box action space", "Discrete(2)"],
    ),
    "discrete actions in base": (
        "[base]\nenv = 'CartPole-v1'\n[grid]\nseeds = 1",
        ["base", "'CartPole-v1'", "non-Box"],
    ),
    "infinite lr": ("[grid]\nlr_alpha = [0.1, inf]", ["grid.lr_alpha[1]", "'lr_alpha' = inf", "finite"]),
    "nan grad clip": ("[base]\ngrad_clip = nan\n[grid]\nseeds = 1", ["base", "'grad_clip' = nan", "finite"]),
    "oac without a kl bound": (
        "[base]\nalgorithm = 'oac'\n[grid]\ndelta = [1, inf]",
        ["grid.delta[1]", "'delta' = inf", "OAC needs a finite KL bound"],
    ),
    "unknown preset": (
        "[base]\npreset = 'laptp'\n[grid]\nseeds = 1",
        ["base.preset", "'laptp'", "did you mean 'laptop'"],
    ),
    "combination": (
        "[base]\nbuffer_size = 100\n[grid]\nbatch_size = [32, 256]",
        ["batch_size", "256", "buffer_size = 100"],
    ),
    "toml syntax": ("[grid]\ndelta = [1, 2", ["not valid TOML"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_file_gives_one_clear_error_and_launches_nothing(case, tmp_path, capsys):
    body, expected = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(f'name = "bad"\n{body}\n')
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    msg = str(e.value)
    assert msg.startswith(str(path)), msg
    for part in expected:
        assert part in msg, (part, msg)
    assert "\n" not in msg
    results = tmp_path / "results"
    assert sweep(["run", str(path), "--results", str(results)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"sweep run: {msg}"
    assert not results.exists()


def test_validating_a_sweep_file_with_gymnasium_envs_imports_no_torch(tmp_path):
    """check_env (agents.envs) makes the Gymnasium env to check its spaces, without the training code."""
    path = sweep_file(tmp_path / "gym.toml", "gym", "[grid]\nenv = ['cartpole', 'Pendulum-v1']\nseeds = 1\n")
    bad = sweep_file(tmp_path / "bad.toml", "bad", "[grid]\nenv = ['CartPole-v1']\n")
    code = (
        f"import sys; from launcher import load_sweep, SweepError; print(len(load_sweep({str(path)!r})))\n"
        f"try:\n    load_sweep({str(bad)!r})\nexcept SweepError as e:\n    print('non-Box' in str(e))\n"
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "True", "False"]


def test_a_sweep_run_is_layered_as_preset_layers_it(tmp_path):
    """One function layers presets (agents.config.resolve_config): a sweep file's runs and preset()
    give the same config, the preset's per-environment entries included."""
    path = tmp_path / "layers.toml"
    path.write_text(
        "name = 'layers'\n[base]\npreset = 'thesis'\nalgorithm = 'ngoac'\nepochs = 2\n"
        "[grid]\nenv = ['cartpole', 'ant']\n"
    )
    runs = {r.config.env: r.config for r in load_sweep(path).runs}
    for env in ("cartpole", "ant"):
        assert runs[env] == preset("thesis", env, algorithm="ngoac", epochs=2)
    assert (runs["cartpole"].num_envs, runs["ant"].num_envs) == (512, 4096)


def test_a_grid_too_large_is_refused_fast_before_anything_is_expanded(tmp_path):
    axes = ["delta", "beta_ub", "lambda", "lr_actor", "lr_critic", "lr_alpha", "tau", "init_alpha", "lr_explore"]
    grid = "".join(f"{a} = {[round(0.1 * (i + 1), 1) for i in range(10)]}\n" for a in axes) + "seeds = 10\n"
    path = sweep_file(tmp_path / "huge.toml", "huge", f"[grid]\n{grid}")
    t0 = time.perf_counter()
    with pytest.raises(
        SweepError,
        match=r"huge.toml: grid: 10 x 10 x 10 x 10 x 10 x 10 x 10 x 10 x 10 x 10 = "
        r"10,000,000,000 runs, more than MAX_RUNS = 100,000",
    ):
        load_sweep(path)
    assert time.perf_counter() - t0 < 1.0
    # the limit is on the union: two tables below it, together above it (seeds as a count is never listed)
    path = sweep_file(tmp_path / "two.toml", "two", "[[grid]]\nseeds = 60000\n[[grid]]\nseeds = 10000000000\n")
    t0 = time.perf_counter()
    with pytest.raises(SweepError, match=r"two.toml: grid\[0\]: 60,000 \+ grid\[1\]: 10,000,000,000 = "):
        load_sweep(path)
    assert time.perf_counter() - t0 < 1.0
    from launcher.sweepfile import MAX_RUNS

    assert MAX_RUNS == 100_000


NOT_A_FOLDER = "--results {file}: not a folder (the results root holds one folder per sweep)"


@pytest.mark.parametrize(
    "command, flags, message",
    [
        ("run", ["--threads", "-3"], "--threads -3: need at least one thread"),
        ("run", ["--workers", "0"], "--workers 0: need at least one worker"),
        ("run", ["--results", "{file}"], NOT_A_FOLDER),
        ("plan", ["--results", "{file}"], NOT_A_FOLDER),
        ("status", ["--results", "{file}"], NOT_A_FOLDER),
        ("cancel", ["--results", "{file}"], NOT_A_FOLDER),
    ],
)
def test_bad_command_line_values_give_one_line_and_launch_nothing(tmp_path, capsys, command, flags, message):
    path = sweep_file(tmp_path / "s.toml", "s", "[grid]\nseeds = 1")
    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder")
    before = sorted(tmp_path.rglob("*"))
    assert sweep([command, str(path), "--results", str(tmp_path / "r"), *(f.format(file=a_file) for f in flags)]) == 2
    out = capsys.readouterr()
    assert out.err.strip().splitlines() == [f"sweep {command}: {message.format(file=a_file)}"] and not out.out, out
    assert sorted(tmp_path.rglob("*")) == before


def test_a_sweep_file_may_start_with_a_utf8_byte_order_mark(tmp_path):
    plain = sweep_file(tmp_path / "plain.toml", "bom", "[grid]\nalgorithm = ['oac', 'ngoac']")
    marked = tmp_path / "marked.toml"
    marked.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())  # what some Windows editors save
    a, b = load_sweep(plain), load_sweep(marked)
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs] and len(b.runs) == 2


def test_a_sweep_needs_a_usable_name(tmp_path):
    path = tmp_path / "n.toml"
    path.write_text('name = "../escape"\n[grid]\nseeds = 1\n')
    with pytest.raises(SweepError, match=r"n.toml: name = '../escape'"):
        load_sweep(path)
    with pytest.raises(SweepError, match="no such sweep file"):
        load_sweep(tmp_path / "missing.toml")


# ----------------------------------------------------------------------------- local runs
@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A sweep run once locally (2 workers): OAC and NGOAC finish, a Pendulum-v1 run whose critics
    blow up (lr 1e30) fails by divergence at epoch 3 (a discrete-action env is refused by the plan)."""
    base = tmp_path_factory.mktemp("local")
    path = sweep_file(
        base / "sweep.toml",
        "local",
        """
[[grid]]
algorithm = ["oac", "ngoac"]
[[grid]]
env = "Pendulum-v1"
lr_critic = 1e30
""",
    )
    s = load_sweep(path)
    t0 = time.monotonic()
    summary = run(s, "local", workers=2, results=base / "results", progress=False)
    return s, base / "results", summary, time.monotonic() - t0


def failed_id(s):
    return next(r.run_id for r in s.runs if r.config.env == "Pendulum-v1")


def test_local_run_writes_finished_parquet_results(done):
    s, results, summary, _ = done
    assert len(summary.todo) == 3 and sorted(summary.local.finished) == sorted(
        r.run_id for r in s.runs if r.config.env == "cartpole"
    )
    assert summary.local.failed == [failed_id(s)]
    for rid in summary.local.finished:
        m = metrics(results / "local" / rid)
        assert list(m["epoch"]) == list(range(1, 7))
        assert schema.read_json(results / "local" / rid / schema.STATUS)["status"] == "finished"
        assert (results / "local" / rid / schema.POLICY).is_file()
        assert not (results / "local" / rid / schema.CHECKPOINT).exists()  # the replay buffer is gone
    manifest = schema.read_json(results / "local" / schema.SWEEP_MANIFEST)
    assert manifest["name"] == "local" and [r["run_id"] for r in manifest["runs"]] == [r.run_id for r in s.runs]
    assert manifest["runs"][0]["config"] == s.runs[0].config.to_dict()


def test_running_again_skips_finished_runs_and_leaves_failed_ones(done, tmp_path):
    s, results, _, _ = done
    stamps = {p: p.stat().st_mtime_ns for p in (results / "local").rglob("status.json")}
    t0 = time.monotonic()
    again = run(s, "local", workers=2, results=results, progress=False)
    assert again.todo == [] and again.local is None and again.failed_left == 1
    assert time.monotonic() - t0 < 5
    assert stamps == {p: p.stat().st_mtime_ns for p in (results / "local").rglob("status.json")}


def test_status_table_reports_each_failure_with_its_reason_and_traceback(done, capsys):
    s, results, _, _ = done
    table = status(s, results)
    assert list(table["state"]) == ["finished", "finished", "failed"]
    row = table.set_index("run_id").loc[failed_id(s)]
    assert row["reason"].startswith("Diverged: diverged at epoch 3: ") and "loss is NaN" in row["reason"]
    assert Path(row["traceback"]).is_file() and "in train_epoch" in Path(row["traceback"]).read_text()
    text = status_text(s, results)
    assert "3 runs: 2 finished, 0 running, 0 pending, 1 failed" in text
    assert f"{failed_id(s)}: Diverged: diverged at epoch 3" in text and row["traceback"] in text
    assert sweep(["status", str(s.file), "--results", str(results)]) == 0
    assert "1 failed" in capsys.readouterr().out


def test_status_shows_the_disk_use_of_each_run_and_of_the_sweep(done, tmp_path):
    s, results, _, _ = done
    shutil.copytree(results, tmp_path / "results")
    results = tmp_path / "results"
    table = status(s, results)
    run_dir = Path(table["run_dir"][0])
    assert table["disk_mb"][0] == pytest.approx(sum(p.stat().st_size for p in run_dir.iterdir()) / 1e6)
    assert (table["disk_mb"] > 0).all()
    text = status_text(s, results)
    assert "disk_mb" in text.splitlines()[3] and f"{table['disk_mb'].sum():.1f} MB on disk" in text.splitlines()[1]
    (run_dir / "extra.bin").write_bytes(bytes(3_000_000))  # say, a checkpoint kept
    grown = status(s, results)
    assert grown["disk_mb"][0] == pytest.approx(table["disk_mb"][0] + 3)
    assert list(grown["disk_mb"][1:]) == list(table["disk_mb"][1:])
    assert f"{grown['disk_mb'].sum():.1f} MB on disk" in status_text(s, results)
    assert plan(s, tmp_path / "elsewhere")["state"].eq("pending").all()
    assert status(s, tmp_path / "elsewhere")["disk_mb"].eq(0).all()  # nothing written yet


def test_plan_shows_the_runs_their_varying_fields_and_what_is_finished(done, capsys):
    s, results, _, _ = done
    assert sweep(["plan", str(s.file), "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert "3 runs, 2 already finished, 0 to run, 1 failed" in out
    assert "varying fields:" in out and "algorithm: oac, ngoac" in out and "env: cartpole, Pendulum-v1" in out
    for r in s.runs:
        assert r.run_id in out


def test_retry_failed_reruns_the_failed_runs_only(done, tmp_path):
    s, results, _, _ = done
    copy = tmp_path / "results"
    shutil.copytree(results, copy)
    finished = {
        p: p.stat().st_mtime_ns for p in copy.rglob("status.json") if schema.read_json(p)["status"] == "finished"
    }
    summary = run(s, "local", workers=1, results=copy, retry_failed=True, progress=False)
    assert summary.todo == [failed_id(s)] and summary.local.failed == [failed_id(s)]  # it fails again, for real
    assert finished == {p: p.stat().st_mtime_ns for p in finished}


def test_an_added_axis_value_runs_only_the_new_runs(done, tmp_path):
    s, results, _, _ = done
    shutil.copytree(results, tmp_path / "results")
    path = tmp_path / "sweep.toml"
    shutil.copy(s.file, path)  # the same file (same content) in another place: the same sweep
    assert run(load_sweep(path), results=tmp_path / "results", progress=False).todo == []
    path.write_text(path.read_text().replace('algorithm = ["oac", "ngoac"]', 'algorithm = ["oac", "ngoac", "sac"]'))
    grown = load_sweep(path)
    new = [r.run_id for r in grown.runs if r.run_id not in {o.run_id for o in s.runs}]
    assert len(new) == 1
    summary = run(grown, "local", workers=1, results=tmp_path / "results", progress=False)
    assert summary.todo == new and summary.local.finished == new
    manifest = schema.read_json(tmp_path / "results/local" / schema.SWEEP_MANIFEST)
    assert len(manifest["runs"]) == 4 and len(manifest["history"]) == 2


def test_a_results_folder_of_another_sweep_file_is_refused(done, tmp_path, capsys):
    s, results, _, _ = done
    other = sweep_file(tmp_path / "other.toml", "local", "[grid]\ndelta = [3]")  # the same name, another file
    before = sorted(p.name for p in (results / "local").iterdir())
    manifest = (results / "local" / schema.SWEEP_MANIFEST).read_text()
    with pytest.raises(SweepError, match=r"other.toml: the results folder .*local belongs to another sweep file"):
        run(load_sweep(other), results=results, progress=False)
    for command in ("run", "plan", "status", "cancel"):
        assert sweep([command, str(other), "--results", str(results)]) == 2
        assert "belongs to another sweep file" in capsys.readouterr().err
    assert sorted(p.name for p in (results / "local").iterdir()) == before
    assert (results / "local" / schema.SWEEP_MANIFEST).read_text() == manifest


# ----------------------------------------------------------------------------- damaged and lost files
def copy_of(done, tmp_path):
    s, results, _, _ = done
    shutil.copytree(results, tmp_path / "results")
    return s, tmp_path / "results"


def test_a_finished_run_with_a_corrupt_metrics_file_is_damaged_and_retry_failed_retrains_it(done, tmp_path, capsys):
    s, results = copy_of(done, tmp_path)
    ok, hurt = [r.run_id for r in s.runs if r.config.env == "cartpole"]
    bad = results / "local" / hurt / schema.METRICS
    bad.write_bytes(b"PAR1 not parquet")
    kept = {p: p.stat().st_mtime_ns for p in (results / "local" / ok).iterdir()}
    table = status(s, results).set_index("run_id")
    assert (table.loc[ok, "state"], table.loc[hurt, "state"]) == ("finished", "damaged")
    assert table.loc[hurt, "reason"].startswith(f"{bad}: corrupt Parquet file")
    again = f"sweep run {s.file} --results {results} --retry-failed"
    text = status_text(s, results)
    assert "3 runs: 1 finished, 0 running, 0 pending, 1 failed, 1 damaged" in text
    assert f"{hurt}: {bad}: corrupt Parquet file" in text and again in text
    assert "1 damaged (--retry-failed retrains them" in plan_text(s, results)
    assert sweep(["run", str(s.file), "--results", str(results), "--no-progress"]) == 1  # left alone, and said so
    out = capsys.readouterr().out
    assert "1 damaged runs left alone" in out and f"`sweep run {s.file} --results {results} --retry-failed`" in out
    assert bad.read_bytes() == b"PAR1 not parquet"
    buf = io.StringIO()
    summary = run(s, "local", workers=1, results=results, retry_failed=True, progress=False, out=buf)
    assert sorted(summary.todo) == sorted([hurt, failed_id(s)]) and summary.local.finished == [hurt]
    (aside,) = (results / "local" / DAMAGED).iterdir()
    assert aside.name.startswith(f"{hurt}-") and (aside / schema.METRICS).read_bytes() == b"PAR1 not parquet"
    assert (aside / schema.CONFIG).is_file() and (aside / schema.STATUS).is_file()
    said = buf.getvalue()
    assert f"{hurt}: damaged, moved to {aside}" in said and "a finished run is never overwritten" in said
    assert status(s, results).set_index("run_id").loc[hurt, "state"] == "finished"
    assert list(metrics(results / "local" / hurt)["epoch"]) == list(range(1, 7))
    assert kept == {p: p.stat().st_mtime_ns for p in kept}
    import analysis

    assert sorted(analysis.load(results / "local").runs["run_id"]) == sorted(r.run_id for r in s.runs)


def test_a_garbage_status_json_says_what_to_do_and_retry_failed_keeps_its_progress(done, tmp_path):
    s, results = copy_of(done, tmp_path)
    rid = s.runs[0].run_id
    run_dir = results / "local" / rid
    before = metrics(run_dir)
    (run_dir / schema.STATUS).write_bytes(b"\x00{garbage")
    row = status(s, results).set_index("run_id").loc[rid]
    assert row["state"] == "failed" and row["reason"].startswith(f"{run_dir / schema.STATUS}: corrupt JSON")
    text = status_text(s, results)
    assert f"sweep run {s.file} --results {results} --retry-failed" in text
    assert f"{rid}: {run_dir / schema.STATUS}: corrupt JSON" in text and "rebuilds it (the run had finished)" in text
    from agents.rundir import RunDirError
    from agents.train import train

    with pytest.raises(RunDirError, match=r"status.json: corrupt JSON .*--retry-failed"):  # what `sweep train` says
        train(s.runs[0].config, run_dir, progress=False)
    buf = io.StringIO()
    summary = run(s, "local", workers=1, results=results, retry_failed=True, progress=False, out=buf)
    assert rid in summary.todo and summary.local.finished == [rid]
    assert schema.read_json(run_dir / schema.STATUS)["status"] == "finished"
    pd.testing.assert_frame_equal(metrics(run_dir), before)  # rebuilt from its files: nothing trained again
    (aside,) = (results / "local" / DAMAGED).glob(f"{rid}-*/{schema.STATUS}")
    assert aside.read_bytes() == b"\x00{garbage"
    assert f"{rid}: unreadable {schema.STATUS} moved to {aside.parent}; it had finished" in buf.getvalue()


def test_a_garbage_status_json_of_an_interrupted_run_continues_from_its_checkpoint(tmp_path):
    from agents.train import train
    from launcher.results import write_manifest

    s = load_sweep(sweep_file(tmp_path / "g.toml", "g", "[grid]\nalgorithm = 'sac'", epochs=12, eval_interval=2))
    results = tmp_path / "results"
    write_manifest(s, results / "g")
    (r,) = s.runs
    run_dir = results / "g" / r.run_id
    assert train(r.config, run_dir, progress=False, stop=StopAfter(5))["status"] == "interrupted"
    before = metrics(run_dir)
    (run_dir / schema.STATUS).write_text("{not json")
    assert status(s, results)["repair"].tolist() == ["continue"]
    buf = io.StringIO()
    summary = run(s, "local", workers=1, results=results, retry_failed=True, progress=False, out=buf)
    assert summary.local.finished == [r.run_id] and "it continues from its checkpoint" in buf.getvalue()
    after = metrics(run_dir)
    assert list(after["epoch"]) == list(range(1, 13))
    assert after.head(5)["wall_seconds"].tolist() == before["wall_seconds"].tolist()  # continued, not restarted


def test_a_lost_or_corrupt_sweep_json_is_restored_by_sweep_adopt_keeping_the_finished_runs(done, tmp_path, capsys):
    s, results = copy_of(done, tmp_path)
    folder = results / "local"
    args = [str(s.file), "--results", str(results)]
    runs_before = {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file() and p.parent != folder}
    for damage in ("corrupt", "deleted"):
        if damage == "corrupt":
            (folder / schema.SWEEP_MANIFEST).write_text('{"name": "loc')
        else:
            (folder / schema.SWEEP_MANIFEST).unlink()
        for command in ("status", "run"):
            assert sweep([command, *args]) == 2
            err = capsys.readouterr().err
            assert len(err.strip().splitlines()) == 1 and f"`sweep adopt {s.file} --results {results}`" in err, err
            assert (
                f"{folder / schema.SWEEP_MANIFEST}: corrupt JSON"
                if damage == "corrupt"
                else f"no {schema.SWEEP_MANIFEST}"
            ) in err
        assert sweep(["adopt", *args]) == 0
        out = capsys.readouterr().out
        assert f"{folder / schema.SWEEP_MANIFEST}: rewritten for {s.file}" in out and "3 run folders" in out
        assert list(status(s, results)["state"]) == ["finished", "finished", "failed"]
        assert run(s, results=results, progress=False).todo == []
    (aside,) = (folder / DAMAGED).glob(f"{schema.SWEEP_MANIFEST}-*")
    assert aside.read_text() == '{"name": "loc'
    assert runs_before == {p: p.stat().st_mtime_ns for p in runs_before}  # no run trained again
    assert sweep(["adopt", *args]) == 0 and "already belongs to" in capsys.readouterr().out
    # a folder holding runs that are not this sweep's is refused, and nothing is written
    (folder / schema.SWEEP_MANIFEST).unlink()
    other = folder / "sac_cartpole_elsewhere"
    other.mkdir()
    schema.write_json(other / schema.CONFIG, {"config": {}, "run_id": other.name})
    assert sweep(["adopt", *args]) == 2
    err = capsys.readouterr().err
    assert "sac_cartpole_elsewhere" in err and "not runs of" in err and len(err.strip().splitlines()) == 1
    assert not (folder / schema.SWEEP_MANIFEST).exists()
    # nor is a folder of another sweep file
    shutil.rmtree(other)
    assert sweep(["adopt", *args]) == 0
    capsys.readouterr()
    foreign = sweep_file(tmp_path / "other.toml", "local", "[grid]\ndelta = [3]")
    assert sweep(["adopt", str(foreign), "--results", str(results)]) == 2
    assert "belongs to another sweep file" in capsys.readouterr().err


def test_status_while_a_sweep_writes_its_first_sweep_json_is_not_taken_for_a_foreign_folder(tmp_path, monkeypatch):
    """`sweep status` next to a starting `sweep run`: sweep.json may appear between status's
    look for it and its look at the folder's files (CI saw it once). The folder is then the
    sweep's own, not one that "already holds files but no sweep.json"."""
    import launcher.results

    s = load_sweep(sweep_file(tmp_path / "q.toml", "q", "[grid]\nalgorithm = 'sac'\nseeds = 2"))
    results = tmp_path / "results"
    folder = results / "q"
    folder.mkdir(parents=True)
    read = launcher.results.read_manifest

    def written_just_after_the_look(f):
        found = read(f)
        if found is None:
            monkeypatch.setattr(launcher.results, "read_manifest", read)
            launcher.results.write_manifest(s, folder)  # the other process, a moment later
        return found

    monkeypatch.setattr(launcher.results, "read_manifest", written_just_after_the_look)
    assert list(status(s, results)["state"]) == ["pending", "pending"]


def unused_pid() -> int:
    pid = int(Path("/proc/sys/kernel/pid_max").read_text()) - 1
    while Path(f"/proc/{pid}").exists():
        pid -= 1
    return pid


def test_status_shows_a_dead_local_sweep_process_as_dead(tmp_path):
    from launcher.results import LOCK, write_local, write_manifest

    s = load_sweep(sweep_file(tmp_path / "z.toml", "z", "[grid]\nseeds = 2"))
    folder = tmp_path / "results" / "z"
    folder.mkdir(parents=True)
    write_manifest(s, folder)
    (folder / LOCK).touch()  # left behind; nobody holds it
    gone = unused_pid()
    write_local(
        folder, {"pid": gone, "pid_start": "4242", "sweep": "z", "workers": [{"pid": gone, "start": "4242"}], "runs": 2}
    )
    line = next(x for x in status_text(s, tmp_path / "results").splitlines() if x.startswith("local:"))
    assert line.startswith(f"local: dead (pid {gone} on ") and "running" not in line
    assert f"`sweep run {s.file} --results {tmp_path / 'results'}` continues" in line
    from launcher.results import process_start

    write_local(folder, {"pid": os.getpid(), "pid_start": "1", "sweep": "z", "workers": [], "runs": 2})  # pid reused
    assert process_start(os.getpid()) != "1"
    line = next(x for x in status_text(s, tmp_path / "results").splitlines() if x.startswith("local:"))
    assert line.startswith(f"local: dead (pid {os.getpid()} on ")
    write_local(folder, {"pid": gone, "pid_start": "4242", "sweep": "z", "workers": [], "runs": 2, "ended": "then"})
    assert not any(x.startswith("local:") for x in status_text(s, tmp_path / "results").splitlines())


def start_sweep(path: Path, results: Path) -> subprocess.Popen:
    return start("run", path, results)


def wait_for_epoch(s, results, epoch: int, proc, timeout: float = 60) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        table = status(s, results)
        if (table["state"] == "running").any() and table["epoch"].max() >= epoch:
            return
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.2)
    raise AssertionError("the run did not get going")


def test_cancel_stops_a_local_sweep_and_the_runs_continue_from_their_checkpoints(tmp_path):
    path = sweep_file(tmp_path / "long.toml", "long", "[grid]\nalgorithm = 'sac'", epochs=160, eval_interval=5)
    s = load_sweep(path)
    results = tmp_path / "results"
    proc = start_sweep(path, results)
    wait_for_epoch(s, results, 10, proc)
    assert "local: running (pid" in status_text(s, results)
    done = cancel(s, results, wait_s=30)
    assert done and "stopped" in done[0]
    assert proc.wait(timeout=30) == 3
    assert "stopped" in proc.stdout.read()
    (row,) = status(s, results).itertuples()
    assert row.state == "interrupted" and 10 <= row.epoch < 160 and row.note == "continues from its checkpoint"
    before = metrics(Path(row.run_dir))
    assert (Path(row.run_dir) / schema.CHECKPOINT).exists()
    summary = run(s, "local", workers=1, results=results, progress=False)
    assert summary.local.finished == [row.run_id]
    after = metrics(Path(row.run_dir))
    assert list(after["epoch"]) == list(range(1, 161))  # no epoch missing or repeated
    assert (after["env_steps"].diff().dropna() == 16).all()
    # continued, not started over: the epochs before the checkpoint kept their wall times
    kept = before[before["epoch"] <= row.epoch]
    assert after.head(len(kept))["wall_seconds"].tolist() == kept["wall_seconds"].tolist()


@pytest.mark.parametrize("signals", [1, 2, 3, 40], ids=["once", "twice", "three-times", "held-down"])
def test_ctrl_c_stops_the_hand_out_at_every_level_and_says_how_to_continue(tmp_path, signals):
    """However quickly the Ctrl-Cs come (10 ms apart: within one poll of the pool), the
    hand-out of runs stops: the running run is interrupted (killed at the third), the other
    three never start, and no signal, not even one during shutdown, gives a traceback."""
    path = sweep_file(tmp_path / "q.toml", "q", "[grid]\nalgorithm = 'sac'\nseeds = 4", epochs=400, eval_interval=5)
    s = load_sweep(path)
    results = tmp_path / "results"
    proc = start_sweep(path, results)
    wait_for_epoch(s, results, 5, proc)
    out = press_ctrl_c(proc, min(signals, 3), held=signals > 3)
    assert proc.returncode == 3
    assert f"continue with `sweep run {path}" in out
    assert ("stopping:" if signals == 1 else "killing the workers" if signals >= 3 else "stopping") in out
    table = status(s, results)
    assert sorted(table["state"]) == ["interrupted", "pending", "pending", "pending"], table  # 1 worker
    assert not local_sweep_running(results / "q")
    (stopped,) = [r for r in table.itertuples() if r.state == "interrupted"]
    assert read_status(Path(stopped.run_dir))["status"] == "interrupted"  # recorded, not inferred


def test_a_full_disk_interrupts_the_runs_and_ends_the_sweep_with_one_line(tmp_path, small_disk):
    """Results on a file system too small for the first run's first checkpoint: every run
    is interrupted (not failed), the sweep stops with one line that names the device, no
    temporary file is left, and after space is freed the sweep finishes from there."""
    disk = small_disk(150)  # a checkpoint of this config is ~100 KB, written next to the old one
    path = sweep_file(
        tmp_path / "full.toml", "full", "[grid]\nalgorithm = 'sac'\nseeds = 4", epochs=30, eval_interval=2, extra=""
    )
    path.write_text(path.read_text().replace("checkpoint_interval = 0", "checkpoint_interval = 5"))
    s = load_sweep(path)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "launcher.cli",
            "run",
            str(path),
            "--results",
            str(disk.path),
            "--workers",
            "1",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 3 and "Traceback" not in out, out
    (line,) = [x for x in out.splitlines() if x.startswith("no space left")]
    assert f"on {disk.path}" in line and " interrupted, " in line and "free space and run again" in line
    table = status(s, disk.path)
    assert set(table["state"]) <= {"interrupted", "pending"} and (table["state"] == "interrupted").any(), table
    assert not list(disk.path.rglob("*.tmp")) and not list(disk.path.rglob(schema.TRACEBACK))
    disk.resize(4096)
    summary = run(s, "local", workers=1, results=disk.path, progress=False)
    assert sorted(summary.local.finished) == sorted(table["run_id"])
    for run_dir in status(s, disk.path)["run_dir"]:
        assert list(metrics(run_dir)["epoch"]) == list(range(1, 31))  # no epoch missing or repeated


def test_a_full_disk_under_sweep_train_is_one_line_and_the_run_resumes(tmp_path, small_disk):
    disk = small_disk(150)
    out_dir = disk.path / "run"
    args = ["train", "--out", str(out_dir), "--no-progress"]
    args += tiny_run.flags(algorithm="sac", epochs=30, eval_interval=2, checkpoint_interval=5)
    proc = subprocess.run([sys.executable, "-m", "launcher.cli", *args], capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 3 and "Traceback" not in out and len(proc.stderr.strip().splitlines()) == 1, out
    assert "no space left on" in proc.stderr and str(disk.path) in proc.stderr
    assert read_status(out_dir).get("status") in ("interrupted", "running")  # running: too full to say more
    assert not list(disk.path.rglob("*.tmp")) and not (out_dir / schema.TRACEBACK).exists()
    disk.resize(4096)
    assert sweep(args) == 0
    assert list(metrics(out_dir)["epoch"]) == list(range(1, 31))


def test_a_worker_that_dies_gets_its_run_recorded_failed_and_the_others_go_on(tmp_path):
    path = sweep_file(tmp_path / "d.toml", "d", "[grid]\nalgorithm = 'sac'\nepochs = [400, 6]", eval_interval=5)
    s = load_sweep(path)
    results = tmp_path / "results"
    proc = start_sweep(path, results)
    wait_for_epoch(s, results, 5, proc)
    (worker,) = schema.read_json(results / "d" / "local.json")["workers"]
    os.kill(worker["pid"], signal.SIGKILL)  # e.g. the kernel's out-of-memory killer
    assert proc.wait(timeout=60) == 1
    killed, other = status(s, results).itertuples()
    assert killed.state == "failed" and killed.reason == "the worker process died (exit code -9)"
    assert other.state == "finished"
    assert "FAILED" in proc.stdout.read()


def test_plan_is_a_table_of_the_runs_and_nothing_is_written(tmp_path):
    s = load_sweep(sweep_file(tmp_path / "p.toml", "p", "[grid]\ndelta = [0.1, 10]\nseeds = 2"))
    table = plan(s, tmp_path / "results")
    assert list(table.columns) == ["run_id", "seed", "delta", "state"] and len(table) == 4  # RunConfig order
    assert set(table["state"]) == {"pending"} and not (tmp_path / "results").exists()


def test_sacct_and_squeue_lines_with_array_ranges_are_read():
    from launcher.slurm import parse_states

    text = "12_0|COMPLETED\n12_1|RUNNING\n12_[2-4,7%2]|PENDING\n13|CANCELLED by 0\n13.batch|CANCELLED\n"
    assert parse_states(text) == {
        "12_0": "COMPLETED",
        "12_1": "RUNNING",
        "12_2": "PENDING",
        "12_3": "PENDING",
        "12_4": "PENDING",
        "12_7": "PENDING",
        "13": "CANCELLED",
    }


def test_waiting_on_slurm_prints_each_new_count_once_and_stops_when_nothing_is_active_or_at_the_timeout():
    from launcher.slurm import wait_until_idle

    looks = [("a", "2 running", True), ("b", "2 running", True), ("c", "1 running, 1 finished", True)]
    looks.append(("d", "2 finished", False))
    out = io.StringIO()
    assert wait_until_idle(iter(looks).__next__, "runs", poll_s=0, timeout_s=None, out=out) == "d"
    lines = [line.split(" ", 1)[1] for line in out.getvalue().splitlines()]  # after the time
    assert lines == ["2 running", "1 running, 1 finished", "2 finished"]
    with pytest.raises(TimeoutError, match="sweep q: runs still active after 0 s"):
        wait_until_idle(lambda: ("a", "1 running", True), "sweep q: runs", poll_s=0.01, timeout_s=0.05, out=out)


def test_a_job_that_just_finished_is_known_while_accounting_lags(tmp_path, monkeypatch):
    """Seen on the test cluster: for a few seconds after an array's tasks end, sacct lists
    only the array's own record (`1|COMPLETED`, no `1_0`), and plain squeue no longer shows
    the tasks. The controller still knows them (squeue --states=all, for MinJobAge), so the
    state must come from there, not read as UNKNOWN."""
    from launcher.slurm import SLURM_JOBS, job_states

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "sacct").write_text("#!/bin/sh\necho '1|COMPLETED'\n")
    (bin_dir / "squeue").write_text(
        '#!/bin/sh\ncase " $* " in *" -t all "*|*" --states=all "*) printf \'1_0|COMPLETED\\n1_1|FAILED\\n\';; esac\n'
    )
    for tool in ("sacct", "squeue"):
        (bin_dir / tool).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    folder = tmp_path / "sweep"
    schema.write_json(folder / SLURM_JOBS, {"submissions": [{"array_id": "1", "jobs": {"a": "1_0", "b": "1_1"}}]})
    assert job_states(folder) == {"a": ("1_0", "COMPLETED"), "b": ("1_1", "FAILED")}


def test_sacct_s_array_record_stands_for_its_tasks_when_nothing_else_knows_them(tmp_path, monkeypatch):
    """Past the controller's MinJobAge with sacct still lagging: the array's own record
    is the only word on its tasks."""
    from launcher.slurm import SLURM_JOBS, job_states

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "sacct").write_text("#!/bin/sh\necho '7|COMPLETED'\n")
    (bin_dir / "squeue").write_text("#!/bin/sh\nexit 0\n")
    for tool in ("sacct", "squeue"):
        (bin_dir / tool).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    folder = tmp_path / "sweep"
    schema.write_json(folder / SLURM_JOBS, {"submissions": [{"array_id": "7", "jobs": {"a": "7_0"}}]})
    assert job_states(folder) == {"a": ("7_0", "COMPLETED")}


def test_runs_are_launched_seed_by_seed_so_a_stopped_sweep_stays_balanced(tmp_path, monkeypatch):
    """A study over several sittings: each seed's runs go before the next seed's (each seed in
    the file's order), so a sweep stopped part way has every cell at the same number of seeds,
    give or take one; a finished run is not launched again."""
    import launcher.api

    path = sweep_file(tmp_path / "b.toml", "b", "[grid]\nalgorithm = ['oac', 'ngoac']\ndelta = [0.1, 10]\nseeds = 3")
    s = load_sweep(path)
    assert [r.config.seed for r in s.runs][:3] == [0, 1, 2]  # the file's order is cell by cell
    launched = []
    monkeypatch.setattr(launcher.api, "run_local", lambda sweep, folder, runs, *args: launched.extend(runs))
    first = s.runs[0]
    summary = run(s, results=tmp_path, progress=False)
    assert [r.config.seed for r in launched] == [0] * 4 + [1] * 4 + [2] * 4
    assert [r.run_id for r in launched if r.config.seed == 0] == [r.run_id for r in s.runs if r.config.seed == 0]
    assert summary.todo == [r.run_id for r in launched]
    (tmp_path / "b" / first.run_id).mkdir()
    schema.write_json(tmp_path / "b" / first.run_id / schema.STATUS, {"status": "finished", "epoch": 6, "score": 1.0})
    launched.clear()
    run(s, results=tmp_path, progress=False)
    assert first.run_id not in [r.run_id for r in launched] and len(launched) == 11


def test_a_grid_sweep_has_a_grid_plan_and_its_folder_is_read_once(tmp_path, monkeypatch):
    import launcher.api
    from launcher.plans import GridPlan, plan_of
    from launcher.results import write_manifest

    s = load_sweep(ROOT / "sweeps/quickstart.toml")
    assert isinstance(plan_of(s), GridPlan)
    write_manifest(s, tmp_path / s.name)
    owners = count_calls(monkeypatch, launcher.api, "check_owner")
    for read in (status_text, plan_text, status, plan):
        owners.clear()
        read(s, tmp_path)
        assert len(owners) == 1, read.__name__  # the owner checked once, the table read once
    owners.clear()
    monkeypatch.setattr(launcher.api, "run_local", lambda *args: None)  # what run launches is not the point here
    assert len(run(s, results=tmp_path, progress=False).todo) == len(s.runs)
    assert len(owners) == 1


# ----------------------------------------------------------------------------- --set overrides
def test_overrides_set_values_of_the_file_as_toml_and_slurm_ones_keep_run_ids(tmp_path):
    path = sweep_file(tmp_path / "o.toml", "o", "[grid]\nalgorithm = ['oac', 'ngoac']\nseeds = 3", epochs=40)
    plain = load_sweep(path)
    smoke = load_sweep(path, ["base.epochs=5", "grid.seeds=1", "slurm.partition=gpu", "grid.delta=[0.1, 10]"])
    assert len(plain.runs) == 6 and len(smoke.runs) == 4
    assert {r.config.epochs for r in smoke.runs} == {5} and {r.config.delta for r in smoke.runs} == {0.1, 10.0}
    assert smoke.slurm.partition == "gpu" and smoke.overrides[0] == "base.epochs=5"
    on_gpu = load_sweep(path, ["slurm.partition=gpu", "slurm.time_min=30"])
    assert [r.run_id for r in on_gpu.runs] == [r.run_id for r in plain.runs]  # resources are no part of a run
    assert on_gpu.slurm.time_min == 30
    several = sweep_file(tmp_path / "s.toml", "s", "[[grid]]\nalgorithm = 'oac'\n[[grid]]\nalgorithm = 'sac'")
    assert {r.config.seed for r in load_sweep(several, ["grid[1].seeds=[4, 5]"]).runs} == {0, 4, 5}


@pytest.mark.parametrize(
    "override, words",
    [
        ("base.epochs=-3", "o.toml: base: field 'epochs' = -3: must be >= 1"),  # the file's message
        ("base.epoch=5", "o.toml: base: unknown field 'epoch' (did you mean 'epochs'?)"),
        ("epochs", "expected TABLE.KEY=VALUE"),
        ("grid[2].seeds=1", "the file has no table grid[2]"),
        ("name.x=1", "name is a value, not a table"),
    ],
)
def test_a_bad_override_is_one_error_naming_the_file_the_field_and_the_value(tmp_path, capsys, override, words):
    path = sweep_file(tmp_path / "o.toml", "o", "[grid]\nalgorithm = ['oac', 'ngoac']")
    with pytest.raises(SweepError, match=re.escape(words)):
        load_sweep(path, [override])


def test_each_run_keeps_the_log_of_the_worker_that_trained_it(tmp_path):
    """train.log in the run folder: what the worker printed while it trained the run (a
    failure's traceback too), appended over attempts."""
    path = sweep_file(
        tmp_path / "log.toml", "log", "[[grid]]\nalgorithm = 'sac'\n[[grid]]\nenv = 'Pendulum-v1'\nlr_critic = 1e30"
    )
    s = load_sweep(path)
    results = tmp_path / "results"
    summary = run(s, "local", workers=1, results=results, progress=False)
    assert len(summary.local.finished) == 1 and len(summary.local.failed) == 1
    ok, bad = (results / "log" / r for r in (summary.local.finished[0], summary.local.failed[0]))
    log = (ok / schema.RUN_LOG).read_text()
    assert f"{ok.name}: pid " in log and f"{ok.name}: finished at epoch 6" in log
    failed = (bad / schema.RUN_LOG).read_text()
    assert "Traceback (most recent call last)" in failed and "diverged at epoch" in failed
    run(s, "local", workers=1, results=results, retry_failed=True, progress=False)
    assert (bad / schema.RUN_LOG).read_text().count(" trains it") == 2  # a second attempt appends


def test_overrides_from_the_shell_are_recorded_and_a_folder_refuses_other_ones(tmp_path, capsys):
    path = sweep_file(tmp_path / "sm.toml", "sm", "[grid]\nalgorithm = ['oac', 'ngoac']\nseeds = 3", epochs=400)
    results = tmp_path / "results"
    smoke = ["--set", "base.epochs=3", "--set", "grid.seeds = 1"]
    assert sweep(["run", str(path), "--results", str(results), "--workers", "1", "--no-progress", *smoke]) == 0
    table = status(load_sweep(path, ["base.epochs=3", "grid.seeds=1"]), results)
    assert list(table["state"]) == ["finished", "finished"] and set(table["epochs"]) == {3}
    manifest = schema.read_json(results / "sm" / schema.SWEEP_MANIFEST)
    assert manifest["overrides"] == ["base.epochs=3", "grid.seeds=1"]  # the effective sweep
    capsys.readouterr()
    assert sweep(["status", str(path), "--results", str(results)]) == 2  # the file alone: other runs
    err = capsys.readouterr().err
    assert "with --set base.epochs=3 --set grid.seeds=1, and this command has no --set" in err
    assert sweep(["plan", str(path), "--results", str(results), *smoke, "--set", "slurm.partition=gpu"]) == 0
    assert "2 runs, 2 already finished" in capsys.readouterr().out  # [slurm] overrides are no part of the runs
    assert sweep(["status", str(path), "--results", str(results), *smoke, "--set", "slurm.partition=gpu"]) == 0


def test_a_sweep_run_first_on_fewer_seeds_by_set_grows_in_its_folder_without_it(tmp_path, capsys):
    # seeds 0-1 first (--set), then the file's 3: the folder's runs are runs of the grown sweep
    path = sweep_file(tmp_path / "gr.toml", "gr", "[grid]\nalgorithm = 'sac'\nseeds = 3", epochs=3)
    results = tmp_path / "results"
    first = ["run", str(path), "--results", str(results), "--workers", "1", "--no-progress"]
    assert sweep([*first, "--set", "grid.seeds=2"]) == 0
    stamps = {p.parent.name: p.stat().st_mtime_ns for p in (results / "gr").glob("*/status.json")}
    assert len(stamps) == 2
    capsys.readouterr()
    assert sweep(first) == 0
    assert "1 finished, 0 failed" in capsys.readouterr().out  # only seed 2 trained
    table = status(load_sweep(path), results)
    assert list(table["state"]) == ["finished"] * 3
    assert {
        p.parent.name: p.stat().st_mtime_ns for p in (results / "gr").glob("*/status.json") if p.parent.name in stamps
    } == stamps
    assert schema.read_json(results / "gr" / schema.SWEEP_MANIFEST)["overrides"] == []
    # a --set that plans other runs than the folder's is still refused
    assert sweep([*first, "--set", "base.epochs=4"]) == 2
    assert "their runs differ" in capsys.readouterr().err


def test_a_renamed_sweep_runs_into_its_own_folder_and_is_reported_from_there(tmp_path):
    path = sweep_file(tmp_path / "rn.toml", "rn", "[grid]\nalgorithm = 'sac'", epochs=3)
    results = tmp_path / "results"
    renamed = ["--set", 'name="rn-smoke"']
    assert sweep(["run", str(path), "--results", str(results), "--workers", "1", "--no-progress", *renamed]) == 0
    assert (results / "rn-smoke" / schema.SWEEP_MANIFEST).exists() and not (results / "rn").exists()
    assert sweep(["report", str(path), "--results", str(results), "--tables-only", *renamed]) == 0
    assert (results / "rn-smoke" / "report" / "index.md").exists()
