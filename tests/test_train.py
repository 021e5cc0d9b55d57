"""SAC's pieces against closed forms, and whole (tiny) training runs: output files,
determinism, resume after a signal, divergence, bad input."""

import dataclasses
import math
import os
import signal
import subprocess
import socket
import sys
import time

import numpy as np
import pandas as pd
import pytest
import torch

from agents import schema
from agents.config import NOT_IDENTITY, ConfigError, identity, preset, run_id
from agents.rundir import RunDirError
from agents.sac import SAC, UPDATE_STATS, Normalizer, ReplayBuffer, confidence_bound, tanh_gaussian
from agents.stops import StopRequests
from agents.train import train
from launcher.cli import main as sweep
from stops import StopAfter
import tiny_run


def tiny(**kw):
    return tiny_run.config(**kw)


def metrics(run_dir):
    return pd.read_parquet(run_dir / schema.METRICS)


# ----------------------------------------------------------------------------- pieces
def test_lower_bound_with_beta_minus_one_is_the_min():
    g = torch.Generator().manual_seed(0)
    q1, q2 = torch.randn(100, generator=g), torch.randn(100, generator=g)
    assert torch.allclose(confidence_bound(q1, q2, -1.0), torch.minimum(q1, q2), atol=1e-6)  # erratum 9
    assert torch.allclose(confidence_bound(q1, q2, 1.0), torch.maximum(q1, q2), atol=1e-6)


def test_tanh_gaussian_log_prob_matches_torch_distributions():
    g = torch.Generator().manual_seed(1)
    mu, std = torch.randn(50, 3, generator=g), torch.rand(50, 3, generator=g) + 0.1
    action, log_prob = tanh_gaussian(mu, std, torch.randn(50, 3, generator=g))
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Independent(torch.distributions.Normal(mu, std), 1), [torch.distributions.TanhTransform()]
    )
    assert torch.allclose(log_prob, dist.log_prob(action.clamp(-1 + 1e-6, 1 - 1e-6)), atol=1e-3)


def test_normalizer_tracks_the_mean_and_variance_of_all_batches():
    x = torch.randn(1000, 3, generator=torch.Generator().manual_seed(2)) * torch.tensor([1.0, 5.0, 0.1]) + torch.tensor(
        [2.0, -1.0, 0.0]
    )
    n = Normalizer(3)
    for chunk in x.split(64):
        n.update(chunk)
    assert torch.allclose(n.mean, x.mean(0), atol=1e-4)
    assert torch.allclose(n.var, x.var(0, unbiased=False), rtol=1e-3)


def test_replay_buffer_wraps_and_mixes_online_and_offline():
    buf = ReplayBuffer(100, 1, 1, torch.device("cpu"))
    for start in range(0, 150, 10):  # 150 transitions into a ring of 100: the oldest 50 are gone
        ids = torch.arange(start, start + 10, dtype=torch.float32)
        buf.add(ids[:, None], ids[:, None], ids, ids[:, None], torch.zeros(10))
    assert buf.size == 100
    g = torch.Generator().manual_seed(0)
    obs = buf.sample(5000, g)[0].squeeze(-1)
    assert obs.min() >= 50 and obs.max() <= 149
    # eq. 5.4/5.5: half of each batch from the newest 20 transitions, half from all 100
    obs = buf.sample(4000, g, online_fraction=0.5, online_size=20)[0].squeeze(-1)
    assert obs[:2000].min() >= 130 and abs(obs[2000:].mean().item() - 99.5) < 2.0
    restored = ReplayBuffer(100, 1, 1, torch.device("cpu"))
    restored.load_state_dict(buf.state_dict())
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    for a, b in zip(buf.sample(64, g1, 0.25, 20), restored.sample(64, g2, 0.25, 20)):
        assert torch.equal(a, b)


def test_critic_target_bootstraps_on_truncation_not_on_termination():
    sac = SAC(4, 1, tiny(gamma=0.9, beta_lb=-1.0))
    g = torch.Generator().manual_seed(3)
    next_obs, next_action = torch.randn(2, 4, generator=g), torch.rand(2, 1, generator=g) * 2 - 1
    log_prob, alpha = torch.tensor([0.3, -0.7]), torch.tensor(0.2)
    with torch.no_grad():
        target = sac.td_target(
            torch.tensor([1.0, 1.0]), next_obs, next_action, log_prob, torch.tensor([1.0, 0.0]), alpha
        )
        q_min = torch.minimum(*sac.target_critics(next_obs, next_action))
    assert target[0].item() == pytest.approx(1.0)  # terminated: the reward alone
    # eq. 3.10 with beta_LB = -1: r + gamma (min(Q1', Q2') - alpha log pi)
    assert target[1].item() == pytest.approx(1.0 + 0.9 * (q_min[1].item() + 0.2 * 0.7), rel=1e-6)


# ----------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "ngoac"
    cfg = tiny(algorithm="ngoac", delta=5.0, beta_ub=2.0)
    return cfg, run_dir, train(cfg, run_dir, progress=False)


def test_run_writes_the_schema(finished):
    cfg, run_dir, status = finished
    assert status["status"] == "finished" and status["epoch"] == cfg.epochs
    config = schema.read_json(run_dir / schema.CONFIG)
    assert config["config"]["algorithm"] == "ngoac" and config["device"] == "cpu"
    assert set(config["versions"]) >= {"torch", "gymnasium", "mujoco"} and config["git_commit"]
    machine = config["machine"]  # which machine made it: runs repeat bit for bit only on the same kind of CPU
    assert set(machine) == {"cpu_model", "logical_cores", "torch_threads", "host"}
    assert machine["cpu_model"] and machine["host"] == socket.gethostname()
    assert machine["logical_cores"] == os.cpu_count() and machine["torch_threads"] >= 1
    m = schema.read_table(run_dir / schema.METRICS, schema.METRICS_SCHEMA).to_pandas()
    assert m.epoch.tolist() == list(range(1, cfg.epochs + 1))
    assert (m.env_steps == m.epoch * cfg.num_envs * cfg.n_steps).all()
    evaluated = m.epoch % cfg.eval_interval == 0
    assert m.eval_return[evaluated].notna().all() and m.eval_return[~evaluated].isna().all()
    assert status["score"] == pytest.approx(m.eval_return.dropna().tail(5).mean())
    learning = m.epoch > cfg.warmup_epochs
    assert m.critic_loss[learning].notna().all() and m.critic_loss[~learning].isna().all()
    assert (m.kl[learning] <= cfg.delta * (1 + 1e-5)).all() and m.ls_step[learning].notna().all()
    assert m.binding_fraction[learning].between(0, 1).all() and m.binding_fraction[~learning].isna().all()
    assert m.wall_seconds.is_monotonic_increasing
    check_diagnostics(m, cfg, obs_dim=4)


def check_diagnostics(m: pd.DataFrame, cfg, obs_dim: int) -> None:
    """The learner's diagnostics (agents.sac.UPDATE_STATS, the normalizer's statistics): where and in what range."""
    learning = m.epoch > cfg.warmup_epochs
    stats = m.loc[learning, list(UPDATE_STATS)]
    assert m.loc[~learning, list(UPDATE_STATS)].isna().all().all()  # no update yet
    if not cfg.normalize_obs:
        assert stats.obs_clip_fraction.isna().all() and m.obs_mean.isna().all() and m.obs_std.isna().all()
        stats = stats.drop(columns="obs_clip_fraction")
    assert np.isfinite(stats.to_numpy()).all()
    assert (stats[["q_gap", "td_abs"]] >= 0).all().all() and (m.temperature > 0).all()
    assert stats.sigma.between(math.exp(cfg.log_std_min), math.exp(cfg.log_std_max)).all()
    assert stats.terminal_fraction.between(0, 1).all()
    if cfg.normalize_obs:  # every epoch, warm-up included: the normalizer learns from the first step
        assert stats.obs_clip_fraction.between(0, 1).all()
        mean, std = np.stack(m.obs_mean), np.stack(m.obs_std)
        assert mean.shape == std.shape == (len(m), obs_dim) and np.isfinite(mean).all() and (std > 0).all()
        assert not np.array_equal(std[0], std[-1])  # they move as the run collects


def test_the_diagnostics_change_nothing_the_run_learns(tmp_path, monkeypatch):
    """A run that records the learner's diagnostics learns exactly what it learns without them: the
    same metrics, evaluations and agent, bit for bit, as a run whose update computes no stats."""
    from agents import sac as sac_module

    cfg = tiny(epochs=6)
    train(cfg, tmp_path / "with", progress=False)
    monkeypatch.setattr(
        sac_module.SAC, "update_stats", lambda self, q, *rest: torch.full((len(UPDATE_STATS),), math.nan, dtype=q.dtype)
    )
    train(cfg, tmp_path / "without", progress=False)
    with_, without = metrics(tmp_path / "with"), metrics(tmp_path / "without")
    learned = [c for c in with_.columns if c not in {*UPDATE_STATS, "wall_seconds"}]
    pd.testing.assert_frame_equal(with_[learned], without[learned])
    assert with_.eval_return.notna().sum() == 3 and without.q_mean.isna().all()
    a, b = (torch.load(tmp_path / d / schema.POLICY, weights_only=True)["model"] for d in ("with", "without"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    check_diagnostics(with_, cfg, obs_dim=4)


def test_the_diagnostics_without_observation_normalization(tmp_path):
    cfg = tiny(algorithm="oac", delta=1.0, beta_ub=2.0, epochs=4, eval_interval=4, normalize_obs=False)
    train(cfg, tmp_path / "run", progress=False)
    check_diagnostics(metrics(tmp_path / "run"), cfg, obs_dim=4)


def test_histograms_count_every_action(finished):
    cfg, run_dir, _ = finished
    h = pd.read_parquet(run_dir / schema.HISTOGRAMS)
    per_eval = h[h.source == "exploration"].groupby(["epoch", "dim"])["count"].sum()
    assert (per_eval == cfg.num_envs * cfg.n_steps * cfg.eval_interval).all()
    assert set(h.epoch) == set(range(cfg.eval_interval, cfg.epochs + 1, cfg.eval_interval))
    assert h["bin"].between(0, schema.HIST_BINS - 1).all()
    assert (h[h.source == "evaluation"].groupby("epoch")["count"].sum() >= cfg.eval_episodes).all()


def test_same_seed_same_run_bit_for_bit(tmp_path, finished):
    cfg, run_dir, _ = finished
    train(cfg, tmp_path / "again", progress=False)
    a, b = metrics(run_dir).drop(columns="wall_seconds"), metrics(tmp_path / "again").drop(columns="wall_seconds")
    pd.testing.assert_frame_equal(a, b)
    other = train(tiny(algorithm="ngoac", delta=5.0, beta_ub=2.0, seed=1), tmp_path / "seed1", progress=False)
    assert other["score"] != pytest.approx(schema.read_json(run_dir / schema.STATUS)["score"])


def test_a_longer_run_begins_as_the_shorter_one_bit_for_bit(tmp_path, finished):
    """A run's first N epochs are the N-epoch run's (nothing depends on the epochs still to come), so
    a calibration reads the frontier at fewer steps from a long run's curve (sweeps/reproduction/
    ant-walk-calibration.toml)."""
    cfg, run_dir, _ = finished
    longer = dataclasses.replace(cfg, epochs=2 * cfg.epochs)
    train(longer, tmp_path / "longer", progress=False)
    short, long = (metrics(d).drop(columns="wall_seconds") for d in (run_dir, tmp_path / "longer"))
    assert len(long) == 2 * len(short)
    pd.testing.assert_frame_equal(short, long.iloc[: len(short)])


def test_a_finished_run_is_never_overwritten(finished):
    cfg, run_dir, status = finished
    before = {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()}
    assert train(cfg, run_dir, progress=False) == status
    assert {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()} == before
    with pytest.raises(RunDirError, match="another config"):
        train(tiny(algorithm="oac"), run_dir, progress=False)


@pytest.mark.parametrize(
    "algorithm, check",
    [
        ("sac", lambda m: (m.kl == 0).all() and (m.mean_shift == 0).all()),
        ("oac", lambda m: np.allclose(m.kl, 3.0, rtol=1e-4)),
        ("oac_reptrick", lambda m: np.allclose(m.ls_step, 0.05) and (m.mean_shift > 0).all()),
        ("sac_bangbang", lambda m: (m.bound_fraction == 1.0).all()),
    ],
)
def test_every_strategy_drives_the_exploration(tmp_path, algorithm, check):
    cfg = tiny(algorithm=algorithm, delta=3.0, beta_ub=1.0, epochs=4, eval_interval=4)
    train(cfg, tmp_path / algorithm, progress=False)
    m = metrics(tmp_path / algorithm)
    assert check(m[m.epoch > cfg.warmup_epochs])


def test_divergence_is_recorded_as_failed(tmp_path, monkeypatch):
    from agents import sac as sac_module

    original = sac_module.SAC.update

    def poisoned(self, batch, generator):
        losses = original(self, batch, generator)
        losses.critic = losses.critic * math.nan
        return losses

    monkeypatch.setattr(sac_module.SAC, "update", poisoned)
    with pytest.raises(FloatingPointError, match="diverged"):
        train(tiny(), tmp_path / "nan", progress=False)
    status = schema.read_json(tmp_path / "nan" / schema.STATUS)
    assert status["status"] == "failed" and "diverged at epoch 3: critic loss is NaN" in status["reason"]
    assert "Traceback" in (tmp_path / "nan" / schema.TRACEBACK).read_text()


@pytest.mark.parametrize("algorithm", ["sac", "oac"])
def test_a_real_divergence_is_named_by_its_loss_not_by_the_nan_policy_it_leaves(tmp_path, algorithm):
    """The critics blow up (lr 1e30) and the actor's next step makes the policy NaN: the exploration
    sees that first, mid-epoch, but the reason names the divergence."""
    with pytest.raises(FloatingPointError, match="diverged"):
        train(tiny(algorithm=algorithm, delta=2.0, beta_ub=1.0, lr_critic=1e30), tmp_path / "run", progress=False)
    reason = schema.read_json(tmp_path / "run" / schema.STATUS)["reason"]
    assert reason.startswith("Diverged: diverged at epoch 3: ") and "loss is NaN" in reason, reason


def test_sigterm_checkpoints_and_a_restart_continues_exactly(tmp_path):
    """A run stopped by SIGTERM and started again has the uninterrupted run's metrics."""
    args = tiny_run.flags(
        epochs=60, eval_interval=5, buffer_size=5000, checkpoint_interval=5, algorithm="oac", delta=2, beta_ub=1
    )
    args += ["--threads", "1", "--no-progress"]
    cmd = [sys.executable, "-m", "launcher.cli", "train", *args]
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "stopped")], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    status_file = tmp_path / "stopped" / schema.STATUS
    deadline = time.time() + 120
    while time.time() < deadline:  # wait for the first checkpoint, then stop it
        if (tmp_path / "stopped" / schema.CHECKPOINT).exists():
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    status = schema.read_json(status_file)
    assert status["status"] == "interrupted", (out, err)
    assert 5 <= status["epoch"] < 60
    first = metrics(tmp_path / "stopped")
    assert first.epoch.max() == status["epoch"]
    assert subprocess.run(cmd + ["--out", str(tmp_path / "stopped")], capture_output=True).returncode == 0
    assert subprocess.run(cmd + ["--out", str(tmp_path / "straight")], capture_output=True).returncode == 0
    resumed, straight = metrics(tmp_path / "stopped"), metrics(tmp_path / "straight")
    assert resumed.epoch.tolist() == list(range(1, 61))  # no missing and no duplicated epochs
    pd.testing.assert_frame_equal(resumed.drop(columns="wall_seconds"), straight.drop(columns="wall_seconds"))


def test_a_killed_run_continues_from_its_last_checkpoint(tmp_path):
    """After a hard kill (status still 'running'), files past the checkpoint are dropped."""
    cfg = tiny(epochs=6, checkpoint_interval=2, eval_interval=3)
    train(cfg, tmp_path / "full", progress=False)
    partial = tmp_path / "killed"
    train(tiny(epochs=4, checkpoint_interval=2, eval_interval=3, keep_checkpoint=True), partial, progress=False)
    # forge the kill: the config of the longer run, a checkpoint at epoch 4, status 'running'
    schema.write_json(partial / schema.CONFIG, schema.read_json(tmp_path / "full" / schema.CONFIG))
    schema.write_json(partial / schema.STATUS, {"status": "running", "epoch": 4})
    train(cfg, partial, progress=False)
    assert metrics(partial).epoch.tolist() == list(range(1, 7))


def test_a_second_trainer_of_a_run_folder_is_refused_and_the_first_goes_on(tmp_path):
    """Two `sweep train --out` on one folder (or a requeued job overlapping the one still
    running) would write the same files: the second is refused with one line, exit 2.
    The first is given far more epochs than it can train before it is stopped: with 400, a
    fast idle machine finished them while the second was still importing torch."""
    epochs = 1_000_000
    args = tiny_run.flags(epochs=epochs, eval_interval=5, algorithm="sac")
    args += ["--threads", "1", "--no-progress", "--out", str(tmp_path / "run")]
    cmd = [sys.executable, "-m", "launcher.cli", "train", *args]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while not (tmp_path / "run" / schema.METRICS).exists() and time.time() < deadline:
            assert first.poll() is None, first.communicate()
            time.sleep(0.05)
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2 and len(second.stderr.strip().splitlines()) == 1, second.stderr
        assert f"{tmp_path / 'run'}: is being trained by pid {first.pid} on " in second.stderr
        assert first.poll() is None  # the first trains on
        assert schema.read_json(tmp_path / "run" / schema.STATUS)["pid"] == first.pid
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert schema.read_json(tmp_path / "run" / schema.STATUS)["status"] == "interrupted"
    assert (
        train(
            tiny(epochs=epochs, eval_interval=5, checkpoint_interval=0),
            tmp_path / "run",
            progress=False,
            stop=_stopped(),
        )["status"]
        == "interrupted"
    )  # the lock went with the first: a third may train


def _stopped():
    stop = StopRequests()
    stop.request()
    return stop


def test_run_id_is_stable_and_distinct():
    assert run_id(tiny()) == run_id(tiny())
    assert run_id(tiny()) == run_id(tiny(device="cpu"))
    assert run_id(tiny()) != run_id(tiny(seed=1)) != run_id(tiny(delta=2.0))


@pytest.mark.parametrize(
    "flags, field",
    [
        (["--env", "cartpol"], "env"),
        (["--algorithm", "ngoa"], "algorithm"),
        (["--delta", "0"], "delta"),
        (["--delta", "-3"], "delta"),
        (["--batch-size", "5000", "--buffer-size", "1000"], "batch_size"),
        (["--online-fraction", "1.5"], "online_fraction"),
        (["--epochs", "ten"], "epochs"),
        (["--lr-alpha", "inf"], "lr_alpha"),
        (["--grad-clip", "nan"], "grad_clip"),
        (["--algorithm", "oac", "--delta", "inf"], "delta"),
        (["--env", "CartPole-v1"], "env"),
    ],
)
def test_bad_values_give_one_clear_error_before_training(tmp_path, capsys, flags, field):
    out = tmp_path / "never"
    assert sweep(["train", *flags, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and (field in err[0] or field.replace("_", "-") in err[0]), err
    assert not out.exists()


def test_the_study_preset_is_grid_with_the_calibrations_one_change():
    """Issue 18's preset: the calibration's cheapest candidate that solves Cartpole in 9 of 10
    seeds, `grid` with a 128-128 MLP and nothing else changed, the same for every strategy."""
    for algorithm in ("sac", "ngoac"):
        grid, study = preset("grid", "cartpole", algorithm=algorithm), preset("study", "cartpole", algorithm=algorithm)
        assert {f for f in grid.to_dict() if getattr(grid, f) != getattr(study, f)} == {"preset", "hidden"}
        assert study.hidden == (128, 128)


def test_the_grid_preset_is_laptop_with_a_cheaper_update():
    """Issue 11's preset: what it changes is the update's cost (and the epochs), the same for
    every strategy; what the strategies differ in stays as in laptop."""
    lap, grid = preset("laptop", "cartpole"), preset("grid", "cartpole")
    changed = {f for f in lap.to_dict() if getattr(lap, f) != getattr(grid, f)}
    assert changed == {"preset", "epochs", "hidden", "batch_size", "lr_actor", "lr_critic", "checkpoint_interval"}
    assert grid.hidden == (64, 64) and grid.batch_size == 256 and grid.epochs == 1000
    assert sum(grid.hidden) < sum(lap.hidden) and grid.batch_size < lap.batch_size
    assert (grid.num_envs, grid.n_mc, grid.n_steps, grid.updates_per_step) == (
        lap.num_envs,
        lap.n_mc,
        lap.n_steps,
        lap.updates_per_step,
    )


def test_ngoac_without_a_step_cap_needs_a_finite_kl_bound():
    assert preset("grid", "cartpole", algorithm="ngoac", beta_max=math.inf).beta_max == math.inf
    with pytest.raises(ConfigError, match="beta_max"):
        preset("grid", "cartpole", algorithm="ngoac", beta_max=math.inf, delta=math.inf)


@pytest.mark.parametrize(
    "field, value",
    [
        ("lr_alpha", math.inf),
        ("grad_clip", math.nan),
        ("lr_critic", math.inf),
        ("init_alpha", math.inf),
        ("log_std_min", math.nan),
        ("log_std_max", math.inf),
        ("gamma", math.nan),
        ("lambda_", math.inf),
        ("beta_lb", -math.inf),
        ("online_fraction", math.nan),
        ("tau", math.nan),
        ("lr_explore", math.inf),
    ],
)
def test_every_float_field_must_be_finite(field, value):
    with pytest.raises(ConfigError) as e:
        preset("laptop", "cartpole", **{field: value})
    assert str(e.value).startswith(f"field {field!r} = {value!r}: ") and "finite" in str(e.value)
    assert len(str(e.value).splitlines()) == 1


def test_a_fixed_temperature_is_lr_alpha_0_and_a_negative_rate_is_refused():
    assert preset("laptop", "cartpole", lr_alpha=0.0, init_alpha=0.2).lr_alpha == 0
    with pytest.raises(ConfigError, match=r"^field 'lr_alpha' = -0.001: must be >= 0 \(0 keeps the temperature"):
        preset("laptop", "cartpole", lr_alpha=-1e-3)
    with pytest.raises(ConfigError, match=r"^field 'lr_actor' = 0.0: must be > 0"):
        preset("laptop", "cartpole", lr_actor=0.0)


def test_only_ngoac_and_the_others_take_an_infinite_kl_bound_not_oac():
    assert preset("grid", "cartpole", algorithm="ngoac", delta=math.inf).delta == math.inf
    assert preset("grid", "cartpole", algorithm="ngoac", delta=10, beta_max=math.inf).beta_max == math.inf
    with pytest.raises(ConfigError, match=r"^field 'delta' = inf: OAC needs a finite KL bound"):
        preset("grid", "cartpole", algorithm="oac", delta=math.inf)
    with pytest.raises(ConfigError, match=r"^field 'delta' = nan"):
        preset("grid", "cartpole", algorithm="ngoac", delta=math.nan)


def test_unknown_field_suggests_the_closest():
    with pytest.raises(ConfigError, match="did you mean 'beta_ub'"):
        preset("laptop", "cartpole", beta_ubb=1.0)


def test_compile_and_device_are_not_part_of_a_runs_identity(tmp_path):
    import dataclasses
    from agents.rundir import check_same_config, write_config

    cfg = tiny()
    other_machine = dataclasses.replace(cfg, compile=True, device="cuda")
    assert run_id(cfg) == run_id(other_machine) and run_id(cfg) != run_id(dataclasses.replace(cfg, seed=1))
    write_config(tmp_path, cfg, torch.device("cpu"))
    check_same_config(tmp_path, other_machine)  # continuing on another machine, compiled: the same run
    with pytest.raises(RunDirError, match="lr_critic"):
        check_same_config(tmp_path, dataclasses.replace(cfg, lr_critic=1e-3))


def test_a_damaged_checkpoint_gives_one_error_naming_it(tmp_path):
    run_dir = tmp_path / "run"
    cfg = tiny(epochs=2, checkpoint_interval=1, keep_checkpoint=True)
    train(cfg, run_dir / "first", progress=False)
    state = torch.load(run_dir / "first" / schema.CHECKPOINT, weights_only=False)
    del state["sac"]["model"]["critics.net.flat"]  # a checkpoint of another learner layout
    run_dir.mkdir(exist_ok=True)
    torch.save(state, run_dir / schema.CHECKPOINT)
    with pytest.raises(RunDirError, match=r"checkpoint\.pt: cannot continue from this checkpoint.*move it away"):
        train(cfg, run_dir, progress=False)
    assert "cannot continue" in schema.read_json(run_dir / schema.STATUS)["reason"]
    (run_dir / schema.CHECKPOINT).write_bytes(b"not a checkpoint")
    with pytest.raises(RunDirError, match="checkpoint.pt: cannot continue"):
        train(cfg, run_dir, progress=False)


# ----------------------------------------------------------------------------- identity across versions
# Ids of today's configs, computed before the identity was frozen (issue 12, item 9): they must never change,
# or every finished run of every results folder would be trained again.
TODAYS_IDS = [
    (lambda: preset("laptop", "cartpole"), "sac-cartpole-s0-91eeb551a7"),
    (lambda: preset("grid", "cartpole", algorithm="ngoac", beta_ub=16, delta=10), "ngoac-cartpole-s0-3fdcebf4c0"),
    (lambda: preset("thesis", "ant", algorithm="oac", beta_ub=4, delta=1000, seed=3), "oac-ant-s3-4d3d7a155b"),
    (
        lambda: preset("grid", "cartpole", algorithm="ngoac", beta_max=math.inf, delta=10, beta_ub=4),
        "ngoac-cartpole-s0-86d4c94018",
    ),
]


@pytest.mark.parametrize("make, expected", TODAYS_IDS)
def test_todays_run_ids_never_change(make, expected):
    assert run_id(make()) == expected


def _with_a_later_field(cfg, **value):
    """`cfg` as a RunConfig that has one more field, `later_knob` (default 0.5), as a field added later would."""
    import dataclasses
    from agents.config import RunConfig

    @dataclasses.dataclass(frozen=True)
    class Later(RunConfig):
        later_knob: float = 0.5

    return Later(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}, **value)


def test_a_field_added_later_changes_no_id_at_its_default(tmp_path):
    from agents.rundir import check_same_config, write_config

    cfg = preset("grid", "cartpole", algorithm="ngoac", beta_ub=16, delta=10)
    at_default, off_default = _with_a_later_field(cfg), _with_a_later_field(cfg, later_knob=0.7)
    assert run_id(at_default) == run_id(cfg) == "ngoac-cartpole-s0-3fdcebf4c0"
    assert run_id(off_default) != run_id(cfg)
    assert run_id(off_default) != run_id(_with_a_later_field(cfg, later_knob=0.9))
    write_config(tmp_path, cfg, torch.device("cpu"))  # a config.json from before the field existed
    assert "later_knob" not in schema.read_json(tmp_path / schema.CONFIG)["config"]
    check_same_config(tmp_path, at_default)  # the same run
    with pytest.raises(RunDirError, match="later_knob"):
        check_same_config(tmp_path, off_default)
    write_config(tmp_path, at_default, torch.device("cpu"))  # and one written with the field at its default
    check_same_config(tmp_path, at_default)


def test_the_frozen_identity_fields_are_fields():
    from agents.config import FIELD_TYPES, IDENTITY_FIELDS_V1, NOT_IDENTITY

    assert set(IDENTITY_FIELDS_V1) <= set(FIELD_TYPES) - set(NOT_IDENTITY)
    assert len(set(IDENTITY_FIELDS_V1)) == len(IDENTITY_FIELDS_V1)


# ----------------------------------------------------------------------------- --out
TINY_FLAGS = tiny_run.flags(epochs=3, eval_interval=3)


def _folders(tmp_path):
    """A results root (a sweep folder of one run, a reference folder), a committed study, run directories
    without a sweep.json."""
    root = tmp_path / "results"
    schema.write_json(root / "sweep-a" / schema.SWEEP_MANIFEST, {"name": "sweep-a", "runs": []})
    schema.write_json(root / "sweep-a" / "run-1" / schema.STATUS, {"status": "finished"})
    schema.write_json(root / "thesis" / schema.REFERENCE, {})
    schema.write_json(tmp_path / "study" / schema.STUDY, {})
    schema.write_json(tmp_path / "loose" / "run-2" / schema.CONFIG, {"config": {}})
    return root


@pytest.mark.parametrize(
    "out, why",
    [
        ("{tmp}/results", "holds sweep-a/sweep.json"),
        ("{tmp}/results/sweep-a", "holds sweep.json"),
        ("{tmp}/results/thesis", "holds reference.json"),
        ("{tmp}/study", "holds study.json"),
        ("{tmp}/loose", "holds the run directory run-2"),
        ("{tmp}/results/sweep-a/sweep.json", "not a directory"),
        ("", "an empty path"),
        ("  ", "an empty path"),
    ],
)
def test_out_must_name_a_run_directory_not_a_results_folder(tmp_path, capsys, monkeypatch, out, why):
    _folders(tmp_path)
    out = out.format(tmp=tmp_path)
    monkeypatch.chdir(tmp_path / "study")
    before = sorted(p for p in tmp_path.rglob("*"))
    assert sweep(["train", *TINY_FLAGS, "--out", out, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"sweep train: --out {out!r}: ") and why in err[0], err
    assert sorted(p for p in tmp_path.rglob("*")) == before  # nothing written, not in the current folder either


@pytest.mark.parametrize("threads", ["-3", "0"])
def test_threads_below_one_give_one_line_before_training(tmp_path, capsys, threads):
    assert sweep(["train", *TINY_FLAGS, "--threads", threads, "--out", str(tmp_path / "never"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"sweep train: --threads {threads}: need at least one thread"]
    assert not (tmp_path / "never").exists()


def test_out_may_be_a_new_or_an_existing_run_directory(tmp_path, capsys):
    run_dir = _folders(tmp_path) / "train" / "new"
    assert sweep(["train", *TINY_FLAGS, "--out", str(run_dir), "--no-progress"]) == 0
    assert sweep(["train", *TINY_FLAGS, "--out", str(run_dir), "--no-progress"]) == 0  # finished: left as it is
    assert capsys.readouterr().out.count(f"{run_dir}: finished at epoch 3") == 2


# ----------------------------------------------------------------------------- atomic checkpoints
def test_a_checkpoint_that_fails_mid_write_leaves_the_old_one_and_no_temporary_file(tmp_path, monkeypatch):
    from agents.train import Training

    run_dir = tmp_path / "run"
    cfg = tiny(epochs=2, checkpoint_interval=1, keep_checkpoint=True)
    train(cfg, run_dir, progress=False)
    old = (run_dir / schema.CHECKPOINT).read_bytes()
    files = sorted(p.name for p in run_dir.iterdir())
    state = Training(cfg, run_dir, torch.device("cpu"))

    def disk_full(obj, f, *args, **kwargs):
        (open(f, "wb") if isinstance(f, (str, os.PathLike)) else f).write(b"half a checkpoint")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_full)
    with pytest.raises(OSError, match="No space left"):
        state.save()
    assert (run_dir / schema.CHECKPOINT).read_bytes() == old
    assert sorted(p.name for p in run_dir.iterdir()) == files  # no temporary file left


def test_atomic_write_replaces_whole_files_only(tmp_path):
    path = tmp_path / "sub" / "f.bin"
    schema.atomic_write(path, lambda f: f.write(b"first"))
    with pytest.raises(ValueError):
        schema.atomic_write(path, lambda f: (f.write(b"sec"), int("ond")))
    assert path.read_bytes() == b"first" and os.listdir(path.parent) == ["f.bin"]
    schema.atomic_write_bytes(path, b"second")
    assert path.read_bytes() == b"second" and os.listdir(path.parent) == ["f.bin"]
    # the mode an ordinary new file gets (0666 less the umask), not mkstemp's 0600: run files are for colleagues too
    (tmp_path / "plain").write_bytes(b"")
    assert oct(path.stat().st_mode & 0o777) == oct((tmp_path / "plain").stat().st_mode & 0o777)


# ----------------------------------------------------------------------------- what a finished run keeps
def test_a_finished_run_keeps_its_policy_not_its_checkpoint(finished):
    cfg, run_dir, _ = finished
    assert (run_dir / schema.POLICY).is_file() and not (run_dir / schema.CHECKPOINT).exists()
    policy = torch.load(run_dir / schema.POLICY, weights_only=True)  # plain tensors and numbers: safe to load
    assert policy["config"] == cfg.to_dict() and (policy["obs_dim"], policy["act_dim"]) == (4, 1)
    assert policy["epoch"] == cfg.epochs and (policy["action_low"], policy["action_high"]) == ([-1.0], [1.0])
    # the actor, the critics, the normalizer and the temperature; no target critics, optimizers or replay
    assert {k.split(".")[0] for k in policy["model"]} == {"actor", "critics", "normalizer", "log_alpha"}
    assert sorted(p.name for p in run_dir.iterdir()) == sorted(
        [schema.CONFIG, schema.METRICS, schema.HISTOGRAMS, schema.STATUS, schema.POLICY]
    )


def test_keep_checkpoint_keeps_both_and_names_the_same_run(tmp_path):
    cfg = tiny(epochs=4, checkpoint_interval=2, eval_interval=2)
    kept = dataclasses.replace(cfg, keep_checkpoint=True)
    assert run_id(kept) == run_id(cfg) and not cfg.keep_checkpoint
    assert "keep_checkpoint" not in identity(kept.to_dict()) and "keep_checkpoint" in NOT_IDENTITY
    train(kept, tmp_path / "kept", progress=False)
    assert (tmp_path / "kept" / schema.POLICY).is_file()
    assert torch.load(tmp_path / "kept" / schema.CHECKPOINT, weights_only=False)["epoch"] == 4  # the last epoch's
    train(cfg, tmp_path / "dropped", progress=False)  # its checkpoint of epoch 2 goes at the end
    assert (tmp_path / "dropped" / schema.POLICY).is_file() and not (tmp_path / "dropped" / schema.CHECKPOINT).exists()
    pd.testing.assert_frame_equal(
        metrics(tmp_path / "kept").drop(columns="wall_seconds"),
        metrics(tmp_path / "dropped").drop(columns="wall_seconds"),
    )


def test_keep_checkpoint_is_a_sweep_train_flag(tmp_path):
    assert (
        sweep(["train", *TINY_FLAGS, "--keep-checkpoint", "true", "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    )
    assert (tmp_path / "run" / schema.CHECKPOINT).is_file() and (tmp_path / "run" / schema.POLICY).is_file()
    assert schema.read_json(tmp_path / "run" / schema.CONFIG)["config"]["keep_checkpoint"] is True


def test_the_checkpoint_goes_only_after_the_run_is_recorded_finished(tmp_path, monkeypatch):
    """A crash at any point of the finish leaves a run that is finished or continues from its checkpoint."""
    from agents.train import Training

    run_dir, seen = tmp_path / "run", []
    original = Training.write_status

    def write_status(self, status, reason=None):
        out = original(self, status, reason)
        seen.append((status, (run_dir / schema.POLICY).exists(), (run_dir / schema.CHECKPOINT).exists()))
        return out

    monkeypatch.setattr(Training, "write_status", write_status)
    train(tiny(epochs=4, checkpoint_interval=2, eval_interval=2), run_dir, progress=False)
    assert seen[-1] == ("finished", True, True)  # policy.pt written first, the checkpoint still there
    assert not (run_dir / schema.CHECKPOINT).exists()


def test_a_finished_run_left_with_its_checkpoint_drops_it_when_trained_again(tmp_path):
    """The crash between 'finished' and the checkpoint's removal: the next train finishes the job,
    and leaves everything else as it was."""
    cfg = tiny(epochs=4, checkpoint_interval=2, eval_interval=2)
    status = train(dataclasses.replace(cfg, keep_checkpoint=True), tmp_path / "run", progress=False)
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "run").iterdir() if p.name != schema.CHECKPOINT}
    assert train(cfg, tmp_path / "run", progress=False) == status
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "run").iterdir()} == before


def test_an_interrupted_run_keeps_its_checkpoint_and_no_policy_until_it_finishes(tmp_path):
    cfg = tiny(epochs=4, eval_interval=2)
    assert train(cfg, tmp_path / "run", progress=False, stop=StopAfter(2))["status"] == "interrupted"
    assert (tmp_path / "run" / schema.CHECKPOINT).is_file() and not (tmp_path / "run" / schema.POLICY).exists()
    assert train(cfg, tmp_path / "run", progress=False)["status"] == "finished"
    assert (tmp_path / "run" / schema.POLICY).is_file() and not (tmp_path / "run" / schema.CHECKPOINT).exists()
    assert metrics(tmp_path / "run").epoch.tolist() == [1, 2, 3, 4]


# ----------------------------------------------------------------------------- using a trained agent
@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    """A tiny finished Pendulum-v1 run (actions in [-2, 2]) that kept its checkpoint."""
    run_dir = tmp_path_factory.mktemp("runs") / "pendulum"
    cfg = tiny_run.config("Pendulum-v1", epochs=4, eval_interval=4, keep_checkpoint=True)
    train(cfg, run_dir, progress=False)
    return cfg, run_dir


def test_the_loaded_policy_acts_as_the_trained_actor(pendulum):
    from agents.envs import make_env
    from agents.policy import load_policy

    cfg, run_dir = pendulum
    sac = SAC(3, 1, cfg)
    sac.restore(torch.load(run_dir / schema.CHECKPOINT, weights_only=False)["sac"])
    env = make_env("Pendulum-v1", 16, seed=5)
    obs = env.reset()
    with torch.no_grad():  # what the evaluation plays: tanh(mu), scaled by the env to its bounds
        expected = env.scale_action(torch.tanh(sac.policy(torch.as_tensor(obs))[0]).numpy())
    for where in (run_dir, run_dir / schema.POLICY):
        policy = load_policy(where)
        action = policy.act(obs)
        assert action.dtype == np.float32 and action.shape == (16, 1)
        np.testing.assert_array_equal(action, expected)
        assert list(policy.action_low) == [-2.0] and list(policy.action_high) == [2.0]  # Pendulum's, not [-1, 1]
    np.testing.assert_array_equal(policy.act(obs[3]), expected[3])  # one observation
    as_tensor = policy.act(torch.as_tensor(obs))
    assert isinstance(as_tensor, torch.Tensor) and np.array_equal(as_tensor.numpy(), expected)
    assert policy.temperature == pytest.approx(sac.alpha.item())
    assert policy.config == cfg and policy.env == "Pendulum-v1" and policy.epoch == cfg.epochs
    with torch.no_grad():  # the critics are there to inspect, too
        x, a = torch.as_tensor(obs), torch.as_tensor(expected) / 2.0
        assert torch.equal(policy.sac.critics(policy.sac.normalizer(x), a)[0], sac.critics(sac.normalizer(x), a)[0])


def test_a_run_without_a_policy_gives_one_error_naming_it(tmp_path):
    from agents.policy import load_policy

    with pytest.raises(schema.RunFileError, match=r"policy\.pt: missing.*finished"):
        load_policy(tmp_path)


def _readme_snippets():
    """The python blocks of the section 'Using a trained agent' of docs/commands.md (the
    README's reference, moved out of README.md)."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "commands.md").read_text()
    section = text.split("\n## Using a trained agent", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def _on(block, run_dir):
    """A snippet with its `run = "..."` line naming `run_dir`."""
    import re

    assert re.search(r'^run = ".*"', block, re.M), block
    return re.sub(r'^run = ".*"', lambda _: f"run = {str(run_dir)!r}", block, count=1, flags=re.M)


def test_the_readme_snippets_load_a_policy_and_play_one_episode(pendulum, finished, capsys):
    gymnasium_env, cartpole = _readme_snippets()
    scope = {}
    exec(_on(gymnasium_env, pendulum[1]), scope)
    assert scope["policy"].env == "Pendulum-v1" and "return" in capsys.readouterr().out
    scope = {}
    exec(_on(cartpole, finished[1]), scope)
    assert scope["policy"].env == "cartpole" and "return" in capsys.readouterr().out


# ----------------------------------------------------------------------------- pruned by a search
class Judge:
    """A prune judge as a search hands it to train: records the evaluated rows it sees and
    prunes at `at` (an epoch), or never."""

    def __init__(self, at: int | None = None):
        self.at, self.seen = at, []

    def __call__(self, row: dict) -> str | None:
        assert row["eval_return"] is not None
        self.seen.append(row["epoch"])
        return f"pruned at epoch {row['epoch']} (test)" if row["epoch"] == self.at else None


def test_a_pruned_run_stops_at_its_epoch_for_good_with_its_agent_and_no_score(tmp_path):
    cfg, run_dir = tiny(epochs=8, eval_interval=2, checkpoint_interval=2), tmp_path / "run"
    judge = Judge(at=4)
    status = train(cfg, run_dir, progress=False, prune=judge)
    assert judge.seen == [2, 4]  # evaluated epochs only, and none after the verdict
    assert status["status"] == "pruned" and status["epoch"] == 4 and status["score"] is None
    assert status["reason"] == "pruned at epoch 4 (test)" and schema.read_json(run_dir / schema.STATUS) == status
    assert metrics(run_dir).epoch.tolist() == [1, 2, 3, 4] and not schema.check_run_files(run_dir, 4)
    assert torch.load(run_dir / schema.POLICY, weights_only=True)["epoch"] == 4
    assert not (run_dir / schema.CHECKPOINT).exists() and not (run_dir / schema.RUN_LOCK).exists()
    before = {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()}
    assert train(cfg, run_dir, progress=False) == status  # final: never trained again
    assert {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()} == before


def test_a_continued_run_is_judged_on_its_restored_evaluations_first(tmp_path):
    cfg, run_dir = tiny(epochs=8, eval_interval=2, checkpoint_interval=2), tmp_path / "run"
    assert train(cfg, run_dir, progress=False, stop=StopAfter(4))["status"] == "interrupted"
    judge = Judge()
    assert train(cfg, run_dir, progress=False, prune=judge)["status"] == "finished"
    assert judge.seen == [2, 4, 6, 8]
    judge, again = Judge(at=4), tmp_path / "again"  # a verdict on a restored row: pruned at the checkpoint
    assert train(cfg, again, progress=False, stop=StopAfter(6))["status"] == "interrupted"
    assert train(cfg, again, progress=False, prune=judge)["status"] == "pruned"
    assert judge.seen == [2, 4] and metrics(again).epoch.tolist() == list(range(1, 7))


def test_a_verdict_at_the_last_epoch_leaves_the_run_finished_with_its_score(tmp_path):
    cfg = tiny(epochs=4, eval_interval=2)
    judge = Judge(at=4)
    status = train(cfg, tmp_path / "run", progress=False, prune=judge)
    assert judge.seen == [2, 4] and status["status"] == "finished" and status["score"] is not None


def test_a_pruned_run_whose_status_was_lost_gets_it_rebuilt_as_pruned(tmp_path):
    cfg, run_dir = tiny(epochs=8, eval_interval=2), tmp_path / "run"
    train(cfg, run_dir, progress=False, prune=Judge(at=4))
    before = metrics(run_dir)
    (run_dir / schema.STATUS).unlink()
    status = train(cfg, run_dir, progress=False)
    assert status["status"] == "pruned" and status["epoch"] == 4 and status["score"] is None
    assert "rebuilt" in status["reason"]
    pd.testing.assert_frame_equal(metrics(run_dir), before)  # nothing trained again


def test_a_trainer_that_waits_trains_once_the_holder_lets_go_and_a_stop_ends_the_wait(tmp_path):
    """train(..., wait=True), as a search's trial that shares its runs with another: no
    refusal while the lock is held, training once it is free, RunBusy at a stop request."""
    import fcntl
    import threading

    from agents.rundir import RunBusy

    cfg, run_dir = tiny(epochs=2, eval_interval=2), tmp_path / "run"
    run_dir.mkdir()
    fd = os.open(run_dir / schema.RUN_LOCK, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # another trainer, as far as the lock can tell
    os.write(fd, b"the other trial")
    stop = StopRequests()
    threading.Timer(0.5, stop.request).start()
    with pytest.raises(RunBusy, match="stopped while waiting for the other trial, which trains it"):
        train(cfg, run_dir, progress=False, stop=stop, wait=True)
    assert not (run_dir / schema.STATUS).exists()
    threading.Timer(3.0, os.close, [fd]).start()  # lets go after longer than a refusal's wait (LOCK_WAIT_S)
    t0 = time.monotonic()
    assert train(cfg, run_dir, progress=False, wait=True)["status"] == "finished"
    assert time.monotonic() - t0 > 3.0
