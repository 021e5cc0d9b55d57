"""Gymnasium's Ant-v5 and Humanoid-v5 re-implemented as batched environments stepped on a thread pool.

`AntBatchedEnv(num_envs, seed, nthread=..., **options)` (and `HumanoidBatchedEnv`) is a `BatchedEnv`
(agents/envs/base.py) that gives, bit for bit, what `GymnasiumBatchedEnv("Ant-v5", num_envs, seed,
**options)` gives for the same actions: the same observations, rewards, terminations, truncations and
auto-resets (the parity tests in tests/test_envs.py compare them with plain `gymnasium.make` instances,
reward terms included). They are what `make_env("ant" / "humanoid", ...)` returns;
`make_env("Ant-v5" / "Humanoid-v5", ...)` or `backend="gymnasium"` still give the Gymnasium envs.

How they stay exact: each env owns an `MjData` of Gymnasium's own XML model (gymnasium/envs/mujoco/
assets) and is advanced with exactly Gymnasium's calls (`data.ctrl[:] = action` with the float32
action, `mj_step(model, data, nstep=frame_skip)`, `mj_rnePostConstraint`; reset: `mj_resetData`,
qpos/qvel noise drawn from the env's own `gymnasium.utils.seeding.np_random(seed + i)` generator on
its first reset and reused after, `mj_forward`). MuJoCo releases the GIL inside `mj_step`, so chunks
of envs run in parallel on `nthread` Python threads; what Gymnasium computes per env in Python
(observation, reward terms, health check, TimeLimit) is done once for the whole batch with numpy,
with the same float operations (per-row numpy sums equal the per-env ones; the forward velocity uses,
as in Gymnasium, the torso `data.xpos` / the mass centre from `data.xipos` before and after the step,
i.e. as left by the last substep's forward pass). Results do not depend on `nthread`.

Why not `mujoco.rollout`: MuJoCo 4.0.1 has no `mujoco.batch` module; its batched API,
`mujoco.rollout`, returns only states and sensor data, while the observations and contact costs need
`cfrc_ext` (from `mj_rnePostConstraint` on the last substep's MjData; no sensor exposes it) and, for
Humanoid, cinert / cvel / qfrc_actuator. Recomputing them would need a per-env forward pass in Python
after the rollout, which costs more than it saves.

Options: those of Gymnasium's task constructor except the XML file, camera and render ones (see
`ANT_KWARGS`, `HUMANOID_KWARGS`, which hold Gymnasium's defaults), plus `max_episode_steps`
(TimeLimit; None or default: 1000) and `nthread` (default: the CPUs this process may use).
`make_env` falls back to the Gymnasium envs for any other keyword.

`last_info` (after each `step`): per-env (N,) float64 arrays named as in Gymnasium's info dict:
reward_forward, reward_ctrl, reward_contact, reward_survive, x_velocity, y_velocity, x_position,
y_position (of the finished episode's last state where an env was reset).

`state_dict()` saves, per env, the MuJoCo state as `GymnasiumBatchedEnv` does (integration state +
every fixed-size MjData array: `gym_adapter.save_mujoco_state`), the reset generator's state and the
TimeLimit counter; it is tagged with backend "mujoco_batch" (this module's name, and what
`make_env(..., backend=...)` calls it) and cannot be loaded into the Gymnasium envs or vice versa.
"""

from __future__ import annotations

import copy
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from agents.envs.base import BoxActionEnv, check_num_envs, check_state
from agents.envs.gym_adapter import full_physics, load_mujoco_state, save_mujoco_state

__all__ = ["AntBatchedEnv", "HumanoidBatchedEnv", "ANT_KWARGS", "HUMANOID_KWARGS", "BATCHED_ENVS", "default_nthread"]

# Ant-v5's defaults (gymnasium/envs/mujoco/ant_v5.py) for the options this class supports.
ANT_KWARGS: dict[str, Any] = dict(
    frame_skip=5,
    forward_reward_weight=1.0,
    ctrl_cost_weight=0.5,
    contact_cost_weight=5e-4,
    healthy_reward=1.0,
    terminate_when_unhealthy=True,
    healthy_z_range=(0.2, 1.0),
    contact_force_range=(-1.0, 1.0),
    reset_noise_scale=0.1,
    exclude_current_positions_from_observation=True,
    include_cfrc_ext_in_observation=True,
    max_episode_steps=1000,
)


def default_nthread() -> int:
    """The CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover -- not Linux
        return max(1, os.cpu_count() or 1)


def _gym_xml(name: str) -> str:
    import gymnasium.envs.mujoco as gm

    return os.path.join(os.path.dirname(gm.__file__), "assets", name)


class _GymMujocoBatchedEnv(BoxActionEnv):
    """N simulations of one Gymnasium MuJoCo task, one MjData each, stepped on a thread pool.

    Subclasses give the task: `name`, `XML`, `DEFAULTS` (its options, `frame_skip` and
    `max_episode_steps` included), `FIELDS` (the MjData arrays the observation and reward read, copied
    into (N, ...) arrays after each step and reset), `_position` (the xy position whose change gives
    the forward velocity), `_noise` (reset noise), `_observe` and `_reward`."""

    backend = "mujoco_batch"
    XML: str
    DEFAULTS: dict[str, Any]
    FIELDS: tuple[str, ...]

    def __init__(self, num_envs: int, seed: int, *, nthread: int | None = None, **kwargs: Any) -> None:
        import mujoco
        from gymnasium.utils import seeding

        # the mujoco module the physics calls go through: public so that a benchmark can stand in
        # for it and time them (tests/benchmarks/envs_bench.py, PhysicsTimer)
        self.mujoco = mujoco
        self._seeding = seeding
        unknown = set(kwargs) - set(self.DEFAULTS)
        if unknown:
            raise TypeError(
                f"{self.name}: unsupported option(s) {sorted(unknown)} for the batched "
                f"env (use make_env({self.name!r}, ...) for Gymnasium's)"
            )
        self.options = {**self.DEFAULTS, **kwargs}
        o = self.options
        self.num_envs = check_num_envs(num_envs, self.name)
        self.seed = int(seed)
        self.frame_skip = int(o["frame_skip"])
        if o["max_episode_steps"] is None:  # gymnasium.make: the registered limit
            o["max_episode_steps"] = self.DEFAULTS["max_episode_steps"]
        self.max_episode_steps = int(o["max_episode_steps"])
        self.nthread = max(1, min(int(nthread) if nthread else default_nthread(), self.num_envs))

        self.model = mujoco.MjModel.from_xml_path(_gym_xml(self.XML))
        m = self.model
        self.dt = m.opt.timestep * self.frame_skip  # Gymnasium's MujocoEnv.dt
        self.init_qpos = np.array(m.qpos0, dtype=np.float64)
        self.init_qvel = np.zeros(m.nv, dtype=np.float64)
        self.act_dim = m.nu
        low = np.asarray(m.actuator_ctrlrange[:, 0], dtype=np.float32)
        high = np.asarray(m.actuator_ctrlrange[:, 1], dtype=np.float32)
        self._set_action_box(low, high, np.float32)  # Gymnasium's float32 Box

        n = self.num_envs
        self.datas = [mujoco.MjData(m) for _ in range(n)]
        # Persistent views of each MjData's fixed-size arrays (their buffers never move).
        self._views = [{k: getattr(d, k) for k in ("ctrl",) + self.FIELDS} for d in self.datas]
        self._buf = {k: np.zeros((n,) + getattr(self.datas[0], k).shape) for k in self.FIELDS}
        self._xy_before = np.zeros((n, 2))
        self._xy_after = np.zeros((n, 2))
        self._ctrl = np.zeros((n, m.nu), dtype=np.float32)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._elapsed = np.zeros(n, dtype=np.int64)
        self.last_info: dict[str, np.ndarray] = {}
        self.obs_dim = int(self._observe(slice(0, 1)).shape[1])
        bounds = np.linspace(0, n, self.nthread + 1).round().astype(int)
        self._chunks = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        self._pool = ThreadPoolExecutor(self.nthread) if len(self._chunks) > 1 else None

    # -- task hooks ---------------------------------------------------------------------------------

    def _position(self, i: int) -> np.ndarray:
        raise NotImplementedError

    def _noise(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _reward(self, xy_velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """(reward (N,) float64, terminated (N,) bool, info) from the gathered arrays."""
        raise NotImplementedError

    # -- per-env physics (runs on the pool) ---------------------------------------------------------

    def _gather(self, i: int) -> None:
        views = self._views[i]
        for k, buf in self._buf.items():
            buf[i] = views[k]

    def _step_range(self, lo: int, hi: int) -> None:
        mj_step, mj_rne = self.mujoco.mj_step, self.mujoco.mj_rnePostConstraint
        m, nstep = self.model, self.frame_skip
        for i in range(lo, hi):
            d = self.datas[i]
            self._xy_before[i] = self._position(i)
            self._views[i]["ctrl"][:] = self._ctrl[i]
            mj_step(m, d, nstep=nstep)
            mj_rne(m, d)
            self._xy_after[i] = self._position(i)
            self._gather(i)

    def _reset_one(self, i: int) -> None:
        """Gymnasium's MujocoEnv.reset + the task's reset_model (+ TimeLimit's counter)."""
        if self._rngs[i] is None:
            self._rngs[i], _ = self._seeding.np_random(self.seed + i)
        mj = self.mujoco
        d = self.datas[i]
        mj.mj_resetData(self.model, d)
        qpos, qvel = self._noise(self._rngs[i])
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mj.mj_forward(self.model, d)
        self._gather(i)
        self._elapsed[i] = 0

    # -- BatchedEnv's hooks -------------------------------------------------------------------------

    def _reset_envs(self, ids: np.ndarray) -> None:
        for i in ids:
            self._reset_one(int(i))

    def _advance(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._ctrl[:] = self.scale_action(action)
        if self._pool is None:
            self._step_range(0, self.num_envs)
        else:
            for f in [self._pool.submit(self._step_range, lo, hi) for lo, hi in self._chunks]:
                f.result()
        xy_velocity = (self._xy_after - self._xy_before) / self.dt
        reward, terminated, info = self._reward(xy_velocity)
        if not self.options["terminate_when_unhealthy"]:
            terminated = np.zeros(self.num_envs, bool)
        self._elapsed += 1
        if self.max_episode_steps:
            truncated = self._elapsed >= self.max_episode_steps
        else:
            truncated = np.zeros(self.num_envs, bool)
        qpos = self._buf["qpos"]
        self.last_info = {
            **info,
            "x_velocity": xy_velocity[:, 0],
            "y_velocity": xy_velocity[:, 1],
            "x_position": qpos[:, 0].copy(),
            "y_position": qpos[:, 1].copy(),
        }
        return reward, terminated, truncated

    def _release(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    # -- state --------------------------------------------------------------------------------------

    def physics(self, env_id: int = 0):
        return self.model, full_physics(self.model, self.datas[env_id])

    def state_dict(self) -> dict:
        return {
            "name": self.name,
            "backend": self.backend,
            "num_envs": self.num_envs,
            "needs_reset": self._needs_reset,
            "elapsed": self._elapsed.copy(),
            "rngs": [None if r is None else copy.deepcopy(r.bit_generator.state) for r in self._rngs],
            "mujoco": [save_mujoco_state(self.model, d) for d in self.datas],
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(state, self.name, self.num_envs)
        if state.get("backend") != self.backend:
            raise ValueError(
                f"{self.name}: state saved by the {state.get('backend', 'gymnasium')!r} "
                f"backend cannot be loaded into the {self.backend!r} one"
            )
        for i, (d, st) in enumerate(zip(self.datas, state["mujoco"])):
            load_mujoco_state(self.model, d, st)
            self._gather(i)
        for i, rs in enumerate(state["rngs"]):
            if rs is None:
                self._rngs[i] = None
            else:
                self._rngs[i] = np.random.Generator(np.random.PCG64())
                self._rngs[i].bit_generator.state = copy.deepcopy(rs)
        self._elapsed[:] = np.asarray(state["elapsed"], dtype=np.int64)
        self._needs_reset = bool(state["needs_reset"])


class AntBatchedEnv(_GymMujocoBatchedEnv):
    """Gymnasium's Ant-v5 (gymnasium/envs/mujoco/ant_v5.py), batched."""

    name = "Ant-v5"
    XML = "ant.xml"
    DEFAULTS = ANT_KWARGS
    FIELDS = ("qpos", "qvel", "cfrc_ext")

    def _position(self, i: int) -> np.ndarray:
        return self._views[i]["xpos"][1, :2]  # data.body(main_body=1).xpos[:2]

    def __init__(self, num_envs: int, seed: int, *, nthread: int | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, seed, nthread=nthread, **kwargs)
        for v, d in zip(self._views, self.datas):
            v["xpos"] = d.xpos

    def _noise(self, rng):
        s = self.options["reset_noise_scale"]
        qpos = self.init_qpos + rng.uniform(low=-s, high=s, size=self.model.nq)
        qvel = self.init_qvel + s * rng.standard_normal(self.model.nv)
        return qpos, qvel

    def _observe(self, ids=slice(None)):
        o, b = self.options, self._buf
        qpos = b["qpos"][ids]
        parts = [qpos[:, 2:] if o["exclude_current_positions_from_observation"] else qpos, b["qvel"][ids]]
        if o["include_cfrc_ext_in_observation"]:
            lo, hi = o["contact_force_range"]
            cf = np.clip(b["cfrc_ext"][ids, 1:], lo, hi)
            parts.append(cf.reshape(cf.shape[0], -1))
        return np.concatenate(parts, axis=1).astype(np.float32)

    def _reward(self, xy_velocity):
        o, b = self.options, self._buf
        forward = xy_velocity[:, 0] * o["forward_reward_weight"]
        qpos, qvel = b["qpos"], b["qvel"]
        z_lo, z_hi = o["healthy_z_range"]
        finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
        healthy = finite & (z_lo <= qpos[:, 2]) & (qpos[:, 2] <= z_hi)
        survive = healthy * o["healthy_reward"]
        # Gymnasium squares and sums the float32 action in float32; per-row sums equal np.sum of a row.
        ctrl_cost = o["ctrl_cost_weight"] * np.sum(np.square(self._ctrl), axis=1)
        c_lo, c_hi = o["contact_force_range"]
        contact_cost = o["contact_cost_weight"] * np.sum(np.square(np.clip(b["cfrc_ext"], c_lo, c_hi)), axis=(1, 2))
        reward = (forward + survive) - (ctrl_cost + contact_cost)
        info = {
            "reward_forward": forward,
            "reward_ctrl": -ctrl_cost.astype(np.float64),
            "reward_contact": -contact_cost,
            "reward_survive": survive.astype(np.float64),
        }
        return reward, ~healthy, info


HUMANOID_KWARGS: dict[str, Any] = dict(
    frame_skip=5,
    forward_reward_weight=1.25,
    ctrl_cost_weight=0.1,
    contact_cost_weight=5e-7,
    contact_cost_range=(-np.inf, 10.0),
    healthy_reward=5.0,
    terminate_when_unhealthy=True,
    healthy_z_range=(1.0, 2.0),
    reset_noise_scale=1e-2,
    exclude_current_positions_from_observation=True,
    include_cinert_in_observation=True,
    include_cvel_in_observation=True,
    include_qfrc_actuator_in_observation=True,
    include_cfrc_ext_in_observation=True,
    max_episode_steps=1000,
)


class HumanoidBatchedEnv(_GymMujocoBatchedEnv):
    """Gymnasium's Humanoid-v5 (gymnasium/envs/mujoco/humanoid_v5.py), batched."""

    name = "Humanoid-v5"
    XML = "humanoid.xml"
    DEFAULTS = HUMANOID_KWARGS
    FIELDS = ("qpos", "qvel", "cinert", "cvel", "qfrc_actuator", "cfrc_ext")

    def __init__(self, num_envs: int, seed: int, *, nthread: int | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, seed, nthread=nthread, **kwargs)
        for v, d in zip(self._views, self.datas):
            v["xipos"] = d.xipos
        self._mass = np.array(self.model.body_mass)
        self._mass_sum = self._mass.sum()

    def _position(self, i: int) -> np.ndarray:
        # gymnasium's mass_center(model, data), with the same einsum
        return (np.einsum("b,bj->j", self._mass, self._views[i]["xipos"]) / self._mass_sum)[0:2]

    def _noise(self, rng):
        s = self.options["reset_noise_scale"]
        qpos = self.init_qpos + rng.uniform(low=-s, high=s, size=self.model.nq)
        qvel = self.init_qvel + rng.uniform(low=-s, high=s, size=self.model.nv)
        return qpos, qvel

    def _observe(self, ids=slice(None)):
        o, b = self.options, self._buf
        qpos = b["qpos"][ids]
        k = qpos.shape[0]
        parts = [qpos[:, 2:] if o["exclude_current_positions_from_observation"] else qpos, b["qvel"][ids]]
        if o["include_cinert_in_observation"]:
            parts.append(b["cinert"][ids, 1:].reshape(k, -1))
        if o["include_cvel_in_observation"]:
            parts.append(b["cvel"][ids, 1:].reshape(k, -1))
        if o["include_qfrc_actuator_in_observation"]:
            parts.append(b["qfrc_actuator"][ids, 6:])
        if o["include_cfrc_ext_in_observation"]:
            parts.append(b["cfrc_ext"][ids, 1:].reshape(k, -1))
        return np.concatenate(parts, axis=1).astype(np.float32)

    def _reward(self, xy_velocity):
        o, b = self.options, self._buf
        forward = o["forward_reward_weight"] * xy_velocity[:, 0]
        z = b["qpos"][:, 2]
        z_lo, z_hi = o["healthy_z_range"]
        healthy = (z_lo < z) & (z < z_hi)
        survive = healthy * o["healthy_reward"]
        # Gymnasium: the cost of data.ctrl (the float32 action stored as float64)
        ctrl_cost = o["ctrl_cost_weight"] * np.sum(np.square(self._ctrl.astype(np.float64)), axis=1)
        c_lo, c_hi = o["contact_cost_range"]
        contact_cost = np.clip(o["contact_cost_weight"] * np.sum(np.square(b["cfrc_ext"]), axis=(1, 2)), c_lo, c_hi)
        reward = (forward + survive) - (ctrl_cost + contact_cost)
        info = {
            "reward_forward": forward,
            "reward_ctrl": -ctrl_cost,
            "reward_contact": -contact_cost,
            "reward_survive": survive.astype(np.float64),
        }
        return reward, ~healthy, info


# make_env's short names -> the batched class
BATCHED_ENVS = {"ant": AntBatchedEnv, "humanoid": HumanoidBatchedEnv}
