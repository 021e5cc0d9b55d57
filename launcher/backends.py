"""The backends a sweep launches on, and the launch options they take: what `sweep run`
and `sweep tune` check before anything starts (a grid and a search launch on the same ones)."""

from __future__ import annotations

from . import slurm
from .sweepfile import SweepError

BACKENDS = ("local", "slurm")


def check_launch(backend: str, workers: int | None, threads: int) -> None:
    """The launch arguments of `sweep run` and `sweep tune`, checked before anything starts."""
    if backend not in BACKENDS:
        raise SweepError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "slurm":
        slurm.check_available()
    if workers is not None and workers < 1:
        raise SweepError(f"--workers {workers}: need at least one worker")
    if threads < 1:
        raise SweepError(f"--threads {threads}: need at least one thread")
