"""Benchmark 1: SAC learner speed against Stable-Baselines3 (issue 7, item 1).

Gradient updates per second of this project's `SAC.update` (with its replay sampling)
and of Stable-Baselines3's `SAC.train` at the same configuration: MLP 256-256, batch 256,
Pendulum-v1's shapes (obs 3, action 1), CPU, the same torch thread count; both sides
and the "machine's limit" (the update's matrix products alone, raw `torch.mm` on
preallocated tensors) interleaved round by round. Then whole training runs of both, one
update per environment step, on Pendulum-v1, alternating in chunks of 100 environment
steps: environment steps per second.

    .venv/bin/python tests/benchmarks/bench_learner.py [--threads 1 2] [--quick]

Needs the `bench` extra (stable-baselines3)."""

from __future__ import annotations

import time
import tempfile
from pathlib import Path

import _common  # noqa: F401  (puts the repo root on sys.path)
import torch

from _common import emit, interleaved, learner_updates, parser, table, timed

ENV = "Pendulum-v1"
HIDDEN = (256, 256)
BATCH = 256


def ours(obs_dim: int, act_dim: int, fill: int, compile: bool = False):
    from agents import sac
    from agents.config import preset

    sac.keep_freed_memory()  # as train() does; process-wide, so SB3's side has it too
    cfg = preset("laptop", ENV, hidden=HIDDEN, batch_size=BATCH, updates_per_step=1, num_envs=1, compile=compile)
    return learner_updates(sac, cfg, obs_dim, act_dim, fill)


def sb3(fill: int):
    from stable_baselines3 import SAC as SB3SAC
    import gymnasium as gym

    env = gym.make(ENV)
    model = SB3SAC(
        "MlpPolicy",
        env,
        policy_kwargs=dict(net_arch=list(HIDDEN)),
        batch_size=BATCH,
        learning_starts=fill,
        buffer_size=fill + 10,
        train_freq=1,
        gradient_steps=1,
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=fill)  # fills the buffer with random actions and sets up the logger

    def k_updates(k: int) -> None:
        model.train(gradient_steps=k, batch_size=BATCH)

    return k_updates


def matmul_limit(obs_dim: int, act_dim: int):
    """The forward and backward matrix products of one update, as raw torch.mm calls:
    target (actor + 2 target critics, forward), critic step (2 critics, forward + weight and
    input gradients but none for the data input), actor step (actor forward + backward,
    2 critics forward + input gradients only)."""
    actor = [obs_dim, *HIDDEN, 2 * act_dim]
    critic = [obs_dim + act_dim, *HIDDEN, 1]
    shapes: list[tuple[int, int, int]] = []  # (m, k, n): (m, k) @ (k, n)

    def layers(sizes):
        return list(zip(sizes[:-1], sizes[1:]))

    def forward(sizes, copies=1):
        shapes.extend([(BATCH, i, o) for i, o in layers(sizes)] * copies)

    def backward(sizes, weights: bool, copies=1):
        for n, (i, o) in enumerate(layers(sizes)):
            if weights:
                shapes.extend([(i, BATCH, o)] * copies)  # dW = x^T dy
            if n > 0 or not weights:
                shapes.extend([(BATCH, o, i)] * copies)  # dx = dy W^T

    forward(actor)  # target
    forward(critic, 2)
    forward(critic, 2)  # critic step
    backward(critic, True, 2)
    forward(actor)  # actor step
    forward(critic, 2)
    backward(critic, False, 2)
    backward(actor, True)
    mats = [(torch.randn(m, k), torch.randn(k, n), torch.empty(m, n)) for m, k, n in shapes]
    flops = sum(2 * m * k * n for m, k, n in shapes)

    def k_updates(k: int) -> None:
        for _ in range(k):
            for a, b, out in mats:
                torch.mm(a, b, out=out)

    return k_updates, flops, len(shapes)


def whole_runs(steps: int, learning_starts: int, threads: int, chunk: int = 100) -> dict[str, float]:
    """Environment steps per second of whole runs, one update per env step, side by side: ours
    (the training `train` builds, epoch by epoch, one epoch = `chunk` steps of 1 environment,
    one evaluation episode at the end) and SB3's `learn` continued `chunk` steps at a time,
    alternating."""
    from agents.config import preset
    from agents.train import Training
    from stable_baselines3 import SAC as SB3SAC
    import gymnasium as gym

    epochs = steps // chunk
    cfg = preset(
        "laptop",
        ENV,
        hidden=HIDDEN,
        batch_size=BATCH,
        updates_per_step=1,
        num_envs=1,
        n_steps=chunk,
        epochs=epochs,
        warmup_epochs=learning_starts // chunk,
        eval_interval=epochs,
        eval_episodes=1,
        checkpoint_interval=0,
        histograms=False,
        buffer_size=steps,
        init_alpha=1.0,
    )
    spent = {"ours": 0.0, "sb3": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        torch.set_num_threads(threads)
        ours_run = Training(cfg, Path(tmp) / "run", torch.device("cpu"))
        model = SB3SAC(
            "MlpPolicy",
            gym.make(ENV),
            policy_kwargs=dict(net_arch=list(HIDDEN)),
            batch_size=BATCH,
            learning_starts=learning_starts,
            buffer_size=steps,
            train_freq=1,
            gradient_steps=1,
            device="cpu",
            seed=0,
            verbose=0,
        )
        for e in range(epochs):
            start = time.perf_counter()
            ours_run.train_epoch()
            if e == epochs - 1:
                ours_run.evaluate()
            spent["ours"] += time.perf_counter() - start
            start = time.perf_counter()
            model.learn(total_timesteps=chunk, reset_num_timesteps=e == 0)
            spent["sb3"] += time.perf_counter() - start
    return {k: steps / v for k, v in spent.items()}


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--k", type=int, default=30, help="updates per timed block")
    p.add_argument("--run-threads", type=int, nargs="+", default=[1], help="thread counts of the whole runs")
    p.add_argument("--run-steps", type=int, default=5000, help="environment steps of each whole run (0: none)")
    args = p.parse_args()
    if args.quick:
        args.rounds, args.k, args.run_steps = 3, 10, 600
    import gymnasium as gym

    env = gym.make(ENV)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    fill = 5000 if not args.quick else 600
    rows, run_rows, compile_s = [], [], []
    for threads in args.threads:
        torch.set_num_threads(threads)
        ours_k, compiled_k, sb3_k = ours(obs_dim, act_dim, fill), ours(obs_dim, act_dim, fill, compile=True), sb3(fill)
        limit_k, flops, n_mm = matmul_limit(obs_dim, act_dim)
        start = time.perf_counter()
        compiled_k(1)  # torch.compile traces and compiles at the first update
        compile_s.append(time.perf_counter() - start)
        for f in (ours_k, compiled_k, sb3_k, limit_k):
            f(5)  # warm up
        t = interleaved(
            {
                "ours": timed(lambda: ours_k(args.k), args.k),
                "compiled": timed(lambda: compiled_k(args.k), args.k),
                "sb3": timed(lambda: sb3_k(args.k), args.k),
                "limit": timed(lambda: limit_k(args.k), args.k),
            },
            args.rounds,
        )
        rows.append(
            [
                threads,
                1 / t["ours"],
                1 / t["compiled"],
                1 / t["sb3"],
                1 / t["limit"],
                t["sb3"] / t["ours"],
                t["sb3"] / t["compiled"],
                t["ours"] / t["limit"],
                t["compiled"] / t["limit"],
            ]
        )
        print(rows[-1], flush=True)
        if args.run_steps and threads in args.run_threads:
            r = whole_runs(args.run_steps, min(1000, args.run_steps // 5), threads)
            run_rows.append([threads, r["ours"], r["sb3"], r["ours"] / r["sb3"]])
            print(run_rows[-1], flush=True)
    text = "\n".join(
        [
            "## 1. SAC learner speed against Stable-Baselines3",
            "",
            f"MLP 256-256, batch {BATCH}, {ENV} shapes (obs {obs_dim}, action {act_dim}), CPU. Updates per second: "
            f"blocks of {args.k} updates, each side's median over {args.rounds} interleaved rounds; ours includes "
            f"the replay sampling, as SB3's `train` does. Machine limit: the {n_mm} matrix products of one update "
            f'({flops / 1e6:.0f} MFLOP) alone, raw `torch.mm` into preallocated outputs. "compiled": the same '
            f"update with `compile = true` (torch.compile; its first update, the compilation, took "
            f"{', '.join(f'{c:.0f}' for c in compile_s)} s and is not in the timing; torch's on-disk compile cache "
            "makes it short after a first run, ~10 s cold).",
            "",
            table(
                [
                    "threads",
                    "ours upd/s",
                    "ours compiled upd/s",
                    "SB3 upd/s",
                    "limit upd/s",
                    "ours / SB3",
                    "compiled / SB3",
                    "ours time / limit time",
                    "compiled time / limit time",
                ],
                rows,
            ),
            "",
            f"Whole runs on {ENV}, one update per environment step, {args.run_steps} environment steps "
            f"(the first {min(1000, args.run_steps // 5)} random), side by side: the two runs alternate in chunks of "
            "100 environment steps (ours: one epoch of `Training`, as `train` runs it, evaluation at the end; SB3: "
            "`learn` continued), same threads:",
            "",
            table(["threads", "ours env steps/s", "SB3 env steps/s", "ours / SB3"], run_rows),
        ]
    )
    emit(args, text)


if __name__ == "__main__":
    main()
