"""Benchmark 2: the cost of optimism (issue 7, item 2).

(a) Time per vectorized environment step of computing the exploration policy (target policy
    forward, the strategy, the sample) for SAC, OAC, NGOAC (n_mc 100, with its line search)
    and OAC-RepTrick (n_mc 100) at 512 environments, cartpole's shapes, with the laptop
    network (256-256) and the thesis network (512-256); the strategies interleaved round by
    round; ratios to SAC.
(b) Whole-run wall time of each strategy at the `laptop` preset on cartpole, shortened to
    --epochs epochs (default 150 of the preset's 1500; 4 of them warm-up), side by side
    in one process, epoch by epoch in turn (and with --back-to-back also as whole `train`
    calls one after the other), the same torch threads; ratios to SAC.
(c) The thesis preset's epoch shape (512 environments, 8 steps, 12 updates of batch 4096
    per step, 512-256): a whole thesis run does not fit a CPU benchmark, so its epoch is
    composed from measured parts: 8 x (exploration at 512 envs, n_mc 100) + 96 x (one update
    at batch 4096), per strategy, as a ratio to SAC's.

    .venv/bin/python tests/benchmarks/bench_optimism.py [--threads 1] [--epochs 150] [--quick]"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import _common  # noqa: F401
import pandas as pd
import torch

from _common import emit, interleaved, learner_updates, parser, table, timed

STRATEGIES = ("sac", "oac", "ngoac", "oac_reptrick")
OBS_DIM, ACT_DIM = 4, 1  # cartpole


def explore_step(cfg):
    """One vectorized step's exploration policy at cfg's shapes, on a fresh (untrained) learner."""
    from agents.exploration import explore
    from agents.sac import SAC

    sac = SAC(OBS_DIM, ACT_DIM, cfg)
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(cfg.num_envs, OBS_DIM, generator=g)
    sac.normalizer.update(obs)
    ecfg = cfg.exploration()

    def step() -> None:
        with torch.no_grad():
            mu_t, sigma_t = sac.policy(obs)
        explore(mu_t, sigma_t, sac.q_fn(obs), ecfg, g).sample(g)

    return step


def update_step(cfg):
    from agents import sac

    updates = learner_updates(sac, cfg, OBS_DIM, ACT_DIM, 4 * cfg.batch_size)
    return lambda: updates(1)


def whole_run(algorithm: str, epochs: int, out: Path) -> tuple[float, float]:
    """One `train` run (what `sweep train` does): wall time, and the median epoch after warm-up."""
    from agents import schema
    from agents.train import train

    cfg = laptop(algorithm, epochs)
    start = time.perf_counter()
    status = train(cfg, out / algorithm, progress=False)
    wall = time.perf_counter() - start
    assert status["status"] == "finished", status
    m = pd.read_parquet(out / algorithm / schema.METRICS)
    return wall, float(m.wall_seconds.diff().iloc[cfg.warmup_epochs + 1 :].median())


def laptop(algorithm: str, epochs: int):
    from agents.config import preset

    return preset("laptop", "cartpole", algorithm=algorithm, epochs=epochs, beta_ub=4.0, checkpoint_interval=0)


def interleaved_runs(epochs: int, out: Path) -> dict[str, float]:
    """The whole runs of all strategies side by side: their trainings built as `train` builds
    them, then epoch by epoch in turn (order rotated each epoch), evaluations included; the
    seconds each run spent in its epochs (what `wall_seconds` records)."""
    import torch as _torch
    from agents.train import Training

    runs = {a: Training(laptop(a, epochs), out / f"i-{a}", _torch.device("cpu")) for a in STRATEGIES}
    spent = dict.fromkeys(STRATEGIES, 0.0)
    names = list(STRATEGIES)
    for e in range(epochs):
        for a in names[e % len(names) :] + names[: e % len(names)]:
            t, cfg = runs[a], runs[a].cfg
            start = time.perf_counter()
            t.train_epoch()
            if t.epoch % cfg.eval_interval == 0 or t.epoch == cfg.epochs:
                t.evaluate()
            spent[a] += time.perf_counter() - start
    return spent


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--epochs", type=int, default=150)
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--back-to-back", action="store_true", help="also time one `train` call per strategy, in turn")
    args = p.parse_args()
    if args.quick:
        args.epochs, args.rounds = 12, 2
    torch.set_num_threads(args.threads)
    from agents.config import preset

    sections = []

    # (a) exploration per vectorized step at 512 envs, n_mc 100
    shape_rows = {}
    for net, hidden in (("laptop 256-256", (256, 256)), ("thesis 512-256", (512, 256))):
        steps = {
            a: explore_step(
                preset("laptop", "cartpole", algorithm=a, num_envs=512, n_mc=100, hidden=hidden, beta_ub=4.0)
            )
            for a in STRATEGIES
        }
        for s in steps.values():
            s()
        t = interleaved({a: timed(s, 1) for a, s in steps.items()}, args.rounds)
        shape_rows[net] = t
    rows = [
        [a, *(x for net in shape_rows for x in (shape_rows[net][a] * 1e3, shape_rows[net][a] / shape_rows[net]["sac"]))]
        for a in STRATEGIES
    ]
    sections.append(
        "\n".join(
            [
                f"(a) Exploration policy per vectorized step at 512 environments (cartpole shapes, n_mc 100, beta_UB 4, "
                f"untrained networks), median of {args.rounds} interleaved rounds, {args.threads} torch thread(s):",
                "",
                table(["strategy", "laptop net ms", "laptop net / SAC", "thesis net ms", "thesis net / SAC"], rows),
            ]
        )
    )

    # (c) the thesis epoch composed from its parts
    thesis = preset("thesis", "cartpole")
    upd = update_step(thesis)
    upd()
    t_upd = interleaved({"update": timed(upd, 1)}, max(2, args.rounds // 2))["update"]
    n_upd = thesis.n_steps * thesis.updates_per_step
    ex = shape_rows["thesis 512-256"]
    epoch = {a: thesis.n_steps * ex[a] + n_upd * t_upd for a in STRATEGIES}
    rows = [[a, epoch[a], epoch[a] / epoch["sac"]] for a in STRATEGIES]
    sections.append(
        "\n".join(
            [
                f"(c) Thesis preset epoch shape, composed: {thesis.n_steps} x exploration (row (a), thesis net) + {n_upd} x one "
                f"update at batch {thesis.batch_size} ({t_upd * 1e3:.0f} ms measured), seconds (environment stepping not included):",
                "",
                table(["strategy", "epoch s", "/ SAC"], rows),
            ]
        )
    )

    # (b) whole runs at the laptop preset
    lap = preset("laptop", "cartpole")
    with tempfile.TemporaryDirectory() as tmp:
        spent = interleaved_runs(args.epochs, Path(tmp))
        print("interleaved", spent, flush=True)
        wall = {a: whole_run(a, args.epochs, Path(tmp)) for a in STRATEGIES} if args.back_to_back else {}
    header = ["strategy", "interleaved run s", "/ SAC"]
    rows = [[a, spent[a], spent[a] / spent["sac"]] for a in STRATEGIES]
    if wall:
        header += ["back-to-back `train` wall s", "/ SAC", "median epoch ms", "/ SAC"]
        for row, a in zip(rows, STRATEGIES):
            row += [wall[a][0], wall[a][0] / wall["sac"][0], wall[a][1] * 1e3, wall[a][1] / wall["sac"][1]]
    sections.append(
        "\n".join(
            [
                f"(b) Whole runs at the laptop preset on cartpole ({lap.num_envs} envs, {lap.n_steps} steps x "
                f"{lap.updates_per_step} updates of batch {lap.batch_size}, n_mc {lap.n_mc}, beta_UB 4), shortened to "
                f"{args.epochs} epochs (the preset has {lap.epochs}; the first {lap.warmup_epochs} are warm-up with random "
                f"actions), {args.threads} torch thread(s). Interleaved: the {len(STRATEGIES)} runs advance epoch by epoch "
                "in turn in one process (evaluations included, file writes not), so load changes on the shared machine "
                "hit all alike" + ("; back to back: one `train` call each, in turn." if wall else "."),
                "",
                table(header, rows),
            ]
        )
    )
    emit(args, "## 2. The cost of optimism\n\n" + "\n\n".join(sections))


if __name__ == "__main__":
    main()
