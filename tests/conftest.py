"""Fixtures shared by the test modules."""

import os

# MuJoCo picks its OpenGL backend when it is first imported, and some test module imports it
# early: offscreen (EGL) for the whole session, as `sweep video` asks for it without a display
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import subprocess
import uuid

import pytest


@pytest.fixture
def small_disk(tmp_path):
    """`small_disk(kib)`: a folder on a new tmpfs of `kib` KiB (a nearly full disk), resized
    with `.resize(kib)`, unmounted at the end. Skips where this process may not mount (not
    root, or a container without CAP_SYS_ADMIN)."""
    mounted = []

    class Disk:
        def __init__(self, kib: int):
            self.path = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
            self.path.mkdir()
            out = subprocess.run(
                ["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(self.path)], capture_output=True, text=True
            )
            if out.returncode != 0:
                pytest.skip(
                    f"cannot mount a small tmpfs to fill ({out.stderr.strip() or 'mount failed'}): "
                    "the full-disk tests need root"
                )
            mounted.append(self.path)

        def resize(self, kib: int) -> None:
            subprocess.run(["mount", "-o", f"remount,size={kib}k", str(self.path)], check=True)

    yield Disk
    for path in mounted:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


# The reproduction sweep whose committed runs the quick start's are cells of (the same configs, so
# the same run ids): the tests of the quick start's figures, report and README numbers read them.
QUICK_START_CELLS_OF = "c2-grid-study2"


@pytest.fixture(scope="session")
def quickstart_cells():
    """The quick start's runs as the committed reproduction study holds them: its run ids (the
    same configs as cells of sweeps/reproduction/<QUICK_START_CELLS_OF>.toml) selected from that
    sweep's folder, so a test of the quick start's figures or report trains nothing."""
    from pathlib import Path

    import analysis
    from launcher.sweepfile import load_sweep

    root = Path(__file__).resolve().parents[1]
    ids = [r.run_id for r in load_sweep(root / "sweeps" / "quickstart.toml").runs]
    cells = analysis.load(root / "results" / "reproduction" / QUICK_START_CELLS_OF).select(run_id=ids)
    assert sorted(cells.runs["run_id"]) == sorted(ids), "the quick start's cells are not all in the committed study"
    return cells
