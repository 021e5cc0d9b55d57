"""Benchmark: environment steps per second, the project's batched envs against Gymnasium's vector envs.

For each task and number of environments, every implementation is built, reset and warmed up; then,
in `--rounds` interleaved rounds (each implementation in turn, so load from other processes on a
shared machine hits all of them alike), each is stepped with fixed uniform random actions in [-1, 1]
for at least `--seconds` seconds; a rate is num_envs x steps / wall time (auto-resets included).
The table gives the median over rounds (and the best round); ratios are medians over Gymnasium's
SyncVectorEnv of the same task, all measured in the same run on the same machine; CPU/wall (this
process's CPU time per wall second) shows how much of the machine it actually got. Not part of the
test suite:

    .venv/bin/python tests/benchmarks/envs_bench.py [--envs cartpole ant humanoid] [--num-envs 64 512]
        [--seconds 1.5] [--rounds 5] [--nthread N] [--async-per-env-max 64]

Implementations:
  * project: `make_env(...)`, i.e. CartPoleEnv (mujoco.rollout), AntBatchedEnv / HumanoidBatchedEnv
    (agents/envs/mujoco_batch.py: one MjData per env on a thread pool of --nthread threads, default: all
    CPUs);
  * project GymnasiumBatchedEnv: the Gymnasium envs in one Python loop (Ant-v5, Humanoid-v5);
  * gymnasium SyncVectorEnv: `gymnasium.vector.SyncVectorEnv` of `gymnasium.make(id)` (cartpole: of a
    one-env gymnasium.Env adapter around CartPoleEnv(1, seed), since Gymnasium has no such task);
  * gymnasium AsyncVectorEnv x2 procs: `AsyncVectorEnv` of 2 worker processes, each a
    SyncVectorEnv of num_envs / 2 envs (Gymnasium's AsyncVectorEnv itself runs one process per env);
  * gymnasium AsyncVectorEnv (1 proc/env): only up to --async-per-env-max envs;
  * MuJoCo physics alone, per core: not an implementation but the time the project env's
    own rounds spend inside MuJoCo's calls (`mj_step(nstep=frame_skip)`,
    `mj_rnePostConstraint`, and `mj_resetData`/`mj_forward` of the resets), summed over its
    threads, as env steps per second of one core: the floor of any implementation that gives
    Gymnasium's numbers on the same trajectories. The ceiling of a batched implementation on
    this machine is (usable CPUs) x this rate; the footnote gives it over SyncVectorEnv.
"""

from __future__ import annotations

import argparse
import collections
import gc
import os
import platform
import shlex
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import gymnasium as gym  # noqa: E402
from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv  # noqa: E402

from agents.envs import CartPoleEnv, GymnasiumBatchedEnv, make_env  # noqa: E402

GYM_IDS = {"ant": "Ant-v5", "humanoid": "Humanoid-v5"}
PHYSICS = "MuJoCo physics alone, per core (inside the project rounds)"


class CartPoleGym(gym.Env):
    """One CartPoleEnv as a plain gymnasium.Env (it resets itself at episode ends)."""

    def __init__(self, seed: int = 0) -> None:
        self.env = CartPoleEnv(1, seed)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        return self.env.reset()[0], {}

    def step(self, action):
        s = self.env.step(np.asarray(action)[None])
        return s.final_obs[0], float(s.reward[0]), bool(s.terminated[0]), bool(s.truncated[0]), {}

    def close(self):
        self.env.close()


class ChunkEnv(gym.Env):
    """A SyncVectorEnv of k envs seen as one gymnasium.Env (for a 2-process AsyncVectorEnv)."""

    def __init__(self, env_id: str, k: int) -> None:
        self.vec = SyncVectorEnv([lambda: gym.make(env_id) for _ in range(k)])
        o, a = self.vec.observation_space, self.vec.action_space
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, o.shape, np.float64)
        self.action_space = gym.spaces.Box(a.low, a.high, a.shape, a.dtype)

    def reset(self, *, seed=None, options=None):
        return self.vec.reset(seed=seed)[0], {}

    def step(self, action):
        o, r, te, tr, _ = self.vec.step(action)
        return o, float(r.sum()), False, False, {}

    def close(self):
        self.vec.close()


class PhysicsTimer:
    """Stands in for the `mujoco` module inside a project env (agents/envs/mujoco_batch.py calls
    MuJoCo through `env.mujoco`): times its physics calls, per calling thread."""

    TIMED = ("mj_step", "mj_rnePostConstraint", "mj_resetData", "mj_forward")

    def __init__(self, mujoco) -> None:
        self._mujoco, self.seconds = mujoco, collections.defaultdict(float)
        for name in self.TIMED:
            setattr(self, name, self._timed(getattr(mujoco, name)))

    def _timed(self, fn):
        def call(*args, **kwargs):
            start = time.perf_counter()
            fn(*args, **kwargs)
            self.seconds[threading.get_ident()] += time.perf_counter() - start

        return call

    def __getattr__(self, name):
        return getattr(self._mujoco, name)


def build(task: str, impl: str, n: int, nthread: int | None):
    """(step_fn(action (n, act_dim) in [-1, 1]), act_dim, close_fn); the project's batched
    MuJoCo envs get a PhysicsTimer as `step_fn.physics`."""
    if impl == "project":
        kw = {"nthread": nthread} if (task != "cartpole" and nthread) else {}
        env = make_env(task, n, 0, **kw)
        env.reset()
        if task not in GYM_IDS:  # cartpole steps through mujoco.rollout
            return env.step, env.act_dim, env.close
        timer = env.mujoco = PhysicsTimer(env.mujoco)

        def step(a):
            return env.step(a)

        step.physics = timer
        return step, env.act_dim, env.close
    if impl == "project GymnasiumBatchedEnv":
        env = GymnasiumBatchedEnv(GYM_IDS[task], n, 0)
        env.reset()
        return env.step, env.act_dim, env.close
    if task == "cartpole":
        fns = [lambda i=i: CartPoleGym(i) for i in range(n)]
        env_id = None
    else:
        env_id = GYM_IDS[task]
        fns = [lambda: gym.make(env_id) for _ in range(n)]
    if impl == "gymnasium SyncVectorEnv":
        vec = SyncVectorEnv(fns)
    elif impl == "gymnasium AsyncVectorEnv (1 proc/env)":
        vec = AsyncVectorEnv(fns)
    elif impl == "gymnasium AsyncVectorEnv x2 procs":
        if env_id is None:
            raise ValueError("cartpole: no x2 variant")
        vec = AsyncVectorEnv([lambda k=k: ChunkEnv(env_id, k) for k in (n // 2, n - n // 2)])
    else:
        raise ValueError(impl)
    vec.reset(seed=0)
    space = vec.action_space
    low = np.asarray(space.low, dtype=np.float64).reshape(-1, space.shape[-1])[0]
    high = np.asarray(space.high, dtype=np.float64).reshape(-1, space.shape[-1])[0]
    act_dim = space.shape[-1]

    def step(a):
        act = (low + (high - low) * (np.clip(a, -1, 1) + 1) / 2).astype(np.float32)
        return vec.step(act.reshape(space.shape))

    return step, act_dim, vec.close


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


def measure(step, actions: np.ndarray, seconds: float) -> tuple[float, float, float | None]:
    """(steps/s, this process's CPU time / wall time, env steps per second of one core spent
    inside MuJoCo's calls where `step` has a PhysicsTimer, else None)."""
    n = actions.shape[1]
    timer = getattr(step, "physics", None)
    if timer is not None:
        timer.seconds.clear()
    steps, start, cpu = 0, time.perf_counter(), _cpu()
    while True:
        step(actions[steps % 16])
        steps += 1
        wall = time.perf_counter() - start
        if wall >= seconds and steps >= 3:
            physics = n * steps / sum(timer.seconds.values()) if timer is not None else None
            return n * steps / wall, (_cpu() - cpu) / wall, physics


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    try:
        ncpu = len(os.sched_getaffinity(0))
    except AttributeError:
        ncpu = os.cpu_count()
    import mujoco

    return (
        f"{cpu}, {ncpu} CPUs usable, {platform.system()} {platform.release()}, Python "
        f"{platform.python_version()}, mujoco {mujoco.__version__}, gymnasium {gym.__version__}, "
        f"numpy {np.__version__}, load average {os.getloadavg()[0]:.2f} at start"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", nargs="+", default=["cartpole", "ant", "humanoid"])
    p.add_argument("--num-envs", type=int, nargs="+", default=[64, 512])
    p.add_argument("--seconds", type=float, default=1.5)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--nthread", type=int, default=None, help="AntBatchedEnv threads (default: all CPUs)")
    p.add_argument("--async-per-env-max", type=int, default=64)
    p.add_argument("--markdown", type=Path, default=None, help="also write the section to this file (run_all.py)")
    p.add_argument("--quick", action="store_true", help="smoke-test sizes (not a measurement)")
    args = p.parse_args()
    if args.quick:
        args.envs, args.num_envs, args.seconds, args.rounds = ["cartpole", "ant"], [8], 0.2, 1

    header = machine()
    command = ".venv/bin/python tests/benchmarks/envs_bench.py " + shlex.join(sys.argv[1:])
    rows, ceilings = [], []
    ncpu = args.nthread or len(os.sched_getaffinity(0))
    for task in args.envs:
        impls = ["project"]
        if task != "cartpole":
            impls.append("project GymnasiumBatchedEnv")
        impls.append("gymnasium SyncVectorEnv")
        if task != "cartpole":
            impls.append("gymnasium AsyncVectorEnv x2 procs")
        impls.append("gymnasium AsyncVectorEnv (1 proc/env)")
        for n in args.num_envs:
            built = {}
            try:
                # the AsyncVectorEnvs first: forking after the big in-process batches are built can
                # fail with ENOMEM (each MjData reserves ~15 MB of address space)
                for impl in sorted(impls, key=lambda i: "Async" not in i):
                    if impl.endswith("(1 proc/env)") and n > args.async_per_env_max:
                        continue
                    step, act_dim, close = build(task, impl, n, args.nthread)
                    built[impl] = (step, close)
                    actions = np.random.default_rng(0).uniform(-1, 1, (16, n, act_dim))
                    for k in range(3):  # warm-up
                        step(actions[k])
                built = {impl: built[impl] for impl in impls if impl in built}
                rates: dict[str, list[float]] = {impl: [] for impl in built}
                cpus: dict[str, list[float]] = {impl: [] for impl in built}
                for r in range(args.rounds):
                    for impl, (step, _) in built.items():
                        rate, cpu, physics = measure(step, actions, args.seconds)
                        rates[impl].append(rate)
                        cpus[impl].append(cpu)
                        if physics is not None:
                            rates.setdefault(PHYSICS, []).append(physics)
                            cpus.setdefault(PHYSICS, []).append(1.0)
                        print(
                            f"{task} n={n} round {r} {impl}: {rate:,.0f} steps/s, cpu/wall {cpu:.2f}",
                            file=sys.stderr,
                            flush=True,
                        )
            finally:
                for _, close in built.values():
                    close()
                built = {}
                gc.collect()  # free the MjData now: a later fork (AsyncVectorEnv) fails with ENOMEM otherwise
            base = float(np.median(rates["gymnasium SyncVectorEnv"]))
            for impl, rs in rates.items():
                med = float(np.median(rs))
                cpu = (
                    "n/a (subprocesses)"
                    if "Async" in impl
                    else "n/a (one core's share)"
                    if impl == PHYSICS
                    else f"{np.median(cpus[impl]):.2f}"
                )
                rows.append((task, n, impl, med, max(rs), med / base, cpu))
                if impl == PHYSICS:
                    ceilings.append(f"{task} at {n} envs: {ncpu} x {med:,.0f} / {base:,.0f} = {ncpu * med / base:.2f}x")

    lines = [
        "## 3. Environment stepping",
        "",
        f"Machine: {header}  ",
        f"Command: `{command}`",
        "",
        f"Median of {args.rounds} interleaved rounds of >= {args.seconds:g} s each; project batched "
        f"MuJoCo envs on {args.nthread or 'all usable CPUs as'} threads. The cartpole baseline is a "
        "SyncVectorEnv of single-env CartPoleEnv instances (Gymnasium has no such task).",
        "",
        "| task | envs | implementation | steps/s (median) | steps/s (best) | x SyncVectorEnv | CPU/wall |",
        "|---|---:|---|---:|---:|---:|---:|",
        *(
            f"| {task} | {n} | {impl} | {med:,.0f} | {best:,.0f} | {ratio:.2f} | {cpu} |"
            for task, n, impl, med, best, ratio, cpu in rows
        ),
        "",
        f"CPU/wall: this process's CPU seconds per wall second while stepping (median); below the "
        f"thread count, other processes were using the CPUs. Load average at the end: {os.getloadavg()[0]:.2f}.",
        *(
            [
                "",
                "Ceiling over SyncVectorEnv of any implementation with Gymnasium's numbers on this machine "
                "(usable CPUs x the physics-alone rate, perfect scaling, zero Python cost): "
                + "; ".join(ceilings)
                + ".",
            ]
            if ceilings
            else []
        ),
    ]
    print("\n".join(lines))
    if args.markdown:
        args.markdown.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
