"""`sweep video`: a finished run's agent rendered offscreen (EGL) to an MP4."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from agents.envs import make_env
from agents.policy import load_policy
from agents.train import train
from launcher.cli import main as sweep
import tiny_run

iio = pytest.importorskip("imageio.v3", reason="the video extra (imageio) is not installed")
pytest.importorskip("imageio_ffmpeg", reason="the video extra (imageio-ffmpeg) is not installed")


def _can_render() -> str | None:
    """None where MuJoCo renders offscreen here; else why not. In a child process: a GL
    backend that cannot start aborts the process, not only raises."""
    probe = 'import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()'
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    if out.returncode == 0:
        return None
    return f"MuJoCo cannot render offscreen here (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {out.stderr[-300:]}"


CANNOT_RENDER = _can_render()
pytestmark = pytest.mark.skipif(CANNOT_RENDER is not None, reason=str(CANNOT_RENDER))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "run"
    train(tiny_run.config(epochs=4), path, progress=False)
    return path


def eval_episode_steps(run_dir, seed: int = 0) -> int:
    """The steps of the episode `sweep video` plays, counted without drawing (tanh(mu) is
    deterministic, and the video plays on the env seed seed + 2_000_003)."""
    agent = load_policy(run_dir)
    env = make_env("cartpole", 1, seed=seed + 2_000_003)
    obs, steps = env.reset(), 0
    while True:
        with torch.no_grad():
            mu, _ = agent.sac.policy(torch.as_tensor(obs))
        step = env.step(torch.tanh(mu).numpy())
        obs, steps = step.obs, steps + 1
        if step.done[0]:
            return steps


def test_a_video_of_the_evaluation_policy_has_a_frame_per_step_of_the_size_asked(run_dir, capsys):
    out = run_dir / "eval.mp4"
    assert sweep(["video", str(run_dir), "--size", "160x128"]) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape == (eval_episode_steps(run_dir) + 1, 128, 160, 3)  # the first state, then one per step
    assert f"{out}: 1 episode(s), {len(frames)} frames, 160x128" in capsys.readouterr().out
    changed = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    assert (changed > 0).mean() > 0.8  # the pole moves: frames differ over time
    assert frames.mean() > 1.0  # not a black picture


def test_the_exploration_policy_and_more_episodes(run_dir, tmp_path):
    one, two = tmp_path / "one.mp4", tmp_path / "two.mp4"
    assert sweep(["video", str(run_dir), "--policy", "explore", "--size", "160x128", "--out", str(one)]) == 0
    assert (
        sweep(["video", str(run_dir), "--policy", "explore", "--size", "160x128", "--episodes", "2", "--out", str(two)])
        == 0
    )
    first, both = iio.imread(one, index=None), iio.imread(two, index=None)
    assert len(both) > len(first) > 1
    # the same seed: the same first episode (up to the lossy codec's rounding)
    assert np.abs(both[: len(first)].astype(np.int16) - first).mean() < 1.0


def test_several_runs_play_side_by_side_on_the_same_episode_each_labelled(run_dir, tmp_path, capsys):
    """Each panel is the run's own video on the same seed (up to the codec and the label strip at
    the top); the shorter run holds its last frame while the longer plays on."""
    other = tmp_path / "oac"
    train(tiny_run.config(epochs=4, algorithm="oac", delta=1000.0), other, progress=False)
    alone = {}
    for name, path in (("sac", run_dir), ("oac", other)):
        alone[name] = tmp_path / f"{name}.mp4"
        assert sweep(["video", str(path), "--policy", "explore", "--size", "160x128", "--out", str(alone[name])]) == 0
    both = tmp_path / "both.mp4"
    argv = ["video", str(run_dir), str(other), "--policy", "explore", "--size", "160x128", "--out", str(both)]
    assert sweep(argv) == 0
    frames = iio.imread(both, index=None)
    left, right = (iio.imread(alone[n], index=None) for n in ("sac", "oac"))
    assert len(left) != len(right)  # their episodes end at different steps (15 and 7 frames here)
    assert frames.shape == (max(len(left), len(right)), 128, 320, 3)
    assert f"{both}: 1, 1 episode(s) (left to right), {len(frames)} frames, 320x128" in capsys.readouterr().out
    below = slice(16, None)  # under the label strip (128 // 24 * 1.6 rows)
    for panel, own in ((frames[:, :, :160], left), (frames[:, :, 160:], right)):
        assert np.abs(panel[: len(own), below].astype(np.int16) - own[:, below]).mean() < 2.0
        if len(own) < len(frames):  # the shorter run holds its last frame
            assert np.abs(panel[len(own) :, below].astype(np.int16) - own[-1, below]).mean() < 2.0
        bright = (panel[: len(own), :16] > 200).all(axis=-1).mean(), (own[:, :16] > 200).all(axis=-1).mean()
        assert bright[0] > bright[1] + 0.01  # the label's white letters across the top
    assert sweep(["video", str(run_dir), str(other)]) == 2  # side by side needs a file named
    assert "2 runs side by side: name the MP4 with out (--out)" in capsys.readouterr().err


def test_the_episodes_reported_are_those_played_each_run_left_to_right(run_dir, tmp_path, capsys):
    """--steps cuts the video short of the episodes asked: the line says how many each run
    played (one cut short counts), not how many were asked."""
    steps = eval_episode_steps(run_dir)
    out = tmp_path / "cut.mp4"
    assert sweep(["video", str(run_dir), "--episodes", "50", "--steps", str(steps + 2), "--out", str(out)]) == 0
    assert f"{out}: 2 episode(s), {steps + 3} frames" in capsys.readouterr().out
    argv = ["video", str(run_dir), str(run_dir), "--episodes", "50", "--steps", str(steps - 1), "--out", str(out)]
    assert sweep([*argv, "--size", "160x128"]) == 0
    assert f"{out}: 1, 1 episode(s) (left to right), {steps} frames, 320x128" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, words",
    [
        (["--size", "100x100"], "an MP4's codec takes frame sizes in multiples of 16"),
        (["--size", "big"], "expected WIDTHxHEIGHT"),
        (["--episodes", "0"], "episodes = 0"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(run_dir, capsys, args, words):
    assert sweep(["video", str(run_dir), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_a_run_without_a_policy_or_a_mujoco_env_is_refused(tmp_path, capsys):
    assert sweep(["video", str(tmp_path)]) == 2
    assert "policy.pt: missing" in capsys.readouterr().err
    pendulum = tmp_path / "pendulum"
    train(tiny_run.config("Pendulum-v1", epochs=2), pendulum, progress=False)
    assert sweep(["video", str(pendulum)]) == 2
    assert "env 'Pendulum-v1' has no MuJoCo model to draw" in capsys.readouterr().err


@pytest.mark.parametrize("env", ["ant", "HalfCheetah-v5"])
def test_the_batched_mujoco_and_gymnasium_envs_are_drawn_too(tmp_path, env):
    run_dir = tmp_path / env
    train(tiny_run.config(env, epochs=2, eval_episodes=1), run_dir, progress=False)
    out = tmp_path / f"{env}.mp4"
    assert sweep(["video", str(run_dir), "--size", "160x128", "--steps", "20", "--out", str(out)]) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape == (21, 128, 160, 3) and frames.mean() > 1.0  # the first state, then 20 steps
    assert np.abs(np.diff(frames.astype(np.int16), axis=0)).mean() > 0  # it moves
