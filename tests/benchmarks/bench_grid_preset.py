"""Benchmark 7: the `grid` preset against `laptop`, side by side in one process.

(a) The runs of every strategy at both presets, built as `train` builds them (Cartpole,
beta_UB 4, delta 1), advance epoch by epoch in turn (order rotated each epoch, evaluations
included, file writes not), shortened to --epochs; the seconds per epoch, the ratio laptop /
grid, and the whole run projected to each preset's epochs. (b) With --full, one whole
`train` run per strategy at the grid preset, back to back (skipped with --no-full): the
wall time that the "at most 60 s of one core" target is about (run it on a quiet machine,
1 thread).

    .venv/bin/python tests/benchmarks/bench_grid_preset.py [--epochs 100] [--no-full] [--markdown FILE]
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

from _common import emit, interleaved_epochs, parser, table

from agents.schema import STRATEGIES

PRESETS = ("laptop", "grid")


def config(preset_name: str, algorithm: str, epochs: int | None = None):
    from agents.config import preset

    extra = {} if epochs is None else dict(epochs=epochs)
    return preset(preset_name, "cartpole", algorithm=algorithm, beta_ub=4.0, delta=1.0, checkpoint_interval=0, **extra)


def preset_epochs(epochs: int, out: Path) -> dict[tuple[str, str], float]:
    """Seconds per epoch (after the warm-up) of every (preset, strategy) run, all advancing in turn."""
    keys = [(p, a) for p in PRESETS for a in STRATEGIES]
    configs = {k: config(*k, epochs=epochs) for k in keys}
    return interleaved_epochs(configs, epochs - max(c.warmup_epochs for c in configs.values()), out)


def full_run(algorithm: str, out: Path) -> float:
    from agents.train import train

    start = time.perf_counter()
    status = train(config("grid", algorithm), out / f"full-{algorithm}", progress=False)
    assert status["status"] == "finished", status
    return time.perf_counter() - start


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--no-full",
        dest="full",
        action="store_false",
        help="skip (b), the whole grid-preset run per strategy (about 4 minutes)",
    )
    args = p.parse_args()
    if args.quick:
        args.epochs, args.full = 10, False
    torch.set_num_threads(args.threads)
    lap, grid = config("laptop", "sac"), config("grid", "sac")
    with tempfile.TemporaryDirectory() as tmp:
        per_epoch = preset_epochs(args.epochs, Path(tmp))
        full = {a: full_run(a, Path(tmp)) for a in STRATEGIES} if args.full else {}
    rows = []
    for a in STRATEGIES:
        lp, gp = per_epoch[("laptop", a)], per_epoch[("grid", a)]
        rows.append(
            [a, lp * 1e3, gp * 1e3, lp / gp, lp * lap.epochs, gp * grid.epochs, lp * lap.epochs / (gp * grid.epochs)]
            + ([full[a]] if full else [])
        )
    header = [
        "strategy",
        "laptop ms/epoch",
        "grid ms/epoch",
        "epoch ratio",
        "laptop run s (projected)",
        "grid run s (projected)",
        "run ratio",
    ] + (["grid whole run s (measured)"] if full else [])
    text = "\n".join(
        [
            "## 7. The grid preset against laptop",
            "",
            f"`grid` cuts `laptop` for grids with seeds on CPUs: MLP {'-'.join(map(str, grid.hidden))} (laptop "
            f"{'-'.join(map(str, lap.hidden))}), batch {grid.batch_size} ({lap.batch_size}), {grid.epochs} epochs "
            f"({lap.epochs}), lr {grid.lr_critic:g} ({lap.lr_critic:g}); the same {grid.num_envs} environments, "
            f"{grid.n_steps} steps x {grid.updates_per_step} updates per epoch and n_mc {grid.n_mc}. Cartpole, beta_UB 4, "
            f"delta 1, {args.threads} torch thread(s). (a) The {len(PRESETS) * len(STRATEGIES)} runs advance epoch by "
            f"epoch in turn in one process for {args.epochs} epochs (the first {grid.warmup_epochs} are warm-up and not "
            "counted; evaluations included, file writes not); a whole run is projected as seconds per epoch x the "
            "preset's epochs. Early epochs are not the whole run (NGOAC's line search works harder once its critics "
            "disagree), so the study's own run times are in REPRODUCTION.md, from the committed runs."
            + (" (b) Measured: one whole `train` run per strategy at the grid preset, back to back." if full else ""),
            "",
            table(header, rows),
        ]
    )
    emit(args, text)


if __name__ == "__main__":
    main()
