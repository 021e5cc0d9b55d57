"""Grid or search: where a sweep's runs come from, chosen once per sweep (plan_of).

    plan = plan_of(sweep)             # GridPlan, or for a [tune] sweep launcher.tune.plan.SearchPlan
    snap = plan.snapshot(folder)      # results.Snapshot: the folder's state, read once
    plan.status_lines(snap)           # what `sweep status` adds: a grid's SLURM arrays
    plan.status_tail(snap, show_all)  # ... after the failures: a search's trials

A grid's runs are the sweep file's, trained by `sweep run`, and its jobs are SLURM job
arrays (launcher.slurm). A search's runs are those its trials planned so far (sweep.json),
trained by `sweep tune`, and its jobs are the SLURM workers that ran its trials. launcher.api
asks the plan for what differs, and never tests which one it has. Both plans have the same
methods; SearchPlan keeps its own module so that a grid never imports Optuna.
"""

from __future__ import annotations

from pathlib import Path

from . import slurm
from .results import DAMAGED, Snapshot, command, read_snapshot
from .sweepfile import Sweep


def plan_of(sweep: Sweep):
    """The sweep's plan: a SearchPlan for a sweep with a [tune] section, else a GridPlan."""
    if sweep.tune is None:
        return GridPlan(sweep)
    from .tune.plan import SearchPlan

    return SearchPlan(sweep)


class GridPlan:
    """The runs of the sweep file, every combination of its axes."""

    def __init__(self, sweep: Sweep):
        self.sweep = sweep

    def check_run(self) -> None:
        """`sweep run` trains a grid's runs (a search refuses)."""

    def snapshot(self, folder: Path) -> Snapshot:
        return read_snapshot(self.sweep, folder, slurm.run_jobs(folder))

    def adopted_runs(self, folder: Path, planned: set[str]) -> set[str]:
        """The run folders that `sweep adopt` keeps besides the planned runs: none."""
        return set()

    def manifest_runs(self, planned: dict[str, dict]) -> list[dict] | None:
        """The runs that `sweep adopt` writes to sweep.json: a grid's come from the sweep file."""
        return None

    def plan_head(self, snap: Snapshot) -> str:
        """The first line of `sweep plan`."""
        state = snap.table["state"]
        failed, damaged = int((state == "failed").sum()), int((state == "damaged").sum())
        return (
            f"sweep {snap.sweep.name} ({snap.sweep.file}): {len(state)} runs, "
            f"{int((state == 'finished').sum())} already finished, "
            f"{int(state.isin(('pending', 'interrupted')).sum())} to run"
            + (f", {failed} failed (--retry-failed reruns them)" if failed else "")
            + (
                f", {damaged} damaged (--retry-failed retrains them, keeping their files aside in {DAMAGED}/)"
                if damaged
                else ""
            )
        )

    def plan_lines(self, snap: Snapshot, show_all: bool) -> list[str]:
        """What `sweep plan` shows between its head and the table of runs: each varying field's values."""
        if not snap.sweep.varying:
            return []
        lines = ["varying fields:"]
        for k in snap.sweep.varying:
            values = []  # in order, once each (by ==: a value may be a list)
            for r in snap.sweep.runs:
                if hasattr(r.config, k) and getattr(r.config, k) not in values:  # (a plug-in's field: its runs')
                    values.append(getattr(r.config, k))
            lines.append(f"  {k}: " + ", ".join(str(v) for v in values))
        return lines

    def status_lines(self, snap: Snapshot) -> list[str]:
        """What `sweep status` shows before the table of runs: the SLURM job arrays' states."""
        table = snap.table
        if not table["job_id"].notna().any():
            return []
        states = table["job_state"].fillna("none").value_counts()
        arrays = sorted({str(j).split("_")[0] for j in table["job_id"].dropna()}, key=int)
        return [f"SLURM: job arrays {', '.join(arrays)}: " + ", ".join(f"{n} {s}" for s, n in states.items())]

    def failed_hint(self, snap: Snapshot) -> str:
        """What `sweep status` says of the failed runs."""
        return f"`{command(snap.sweep, snap.folder, 'run', '--retry-failed')}` reruns them"

    def status_tail(self, snap: Snapshot, show_all: bool) -> list[str]:
        """What `sweep status` shows after the failed and damaged runs: nothing for a grid."""
        return []
