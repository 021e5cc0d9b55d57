"""Render a finished run's agent to an MP4: its policy.pt played in its environment, drawn
by MuJoCo's offscreen renderer (EGL where there is no display). `--policy eval` plays
tanh(mu), the action of the evaluations; `--policy explore` samples the run's exploration
policy (its strategy against its critics), so OAC's pushes to the action bounds show next
to NGOAC's: given several runs, they play side by side on the same episode seed, each labelled
with its strategy and settings. Needs the video extra: pip install -e '.[video]'."""

from __future__ import annotations

import argparse
import sys

from . import error


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "run_dirs",
        metavar="RUN_DIR",
        nargs="+",
        help="a finished run's directory (it holds policy.pt); several: side by side, left to right, on the same "
        "episode seed (needs --out)",
    )
    p.add_argument(
        "--policy",
        choices=("eval", "explore"),
        default="eval",
        help="eval: tanh(mu) (default); explore: the run's exploration policy, sampled",
    )
    p.add_argument("--episodes", metavar="N", type=int, default=1, help="episodes to play (default: 1)")
    p.add_argument("--out", metavar="FILE", default=None, help="the MP4 (default: RUN_DIR/<policy>.mp4)")
    p.add_argument(
        "--size", metavar="WxH", default="640x480", help="frame size of each run, multiples of 16 (default: 640x480)"
    )
    p.add_argument("--fps", type=int, default=30, help="frames per second (default: 30)")
    p.add_argument("--seed", type=int, default=0, help="the episodes' seed (default: 0)")
    p.add_argument("--steps", metavar="N", type=int, default=None, help="at most N steps in all (a preview)")


def main(args: argparse.Namespace) -> int:
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        return error("video", f"--size {args.size!r}: expected WIDTHxHEIGHT, e.g. 640x480")
    from agents import schema
    from agents.video import record  # without a display it asks MuJoCo for EGL before importing it

    try:
        video = record(
            args.run_dirs, args.out, args.policy, args.episodes, width, height, args.fps, args.seed, args.steps
        )
    except (ValueError, ImportError, schema.RunFileError) as e:
        return error("video", e)
    print(
        f"{video.path}: {', '.join(map(str, video.episodes))} episode(s)"
        + (" (left to right)" if len(video.episodes) > 1 else "")
        + f", {video.frames} frames, {video.width}x{video.height}",
        file=sys.stdout,
    )
    return 0
