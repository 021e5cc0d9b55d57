"""The batched-environment contract: N environments stepped as one, with auto-reset in the same step.

Every environment of a run is a `BatchedEnv`: `reset()` gives an (N, obs_dim) float32 array, and
`step(action)` takes an (N, act_dim) action in [-1, 1] (clipped to it, then scaled inside to the
environment's real action bounds) and returns a `Step`. An environment whose episode ended on a step
is reset in that same step: `Step.obs` holds the first observation of its new episode and
`Step.final_obs` the true last observation of the finished one (elsewhere the two are equal).
`terminated` marks a true terminal state (no bootstrapping); `truncated` marks the time limit
(bootstrap from `final_obs`). Both can be true on one step (as in Gymnasium's TimeLimit); whenever
`terminated` is true, do not bootstrap. Same seed and same actions give the same trajectories, bit for
bit; `state_dict()` / `load_state_dict()` continue a run bit for bit.

`BatchedEnv.reset` and `BatchedEnv.step` are the one template of that contract (the call order, the
checks, the same-step auto-reset); a backend gives only its physics through three hooks:
`_reset_envs(ids)` starts new episodes in some envs, `_advance(action)` steps all of them and returns
(reward, terminated, truncated), `_observe(ids)` gives observations. So every backend resets the same
way, and a fix to the contract is made once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Step:
    """The result of one batched step (N = num_envs)."""

    obs: np.ndarray  # (N, obs_dim) float32: what the agent acts on next (a reset obs where done)
    reward: np.ndarray  # (N,) float32
    terminated: np.ndarray  # (N,) bool: a true terminal state, no bootstrapping
    truncated: np.ndarray  # (N,) bool: time limit, bootstrap from final_obs
    final_obs: np.ndarray  # (N, obs_dim) float32: the true next observation of this transition

    @property
    def done(self) -> np.ndarray:
        """(N,) bool: the episode ended on this step (terminated or truncated)."""
        return self.terminated | self.truncated


class BatchedEnv:
    """N environments stepped together with same-step auto-reset (see the module docstring).

    A backend sets num_envs, obs_dim, act_dim, max_episode_steps and name, and implements
    `_reset_envs`, `_advance`, `_observe`, `state_dict`, `load_state_dict` (and `_release` if it
    holds threads or processes)."""

    num_envs: int
    obs_dim: int
    act_dim: int
    max_episode_steps: int  # the most transitions an episode can have (0: no time limit)
    name: str
    _needs_reset = True  # step() before the first reset() is an error
    _closed = False

    # -- the contract -------------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Start new episodes in all envs; (N, obs_dim) float32. Reseeds nothing."""
        self._check_open()
        self._reset_envs(np.arange(self.num_envs))
        self._needs_reset = False
        return self._observe()

    def step(self, action: np.ndarray) -> Step:
        """Step all envs with `action` (N, act_dim) in [-1, 1] (clipped to it); the envs whose
        episode ended are reset in this same step (Step.obs: their first observation)."""
        self._check_open()
        if self._needs_reset:
            raise RuntimeError(f"{self.name}: call reset() before step()")
        reward, terminated, truncated = self._advance(self.clip_action(action))
        final_obs = self._observe()
        obs = final_obs.copy()
        done = np.flatnonzero(terminated | truncated)
        if done.size:
            self._reset_envs(done)
            obs[done] = self._observe(done)
        return Step(
            obs=obs, reward=reward.astype(np.float32), terminated=terminated, truncated=truncated, final_obs=final_obs
        )

    def state_dict(self) -> dict:
        """Everything needed to continue bit for bit (picklable: numpy arrays, python scalars)."""
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError

    def physics(self, env_id: int = 0):
        """(MjModel, its full-physics state vector, mjSTATE_FULLPHYSICS) of env `env_id` as it
        stands, for MuJoCo's renderer (agents.video); None where the backend simulates
        without a MuJoCo model."""
        return None

    def close(self) -> None:
        """Free the backend's threads and simulators; reset() and step() refuse afterwards."""
        if not self._closed:
            self._release()
            self._closed = True

    def __enter__(self) -> "BatchedEnv":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def clip_action(self, action: np.ndarray) -> np.ndarray:
        """`action` as an (N, act_dim) float64 array clipped to [-1, 1]; ValueError naming the env
        for a wrong shape or a non-finite value."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.num_envs, self.act_dim):
            if a.size == self.num_envs * self.act_dim:
                a = a.reshape(self.num_envs, self.act_dim)
            else:
                raise ValueError(
                    f"{self.name}: action of shape {np.shape(action)}, expected ({self.num_envs}, {self.act_dim})"
                )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{self.name}: non-finite action")
        return np.clip(a, -1.0, 1.0)

    # -- what a backend implements ------------------------------------------------------------------

    def _reset_envs(self, ids: np.ndarray) -> None:
        """Start new episodes in the envs `ids` (ascending indices)."""
        raise NotImplementedError

    def _advance(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step every env with `action` (N, act_dim), already clipped to [-1, 1]; returns
        reward (N,), terminated (N,) bool and truncated (N,) bool."""
        raise NotImplementedError

    def _observe(self, ids: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The current observations of the envs `ids`, a new (k, obs_dim) float32 array."""
        raise NotImplementedError

    def _release(self) -> None:
        """Free what the backend holds (called once, by close())."""

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{self.name}: environment is closed")


class BoxActionEnv(BatchedEnv):
    """A BatchedEnv over envs that act in a Box [action_low, action_high]: `scale_action` maps the
    agent's [-1, 1] to it as (high + low) / 2 + (high - low) / 2 * a (exact for symmetric bounds),
    in the Box's dtype. One place for the Gymnasium adapter and the batched MuJoCo tasks, whose
    actions must be scaled bit for bit alike."""

    action_low: np.ndarray  # (act_dim,) float64
    action_high: np.ndarray  # (act_dim,) float64

    def _set_action_box(self, low: np.ndarray, high: np.ndarray, dtype: Any) -> None:
        self.action_low = np.asarray(low, dtype=np.float64)
        self.action_high = np.asarray(high, dtype=np.float64)
        self._act_center = (self.action_high + self.action_low) / 2.0
        self._act_half = (self.action_high - self.action_low) / 2.0
        self._act_dtype = dtype

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        """(N, act_dim) in [-1, 1] (clipped) -> the env's real bounds, in the action space's dtype."""
        return (self._act_center + self._act_half * self.clip_action(action)).astype(self._act_dtype)


def check_num_envs(num_envs: int, name: str) -> int:
    """`num_envs` as an int; ValueError naming the env unless it is a positive integer."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"{name}: num_envs must be a positive integer, got {num_envs!r}")
    return int(num_envs)


def check_state(state: dict, name: str, num_envs: int) -> None:
    """ValueError unless `state` (a state_dict) was saved by an env `name` of `num_envs` envs."""
    if state.get("name") != name or state.get("num_envs") != num_envs:
        raise ValueError(
            f"state of {state.get('name')!r} x{state.get('num_envs')} cannot be loaded into {name!r} x{num_envs}"
        )
