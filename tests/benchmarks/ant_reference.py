"""Benchmark 11: our SAC against Stable-Baselines3's on Ant-v5, learning per environment step
(issue 19, item 1: is our SAC a fair baseline on Ant before any calibration?).

Both sides at SB3's SAC defaults, the schedule of sweeps/reproduction/ant-sb3-reference.toml:
one update per environment step, batch 256, MLP 256-256, learning rate 3e-4 everywhere, initial
temperature 1, 10k random steps first, 150k steps, the deterministic policy evaluated on 5
episodes every 5k steps, seeds 0, 1 and 2. Ours are that sweep's runs; SB3's are trained here:

    .venv/bin/python tests/benchmarks/ant_reference.py --train [--seeds 0 1 2] [--steps 150000] [--threads 1]
        # writes results/reproduction/ant-sb3-reference-sb3/seed<S>.csv (env_steps, eval_return,
        # wall_seconds), one row per evaluation, atomically after each (a killed run restarts)
    .venv/bin/python tests/benchmarks/ant_reference.py [--markdown FILE]
        # the section, from the committed files of both sides (or as section 11 of run_all.py)

Needs the `bench` extra (stable-baselines3) for --train only.
"""

from __future__ import annotations

import time

import _common  # noqa: F401
import pandas as pd

from _common import ROOT, emit, machine, parser, table

from analysis import inference, load

SWEEP = ROOT / "sweeps" / "reproduction" / "ant-sb3-reference.toml"
FOLDER = ROOT / "results" / "reproduction" / "ant-sb3-reference"
# Beside the sweep's folder, not in it: a sweep's results folder holds its runs only (a file
# there before its sweep.json makes `sweep run` refuse the folder as another's).
SB3_DIR = FOLDER.with_name(FOLDER.name + "-sb3")
MARKS = (10_000, 25_000, 50_000, 100_000, 150_000)  # environment steps the table reads
# Whether ours learns Ant as fast per step as SB3's (issue 33, item 4): the ratio of the sides' means
# of "mean after the random steps" (a run's evaluations after SB3's learning_starts: the area under
# its curve, so how fast it learns per step), read by inference.judge against the margin of Ant's
# other claims, a tenth either way. Fixed on 2026-12-24, before the third seed of either side ran.
AS_FAST = (0.9, 1 / 0.9)
SPEED = "mean after the random steps"  # the measure the verdict reads


def schedule() -> dict:
    """The sweep's settings, as SB3's arguments and our evaluation schedule."""
    from launcher import load_sweep

    cfg = load_sweep(SWEEP).runs[0].config
    return dict(
        steps=cfg.epochs * cfg.n_steps * cfg.num_envs,
        learning_starts=cfg.warmup_epochs * cfg.n_steps * cfg.num_envs,
        eval_every=cfg.eval_interval * cfg.n_steps * cfg.num_envs,
        eval_episodes=cfg.eval_episodes,
        hidden=list(cfg.hidden),
        batch_size=cfg.batch_size,
        learning_rate=cfg.lr_critic,
        buffer_size=cfg.buffer_size,
        gamma=cfg.gamma,
        tau=cfg.tau,
    )


def train_sb3(seed: int, steps: int) -> None:
    """SB3's SAC on Ant-v5 with the sweep's schedule, evaluated as ours is (deterministic, the
    same episodes count and interval), its curve written after every evaluation."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3 import SAC as SB3SAC

    from agents.schema import atomic_write_bytes

    s = schedule()
    out = SB3_DIR / f"seed{seed}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    model = SB3SAC(
        "MlpPolicy",
        gym.make("Ant-v5"),
        policy_kwargs=dict(net_arch=s["hidden"]),
        learning_rate=s["learning_rate"],
        buffer_size=s["buffer_size"],
        learning_starts=s["learning_starts"],
        batch_size=s["batch_size"],
        tau=s["tau"],
        gamma=s["gamma"],
        train_freq=1,
        gradient_steps=1,
        ent_coef="auto",  # starts at 1, target entropy -dim(A): SB3's defaults
        device="cpu",
        seed=seed,
        verbose=0,
    )
    eval_env = gym.make("Ant-v5")
    rows, start = [], time.perf_counter()
    for k in range(1, steps // s["eval_every"] + 1):
        model.learn(total_timesteps=s["eval_every"], reset_num_timesteps=k == 1)
        returns = []
        for episode in range(s["eval_episodes"]):
            obs, _ = eval_env.reset(seed=10_000 * (seed + 1) + 100 * k + episode)
            done, total = False, 0.0
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, _ = eval_env.step(action)
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
        rows.append(
            dict(
                env_steps=k * s["eval_every"],
                eval_return=float(np.mean(returns)),
                wall_seconds=time.perf_counter() - start,
            )
        )
        atomic_write_bytes(out, pd.DataFrame(rows).to_csv(index=False).encode())
        print(f"sb3 seed {seed}: {rows[-1]['env_steps']} steps, eval return {rows[-1]['eval_return']:.1f}", flush=True)


def zero_action_return(episodes: int) -> float:
    """The mean return of doing nothing (every action 0) on Ant-v5: the ant stays healthy and
    pays no control cost, so it scores ~1000 without moving: the floor a learned policy has to
    beat, and why the calibration's "standing" bar is 1000."""
    import gymnasium as gym
    import numpy as np

    env, returns = gym.make("Ant-v5"), []
    for episode in range(episodes):
        env.reset(seed=episode)
        done, total = False, 0.0
        while not done:
            _, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def curves() -> pd.DataFrame:
    """One row per evaluation of either side: side, seed, env_steps, eval_return, wall_seconds."""
    frames = []
    if (FOLDER / "sweep.json").is_file():
        res = load(FOLDER)
        done = res.runs[res.runs["status"].isin(["finished", "interrupted", "running"])]
        m = res.metrics.dropna(subset=["eval_return"]).merge(done[["run", "seed"]], on="run")
        frames.append(m.assign(side="ours")[["side", "seed", "env_steps", "eval_return", "wall_seconds"]])
    for path in sorted(SB3_DIR.glob("seed*.csv")):
        frames.append(pd.read_csv(path).assign(side="SB3", seed=int(path.stem.removeprefix("seed"))))
    if not frames:
        return pd.DataFrame(columns=["side", "seed", "env_steps", "eval_return", "wall_seconds"])
    return pd.concat(frames, ignore_index=True)


def side_by_side(rows: list[list], measures: dict[str, int]) -> str:
    """For each measure (its column in `rows`), each side's mean over its seeds, ours as a
    multiple of SB3's, and whether the seeds' ranges overlap: the plain reading of few seeds."""
    parts = []
    for name, col in measures.items():
        by = {side: [r[col] for r in rows if r[0] == side] for side in ("ours", "SB3")}
        if not by["ours"] or not by["SB3"]:
            continue
        mean = {side: sum(v) / len(v) for side, v in by.items()}
        if max(by["ours"]) < min(by["SB3"]):
            spread = "every seed of ours below every seed of SB3's"
        elif min(by["ours"]) > max(by["SB3"]):
            spread = "every seed of ours above every seed of SB3's"
        else:
            spread = "the seeds overlap"
        parts.append(
            f"{name}: ours {mean['ours']:.0f}, SB3 {mean['SB3']:.0f}, {mean['ours'] / mean['SB3']:.2f}x ({spread})"
        )
    seeds = {side: sum(r[0] == side for r in rows) for side in ("ours", "SB3")}
    count = f"{seeds['ours']} a side" if seeds["ours"] == seeds["SB3"] else f"ours {seeds['ours']}, SB3 {seeds['SB3']}"
    return f"\n\nMeans over the seeds ({count}): " + "; ".join(parts) + "." if parts else ""


def speed_verdict(rows: list[list], col: int) -> str:
    """Whether ours learns as fast per step as SB3's: ours' mean of column `col` over SB3's, with
    Fieller's interval (unpaired: a seed draws other networks and episodes on each side), judged
    against AS_FAST."""
    ours, sb3 = ([r[col] for r in rows if r[0] == side] for side in ("ours", "SB3"))
    if min(len(ours), len(sb3)) < 2:
        return ""
    effect = inference.ratio(ours, sb3, paired=False)
    reading = inference.judge(effect, AS_FAST)
    if reading == inference.MATTERS:
        said = f"**ours learns Ant {'slower' if effect.estimate < 1 else 'faster'} per step than SB3's**"
    elif reading in (inference.NONE, inference.SMALL):
        said = "**ours learns Ant as fast per step as SB3's** (within a tenth)"
    else:
        said = "**not settled by these seeds**: the interval holds a difference of a tenth or more"
    interval = "unbounded" if pd.isna(effect.low) else f"[{effect.low:.2f}, {effect.high:.2f}]"
    return (
        f"\n\nOurs over SB3's, {SPEED}: {effect.estimate:.2f}x {interval} (95 %, {effect.method}; "
        f"the margin, a tenth either way, fixed before the third seed ran): {said}."
    )


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--train", action="store_true", help="train SB3's side (long) instead of writing the section")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=None, help="environment steps (default: the sweep's)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (ours run with 1)")
    args = p.parse_args()
    if args.train:
        import torch

        torch.set_num_threads(args.threads)
        for seed in args.seeds:
            train_sb3(seed, args.steps or schedule()["steps"])
        return
    c, s = curves(), schedule()
    rows = []
    for (side, seed), part in c.groupby(["side", "seed"]):
        part = part.sort_values("env_steps")
        at = [
            part.loc[part["env_steps"] <= m, "eval_return"].iloc[-1] if (part["env_steps"] <= m).any() else "–"
            for m in MARKS
        ]
        last = part["eval_return"].tail(5).mean()  # a run's score, as the study reads it
        learning = part.loc[part["env_steps"] > s["learning_starts"], "eval_return"].mean()
        rows.append([side, seed, *at, last, learning, part["env_steps"].max(), part["wall_seconds"].max() / 60])
    episodes = s["eval_episodes"]
    zero = zero_action_return(episodes)
    emit(
        args,
        "## 11. SAC on Ant against Stable-Baselines3: learning per environment step\n\n"
        f"`tests/benchmarks/ant_reference.py` (this table from the committed curves; the runs: "
        "`sweeps/reproduction/ant-sb3-reference.toml` for ours, `--train` for SB3's), "
        f"{machine()}. Both at SB3's SAC defaults: one update per environment step, batch 256, MLP 256-256, "
        "learning rate 3e-4, initial temperature 1, no observation normalization, 10k random steps first; the "
        "deterministic policy's mean return over 5 episodes, every 5k steps (Ant-v5: 1 a step for staying "
        "healthy, the forward velocity, minus 0.5 |a|² of control cost; ~1000 is standing, ≥ 2000 walking). "
        f"Doing nothing (every action 0) scores {zero:.1f} (mean of {episodes} episodes, measured here): a "
        "policy has to beat that to have learned anything. One evaluation is noisy (single seeds swing by "
        "hundreds between evaluations 5k steps apart); the mean of the last 5 is a run's score as the study "
        "reads it. The minutes are wall time with one other 1-thread run on the second core.\n\n"
        + (
            table(
                ["side", "seed"]
                + [f"return at {m // 1000}k" for m in MARKS]
                + ["mean of the last 5", "mean after the random steps", "steps run", "minutes"],
                rows,
            )
            + side_by_side(rows, {"mean of the last 5": 2 + len(MARKS), SPEED: 3 + len(MARKS)})
            + speed_verdict(rows, 3 + len(MARKS))
            if rows
            else "No curves yet: run the sweep and `--train`."
        ),
    )


if __name__ == "__main__":
    main()
