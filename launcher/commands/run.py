"""Run a sweep: train every run of the sweep file that is not finished yet, locally (a pool
of worker processes) or as SLURM job arrays. Run it again on the same file and it skips the
finished runs, continues the interrupted ones from their checkpoints and, after a value
was added to an axis, runs only the new runs. Failed and damaged runs (finished or
interrupted, but a file is unreadable: `sweep status` names it) are left alone unless
--retry-failed, which reruns only them: first it moves each damaged run's folder, or the
unreadable status.json of a failed run with a checkpoint, to results/<name>/_damaged/ (a
finished run is never overwritten; nothing is deleted), then trains them."""

from __future__ import annotations

import argparse
import contextlib
import sys

from . import add_common, add_launch_arguments, error, same_sweep


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)
    add_launch_arguments(
        p,
        slurm="job arrays through submitit",
        workers="local: worker processes (default: one per core)",
        wait="wait until the jobs are done",
        progress="no progress bars, one line per run",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="rerun the failed and damaged runs only (their unreadable files are moved to _damaged/ first)",
    )


def main(args: argparse.Namespace) -> int:
    from agents import schema
    from launcher import api
    from launcher.local import StopRequests
    from launcher.results import sweep_dir
    from launcher.sweepfile import SweepError, load_sweep

    try:
        sweep = load_sweep(args.file, args.overrides)
        api.check_launch(args.backend, args.workers, args.threads)  # one line before any other
        if args.backend == "local":
            print(
                f"sweep {sweep.name}: {len(sweep.runs)} runs planned; results in {sweep_dir(sweep, args.results)}",
                flush=True,
            )
        # local: a stop request from here on is counted, never raised (launcher.local)
        with StopRequests(linger=True) if args.backend == "local" else contextlib.nullcontext() as stop:
            summary = api.run(
                sweep,
                args.backend,
                args.workers,
                args.results,
                args.retry_failed,
                args.threads,
                progress=not args.no_progress,
                stop=stop,
            )
    except SweepError as e:
        return error("run", e)
    except OSError as e:
        if not schema.no_space(e):  # before any run started: the sweep's own files
            raise
        return error(
            "run",
            f"no space left on {schema.mount_point(args.results)} ({e.filename or args.results}): "
            "nothing was started; free space and run again",
        )
    same = same_sweep(args)
    again = f"sweep run{same}"
    if summary.left_to_jobs:
        print(f"{len(summary.left_to_jobs)} runs are queued or running as SLURM jobs already: left to them")
    if summary.failed_left:
        print(
            f"{summary.failed_left} failed runs left alone (`{again} --retry-failed` reruns them; "
            f"`sweep status{same}` shows why they failed)"
        )
    if summary.damaged_left:
        print(
            f"{summary.damaged_left} damaged runs left alone: a file of theirs is unreadable "
            f"(`sweep status{same}` names it; `{again} --retry-failed` trains them again, keeping the "
            "damaged files aside)"
        )
    if not summary.todo:
        print(f"nothing to run: {summary.finished_before}/{summary.planned} runs finished")
        return 1 if summary.failed_left or summary.damaged_left else 0
    if args.backend == "slurm":
        for sub in summary.submissions:
            print(f"submitted job array {sub['array_id']} ({len(sub['jobs'])} runs)")
        print(f"follow it with: sweep status{same}; stop it with: sweep cancel{same}")
        if args.wait:
            table = api.wait(sweep, args.results)
            print(api.status_text(sweep, args.results))
            return 0 if (table["state"] == "finished").all() else 1
        return 0
    rep = summary.local
    print(
        f"sweep {sweep.name}: {len(rep.finished)} finished, {len(rep.failed)} failed, "
        f"{len(rep.interrupted)} interrupted, {len(rep.not_started)} not started in {rep.seconds:.0f} s"
    )
    if rep.no_space:
        n = len(rep.interrupted)
        print(
            f"no space left on {rep.no_space} ({sweep_dir(sweep, args.results)}): {n} run{'s' * (n != 1)} "
            f"interrupted, free space and run again (`{again}` continues them from their checkpoints)"
        )
        return 3
    if rep.stopped:
        print(f"stopped: continue with `{again}` (interrupted runs continue from their checkpoints)")
        return 3
    if rep.failed:
        print(
            f"`sweep status{same}` shows why runs failed; `{again} --retry-failed` reruns them",
            file=sys.stderr,
        )
        return 1
    return 0
