"""Any Gymnasium environment with a bounded Box action space as a `BatchedEnv`.

`GymnasiumBatchedEnv(env_id, num_envs, seed, **make_kwargs)`: N `gymnasium.make(env_id, **make_kwargs)`
instances stepped in a Python loop, env i seeded with seed + i at its first reset and reset without a
seed after that (as a plain `env.reset(seed=seed + i)` followed by `env.reset()` at each episode end).
Observations and rewards are cast to float32. Actions are mapped from [-1, 1] to [low, high] as
(high + low) / 2 + (high - low) / 2 * a (exact for symmetric bounds).

`state_dict()` saves each MuJoCo sub-env's full integration state (mj_getState(mjSTATE_INTEGRATION):
qpos, qvel, act, warm start, ctrl, ...) and every fixed-size array of its MjData (Gymnasium's envs read
position-dependent quantities such as body xpos left over from the last substep, which qpos/qvel alone
cannot rebuild bit for bit: `save_mujoco_state`, also used by the batched MuJoCo tasks), the TimeLimit
elapsed steps and its np_random bit-generator state. Classic-control envs with a numpy `state`
attribute are saved through that attribute; others raise NotImplementedError.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from agents.envs.base import BoxActionEnv, check_num_envs, check_state


def check_spaces(env: Any, name: str) -> None:
    """Raise ValueError naming `name` unless the Gymnasium `env` has a 1-D Box action space with
    finite bounds and a 1-D Box observation space (what a GymnasiumBatchedEnv can batch)."""
    from gymnasium.spaces import Box

    if not isinstance(env.action_space, Box):
        raise ValueError(
            f"environment {name!r} has a non-Box action space "
            f"({env.action_space}); only continuous Box actions are supported"
        )
    if len(env.action_space.shape) != 1 or not (
        np.all(np.isfinite(env.action_space.low)) and np.all(np.isfinite(env.action_space.high))
    ):
        raise ValueError(
            f"environment {name!r}: the action space must be a 1-D Box with finite bounds, got {env.action_space}"
        )
    if not isinstance(env.observation_space, Box) or len(env.observation_space.shape) != 1:
        raise ValueError(f"environment {name!r}: the observation space must be a 1-D Box, got {env.observation_space}")


class GymnasiumBatchedEnv(BoxActionEnv):
    """N Gymnasium envs (`gymnasium.make(env_id, **make_kwargs)`), env i seeded with seed + i."""

    def __init__(self, env_id: str, num_envs: int, seed: int, **make_kwargs: Any) -> None:
        import gymnasium as gym

        self._gym = gym
        self.name = env_id
        self.num_envs = check_num_envs(num_envs, env_id)
        self.seed = int(seed)
        self.envs = []
        try:
            for _ in range(self.num_envs):
                try:
                    env = gym.make(env_id, **make_kwargs)
                except gym.error.Error as e:
                    raise ValueError(f"unknown environment {env_id!r}: {e}") from e
                self.envs.append(env)
                if len(self.envs) == 1:
                    check_spaces(env, self.name)
        except BaseException:
            self.close()
            raise
        env = self.envs[0]
        self.obs_dim = int(env.observation_space.shape[0])
        self.act_dim = int(env.action_space.shape[0])
        self._set_action_box(env.action_space.low, env.action_space.high, env.action_space.dtype)
        spec = env.spec
        self.max_episode_steps = int(spec.max_episode_steps) if spec and spec.max_episode_steps else 0
        self._seeded = [False] * self.num_envs
        # each env's last observation (what Gymnasium's step and reset return), for _observe
        self._obs = np.zeros((self.num_envs, self.obs_dim), dtype=np.float32)

    # -- BatchedEnv's hooks -------------------------------------------------------------------------

    def _reset_envs(self, ids: np.ndarray) -> None:
        for i in ids:
            i = int(i)
            if not self._seeded[i]:
                self._obs[i], _ = self.envs[i].reset(seed=self.seed + i)
                self._seeded[i] = True
            else:
                self._obs[i], _ = self.envs[i].reset()

    def _advance(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        act = self.scale_action(action)
        n = self.num_envs
        reward = np.empty(n, dtype=np.float32)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        for i, env in enumerate(self.envs):
            self._obs[i], reward[i], terminated[i], truncated[i], _ = env.step(act[i])
        return reward, terminated, truncated

    def _observe(self, ids: np.ndarray | slice = slice(None)) -> np.ndarray:
        return self._obs[ids].copy()

    def _release(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []

    # -- state --------------------------------------------------------------------------------------

    def _wrappers(self, env: Any) -> list:
        chain = []
        while isinstance(env, self._gym.Wrapper):
            chain.append(env)
            env = env.env
        return chain

    def _env_state(self, env: Any) -> dict:
        u = env.unwrapped
        st: dict[str, Any] = {}
        if hasattr(u, "model") and hasattr(u, "data"):
            st["mujoco"] = save_mujoco_state(u.model, u.data)
        elif hasattr(u, "state"):
            st["state"] = copy.deepcopy(u.state)
        else:
            raise NotImplementedError(
                f"{self.name}: state_dict supports MuJoCo envs and envs with a numpy `state` attribute"
            )
        st["np_random"] = None if u._np_random is None else copy.deepcopy(u._np_random.bit_generator.state)
        st["np_random_seed"] = u._np_random_seed
        st["wrappers"] = [
            {k: getattr(w, k) for k in ("_elapsed_steps", "_has_reset") if hasattr(w, k)} for w in self._wrappers(env)
        ]
        return st

    def _load_env_state(self, env: Any, st: dict) -> None:
        u = env.unwrapped
        if "mujoco" in st:
            load_mujoco_state(u.model, u.data, st["mujoco"])
        else:
            u.state = copy.deepcopy(st["state"])
        if st["np_random"] is None:
            u._np_random = None
        else:
            if u._np_random is None:
                u._np_random = np.random.Generator(np.random.PCG64())
            u._np_random.bit_generator.state = copy.deepcopy(st["np_random"])
        u._np_random_seed = st["np_random_seed"]
        chain = self._wrappers(env)
        if len(chain) != len(st["wrappers"]):
            raise ValueError(f"{self.name}: saved wrapper chain does not match this env's")
        for w, attrs in zip(chain, st["wrappers"]):
            for k, v in attrs.items():
                setattr(w, k, v)

    def physics(self, env_id: int = 0):
        env = self.envs[env_id].unwrapped  # a Gymnasium MuJoCo env holds its model and data
        if not (hasattr(env, "model") and hasattr(env, "data")):
            return None
        return env.model, full_physics(env.model, env.data)

    def state_dict(self) -> dict:
        return {
            "name": self.name,
            "num_envs": self.num_envs,
            "seeded": list(self._seeded),
            "needs_reset": self._needs_reset,
            "envs": [self._env_state(env) for env in self.envs],
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(state, self.name, self.num_envs)
        for env, st in zip(self.envs, state["envs"]):
            self._load_env_state(env, st)
        self._seeded = [bool(s) for s in state["seeded"]]
        self._needs_reset = bool(state["needs_reset"])


# -- one MjData's state, bit for bit ----------------------------------------------------------------


def _mujoco_arrays(data: Any) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(data):
        if name.startswith("_"):
            continue
        try:
            value = getattr(data, name)
        except Exception:  # noqa: BLE001 -- some attributes are not readable in every build
            continue
        if isinstance(value, np.ndarray):
            out[name] = value
    return out


def full_physics(model: Any, data: Any) -> np.ndarray:
    """An MjData's full-physics state vector (mjSTATE_FULLPHYSICS), for BatchedEnv.physics."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec), dtype=np.float64)
    mujoco.mj_getState(model, data, state, spec)
    return state


def save_mujoco_state(model: Any, data: Any) -> dict:
    """Integration state + every MjData array (derived quantities included), as numpy copies."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec), dtype=np.float64)
    mujoco.mj_getState(model, data, state, spec)
    return {"integration": state, "arrays": {k: v.copy() for k, v in _mujoco_arrays(data).items()}}


def load_mujoco_state(model: Any, data: Any, st: dict) -> None:
    """Restore the integration state, recompute, then overwrite every array of the same shape (the
    ones whose size depends on the contacts are recomputed from scratch by the next mj_step)."""
    import mujoco

    mujoco.mj_setState(
        model, data, np.asarray(st["integration"], dtype=np.float64), mujoco.mjtState.mjSTATE_INTEGRATION
    )
    mujoco.mj_forward(model, data)
    current = _mujoco_arrays(data)
    for k, v in st["arrays"].items():
        if k in current and current[k].shape == v.shape:
            current[k][...] = v
