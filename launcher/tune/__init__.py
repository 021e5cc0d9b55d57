"""Hyperparameter search over a sweep file's [tune] section: `sweep tune`.

    from launcher import load_sweep
    from launcher.tune import tune, trials, trials_text
    sweep = load_sweep("sweeps/laptop/tune-ngoac.toml")   # [tune] validated; SweepError if not
    summary = tune(sweep, backend="local", workers=2)    # or backend="slurm": a job array of workers
    summary.best                                         # {"number", "value", "params", "run_ids", "scores"}
    summary.importance                                   # {param: share} (PED-ANOVA), or None (importance_note)
    trials(sweep)                                        # DataFrame: number, state, params, value, note, runs
    print(trials_text(sweep))                            # what `sweep status` adds for a tune sweep

A trial is one point of the search space; its value is the mean score (mean of the last
five evaluations, agents.schema.score) of one run per seed of [tune] seeds. The runs are
ordinary runs of the sweep (run directories named by run_id under results/<name>/,
listed in sweep.json), so `sweep status`, `sweep report` and the analysis see them as they
see a grid's. The study (Optuna) lives in results/<name>/study.journal, or in the RDB
that [tune] storage names; running `sweep tune` again continues it. With a [tune] pruner a
trial whose evaluations fall behind is stopped early: its runs are recorded pruned and the
trial PRUNED (launcher.tune.worker; PRUNING.md measures what it saves).

The format: launcher.tunespec. The study's storage, sampler and lock: launcher.tune.storage.
The trials' attributes, what counts, dead workers and retries: launcher.tune.book. The
worker loop, interruption and pruning: launcher.tune.worker. The backends: launcher.tune.local,
launcher.tune.slurm.
"""

from __future__ import annotations

import importlib

_EXPORTS = {  # name -> its module, relative to this package (..tunespec: launcher.tunespec, the [tune] format)
    "tune": ".api",
    "tune_summary": ".api",
    "trials": ".api",
    "trials_text": ".api",
    "wait": ".api",
    "importance": ".api",
    "TuneSummary": ".api",
    "TuneSpec": "..tunespec",
    "Param": "..tunespec",
    "parse_tune": "..tunespec",
    "load_study": ".storage",
    "recover": ".book",
    "work": ".worker",
    "Identity": ".book",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
