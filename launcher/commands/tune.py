"""Search the space of a sweep file's [tune] section: Optuna trials (TPE, a grid, CMA-ES),
each the mean score of one run per seed, run by local worker processes or by SLURM jobs
(each a worker asking the study for trials). The runs are the sweep's runs, as a grid's:
`sweep status FILE` shows them and the trials, `sweep report results/<name>` reads them.
The study lives in results/<name>/study.journal; run the command again and it continues:
first the interrupted trials (from their checkpoints) and, once, the trials whose worker
died. At the end it prints the best trial and each parameter's importance."""

from __future__ import annotations

import argparse
import contextlib

from . import add_common, add_launch_arguments, error, same_sweep


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)
    add_launch_arguments(
        p,
        slurm="a job array of workers",
        workers="workers, each running one trial at a time (default: local, one per core; slurm, the "
        "trials left, at most [slurm] array_parallelism)",
        wait="wait until the workers are done, then summarize",
        progress="no progress bar, one line per trial",
    )


def main(args: argparse.Namespace) -> int:
    from launcher.local import StopRequests
    from launcher.sweepfile import SweepError, load_sweep
    from launcher.tune import api

    try:
        sweep = load_sweep(args.file, args.overrides)
        if sweep.tune is None:
            raise SweepError(f"{args.file}: no [tune] section: a grid sweep runs with `sweep run {args.file}`")
        # local: a stop request from here on is counted, never raised (launcher.local)
        with StopRequests(linger=True) if args.backend == "local" else contextlib.nullcontext() as stop:
            summary = api.tune(
                sweep, args.backend, args.workers, args.results, args.threads, progress=not args.no_progress, stop=stop
            )
        failed_before = summary.failed  # what its workers failed is what the wait adds
        waited = args.backend == "slurm" and summary.submission is not None and args.wait
        if waited:
            sub = summary.submission
            print(f"submitted {len(sub['jobs'])} tune worker(s) as job array {sub['array_id']}; waiting", flush=True)
            api.wait(sweep, args.results)
            summary = api.tune_summary(sweep, args.results, "slurm")
    except SweepError as e:
        return error("tune", e)
    same = same_sweep(args)
    again = f"sweep tune{same}"
    print("\n".join(summary_lines(sweep, summary, again, same)), flush=True)
    if summary.local is not None and summary.local.stopped:
        return 3
    if summary.local is not None and (summary.local.errors or summary.local.failed):
        return 1  # a trial that raised is a failed run (docs/commands.md), as in `sweep run`
    if waited and (summary.failed > failed_before or not summary.finished):
        return 1  # as `sweep run --backend slurm --wait`: a trial raised, or the workers left the study unfinished
    return 0


def summary_lines(sweep, s, again: str, same: str) -> list[str]:
    from launcher.tune.local import params_text

    lines = []
    if s.note:
        lines.append(s.note)
    if s.submission:
        lines.append(f"submitted {len(s.submission['jobs'])} tune worker(s) as job array {s.submission['array_id']}")
        lines.append(f"follow it with: sweep status{same}; stop it with: sweep cancel{same}")
    rep = s.local
    if rep is not None:
        lines.append(
            f"tune {sweep.name}: {len(rep.complete)} trials complete, "
            + (f"{len(rep.pruned)} pruned, " if rep.pruned else "")
            + f"{len(rep.failed)} failed, {len(rep.interrupted)} interrupted in {rep.seconds:.0f} s"
        )
    lines.append(
        f"study: {s.complete + s.pruned + s.failed}/{s.trials} trials done ({s.complete} complete, "
        + (f"{s.pruned} pruned, " if s.pruned else "")
        + f"{s.failed} failed"
        + (f", {s.running} running" if s.running else "")
        + (f", {s.waiting} waiting" if s.waiting else "")
        + (f"; {s.not_results} interrupted or lost: continued or retried, not results" if s.not_results else "")
        + f"); {s.storage}"
    )
    if s.best:
        b = s.best
        lines.append(f"best: trial {b['number']}, value {b['value']:.2f} ({params_text(b['params'])})")
        lines.append(f"  runs: {', '.join(b['run_ids'])}")
    if s.importance:
        lines.append(
            "importance: " + ", ".join(f"{k} {v:.2f}" for k, v in s.importance.items()) + f" ({s.importance_note})"
        )
    elif s.best:
        lines.append(f"importance: {s.importance_note}")
    if rep is not None and rep.stopped:
        lines.append(f"stopped: continue with `{again}` (interrupted trials continue from their checkpoints)")
    elif s.waiting and not s.submission and not s.left_to_jobs:
        lines.append(f"{s.waiting} trial(s) wait: `{again}` runs them")
    return lines
