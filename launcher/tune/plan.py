"""The plan of a [tune] sweep (launcher.plans): its runs are those its trials planned so
far, trained by `sweep tune`; its jobs are the SLURM workers that ran its trials. It has
GridPlan's methods; launcher.plans.plan_of chooses it."""

from __future__ import annotations

from pathlib import Path

from ..results import Snapshot, read_snapshot
from ..slurm import as_jobs
from ..sweepfile import Sweep, SweepError
from . import book, storage
from .api import describe_trials, trials_table


class SearchPlan:
    """The runs of the trials of the sweep's study (sweep.json), and the study's trials."""

    def __init__(self, sweep: Sweep):
        self.sweep = sweep
        self.spec = storage.spec_of(sweep)

    def check_run(self) -> None:
        """`sweep run` refuses a search: its trials choose the runs."""
        raise SweepError(
            f"{self.sweep.file}: a [tune] sweep: its trials choose the runs; run it with `sweep tune {self.sweep.file}`"
        )

    def snapshot(self, folder: Path) -> Snapshot:
        """The runs planned so far and the study's trials, the study read once."""
        trials = book.read_trials(self.sweep, folder)
        planned = book.planned(self.sweep, folder)
        return read_snapshot(planned, folder, as_jobs(book.run_jobs(trials)), trials=trials_table(self.spec, trials))

    def adopted_runs(self, folder: Path, planned: set[str]) -> set[str]:
        """The run folders that `sweep adopt` keeps besides the planned runs: those of the trials."""
        return book.trial_run_ids(book.read_trials(self.sweep, folder)) - planned

    def manifest_runs(self, planned: dict[str, dict]) -> list[dict] | None:
        """The runs that `sweep adopt` writes to sweep.json: the trials' too ({run_id: config})."""
        return [{"run_id": i, "config": c} for i, c in planned.items()]

    def plan_head(self, snap: Snapshot) -> str:
        """The first line of `sweep plan`."""
        state = snap.table["state"]
        return (
            f"sweep {snap.sweep.name} ({snap.sweep.file}): a search ({self.spec.describe()}); "
            f"{len(state)} runs planned so far, {int((state == 'finished').sum())} finished"
        )

    def plan_lines(self, snap: Snapshot, show_all: bool) -> list[str]:
        """What `sweep plan` shows between its head and the table of runs: the space and the trials."""
        lines = ["search space:"] + [f"  {p.describe()}" for p in self.spec.params]
        return lines + ["", describe_trials(self.sweep, snap.folder, snap.trials, show_all)]

    def status_lines(self, snap: Snapshot) -> list[str]:
        """What `sweep status` shows before the table of runs: nothing (its jobs are workers:
        the trials' text shows them)."""
        return []

    def failed_hint(self, snap: Snapshot) -> str:
        """What `sweep status` says of the failed runs."""
        return "a trial whose run failed is a result: these params fail"

    def status_tail(self, snap: Snapshot, show_all: bool) -> list[str]:
        """What `sweep status` shows after the failed and damaged runs: the study's trials."""
        return ["", describe_trials(self.sweep, snap.folder, snap.trials, show_all)]
