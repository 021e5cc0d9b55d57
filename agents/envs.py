"""Batched environments for the training loop: N environments stepped as one, with auto-reset.

Every environment here is a `BatchedEnv`: `reset()` gives an (N, obs_dim) float32 array, and
`step(action)` takes an (N, act_dim) action in [-1, 1] (clipped to it, then scaled inside to the
environment's real action bounds) and returns a `Step`. An environment whose episode ended on a step
is reset in that same step: `Step.obs` holds the first observation of its new episode and
`Step.final_obs` the true last observation of the finished one (elsewhere the two are equal).
`terminated` marks a true terminal state (no bootstrapping); `truncated` marks the time limit
(bootstrap from `final_obs`). Both can be true on one step (as in Gymnasium's TimeLimit); whenever
`terminated` is true, do not bootstrap. Same seed and same actions give the same trajectories, bit for
bit; `state_dict()` / `load_state_dict()` continue a run bit for bit.

`make_env(name, num_envs, seed, **kwargs)`:
  * "cartpole" -> `CartPoleEnv`, the MuJoCo cart-pole below (kwargs: its keyword options);
  * "ant" -> `agents.mujoco_batch.AntBatchedEnv`, "humanoid" -> `agents.mujoco_batch.HumanoidBatchedEnv`:
    Gymnasium's "Ant-v5" / "Humanoid-v5" (default kwargs: quadratic control cost) re-implemented on
    one MjData per env stepped on a thread pool, bit for bit the same trajectories as
    `GymnasiumBatchedEnv("Ant-v5" / "Humanoid-v5")` for the same seed and actions (kwargs: the task's
    reward/reset/observation options, `max_episode_steps`, `nthread`); any other kwarg, or
    `backend="gymnasium"`, gives the Gymnasium envs instead, as do the ids "Ant-v5", "Humanoid-v5";
  * any other Gymnasium id with a bounded Box action space and a flat Box observation space, by name
    (kwargs go to `gymnasium.make`, e.g. `max_episode_steps=5`, `healthy_z_range=(0.5, 1.0)`);
  * anything else raises ValueError naming the environment.

Cart-pole semantics (IsaacGymEnvs' `Cartpole` task: isaacgymenvs/tasks/cartpole.py,
cfg/task/Cartpole.yaml, tasks/base/vec_task.py; model: assets/urdf/cartpole.urdf -> agents/cartpole.xml):
  * state (x, x_dot, theta, theta_dot): cart position on a frictionless slider, unactuated pole hinge;
    observation = that state as float32, clipped to +-clip_obs = 5 (Cartpole.yaml clipObservations: 5.0,
    applied by VecTask.step to what the policy sees; reward and termination use the unclipped state).
  * action a clipped to [-1, 1] (clipActions: 1.0); force on the cart = 400 * a N (maxEffort: 400).
  * physics: dt = 1/60 s per env step as 2 substeps (sim.dt 1/60, substeps 2): MuJoCo timestep 1/120 s,
    two mj_steps per env step, all environments stepped in C by `mujoco.rollout` (no Python loop).
  * reward (compute_cartpole_reward), on the state after the step:
        r = 1 - theta^2 - 0.01 |x_dot| - 0.005 |theta_dot|,
        r = -2 where |x| > reset_dist = 3 (resetDist: 3.0) or |theta| > pi/2, which also end the
        episode: terminated = True.
  * time limit: max_episode_length = 500 and, as in IsaacGymEnvs, the episode ends when the per-episode
    step counter (incremented before the check) reaches `progress >= max_episode_length - 1`, so an
    episode has at most 499 transitions: truncated = True on the 499th step (`max_episode_steps` = 499)
    and the best possible return is just under 499.
  * reset (reset_idx): positions (x, theta) = 0.2 (U[0,1) - 0.5), i.e. uniform in [-0.1, 0.1);
    velocities (x_dot, theta_dot) = 0.5 (U[0,1) - 0.5), uniform in [-0.25, 0.25). Drawn from one
    numpy PCG64 generator seeded with `seed` at construction, in env order (positions then velocities
    of the envs being reset), so a batch's reset draws differ from those of single-env instances.
  * one deliberate difference: IsaacGymEnvs resets a finished env at the start of its *next* step (the
    action of that step is spent on the terminal state and the reset observation is returned with a
    reward computed on it); here the reset happens in the same step (Step.obs / Step.final_obs).

Gymnasium environments (`GymnasiumBatchedEnv`): N `gymnasium.make(id, **kwargs)` instances stepped in a
Python loop, env i seeded with seed + i at its first reset and reset without a seed after that (as a
plain `env.reset(seed=seed + i)` followed by `env.reset()` at each episode end). Observations and
rewards are cast to float32. Actions are mapped from [-1, 1] to [low, high] as
(high + low) / 2 + (high - low) / 2 * a (exact for symmetric bounds). `state_dict()` saves each MuJoCo
sub-env's full integration state (mj_getState(mjSTATE_INTEGRATION): qpos, qvel, act, warm start, ctrl,
...) and every fixed-size array of its MjData (Gymnasium's envs read position-dependent quantities
such as body xpos left over from the last substep, which qpos/qvel alone cannot rebuild bit for bit),
the TimeLimit elapsed steps and its np_random bit-generator state. Classic-control envs with a numpy
`state` attribute are saved through that attribute; others raise NotImplementedError.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Step",
    "BatchedEnv",
    "CartPoleEnv",
    "GymnasiumBatchedEnv",
    "make_env",
    "GYM_ALIASES",
    "CARTPOLE_XML",
]

CARTPOLE_XML = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cartpole.xml")

# Short names of the thesis' environments -> Gymnasium ids (default kwargs: quadratic control cost).
GYM_ALIASES = {"ant": "Ant-v5", "humanoid": "Humanoid-v5"}


@dataclass
class Step:
    """The result of one batched step (N = num_envs)."""

    obs: np.ndarray         # (N, obs_dim) float32: what the agent acts on next (a reset obs where done)
    reward: np.ndarray      # (N,) float32
    terminated: np.ndarray  # (N,) bool: a true terminal state, no bootstrapping
    truncated: np.ndarray   # (N,) bool: time limit, bootstrap from final_obs
    final_obs: np.ndarray   # (N, obs_dim) float32: the true next observation of this transition

    @property
    def done(self) -> np.ndarray:
        """(N,) bool: the episode ended on this step (terminated or truncated)."""
        return self.terminated | self.truncated


class BatchedEnv:
    """N environments stepped together with same-step auto-reset (see the module docstring)."""

    num_envs: int
    obs_dim: int
    act_dim: int
    max_episode_steps: int  # the most transitions an episode can have (0: no time limit)
    name: str

    def reset(self) -> np.ndarray:
        """Start new episodes in all envs; (N, obs_dim) float32. Reseeds nothing."""
        raise NotImplementedError

    def step(self, action: np.ndarray) -> Step:
        """Step all envs with `action` (N, act_dim) in [-1, 1] (clipped to it)."""
        raise NotImplementedError

    def state_dict(self) -> dict:
        """Everything needed to continue bit for bit (picklable: numpy arrays, python scalars)."""
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> "BatchedEnv":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _check_action(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.num_envs, self.act_dim):
            if a.size == self.num_envs * self.act_dim:
                a = a.reshape(self.num_envs, self.act_dim)
            else:
                raise ValueError(
                    f"{self.name}: action of shape {np.shape(action)}, expected "
                    f"({self.num_envs}, {self.act_dim})"
                )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{self.name}: non-finite action")
        return np.clip(a, -1.0, 1.0)


# ---------------------------------------------------------------------------------------------------
# Cart-pole (MuJoCo, IsaacGymEnvs task semantics)
# ---------------------------------------------------------------------------------------------------


class CartPoleEnv(BatchedEnv):
    """IsaacGymEnvs' Cartpole task on MuJoCo (agents/cartpole.xml), all envs stepped in one C call."""

    name = "cartpole"
    obs_dim = 4
    act_dim = 1

    def __init__(
        self,
        num_envs: int,
        seed: int,
        *,
        max_episode_length: int = 500,
        reset_dist: float = 3.0,
        max_push_effort: float = 400.0,
        clip_obs: float = 5.0,
        substeps: int = 2,
        nthread: int = 0,
    ) -> None:
        import mujoco
        from mujoco import rollout

        self._mujoco = mujoco
        self.num_envs = _check_num_envs(num_envs, self.name)
        self.seed = int(seed)
        self.max_episode_length = int(max_episode_length)
        if self.max_episode_length < 2:
            raise ValueError(f"{self.name}: max_episode_length must be >= 2, got {max_episode_length}")
        # IsaacGymEnvs: reset when progress_buf >= max_episode_length - 1.
        self.max_episode_steps = self.max_episode_length - 1
        self.reset_dist = float(reset_dist)
        self.max_push_effort = float(max_push_effort)
        self.clip_obs = float(clip_obs)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise ValueError(f"{self.name}: substeps must be >= 1")

        self.model = mujoco.MjModel.from_xml_path(CARTPOLE_XML)
        self.model.actuator_ctrlrange[0] = (-self.max_push_effort, self.max_push_effort)
        self.dt = self.model.opt.timestep * self.substeps
        self._spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self._nstate = mujoco.mj_stateSize(self.model, self._spec)
        nq, nv = self.model.nq, self.model.nv
        # FULLPHYSICS layout: time, qpos, qvel, (act, ...) -- in mjtState bit order.
        self._qpos = slice(1, 1 + nq)
        self._qvel = slice(1 + nq, 1 + nq + nv)
        self._nthread = max(0, int(nthread))
        self._rollout = rollout.Rollout(nthread=self._nthread)
        self._datas = [mujoco.MjData(self.model) for _ in range(max(1, self._nthread))]

        n = self.num_envs
        self._state = np.zeros((n, self._nstate), dtype=np.float64)
        self._out = np.zeros((n, self.substeps, self._nstate), dtype=np.float64)
        self._ctrl = np.zeros((n, self.substeps, self.model.nu), dtype=np.float64)
        self._sensordata = np.zeros((n, self.substeps, self.model.nsensordata), dtype=np.float64)
        self._models = [self.model] * n  # rollout's fast path takes one model per trajectory
        self._steps = np.zeros(n, dtype=np.int64)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self._needs_reset = True
        self._closed = False

    # -- physics state ------------------------------------------------------------------------------

    def set_state(
        self,
        qpos: np.ndarray,
        qvel: np.ndarray,
        env_ids: np.ndarray | None = None,
        steps: np.ndarray | int | None = None,
    ) -> np.ndarray:
        """Put envs `env_ids` (default all) in state qpos = (x, theta), qvel = (x_dot, theta_dot)
        (arrays (k, 2)); optionally set their episode step counters. Returns their observations.
        Counts as a reset (the env can be stepped afterwards)."""
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        qpos = np.asarray(qpos, dtype=np.float64).reshape(len(ids), -1)
        qvel = np.asarray(qvel, dtype=np.float64).reshape(len(ids), -1)
        self._state[ids] = 0.0
        self._state[ids, self._qpos] = qpos
        self._state[ids, self._qvel] = qvel
        if steps is not None:
            self._steps[ids] = steps
        if env_ids is None:
            self._needs_reset = False
        return self._observe(ids)

    @property
    def qpos(self) -> np.ndarray:
        """(N, 2) float64 (x, theta) of the current physics states (a copy)."""
        return self._state[:, self._qpos].copy()

    @property
    def qvel(self) -> np.ndarray:
        """(N, 2) float64 (x_dot, theta_dot) of the current physics states (a copy)."""
        return self._state[:, self._qvel].copy()

    @property
    def episode_steps(self) -> np.ndarray:
        """(N,) int64: transitions taken in each env's current episode (a copy)."""
        return self._steps.copy()

    def _observe(self, ids: np.ndarray | None = None) -> np.ndarray:
        s = self._state if ids is None else self._state[ids]
        obs = np.empty((s.shape[0], 4), dtype=np.float64)
        obs[:, 0] = s[:, self._qpos.start]       # x
        obs[:, 1] = s[:, self._qvel.start]       # x_dot
        obs[:, 2] = s[:, self._qpos.start + 1]   # theta
        obs[:, 3] = s[:, self._qvel.start + 1]   # theta_dot
        np.clip(obs, -self.clip_obs, self.clip_obs, out=obs)
        return obs.astype(np.float32)

    def _reset_idx(self, ids: np.ndarray) -> None:
        k = len(ids)
        positions = 0.2 * (self._rng.random((k, 2)) - 0.5)
        velocities = 0.5 * (self._rng.random((k, 2)) - 0.5)
        self._state[ids] = 0.0
        self._state[ids, self._qpos] = positions
        self._state[ids, self._qvel] = velocities
        self._steps[ids] = 0

    # -- BatchedEnv ---------------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        self._check_open()
        self._reset_idx(np.arange(self.num_envs))
        self._needs_reset = False
        return self._observe()

    def step(self, action: np.ndarray) -> Step:
        self._check_open()
        if self._needs_reset:
            raise RuntimeError(f"{self.name}: call reset() before step()")
        a = self._check_action(action)
        self._ctrl[:] = (self.max_push_effort * a)[:, None, :]
        self._rollout.rollout(
            self._models, self._datas, self._state, self._ctrl, nstep=self.substeps,
            state=self._out, sensordata=self._sensordata, skip_checks=True,
        )
        self._state[:] = self._out[:, -1]

        s = self._state
        x, th = s[:, self._qpos.start], s[:, self._qpos.start + 1]
        xd, thd = s[:, self._qvel.start], s[:, self._qvel.start + 1]
        reward = 1.0 - th * th - 0.01 * np.abs(xd) - 0.005 * np.abs(thd)
        terminated = (np.abs(x) > self.reset_dist) | (np.abs(th) > math.pi / 2)
        reward[terminated] = -2.0
        self._steps += 1
        truncated = self._steps >= self.max_episode_length - 1

        final_obs = self._observe()
        obs = final_obs.copy()
        done = np.flatnonzero(terminated | truncated)
        if done.size:
            self._reset_idx(done)
            obs[done] = self._observe(done)
        return Step(obs=obs, reward=reward.astype(np.float32), terminated=terminated,
                    truncated=truncated, final_obs=final_obs)

    def state_dict(self) -> dict:
        return {
            "name": self.name,
            "num_envs": self.num_envs,
            "physics": self._state.copy(),
            "steps": self._steps.copy(),
            "rng": copy.deepcopy(self._rng.bit_generator.state),
            "needs_reset": self._needs_reset,
        }

    def load_state_dict(self, state: dict) -> None:
        _check_state(state, self.name, self.num_envs)
        physics = np.asarray(state["physics"], dtype=np.float64)
        if physics.shape != self._state.shape:
            raise ValueError(f"{self.name}: physics state of shape {physics.shape}, "
                             f"expected {self._state.shape}")
        self._state[:] = physics
        self._steps[:] = np.asarray(state["steps"], dtype=np.int64)
        self._rng.bit_generator.state = copy.deepcopy(state["rng"])
        self._needs_reset = bool(state["needs_reset"])

    def close(self) -> None:
        if not self._closed:
            self._rollout.close()
            self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{self.name}: environment is closed")


# ---------------------------------------------------------------------------------------------------
# Gymnasium environments
# ---------------------------------------------------------------------------------------------------


def check_spaces(env: Any, name: str) -> None:
    """Raise ValueError naming `name` unless the Gymnasium `env` has a 1-D Box action space with
    finite bounds and a 1-D Box observation space (what a GymnasiumBatchedEnv can batch)."""
    from gymnasium.spaces import Box
    if not isinstance(env.action_space, Box):
        raise ValueError(f"environment {name!r} has a non-Box action space "
                         f"({env.action_space}); only continuous Box actions are supported")
    if len(env.action_space.shape) != 1 or not (
        np.all(np.isfinite(env.action_space.low)) and np.all(np.isfinite(env.action_space.high))
    ):
        raise ValueError(f"environment {name!r}: the action space must be a 1-D Box with "
                         f"finite bounds, got {env.action_space}")
    if not isinstance(env.observation_space, Box) or len(env.observation_space.shape) != 1:
        raise ValueError(f"environment {name!r}: the observation space must be a 1-D Box, "
                         f"got {env.observation_space}")


class GymnasiumBatchedEnv(BatchedEnv):
    """N Gymnasium envs (`gymnasium.make(env_id, **make_kwargs)`), env i seeded with seed + i."""

    def __init__(self, env_id: str, num_envs: int, seed: int, **make_kwargs: Any) -> None:
        import gymnasium as gym

        self._gym = gym
        self.name = env_id
        self.num_envs = _check_num_envs(num_envs, env_id)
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
        low = np.asarray(env.action_space.low, dtype=np.float64)
        high = np.asarray(env.action_space.high, dtype=np.float64)
        self.action_low, self.action_high = low, high
        self._act_center = (high + low) / 2.0
        self._act_half = (high - low) / 2.0
        self._act_dtype = env.action_space.dtype
        spec = env.spec
        self.max_episode_steps = int(spec.max_episode_steps) if spec and spec.max_episode_steps else 0
        self._seeded = [False] * self.num_envs
        self._needs_reset = True

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        """(N, act_dim) in [-1, 1] (clipped) -> the env's real bounds, in the action space's dtype."""
        a = self._check_action(action)
        return (self._act_center + self._act_half * a).astype(self._act_dtype)

    def _reset_one(self, i: int) -> np.ndarray:
        if not self._seeded[i]:
            obs, _ = self.envs[i].reset(seed=self.seed + i)
            self._seeded[i] = True
        else:
            obs, _ = self.envs[i].reset()
        return obs

    def reset(self) -> np.ndarray:
        obs = np.empty((self.num_envs, self.obs_dim), dtype=np.float32)
        for i in range(self.num_envs):
            obs[i] = self._reset_one(i)
        self._needs_reset = False
        return obs

    def step(self, action: np.ndarray) -> Step:
        if self._needs_reset:
            raise RuntimeError(f"{self.name}: call reset() before step()")
        act = self.scale_action(action)
        n = self.num_envs
        obs = np.empty((n, self.obs_dim), dtype=np.float32)
        final_obs = np.empty((n, self.obs_dim), dtype=np.float32)
        reward = np.empty(n, dtype=np.float32)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        for i, env in enumerate(self.envs):
            o, r, term, trunc, _ = env.step(act[i])
            final_obs[i] = o
            reward[i] = r
            terminated[i] = term
            truncated[i] = trunc
            obs[i] = self._reset_one(i) if (term or trunc) else final_obs[i]
        return Step(obs=obs, reward=reward, terminated=terminated, truncated=truncated,
                    final_obs=final_obs)

    # -- state ----------------------------------------------------------------------------------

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
            st["mujoco"] = _mujoco_state(u.model, u.data)
        elif hasattr(u, "state"):
            st["state"] = copy.deepcopy(u.state)
        else:
            raise NotImplementedError(f"{self.name}: state_dict supports MuJoCo envs and envs "
                                      f"with a numpy `state` attribute")
        st["np_random"] = (None if u._np_random is None
                           else copy.deepcopy(u._np_random.bit_generator.state))
        st["np_random_seed"] = u._np_random_seed
        st["wrappers"] = [
            {k: getattr(w, k) for k in ("_elapsed_steps", "_has_reset") if hasattr(w, k)}
            for w in self._wrappers(env)
        ]
        return st

    def _load_env_state(self, env: Any, st: dict) -> None:
        u = env.unwrapped
        if "mujoco" in st:
            _load_mujoco_state(u.model, u.data, st["mujoco"])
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

    def state_dict(self) -> dict:
        return {
            "name": self.name,
            "num_envs": self.num_envs,
            "seeded": list(self._seeded),
            "needs_reset": self._needs_reset,
            "envs": [self._env_state(env) for env in self.envs],
        }

    def load_state_dict(self, state: dict) -> None:
        _check_state(state, self.name, self.num_envs)
        for env, st in zip(self.envs, state["envs"]):
            self._load_env_state(env, st)
        self._seeded = [bool(s) for s in state["seeded"]]
        self._needs_reset = bool(state["needs_reset"])

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []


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


def _mujoco_state(model: Any, data: Any) -> dict:
    """Integration state + every MjData array (derived quantities included), as numpy copies."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec), dtype=np.float64)
    mujoco.mj_getState(model, data, state, spec)
    return {"integration": state,
            "arrays": {k: v.copy() for k, v in _mujoco_arrays(data).items()}}


def _load_mujoco_state(model: Any, data: Any, st: dict) -> None:
    """Restore the integration state, recompute, then overwrite every array of the same shape (the
    ones whose size depends on the contacts are recomputed from scratch by the next mj_step)."""
    import mujoco

    mujoco.mj_setState(model, data, np.asarray(st["integration"], dtype=np.float64),
                       mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    current = _mujoco_arrays(data)
    for k, v in st["arrays"].items():
        if k in current and current[k].shape == v.shape:
            current[k][...] = v


# ---------------------------------------------------------------------------------------------------
# Factory
# ---------------------------------------------------------------------------------------------------


def _check_num_envs(num_envs: int, name: str) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"{name}: num_envs must be a positive integer, got {num_envs!r}")
    return int(num_envs)


def _check_state(state: dict, name: str, num_envs: int) -> None:
    if state.get("name") != name or state.get("num_envs") != num_envs:
        raise ValueError(f"state of {state.get('name')!r} x{state.get('num_envs')} cannot be "
                         f"loaded into {name!r} x{num_envs}")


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
        from agents.mujoco_batch import BATCHED_ENVS

        cls = BATCHED_ENVS[key.lower()]
        if backend == "mujoco_batch" or set(kwargs) <= set(cls.DEFAULTS) | {"nthread"}:
            return cls(num_envs, seed, **kwargs)
    if key.lower() in GYM_ALIASES:
        kwargs.pop("nthread", None)  # the Gymnasium envs are stepped in one Python loop
    env_id = GYM_ALIASES.get(key.lower(), key)
    return GymnasiumBatchedEnv(env_id, num_envs, seed, **kwargs)
