"""Batched environments for the training loop: N environments stepped as one, with auto-reset.

The contract (`BatchedEnv`, `Step`: shapes, dtypes, same-step auto-reset, bit-for-bit state) and its
one auto-reset template are in agents/envs/base.py; the backends are
  * agents/envs/cartpole.py: `CartPoleEnv`, the MuJoCo cart-pole with IsaacGymEnvs' task semantics;
  * agents/envs/gym_adapter.py: `GymnasiumBatchedEnv`, any Gymnasium id with a bounded Box action space;
  * agents/envs/mujoco_batch.py: `AntBatchedEnv`, `HumanoidBatchedEnv`, Gymnasium's Ant-v5 and
    Humanoid-v5 re-implemented on one MjData per env stepped on a thread pool, bit for bit the same
    trajectories as the Gymnasium envs.

`make_env(name, num_envs, seed, **kwargs)`:
  * "cartpole" -> `CartPoleEnv` (kwargs: its keyword options);
  * "ant" -> `AntBatchedEnv`, "humanoid" -> `HumanoidBatchedEnv`: Gymnasium's "Ant-v5" / "Humanoid-v5"
    (default kwargs: quadratic control cost), bit for bit the same trajectories as
    `GymnasiumBatchedEnv("Ant-v5" / "Humanoid-v5")` for the same seed and actions (kwargs: the task's
    reward/reset/observation options, `max_episode_steps`, `nthread`); any other kwarg, or
    `backend="gymnasium"`, gives the Gymnasium envs instead, as do the ids "Ant-v5", "Humanoid-v5";
  * any other Gymnasium id with a bounded Box action space and a flat Box observation space, by name
    (kwargs go to `gymnasium.make`, e.g. `max_episode_steps=5`, `healthy_z_range=(0.5, 1.0)`);
  * anything else raises ValueError naming the environment.

`check_env(name)` checks a run config's `env` before anything runs. Nothing here imports torch, so
the launcher validates a sweep file with it without loading the training code; MuJoCo and Gymnasium
are imported only when an environment is made.
"""

from __future__ import annotations

from typing import Any

from agents.config import ConfigError
from agents.envs.base import BatchedEnv, Step
from agents.envs.cartpole import CARTPOLE_XML, CartPoleEnv
from agents.envs.gym_adapter import GymnasiumBatchedEnv, check_spaces
from agents.envs.mujoco_batch import BATCHED_ENVS, AntBatchedEnv, HumanoidBatchedEnv

__all__ = [
    "Step",
    "BatchedEnv",
    "CartPoleEnv",
    "GymnasiumBatchedEnv",
    "AntBatchedEnv",
    "HumanoidBatchedEnv",
    "make_env",
    "check_env",
    "check_spaces",
    "GYM_ALIASES",
    "BUILTIN_ENVS",
    "CARTPOLE_XML",
]

# Short names of the thesis' environments -> Gymnasium ids (default kwargs: quadratic control cost).
GYM_ALIASES = {"ant": "Ant-v5", "humanoid": "Humanoid-v5"}
# The names make_env knows without asking Gymnasium: the thesis' three tasks.
BUILTIN_ENVS = ("cartpole", *GYM_ALIASES)


def make_env(name: str, num_envs: int, seed: int, **kwargs: Any) -> BatchedEnv:
    """A `BatchedEnv` of `num_envs` copies of `name` (see the module docstring), seeded with `seed`.

    kwargs: `CartPoleEnv` options for "cartpole"; the batched env's options for "ant" / "humanoid"
    (falling back to the Gymnasium envs for other kwargs or `backend="gymnasium"`); `gymnasium.make`
    kwargs otherwise.
    Raises ValueError naming the env for an unknown name or an unsupported (non-Box) action space.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"unknown environment {name!r}")
    key = name.strip()
    if key.lower() == "cartpole":
        return CartPoleEnv(num_envs, seed, **kwargs)
    backend = kwargs.pop("backend", None) if key.lower() in GYM_ALIASES else None
    if backend not in (None, "gymnasium", "mujoco_batch"):
        raise ValueError(f"{name}: unknown backend {backend!r} (expected 'gymnasium' or 'mujoco_batch')")
    if key.lower() in GYM_ALIASES and backend != "gymnasium":
        cls = BATCHED_ENVS[key.lower()]
        if backend == "mujoco_batch" or set(kwargs) <= set(cls.DEFAULTS) | {"nthread"}:
            return cls(num_envs, seed, **kwargs)
    if key.lower() in GYM_ALIASES:
        kwargs.pop("nthread", None)  # the Gymnasium envs are stepped in one Python loop
    env_id = GYM_ALIASES.get(key.lower(), key)
    return GymnasiumBatchedEnv(env_id, num_envs, seed, **kwargs)


def check_env(name: str) -> None:
    """An unknown environment, or a Gymnasium one this learner cannot batch (discrete actions,
    say), is a config error, found before anything is written: one env is made and closed."""
    if name in BUILTIN_ENVS:
        return
    import gymnasium

    try:
        gymnasium.spec(name)
    except gymnasium.error.Error:
        raise ConfigError(
            f"field 'env' = {name!r}: unknown environment; use one of {', '.join(BUILTIN_ENVS)} "
            "or a registered Gymnasium id with a Box action space"
        ) from None
    try:
        env = gymnasium.make(name)
    except Exception as e:
        raise ConfigError(f"field 'env' = {name!r}: cannot make it ({type(e).__name__}: {e})".splitlines()[0]) from None
    try:
        check_spaces(env, name)
    except ValueError as e:
        raise ConfigError(f"field 'env' = {name!r}: {e}") from None
    finally:
        env.close()
