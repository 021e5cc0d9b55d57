"""A finished run's agent on video (`sweep video`): its policy.pt played in its environment
and drawn by MuJoCo's offscreen renderer into an MP4.

    from agents.video import record
    video = record("results/quickstart/RUN", policy="explore", episodes=1)   # -> RUN/explore.mp4
    video.path, video.frames, video.episodes

`policy="eval"` plays tanh(mu), the action the evaluations play; `"explore"` samples the
run's exploration policy (its strategy against its critics, as training does), so OAC's
pushes to the action bounds can be watched next to NGOAC's: given several runs, `record`
plays each on the same episode seed and sets them side by side, left to right, each panel
labelled with its strategy and settings.

    record(["results/ant/OAC_RUN", "results/ant/NGOAC_RUN"], "oac-ngoac.mp4", policy="explore")

Cartpole, the batched Ant and Humanoid, and Gymnasium's MuJoCo envs render
(BatchedEnv.physics); others are refused. Without a display set MUJOCO_GL=egl (the `sweep
video` command does) before mujoco is imported. Writing MP4 needs the `video` extra (imageio with imageio-ffmpeg)."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from agents import schema
from agents.envs import make_env
from agents.exploration import explore
from agents.policy import load_policy

POLICIES = ("eval", "explore")

# MuJoCo picks its OpenGL backend when it is first imported: without a display only EGL
# (offscreen) can draw, and a backend that cannot start aborts the process
if "mujoco" not in sys.modules and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")


@dataclass(frozen=True)
class Video:
    path: Path
    frames: int  # one per environment step, and one of each episode's first state
    episodes: tuple[int, ...]  # each run's, left to right, the last one cut short by max_steps counted
    width: int
    height: int


def record(
    run_dirs: str | Path | Sequence[str | Path],
    out: str | Path | None = None,
    policy: str = "eval",
    episodes: int = 1,
    width: int = 640,
    height: int = 480,
    fps: int = 30,
    seed: int = 0,
    max_steps: int | None = None,
) -> Video:
    """Play `episodes` episodes of each run's agent (at most `max_steps` steps in all: a
    preview) and write them to `out` (default RUN_DIR/<policy>.mp4 for one run; several runs
    need `out`): one run fills the frame; several are panels of width x height side by side,
    the same episode seed for each, a panel that ends first holding its last frame. Raises
    ValueError for a bad argument or an env that cannot be drawn."""
    runs = [run_dirs] if isinstance(run_dirs, (str, Path)) else list(run_dirs)
    if not runs:
        raise ValueError("no run to record: give at least one run directory")
    if policy not in POLICIES:
        raise ValueError(f"policy {policy!r}: choose one of {', '.join(POLICIES)}")
    if episodes < 1 or fps < 1 or (max_steps is not None and max_steps < 1):
        raise ValueError(f"episodes = {episodes}, fps = {fps}, steps = {max_steps}: need at least 1")
    if width < 16 or height < 16 or width % 16 or height % 16:
        raise ValueError(f"{width}x{height}: an MP4's codec takes frame sizes in multiples of 16")
    if out is None and len(runs) > 1:
        raise ValueError(f"{len(runs)} runs side by side: name the MP4 with out (--out)")
    out = Path(runs[0]) / f"{policy}.mp4" if out is None else Path(out)
    played = [_play(run, policy, episodes, width, height, seed, max_steps, label=len(runs) > 1) for run in runs]
    panels = [p for p, _ in played]
    longest = max(len(p) for p in panels)
    frames = [np.concatenate([p[min(i, len(p) - 1)] for p in panels], axis=1) for i in range(longest)]
    _write_mp4(out, frames, fps)
    return Video(out, len(frames), tuple(n for _, n in played), width * len(runs), height)


def _play(
    run_dir: str | Path,
    policy: str,
    episodes: int,
    width: int,
    height: int,
    seed: int,
    max_steps: int | None,
    label: bool,
) -> tuple[list[np.ndarray], int]:
    """The frames of one run's episodes (its first state, then one per step; with `label`,
    the run's strategy and settings written in the top left corner of each) and how many
    episodes they show, one that max_steps cut short counted."""
    import mujoco

    agent = load_policy(run_dir)
    env = make_env(agent.env, 1, seed=seed + 2_000_003)  # neither a training nor an evaluation seed
    if env.physics() is None:
        env.close()
        raise ValueError(f"{run_dir}: env {agent.env!r} has no MuJoCo model to draw")
    model = env.physics()[0]
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    model.vis.headlight.ambient[:] = 0.45  # brighter than MuJoCo's default: the envs have no lights of their own
    model.vis.headlight.diffuse[:] = 0.6
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()  # following the first body (the cart, the torso), from the side
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = 1
    camera.distance, camera.azimuth, camera.elevation = 0.6 * model.stat.extent, 90.0, -10.0
    cfg, strategy = agent.config, agent.config.exploration()
    strip = _caption_strip(_caption_text(cfg), width, height) if label else None
    frames = []
    generator = torch.Generator().manual_seed(seed)
    with mujoco.Renderer(model, height, width) as renderer, env:
        obs = env.reset()

        def draw() -> None:
            _, state = env.physics()
            mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            frame = renderer.render()  # a new array each call
            if strip is not None:
                frame[: len(strip)] = strip
            frames.append(frame)

        draw()
        done, steps = 0, 0
        while done < episodes and (max_steps is None or steps < max_steps):
            with torch.no_grad():
                x = torch.as_tensor(obs, dtype=torch.float32)
                mu, sigma = agent.sac.policy(x)
            if policy == "eval":
                action = torch.tanh(mu)
            else:
                action = explore(mu, sigma, agent.sac.q_fn(x), strategy, generator).sample(generator)
            step = env.step(action.numpy())
            obs = step.obs
            draw()  # an episode's end shows its first state next: the env resets at once
            done, steps = done + int(step.done[0]), steps + 1
    return frames, done + int(not step.done[0])  # the loop ran at least once: episodes, max_steps >= 1


def _caption_text(cfg) -> str:
    """ "OAC  delta 1000  beta_UB 16  seed 0": the strategy with its grid's settings (none for
    SAC and SAC-Bang-Bang) and the seed."""
    param = schema.GRID_PARAM.get(cfg.algorithm)
    settings = f"  {param.rstrip('_')} {getattr(cfg, param):g}  beta_UB {cfg.beta_ub:g}" if param else ""
    return f"{schema.STRATEGY_NAMES[cfg.algorithm]}{settings}  seed {cfg.seed}"


def _caption_strip(text: str, width: int, height: int) -> np.ndarray:
    """`text` in white on a dark strip as wide as a frame (drawn once, laid over each frame's
    top rows; Pillow: matplotlib's own image library)."""
    from PIL import Image, ImageDraw, ImageFont

    size = max(10, height // 24)
    image = Image.new("RGB", (width, int(size * 1.6)), (20, 20, 20))
    ImageDraw.Draw(image).text(
        (size // 2, size // 4), text, fill=(255, 255, 255), font=ImageFont.load_default(size=size)
    )
    return np.asarray(image)


def _write_mp4(path: Path, frames: list[np.ndarray], fps: int) -> None:
    try:
        import imageio.v3 as iio
        import imageio_ffmpeg  # noqa: F401  (imageio's MP4 writer needs it)
    except ImportError as e:
        raise ImportError(f"writing MP4 needs the video extra: pip install -e '.[video]' ({e})") from None
    schema.atomic_write(
        path, lambda f: f.write(iio.imwrite("<bytes>", np.stack(frames), extension=".mp4", fps=fps, codec="libx264"))
    )
