"""Benchmark 10: whole runs of the five strategies at the `study` preset, NGOAC's against SAC's
(issue 18, item 7: the faster line search, seen in whole runs).

The runs are seed 0 of each strategy of sweeps/reproduction/c4-benchmark.toml (their best pairs,
the study preset). They advance epoch by epoch in turn in one process (the order rotated each
epoch; evaluations included, file writes not) for --epochs epochs after the warm-up; a whole run
is projected as seconds per epoch x its epochs. Beside them, the study's own runs as committed
(results/reproduction/c4-benchmark: two at a time on the machine their config.json names, so
noisier): their median wall seconds per strategy and its ratio to SAC's.

    .venv/bin/python tests/benchmarks/bench_study_runs.py [--epochs 60] [--markdown FILE]
    (or as section 10 of tests/benchmarks/run_all.py)
"""

from __future__ import annotations

import _common  # noqa: F401

from _common import ROOT, emit, interleaved_parser, machine, projected_runs, table

from analysis.documents.reproduction import RESULTS_DIR, SWEEPS, Study

SWEEP = ROOT / "sweeps" / "reproduction" / "c4-benchmark.toml"
ORDER = ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang")


def strategies() -> dict:
    """Seed 0 of each strategy of the C4 sweep, SAC's first."""
    from launcher import load_sweep

    runs = {r.config.algorithm: r.config for r in load_sweep(SWEEP).runs if r.config.seed == 0}
    return {a: runs[a] for a in ORDER if a in runs}


def committed_walls() -> dict:
    """Per strategy: (finished runs, median wall seconds, their machines) of the committed study,
    from its per-run table (the `wall` REPRODUCTION.md's cost section reads)."""
    if not (RESULTS_DIR / SWEEPS["benchmark"]).is_dir():
        return {}
    runs = Study.load(RESULTS_DIR).runs("benchmark")
    return {
        a: (len(part), float(part["wall"].median()), ", ".join(sorted(part["cpu_model"].dropna().astype(str).unique())))
        for a, part in runs.groupby("algorithm")
    }


def main() -> None:
    args = interleaved_parser(__doc__).parse_args()
    configs = strategies()
    seconds, whole = projected_runs(configs, args)
    walls = committed_walls()
    sac_wall = walls.get("sac", (0, float("nan"), ""))[1]
    rows = []
    for a, cfg in configs.items():
        n, median, _ = walls.get(a, (0, float("nan"), ""))
        label = a + (f" (β_UB {cfg.beta_ub:g}, δ {cfg.delta:g})" if a in ("oac", "ngoac") else "")
        rows.append([label, seconds[a] * 1e3, whole[a], whole[a] / whole["sac"], n, median, median / sac_wall])
    machines = sorted({m for _, _, m in walls.values() if m})
    emit(
        args,
        "## 10. Whole runs at the study preset: each strategy against SAC\n\n"
        f"`tests/benchmarks/bench_study_runs.py`, {machine()}, {args.threads} torch thread(s). Seed 0 of each "
        f"strategy of `sweeps/reproduction/c4-benchmark.toml` (its best pair, the `study` preset), {args.epochs} "
        "epochs after the warm-up, interleaved epoch by epoch in one process; a whole run projected as seconds per "
        "epoch x its epochs (early epochs: how often NGOAC's KL bound binds changes as the critics learn). Beside "
        "them, the committed study's own runs (`results/reproduction/c4-benchmark`, two at a time on "
        f"{', '.join(machines) or 'no machine yet'}): their median wall seconds and its ratio to SAC's.\n\n"
        + table(
            [
                "strategy",
                "ms per epoch",
                "whole run s (projected)",
                "× SAC",
                "study runs",
                "study median s",
                "study × SAC",
            ],
            rows,
        ),
    )


if __name__ == "__main__":
    main()
