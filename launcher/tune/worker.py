"""The worker loop of a [tune] study.

A worker (a local process or a SLURM job) loops: mark the trials of dead workers failed
(`recover`, launcher.tune.book), ask the study for a trial (an enqueued one first), train
its runs one seed after the other (`agents.train.train`, into the sweep folder like a
grid's runs, named by run_id, and added to `sweep.json`), tell the mean score. It stops
when the study has its trials (complete, running or waiting ones, and trials whose run
failed), when it is signalled, or when its parent is gone.

Interruption (SIGTERM, SIGUSR2 before a SLURM time limit, Ctrl-C): train saves a checkpoint
at the end of the epoch and returns "interrupted". The trial is not told as a result:
an enqueued continuation (same params: the same run ids, so train continues from the
checkpoints, and the seeds already finished are not trained again) is added, and the
trial is marked FAIL with outcome "interrupted". Interrupted trials do not count toward
[tune] trials; the continuations do. A continuation of a continuation is fine (a long trial
over several SLURM time limits).

Pruning ([tune] pruner, launcher.tunespec): every evaluation of a trial's runs is reported
to the trial as it is written (Judge, handed to agents.train as its prune judge), at the step
that counts the trial's epochs over its seeds, and the study's pruner is asked. Where it says
prune, the run stops at the end of that epoch, recorded pruned; the trial's later seeds are
recorded pruned without training (agents.train.record_pruned), and the trial is told PRUNED
(Optuna keeps its last reported value). A verdict at a run's last epoch leaves that run
finished, but still prunes the seeds after it. A pruned run is final: a later trial with the
same params meets it pruned and is pruned too.

Asking (with the check of the budget) and the continuation of an interrupted trial hold
the study lock (launcher.tune.storage.study_lock). Two trials with the same params (the
grid sampler under races, a categorical space) share their runs: the second waits on the
run's own lock (agents.train's, train(..., wait=True)) for the first, and then it finds
them finished (or pruned).
"""

from __future__ import annotations

import contextlib
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from agents import schema
from agents.stops import StopRequests

from ..results import read_status
from ..fields import Run, SweepError, run_label
from ..sweepfile import Sweep
from ..tunespec import NO_PRUNER, TuneSpec
from .book import MAX_DEATHS, Identity, add_runs, counted, recover, successors, trial_states
from .storage import load_study, make_sampler, spec_of, study_lock, worker_seed


# ----------------------------------------------------------------------------- pruning
class Judge:
    """The study's pruner as agents.train sees it (a prune judge): each evaluated metrics
    row of the trial's runs is reported to the trial at its step (seed i's epoch e: step
    i * epochs + e), once, and the pruner asked; `verdict` holds its last answer."""

    def __init__(self, trial, spec: TuneSpec):
        self.trial, self.pruner = trial, spec.pruner
        self.offset, self.seed = 0, 0
        self.reported: set[int] = set()
        self.verdict: str | None = None

    def start_seed(self, index: int, epochs: int, seed: int) -> None:
        self.seed, self.offset = seed, index * epochs

    def __call__(self, row: dict) -> str | None:
        self.report(row)
        return self.ask(row)

    def report(self, row: dict) -> None:
        step = self.offset + int(row["epoch"])
        if step not in self.reported:
            self.trial.report(float(row["eval_return"]), step)
            self.reported.add(step)

    def ask(self, row: dict) -> str | None:
        """The pruner's verdict after `row` (the last evaluation reported): a reason, or None."""
        self.verdict = None
        if self.trial.should_prune():
            self.verdict = (
                f"pruned by the study's {self.pruner} pruner at epoch {row['epoch']} (trial {self.trial.number}, "
                f"seed {self.seed}, evaluation return {row['eval_return']:.1f})"
            )
        return self.verdict

    def catch_up(self, run_dir: Path) -> str | None:
        """Report what train did not (a run finished before this trial: a continuation's,
        or another trial's with the same params), then ask once more: the verdict."""
        rows = schema.read_table(run_dir / schema.METRICS, schema.METRICS_SCHEMA).to_pylist()
        evaluated = [row for row in rows if row["eval_return"] is not None]
        for row in evaluated:
            self.report(row)
        return self.ask(evaluated[-1]) if evaluated else self.verdict


# ----------------------------------------------------------------------------- the worker loop
@contextlib.contextmanager
def _training(stop: StopRequests):
    """While a run trains, a second Ctrl-C stops at once; the worker's requests are handed
    to agents.train (train(..., stop=)), so a signal between two epochs, runs or trials is
    never lost."""
    stop.interrupt = True
    try:
        yield stop
    finally:
        stop.interrupt = False


@dataclass
class WorkerReport:
    complete: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    interrupted: list[int] = field(default_factory=list)
    pruned: list[int] = field(default_factory=list)
    lost: list[int] = field(default_factory=list)  # told after another process had marked it failed
    stopped: bool = False  # by a signal or its parent's death
    done: bool = False  # the study has its trials
    note: str = ""


def work(
    sweep: Sweep,
    folder: Path,
    here: Identity,
    stop: StopRequests,
    emit: Callable[[dict], None],
    index: int = 0,
    should_stop: Callable[[], bool] = lambda: False,
) -> WorkerReport:
    """The worker loop (module docstring). Trains in this process; returns when the study
    has its trials or the worker is stopped."""
    from agents.train import train

    spec = spec_of(sweep)
    study = load_study(sweep, folder)
    # the sampler's seed depends on the trials so far: the study is read once, then given its seeded sampler
    study.sampler = make_sampler(spec, worker_seed(spec, len(study.get_trials(deepcopy=False)), index, here.restart))
    dists = spec.distributions()
    rep = WorkerReport()
    while True:
        if stop.requested or should_stop():
            rep.stopped = True
            break
        for e in recover(study, sweep, folder, here):
            emit(e)
        got = ask_trial(study, sweep, folder, here, dists)
        if got == "again":
            continue
        if isinstance(got, str):
            rep.done, rep.note = got == "done", got
            break
        trial, runs = got
        emit(
            {
                "event": "started",
                "trial": trial.number,
                "params": dict(trial.params),
                "run_ids": [r.run_id for r in runs],
                "worker": here.label,
                "continues": trial.user_attrs.get("continues"),
                "retry_of": trial.user_attrs.get("retry_of"),
            }
        )
        outcome, value, detail = _train_trial(train, sweep, folder, trial, runs, stop)
        finish_trial(study, sweep, folder, trial, outcome, value, detail, rep, emit)
        if outcome == "interrupted":
            rep.stopped = True
            break
    return rep


def ask_trial(study, sweep: Sweep, folder: Path, here: Identity, dists: dict):
    """Under the study lock: a waiting (enqueued) trial, else a new one if the study has
    fewer than [tune] trials; "done" when it has them; "again" after a sampled config that
    is no valid run (recorded as a failed trial). With finish_trial, the worker loop's two
    steps around training: public so that a test drives the loop without training (test_tune.py)."""
    spec = spec_of(sweep)
    with study_lock(folder):
        trials = study.get_trials(deepcopy=False)
        waiting = any(t.state.name == "WAITING" for t in trials)
        deaths = sum(1 for t in trials if t.state.name == "FAIL" and t.user_attrs.get("outcome") == "worker died")
        if not waiting:
            if counted(trials) >= spec.trials:
                return "done"
            if deaths >= max(MAX_DEATHS, spec.trials):
                return (
                    f"stopped: the workers of {deaths} trials died (killed, out of memory?); no more trials are started"
                )
        trial = study.ask(dists)
        trial.set_user_attr("worker", here.attr())
        try:
            runs = spec.runs(dict(trial.params))
        except SweepError as e:
            trial.set_user_attr("outcome", f"run failed: {e}")
            study.tell(trial, state=trial_states().FAIL)
            return "again"
        trial.set_user_attr("run_ids", [r.run_id for r in runs])
        trial.set_user_attr("seeds", list(spec.seeds))
    add_runs(sweep, folder, runs)
    return trial, runs


def _train_trial(train, sweep: Sweep, folder: Path, trial, runs: list[Run], stop: StopRequests):
    """Train the trial's runs, one seed after the other: ("complete", mean, scores),
    ("pruned", None, reason), ("interrupted", None, run_id) or ("failed", None, reason)."""
    from agents.rundir import RunBusy

    spec = spec_of(sweep)
    judge = None if spec.pruner == NO_PRUNER else Judge(trial, spec)
    scores = []
    for index, run in enumerate(runs):
        if stop.requested:
            return "interrupted", None, run.run_id
        run_dir = folder / run.run_id
        if judge is not None:
            judge.start_seed(index, run.config.epochs, run.config.seed)
        try:
            with _training(stop):
                label = run_label(run.config, (*spec.names, "seed"))
                status = train(run.config, run_dir, progress=False, stop=stop, label=label, prune=judge, wait=True)
        except (KeyboardInterrupt, RunBusy):  # (RunBusy: stopped while another trial trains the run)
            return "interrupted", None, run.run_id
        except Exception as e:  # recorded by train in the run directory (but for errors before it starts)
            st = read_status(run_dir)
            reason = st.get("reason") if st.get("status") == "failed" else f"{type(e).__name__}: {e}".splitlines()[0]
            return "failed", None, f"{run.run_id}: {reason}"
        if status["status"] == "interrupted":
            return "interrupted", None, run.run_id
        if status["status"] == "pruned":
            reason = status.get("reason") or "pruned"
            _record_pruned(folder, runs[index + 1 :], trial.number, run.run_id)
            return "pruned", None, f"{run.run_id}: {reason}"
        if status["status"] != "finished" or status.get("score") is None:
            return "failed", None, f"{run.run_id}: {status['status']} without a score"
        scores.append(float(status["score"]))
        if judge is not None and index + 1 < len(runs) and judge.catch_up(run_dir) is not None:
            _record_pruned(folder, runs[index + 1 :], trial.number, run.run_id)
            return "pruned", None, f"{run.run_id}: finished, then {judge.verdict}"
    return "complete", statistics.fmean(scores), scores


def _record_pruned(folder: Path, runs: list[Run], number: int, after: str) -> None:
    """The seeds of a pruned trial after the one it was pruned in: recorded pruned, untrained."""
    from agents.train import record_pruned

    for run in runs:
        record_pruned(run.config, folder / run.run_id, f"trial {number} was pruned in its run {after}; not trained")


def finish_trial(
    study, sweep: Sweep, folder: Path, trial, outcome: str, value, detail, rep: WorkerReport, emit
) -> None:
    """Tell the study a trial's outcome ("complete", "pruned", "failed" or "interrupted": an enqueued
    continuation replaces it), recorded in `rep` and emitted as an event (ask_trial: why it is public)."""
    TrialState = trial_states()
    base = {"trial": trial.number, "params": dict(trial.params)}
    if outcome == "complete":
        trial.set_user_attr("scores", detail)
        state, _ = _tell(study, trial, value=value)
        if state == TrialState.COMPLETE:
            rep.complete.append(trial.number)
            emit({"event": "complete", "value": value, "scores": detail, **base})
        else:
            rep.lost.append(trial.number)
            emit({"event": "lost", "value": value, **base})
        return
    if outcome == "pruned":
        state, _ = _tell(study, trial, state=TrialState.PRUNED)
        if state == TrialState.PRUNED:
            rep.pruned.append(trial.number)
            emit({"event": "pruned", "reason": detail, **base})
        else:
            rep.lost.append(trial.number)
            emit({"event": "lost", "value": None, **base})
        return
    if outcome == "failed":
        trial.set_user_attr("outcome", f"run failed: {detail}")
        _tell(study, trial, state=TrialState.FAIL)
        rep.failed.append(trial.number)
        emit({"event": "failed", "reason": detail, **base})
        return
    # interrupted: a continuation with the same params (and runs) replaces it
    with study_lock(folder):
        t = study.read_trial(trial.number)
        if t.state != TrialState.RUNNING:
            rep.lost.append(trial.number)
            emit({"event": "lost", "value": None, **base})
            return
        after = successors(study.get_trials(deepcopy=False), trial.number)
        if not after:
            attrs = {"continues": trial.number}
            if t.user_attrs.get("retry_of") is not None:
                attrs["retry_of"] = t.user_attrs["retry_of"]
            study.enqueue_trial(dict(trial.params), user_attrs=attrs)
            after = successors(study.get_trials(deepcopy=False), trial.number)
        trial.set_user_attr("outcome", "interrupted")
        _tell(study, trial, state=TrialState.FAIL)
    rep.interrupted.append(trial.number)
    emit({"event": "interrupted", "run_id": detail, "by": after[0].number if after else None, **base})


def _tell(study, trial, value=None, state=None):
    """Tell; a trial that another process already marked failed (recover judged its worker
    dead) stays failed. Returns its state and values as stored."""
    from optuna.exceptions import UpdateFinishedTrialError

    try:
        if state is None:
            study.tell(trial, value, skip_if_finished=True)  # finished before: skipped
        else:
            study.tell(trial, state=state, skip_if_finished=True)
    except UpdateFinishedTrialError:  # marked failed between tell's check and its write: it stays so
        pass
    t = study.read_trial(trial.number)
    return t.state, t.values
