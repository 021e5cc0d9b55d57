"""The MuJoCo cart-pole with IsaacGymEnvs' `Cartpole` task semantics, all envs stepped in one C call.

Semantics (IsaacGymEnvs' `Cartpole` task: isaacgymenvs/tasks/cartpole.py, cfg/task/Cartpole.yaml,
tasks/base/vec_task.py; model: assets/urdf/cartpole.urdf -> agents/envs/cartpole.xml):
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
"""

from __future__ import annotations

import copy
import math
import os

import numpy as np

from agents.envs.base import BatchedEnv, check_num_envs, check_state

CARTPOLE_XML = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cartpole.xml")


class CartPoleEnv(BatchedEnv):
    """IsaacGymEnvs' Cartpole task on MuJoCo (agents/envs/cartpole.xml), all envs stepped in one C call."""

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

        self.num_envs = check_num_envs(num_envs, self.name)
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
        nstate = mujoco.mj_stateSize(self.model, int(mujoco.mjtState.mjSTATE_FULLPHYSICS))
        nq, nv = self.model.nq, self.model.nv
        # FULLPHYSICS layout: time, qpos, qvel, (act, ...) -- in mjtState bit order.
        self._qpos = slice(1, 1 + nq)
        self._qvel = slice(1 + nq, 1 + nq + nv)
        nthread = max(0, int(nthread))
        self._rollout = rollout.Rollout(nthread=nthread)
        self._datas = [mujoco.MjData(self.model) for _ in range(max(1, nthread))]

        n = self.num_envs
        self._state = np.zeros((n, nstate), dtype=np.float64)
        self._out = np.zeros((n, self.substeps, nstate), dtype=np.float64)
        self._ctrl = np.zeros((n, self.substeps, self.model.nu), dtype=np.float64)
        self._sensordata = np.zeros((n, self.substeps, self.model.nsensordata), dtype=np.float64)
        self._models = [self.model] * n  # rollout's fast path takes one model per trajectory
        self._steps = np.zeros(n, dtype=np.int64)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))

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

    def physics(self, env_id: int = 0):
        return self.model, self._state[env_id].copy()

    @property
    def episode_steps(self) -> np.ndarray:
        """(N,) int64: transitions taken in each env's current episode (a copy)."""
        return self._steps.copy()

    # -- BatchedEnv's hooks -------------------------------------------------------------------------

    def _observe(self, ids: np.ndarray | slice = slice(None)) -> np.ndarray:
        s = self._state[ids]
        obs = np.empty((s.shape[0], 4), dtype=np.float64)
        obs[:, 0] = s[:, self._qpos.start]  # x
        obs[:, 1] = s[:, self._qvel.start]  # x_dot
        obs[:, 2] = s[:, self._qpos.start + 1]  # theta
        obs[:, 3] = s[:, self._qvel.start + 1]  # theta_dot
        np.clip(obs, -self.clip_obs, self.clip_obs, out=obs)
        return obs.astype(np.float32)

    def _reset_envs(self, ids: np.ndarray) -> None:
        k = len(ids)
        positions = 0.2 * (self._rng.random((k, 2)) - 0.5)
        velocities = 0.5 * (self._rng.random((k, 2)) - 0.5)
        self._state[ids] = 0.0
        self._state[ids, self._qpos] = positions
        self._state[ids, self._qvel] = velocities
        self._steps[ids] = 0

    def _advance(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._ctrl[:] = (self.max_push_effort * action)[:, None, :]
        self._rollout.rollout(
            self._models,
            self._datas,
            self._state,
            self._ctrl,
            nstep=self.substeps,
            state=self._out,
            sensordata=self._sensordata,
            skip_checks=True,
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
        return reward, terminated, truncated

    def _release(self) -> None:
        self._rollout.close()

    # -- state --------------------------------------------------------------------------------------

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
        check_state(state, self.name, self.num_envs)
        physics = np.asarray(state["physics"], dtype=np.float64)
        if physics.shape != self._state.shape:
            raise ValueError(f"{self.name}: physics state of shape {physics.shape}, expected {self._state.shape}")
        self._state[:] = physics
        self._steps[:] = np.asarray(state["steps"], dtype=np.int64)
        self._rng.bit_generator.state = copy.deepcopy(state["rng"])
        self._needs_reset = bool(state["needs_reset"])
