"""tune a [tune] sweep, and read its study: what `sweep tune` and `sweep status` call."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from ..backends import check_launch
from ..local import StopRequests
from ..results import DEFAULT_RESULTS, already_running, check_owner, local_sweep_running, sweep_dir
from ..sweepfile import Sweep
from ..tunespec import JOURNAL
from . import book, storage
from .local import LocalTuneReport, best_trial, describe, params_text

WIDE = 40


@dataclass
class TuneSummary:
    """What one `sweep tune` did, and where the study stands."""

    backend: str
    trials: int  # [tune] trials
    storage: str = ""
    complete: int = 0
    pruned: int = 0  # trials stopped early by the pruner (they count, but have no value of their own)
    failed: int = 0  # trials whose run failed (they count)
    not_results: int = 0  # interrupted or dead-worker trials (replaced)
    running: int = 0
    waiting: int = 0
    best: dict | None = None  # number, value, params, run_ids
    importance: dict[str, float] | None = None
    importance_note: str = ""
    recovered: list[dict] = field(default_factory=list)  # dead workers' trials found at the start
    local: LocalTuneReport | None = None
    submission: dict | None = None  # the SLURM job array of workers
    left_to_jobs: dict[str, tuple[str, str]] = field(default_factory=dict)  # workers queued or running already
    note: str = ""

    @property
    def finished(self) -> bool:
        return self.complete + self.pruned + self.failed >= self.trials and not self.running and not self.waiting


def tune(
    sweep: Sweep,
    backend: str = "local",
    workers: int | None = None,
    results: str | Path = DEFAULT_RESULTS,
    threads: int = 1,
    progress: bool = True,
    out: TextIO | None = None,
    stop: StopRequests | None = None,
) -> TuneSummary:
    """Run the study of a [tune] sweep until it has its trials: local worker processes
    (returns when done or stopped; `stop`: the caller's StopRequests, see launcher.local)
    or SLURM workers (returns once they are submitted).
    Run again, it continues the study: first the continuations of interrupted trials and
    the retries of trials whose worker died (marked failed here, retried once)."""
    spec = storage.spec_of(sweep)
    check_launch(backend, workers, threads)
    storage.check_sampler(spec)
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    if local_sweep_running(folder):
        raise already_running(sweep, folder)
    out = out or sys.stdout
    study = book.start(sweep, folder)
    summary = TuneSummary(backend, spec.trials, storage=storage.storage_label(sweep, folder))
    summary.recovered = book.recover(study, sweep, folder, book.Identity.here(label="sweep tune"))
    for e in summary.recovered:
        print(describe(e), file=out, flush=True)
    trials = study.get_trials(deepcopy=False)
    waiting = sum(1 for t in trials if t.state.name == "WAITING")
    need = max(spec.trials - book.counted(trials), 0) + waiting
    if need == 0:
        running = sum(1 for t in trials if t.state.name == "RUNNING")
        summary.note = f"the study has its {spec.trials} trials" + (
            f" ({running} still running elsewhere)" if running else ""
        )
    elif backend == "local":
        from ..local import default_workers
        from .local import run_local

        n = min(workers or default_workers(), need)
        print(
            f"tune {sweep.name}: {spec.describe()}; {need} trial(s) to run with {n} worker(s); study {summary.storage}",
            file=out,
            flush=True,
        )
        summary.local = run_local(sweep, folder, n, threads, progress, out, stop)
    else:
        from .slurm import active_workers, submit

        active = active_workers(folder)
        if active:
            summary.left_to_jobs = active
            summary.note = (
                f"{len(active)} tune worker job(s) are queued or running already "
                f"({', '.join(j for j, _ in active.values())}): they continue the study"
            )
        else:
            n = min(workers or min(need, sweep.slurm.array_parallelism), need)
            summary.submission = submit(sweep, folder, n)
    _fill(summary, study, spec)
    return summary


def tune_summary(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, backend: str = "") -> TuneSummary:
    """Where the study stands (its counts, best trial, importances), running nothing."""
    spec = storage.spec_of(sweep)
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    summary = TuneSummary(backend, spec.trials, storage=storage.storage_label(sweep, folder))
    study = storage.load_study(sweep, folder, create=False)
    if study is not None:
        _fill(summary, study, spec)
    return summary


def _fill(summary: TuneSummary, study, spec) -> None:
    trials = study.get_trials(deepcopy=False)
    summary.complete = sum(1 for t in trials if t.state.name == "COMPLETE")
    summary.pruned = sum(1 for t in trials if t.state.name == "PRUNED")
    summary.failed = sum(1 for t in trials if t.state.name == "FAIL" and not book.not_a_result(t))
    summary.not_results = sum(1 for t in trials if book.not_a_result(t))
    summary.running = sum(1 for t in trials if t.state.name == "RUNNING")
    summary.waiting = sum(1 for t in trials if t.state.name == "WAITING")
    best = best_trial(trials, spec.direction)
    if best is not None:
        summary.best = {
            "number": best.number,
            "value": best.value,
            "params": dict(best.params),
            "run_ids": list(best.user_attrs.get("run_ids") or []),
            "scores": list(best.user_attrs.get("scores") or []),
        }
    summary.importance, summary.importance_note = importance(study, spec)


def importance(study, spec) -> tuple[dict[str, float] | None, str]:
    """Each parameter's importance over the complete trials (Optuna's PED-ANOVA evaluator,
    which needs no scikit-learn), or None and why not."""
    names = [p.name for p in spec.params if p.kind != "categorical" or len(p.choices) > 1]
    complete = [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE"]
    if len(names) < 2:
        return None, "one parameter searched: nothing to compare"
    if len(complete) < 3:
        return None, f"needs at least 3 complete trials ({len(complete)} so far)"
    try:
        import optuna
        from optuna.importance import PedAnovaImportanceEvaluator

        with _quiet():
            imp = optuna.importance.get_param_importances(study, evaluator=PedAnovaImportanceEvaluator(), params=names)
    except Exception as e:  # too few distinct values, ...
        return None, f"not computable ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
    return dict(imp), "Optuna's PED-ANOVA evaluator"


class _quiet:
    def __enter__(self):
        import warnings

        self.w = warnings.catch_warnings()
        self.w.__enter__()
        warnings.simplefilter("ignore")

    def __exit__(self, *exc):
        self.w.__exit__(*exc)


# ----------------------------------------------------------------------------- reading the study
def trials(sweep: Sweep, results: str | Path = DEFAULT_RESULTS):
    """One row per trial: number, state, the params, value, note (why it failed, what it
    continues or retries), runs (ids), worker, started, completed. Empty before the first
    `sweep tune`."""
    folder = sweep_dir(sweep, results)
    check_owner(sweep, folder)
    return trials_table(storage.spec_of(sweep), book.read_trials(sweep, folder))


def trials_table(spec, all_trials):
    """trials() of the study's trials as read (book.read_trials)."""
    import pandas as pd

    columns = ["number", "state", *spec.names, "value", "note", "outcome", "runs", "worker", "started", "completed"]
    rows = []
    for t in all_trials:
        row: dict[str, Any] = {"number": t.number, "state": t.state.name}
        params = dict(t.params) or dict(t.system_attrs.get("fixed_params") or {})
        row.update({k: params.get(k) for k in spec.names})
        w = t.user_attrs.get("worker") or {}
        row.update(
            value=t.value,
            note=_note(t, all_trials),
            outcome=t.user_attrs.get("outcome"),
            runs=list(t.user_attrs.get("run_ids") or []),
            worker=w.get("label"),
            started=t.datetime_start,
            completed=t.datetime_complete,
        )
        rows.append(row)
    return pd.DataFrame(rows, columns=columns)


def _note(t, all_trials) -> str:
    parts = []
    if t.user_attrs.get("continues") is not None:
        parts.append(f"continues {t.user_attrs['continues']}")
    elif t.user_attrs.get("retry_of") is not None:
        parts.append(f"retry of {t.user_attrs['retry_of']}")
    outcome = t.user_attrs.get("outcome")
    if t.state.name == "PRUNED":
        steps = sorted(t.intermediate_values)
        parts.append(f"pruned at step {steps[-1]} (value: its last evaluation)" if steps else "pruned")
    if t.state.name == "FAIL":
        after = book.successors(all_trials, t.number)
        if outcome == "interrupted":
            parts.append(f"interrupted: continued by {after[0].number}" if after else "interrupted")
        elif outcome == "worker died":
            parts.append(f"worker died: retried as {after[0].number}" if after else "worker died: not retried")
        elif outcome:
            parts.append(str(outcome))
    return "; ".join(parts)


def trials_text(sweep: Sweep, results: str | Path = DEFAULT_RESULTS, show_all: bool = False) -> str:
    """The study in words and a table of its trials (what `sweep status` adds for a tune sweep)."""
    return describe_trials(sweep, sweep_dir(sweep, results), trials(sweep, results), show_all)


def describe_trials(sweep: Sweep, folder: Path, table, show_all: bool = False) -> str:
    """trials_text() of the table of trials as read (trials_table)."""
    spec = storage.spec_of(sweep)
    n = table["state"].value_counts()
    outcome = table["outcome"].fillna("").astype(str)
    replaced = (table["state"] == "FAIL") & outcome.str.startswith(("interrupted", "worker died"))
    fail = int(n.get("FAIL", 0))
    head = (
        f"study {sweep.name} ({spec.describe()}; {storage.storage_label(sweep, folder)}): "
        f"{int(n.get('COMPLETE', 0))} complete, "
        + (f"{int(n['PRUNED'])} pruned, " if n.get("PRUNED", 0) else "")
        + f"{int(n.get('RUNNING', 0))} running, "
        f"{int(n.get('WAITING', 0))} waiting, {fail} failed"
        + (
            f" ({int(replaced.sum())} interrupted or lost with their worker: continued or retried, not results)"
            if replaced.any()
            else ""
        )
    )
    lines = [head] + _worker_jobs(folder)
    journal = folder / storage.STUDY_JOURNAL
    if spec.storage == JOURNAL and journal.is_file():
        data = journal.read_bytes()
        if storage.intact_records(data) < len(data):  # a writer died mid-append: what reads here misses it
            lines.append(
                f"{journal}: its end is torn (a worker killed mid-write), so a trial may show as running; "
                f"the next `sweep tune {sweep.file}` sets it aside and continues from its intact records"
            )
    if not len(table):
        return "\n".join(lines + [f"(no trials yet: `sweep tune {sweep.file}` runs them)"])
    done = table[table["state"] == "COMPLETE"]
    if len(done):
        best = done.loc[done["value"].idxmax() if spec.direction == "maximize" else done["value"].idxmin()]
        lines.append(
            f"best: trial {best['number']}, value {best['value']:.2f} ({params_text({k: best[k] for k in spec.names})})"
        )
    continued = replaced & table["note"].str.contains("interrupted: continued by")
    shown = table if show_all else table[~continued]
    if len(shown) < len(table):
        lines.append(
            f"({int(continued.sum())} interrupted trials continued by later ones are not shown; "
            "--all shows every trial)"
        )
    view = shown[["number", "state", *spec.names, "value", "note"]].copy()
    view["value"] = view["value"].map(lambda x: "" if x is None or x != x else f"{x:.2f}")
    for k in spec.names:
        view[k] = view[k].map(lambda v: "" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v))
    text = view.to_string(index=False).splitlines()
    if not show_all and len(view) > WIDE:
        head_n, tail = WIDE // 2, 5
        text = (
            text[: head_n + 1]
            + [f"  ... {len(view) - head_n - tail} more trials (--all prints every trial) ..."]
            + text[-tail:]
        )
    return "\n".join(lines + [""] + text)


def _worker_jobs(folder: Path) -> list[str]:
    """A line on the SLURM workers of the study, if it had any."""
    if not (folder / "slurm_jobs.json").exists():
        return []
    from ..slurm import read_jobs

    subs = [sub for sub in read_jobs(folder)["submissions"] if sub.get("tune")]
    if not subs:
        return []
    jobs = [j for sub in subs for j in sub["jobs"].values()]
    states = book.worker_job_states(set(jobs))
    counts: dict[str, int] = {}
    for job in jobs:
        counts[states.get(job, "UNKNOWN")] = counts.get(states.get(job, "UNKNOWN"), 0) + 1
    return [
        f"SLURM workers: job array(s) {', '.join(sub['array_id'] for sub in subs)}: "
        + ", ".join(f"{c} {st}" for st, c in sorted(counts.items()))
    ]


def wait(
    sweep: Sweep,
    results: str | Path = DEFAULT_RESULTS,
    poll_s: float = 5.0,
    timeout_s: float | None = None,
    out: TextIO | None = None,
):
    """Wait until no tune worker of the sweep is queued or running on SLURM; returns trials()."""
    from ..slurm import wait_until_idle
    from .slurm import active_workers

    folder = sweep_dir(sweep, results)

    def look():
        table = trials(sweep, results)
        counts = ", ".join(f"{c} {s.lower()}" for s, c in table["state"].value_counts().sort_index().items())
        active = active_workers(folder)
        line = f"{len(table)} trials: {counts or 'none yet'}; {len(active)} worker job(s) active"
        return table, line, bool(active)

    return wait_until_idle(look, f"sweep {sweep.name}: tune workers", poll_s, timeout_s, out or sys.stdout)
