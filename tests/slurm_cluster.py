"""The marks of tests that need the real SLURM cluster (.ci/run starts one): they skip with
a clear reason where there is no sbatch or no slurmctld answers."""

import shutil
import subprocess

import pytest


def cluster_up() -> bool:
    try:
        out = subprocess.run(["scontrol", "ping"], capture_output=True, text=True, timeout=15)
        return "UP" in out.stdout
    except (OSError, subprocess.SubprocessError):
        return False


ON_SLURM = [
    pytest.mark.slurm,
    pytest.mark.skipif(
        shutil.which("sbatch") is None,
        reason="SLURM's sbatch is not installed: no cluster to "
        "test the slurm backend against (.ci/run starts one with ../shared/slurm/start-slurm.sh)",
    ),
    pytest.mark.skipif(
        shutil.which("sbatch") is not None and not cluster_up(),
        reason="sbatch is installed but no slurmctld answers `scontrol ping`",
    ),
]


def needs_slurm(f):
    """A test function with the ON_SLURM marks (for a module whose other tests need no cluster)."""
    for mark in reversed(ON_SLURM):
        f = mark(f)
    return f
