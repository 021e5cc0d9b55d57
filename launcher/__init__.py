"""Sweep files -> runs -> local or SLURM jobs, and the `sweep` command.

    from launcher import load_sweep, plan, plan_text, run, status, status_text, cancel, adopt
    sweep = load_sweep("sweeps/quickstart.toml")   # SweepError names the file, field and value
    sweep.runs                                     # (run_id, RunConfig) pairs
    plan(sweep)                                    # a DataFrame: run_id, varying fields, state
    run(sweep, backend="local", workers=2)         # or backend="slurm"
    status(sweep)                                  # a DataFrame, one row per planned run
    cancel(sweep)
    adopt(sweep)                                   # a lost or unreadable sweep.json restored

The names load lazily, so that `sweep --help` does not import pandas or submitit.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "load_sweep": "sweepfile",
    "Sweep": "sweepfile",
    "Run": "sweepfile",
    "SweepError": "sweepfile",
    "SlurmResources": "sweepfile",
    "plan": "api",
    "plan_text": "api",
    "run": "api",
    "wait": "api",
    "status": "api",
    "status_text": "api",
    "cancel": "api",
    "adopt": "api",
    "RunSummary": "api",
    "DEFAULT_RESULTS": "results",
    "STATES": "results",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
