"""Benchmark: does the `laptop` preset learn cartpole with plain SAC on this machine?

For each seed, one `sweep train`-equivalent run at the laptop preset (2 torch threads),
then: the wall time and environment steps until the evaluation return first reaches 450,
and the run score (mean of the last five evaluations) at the end of the preset.
Not part of the test suite (it takes about 3 x the preset's wall time):

    .venv/bin/python tests/benchmarks/laptop_cartpole.py [--seeds 0 1 2] [--threads 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import pandas as pd
import torch

from agents import schema
from agents.config import preset
from agents.train import train


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--algorithm", default="sac")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    out = args.out or Path(tempfile.mkdtemp(prefix="laptop-bench-"))
    rows = []
    for seed in args.seeds:
        cfg = preset("laptop", "cartpole", algorithm=args.algorithm, seed=seed)
        start = time.perf_counter()
        status = train(cfg, out / f"seed{seed}", progress=False)
        total = time.perf_counter() - start
        m = pd.read_parquet(out / f"seed{seed}" / schema.METRICS)
        hit = m[m.eval_return >= 450]
        rows.append(
            dict(
                seed=seed,
                time_to_450_s=hit.wall_seconds.iloc[0] if len(hit) else None,
                steps_to_450=hit.env_steps.iloc[0] if len(hit) else None,
                score=status["score"],
                best_eval=m.eval_return.max(),
                wall_s=total,
            )
        )
        print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    print(
        f"\nlaptop preset, cartpole, {args.algorithm}, {args.threads} threads, {platform.processor() or platform.machine()}, "
        f"{time.strftime('%Y-%m-%d')}"
    )
    print(table.to_string(index=False))
    print(f"seeds with score >= 400: {(table.score >= 400).sum()} of {len(table)}")


if __name__ == "__main__":
    main()
