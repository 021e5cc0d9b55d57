"""Benchmark 4: sweep overhead (issue 7, item 4).

Launches and collects --runs trivial runs (cartpole, 1 epoch of 1 step on 1 environment,
an 8-unit network, one evaluation episode) through the local backend (`launcher.run`,
then `launcher.status` to collect them), and reports the overhead per run: the total wall
time minus the sum of the runs' own training time (their last `wall_seconds`), divided by
the number of runs. With one worker the runs are sequential, so this is exactly the time
the launcher, the worker's per-run set-up and the run files cost; the worker process's
start (importing torch) is paid once per sweep and is included.

    .venv/bin/python tests/benchmarks/bench_sweep.py [--runs 100] [--workers 1]"""

from __future__ import annotations

import io
import tempfile
import time
from pathlib import Path

import _common  # noqa: F401
import pandas as pd

from _common import emit, parser, table

TRIVIAL = """\
name = "bench-overhead-{workers}"
[base]
preset = "laptop"
env = "cartpole"
epochs = 1
num_envs = 1
n_steps = 1
warmup_epochs = 1
eval_interval = 1
eval_episodes = 1
hidden = [8]
batch_size = 8
buffer_size = 100
checkpoint_interval = 0
[grid]
seeds = {runs}
"""


def one(runs: int, workers: int, root: Path) -> dict:
    from agents import schema
    from launcher import load_sweep, run, status

    path = root / f"trivial-{workers}.toml"
    path.write_text(TRIVIAL.format(runs=runs, workers=workers))
    results = root / "results"
    start = time.perf_counter()
    sweep = load_sweep(path)
    summary = run(sweep, backend="local", workers=workers, results=results, progress=False, out=io.StringIO())
    table_ = status(sweep, results)
    total = time.perf_counter() - start
    assert (table_["state"] == "finished").sum() == runs, table_["state"].value_counts()
    folder = next(results.glob(f"bench-overhead-{workers}*"))
    inside = sum(
        float(pd.read_parquet(d / schema.METRICS).wall_seconds.iloc[-1])
        for d in folder.iterdir()
        if (d / schema.METRICS).exists()
    )
    del summary
    return dict(total=total, inside=inside, per_run=(total - inside / workers) / runs)


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = p.parse_args()
    if args.quick:
        args.runs = 10
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for w in args.workers:
            r = one(args.runs, w, Path(tmp))
            rows.append([w, args.runs, r["total"], r["inside"], r["per_run"]])
            print(rows[-1], flush=True)
    text = "\n".join(
        [
            "## 4. Sweep overhead",
            "",
            f"{args.runs} trivial runs launched and collected through the local backend. Overhead per run = "
            "(total wall time − the runs' own training time / workers) / runs; the once-per-sweep worker start "
            "(importing torch in a spawned process) is included. Target: under 0.5 s per run.",
            "",
            table(["workers", "runs", "total s", "sum of in-run s", "overhead s / run"], rows),
        ]
    )
    emit(args, text)


if __name__ == "__main__":
    main()
