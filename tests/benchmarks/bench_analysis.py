"""Benchmark 5: analysis at scale (issue 7, item 5).

Generates (once, not timed) a results root of 10,080 synthetic finished runs with 200
epochs each: OAC, NGOAC (delta) and OAC-RepTrick (lambda) grids of 8 beta_UB x 7 values
x 20 seeds on cartpole, ant and humanoid, written with the project's own run-file writers
(tests/analysis_data.py; metrics only, evaluations every 10 epochs). Then times
`analysis.load` of the root and building every grid table (9) and best-pair table (3).

    .venv/bin/python tests/benchmarks/bench_analysis.py [--seeds 20] [--keep DIR]"""

from __future__ import annotations

import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import _common  # noqa: F401
from _common import ROOT, emit, parser, table

ALGORITHMS = ("oac", "ngoac", "oac_reptrick")
ENVS = ("cartpole", "ant", "humanoid")
BETAS = (0, 1, 2, 4, 8, 16, 32, 64)
VALUES = {
    "oac": (0.01, 0.1, 1, 5, 10, 50, 100),
    "ngoac": (0.01, 0.1, 1, 5, 10, 50, 100),
    "oac_reptrick": (0.001, 0.01, 0.1, 1, 10, 100, 1000),
}


def generate(root: str, algorithm: str, seeds: int, epochs: int) -> int:
    import sys

    sys.path.insert(0, str(ROOT / "tests"))
    import analysis_data as ad

    cfgs = ad.grid(algorithm, ENVS, BETAS, VALUES[algorithm], range(seeds), epochs=epochs, eval_interval=10)
    ad.make_sweep(Path(root), f"grid-{algorithm}", cfgs, histograms=False)
    return len(cfgs)


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--epochs", type=int, default=200)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--keep", type=Path, default=None, help="generate into (or reuse) this folder and keep it")
    args = p.parse_args()
    if args.quick:
        args.seeds, args.rounds = 1, 1
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench-analysis-"))
    try:
        if not any(root.glob("grid-*")):
            start = time.perf_counter()
            with ProcessPoolExecutor(2) as pool:
                n = sum(pool.map(generate, [str(root)] * 3, ALGORITHMS, [args.seeds] * 3, [args.epochs] * 3))
            print(f"generated {n} runs in {time.perf_counter() - start:.0f} s", flush=True)
        from analysis import best_pairs, grid_table, load

        rows = []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            res = load(root)
            t1 = time.perf_counter()
            grids = [grid_table(res.runs, a, e) for a in ALGORITHMS for e in ENVS]
            pairs = [best_pairs(res.runs, a) for a in ALGORITHMS]
            t2 = time.perf_counter()
            n_runs = len(res.runs)
            rows.append([n_runs, len(grids), len(pairs), t1 - t0, t2 - t1, t2 - t0])
            print(rows[-1], flush=True)
        best = min(rows, key=lambda r: r[-1])
        text = "\n".join(
            [
                "## 5. Analysis at scale",
                "",
                f"{best[0]:,} generated finished runs x {args.epochs} epochs (evaluations every 10), in 3 sweep folders; "
                f"`analysis.load` of the root, then all {best[1]} grid tables and {best[2]} best-pair tables. "
                f"Best of {args.rounds} rounds (file cache warm after generation). Target: under 10 s.",
                "",
                table(["runs", "grid tables", "best-pair tables", "load s", "tables s", "total s"], [best]),
            ]
        )
        emit(args, text)
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
