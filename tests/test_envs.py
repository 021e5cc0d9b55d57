"""Tests of agents/envs/: the MuJoCo cart-pole (IsaacGymEnvs semantics), the Gymnasium wrapper and the
batched MuJoCo tasks."""

from __future__ import annotations

import math
import pickle

import mujoco
import numpy as np
import pytest

import agents.envs as agents_envs
from agents.envs import AntBatchedEnv, CartPoleEnv, GymnasiumBatchedEnv, HumanoidBatchedEnv, Step, make_env

MAX_STEPS = 499  # IsaacGymEnvs: reset when progress >= max_episode_length (500) - 1


# -- helpers -----------------------------------------------------------------------------------------


def _lqr_gain() -> np.ndarray:
    """Discrete LQR on the model linearised about upright, for one env step (2 substeps).
    Returns K for force = -K @ (x, theta, x_dot, theta_dot), in newtons."""
    env = CartPoleEnv(1, 0)
    m = env.model
    d = mujoco.MjData(m)
    a = np.zeros((4, 4))
    b = np.zeros((4, 1))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, a, b, None, None)
    env.close()
    a2, b2 = a @ a, a @ b + b  # two substeps with the same control
    q, r = np.diag([1.0, 10.0, 1.0, 1.0]), np.array([[1e-4]])
    p = q.copy()
    for _ in range(1000):
        k = np.linalg.solve(r + b2.T @ p @ b2, b2.T @ p @ a2)
        p = q + a2.T @ p @ (a2 - b2 @ k)
    return k[0]


K_LQR = _lqr_gain()


def lqr_policy(obs: np.ndarray) -> np.ndarray:
    s = obs[:, [0, 2, 1, 3]].astype(np.float64)  # (x, x_dot, theta, theta_dot) -> (x, th, xd, thd)
    return np.clip(-(s @ K_LQR) / 400.0, -1.0, 1.0)[:, None]


def run_episodes(env, policy, n_steps):
    """Run `n_steps`; per env, the length/return/flags of its first episode."""
    n = env.num_envs
    obs = env.reset()
    length = np.full(n, -1)
    ret = np.zeros(n)
    term = np.zeros(n, bool)
    trunc = np.zeros(n, bool)
    max_abs_action = 0.0
    for t in range(1, n_steps + 1):
        act = policy(obs)
        max_abs_action = max(max_abs_action, float(np.abs(act).max()))
        s = env.step(act)
        live = length < 0
        ret[live] += s.reward[live]
        ended = live & s.done
        length[ended] = t
        term[ended] = s.terminated[ended]
        trunc[ended] = s.truncated[ended]
        obs = s.obs
    return length, ret, term, trunc, max_abs_action


def assert_in_reset_ranges(obs):
    obs = np.asarray(obs)
    assert np.all(np.abs(obs[..., [0, 2]]) <= 0.1)
    assert np.all(np.abs(obs[..., [1, 3]]) <= 0.25)


def steps_equal(a: Step, b: Step) -> bool:
    return all(
        np.array_equal(getattr(a, f), getattr(b, f)) for f in ("obs", "reward", "terminated", "truncated", "final_obs")
    )


# -- cart-pole -------------------------------------------------------------------------------------------


def test_cartpole_api_and_dtypes():
    env = make_env("cartpole", 3, seed=0)
    assert isinstance(env, CartPoleEnv)
    assert (env.num_envs, env.obs_dim, env.act_dim, env.name) == (3, 4, 1, "cartpole")
    assert env.max_episode_steps == MAX_STEPS
    assert env.dt == pytest.approx(1 / 60) and env.model.opt.timestep == pytest.approx(1 / 120)
    with pytest.raises(RuntimeError):
        env.step(np.zeros((3, 1)))
    obs = env.reset()
    assert obs.shape == (3, 4) and obs.dtype == np.float32
    s = env.step(np.zeros((3, 1)))
    assert s.obs.dtype == s.final_obs.dtype == s.reward.dtype == np.float32
    assert s.terminated.dtype == s.truncated.dtype == bool
    with pytest.raises(ValueError):
        env.step(np.zeros((2, 1)))
    env.close()


def test_cartpole_force_is_400_times_clipped_action_over_two_substeps():
    """The env step equals two plain mj_steps (timestep 1/120) under ctrl = 400 * clip(a, -1, 1)."""
    acts = np.array([[0.25], [0.5], [1.0], [3.0], [-7.0]])
    qpos = np.array([[0.0, 0.0], [0.1, -0.05], [0.0, 0.1], [-1.0, 0.2], [0.5, -0.3]])
    qvel = np.array([[0.0, 0.0], [0.2, 0.1], [-0.5, 0.3], [0.0, -1.0], [1.0, 0.0]])
    env = make_env("cartpole", 5, seed=0)
    env.reset()
    env.set_state(qpos, qvel)
    env.step(acts)
    m = mujoco.MjModel.from_xml_path(agents_envs.CARTPOLE_XML)
    for i in range(5):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        d.ctrl[0] = 400.0 * np.clip(acts[i, 0], -1, 1)
        mujoco.mj_step(m, d, nstep=2)
        np.testing.assert_array_equal(env.qpos[i], d.qpos)  # unclipped physics state
        np.testing.assert_array_equal(env.qvel[i], d.qvel)
    # Masses/lengths of IsaacGymEnvs' cartpole.urdf: cart 1 kg, pole 1 kg with its centre of mass
    # 0.47 m above the hinge, box inertia of a 1 m pole. From rest the cart's effective mass is
    # m_c + m_p - (m_p l)^2 / (I_com + m_p l^2), so 100 N gives x_dot ~ 100 / m_eff * (1/60).
    i_hinge = (0.06**2 + 1.0) / 12 + 0.47**2
    m_eff = 2.0 - 0.47**2 / i_hinge
    assert env.qvel[0, 0] == pytest.approx(100.0 / m_eff / 60, rel=0.01)


def test_cartpole_reward_formula():
    env = make_env("cartpole", 4, seed=0)
    env.reset()
    qpos = np.array([[0.0, 0.0], [1.0, 0.3], [-2.0, -0.5], [0.5, 1.2]])
    qvel = np.array([[0.0, 0.0], [2.0, -1.5], [-1.0, 3.0], [0.3, -0.2]])
    env.set_state(qpos, qvel)
    s = env.step(np.zeros((4, 1)))
    x, xd, th, thd = (s.final_obs[:, i].astype(np.float64) for i in range(4))
    expected = 1.0 - th**2 - 0.01 * np.abs(xd) - 0.005 * np.abs(thd)
    np.testing.assert_allclose(s.reward, expected, rtol=0, atol=1e-5)
    # the terms matter: the tilted / moving envs earn clearly less than the resting one
    assert s.reward[0] == pytest.approx(1.0, abs=1e-6)
    assert s.reward[1] < 0.91 and s.reward[3] < 0.0
    assert not s.terminated.any() and not s.truncated.any()
    np.testing.assert_array_equal(s.obs, s.final_obs)


@pytest.mark.parametrize(
    "qpos, qvel, why",
    [
        ((2.99, 0.0), (3.0, 0.0), "x > 3"),
        ((-2.99, 0.0), (-3.0, 0.0), "x < -3"),
        ((0.0, 1.56), (0.0, 3.0), "theta > pi/2"),
        ((0.0, -1.56), (0.0, -3.0), "theta < -pi/2"),
    ],
)
def test_cartpole_termination_reward_and_auto_reset(qpos, qvel, why):
    env = make_env("cartpole", 3, seed=1)
    env.reset()
    # env 0: about to fail; env 1: just inside the limits and staying there; env 2: a normal state
    env.set_state(
        [qpos, (2.9 * np.sign(qpos[0] or 1), 1.5 * np.sign(qpos[1] or 1)), (0, 0.05)], [qvel, (0.0, 0.0), (0.0, 0.0)]
    )
    s = env.step(np.zeros((3, 1)))
    assert s.terminated.tolist() == [True, False, False], why
    assert not s.truncated.any()
    assert s.reward[0] == -2.0
    assert s.reward[1] > -2.0 and s.reward[2] > 0.9
    x, th = float(s.final_obs[0, 0]), float(s.final_obs[0, 2])
    assert abs(x) > 3.0 or abs(th) > math.pi / 2  # final_obs is the terminal observation
    assert_in_reset_ranges(s.obs[0])  # obs is a fresh reset observation
    assert not np.array_equal(s.obs[0], s.final_obs[0])
    np.testing.assert_array_equal(s.obs[1:], s.final_obs[1:])
    assert env.episode_steps.tolist() == [0, 1, 1]


def test_cartpole_observation_is_clipped_but_reward_is_not():
    env = make_env("cartpole", 1, seed=0)
    env.reset()
    env.set_state([[0.0, 0.0]], [[8.0, 0.0]])
    s = env.step(np.zeros((1, 1)))
    assert s.final_obs[0, 1] == 5.0  # Cartpole.yaml clipObservations: 5.0
    assert s.reward[0] < 1.0 - 0.01 * 7.0  # computed on the true velocity (about 8)


def test_cartpole_reset_distribution():
    env = make_env("cartpole", 4096, seed=3)
    obs = env.reset().astype(np.float64)
    assert_in_reset_ranges(obs)
    for i, half in enumerate([0.1, 0.25, 0.1, 0.25]):
        col = obs[:, i]
        assert col.min() < -0.95 * half and col.max() > 0.95 * half  # fills the range
        assert abs(col.mean()) < 0.05 * half  # centred
        assert col.std() == pytest.approx(2 * half / math.sqrt(12), rel=0.05)  # uniform
    assert abs(np.corrcoef(obs.T)[0, 2]) < 0.1  # x and theta drawn independently


def test_cartpole_balancing_controller_is_truncated_at_the_limit():
    env = make_env("cartpole", 8, seed=4)
    obs = env.reset()
    total = np.zeros(8)
    for t in range(1, MAX_STEPS + 1):
        s = env.step(lqr_policy(obs))
        total += s.reward
        if t < MAX_STEPS:
            assert not s.done.any(), f"episode ended early at step {t}"
            np.testing.assert_array_equal(s.obs, s.final_obs)
        obs = s.obs
    assert s.truncated.all() and not s.terminated.any()
    assert np.all(total > 0.99 * MAX_STEPS)
    assert_in_reset_ranges(s.obs)  # auto-reset into new episodes
    assert not np.array_equal(s.obs, s.final_obs)
    assert env.episode_steps.tolist() == [0] * 8
    s = env.step(lqr_policy(s.obs))  # the new episodes go on
    assert not s.done.any() and env.episode_steps.tolist() == [1] * 8


def test_cartpole_bang_bang_fails_while_smooth_control_survives():
    n = 32
    length, ret, term, trunc, max_a = run_episodes(make_env("cartpole", n, seed=5), lqr_policy, MAX_STEPS)
    assert np.all(length == MAX_STEPS) and trunc.all() and not term.any()
    assert max_a < 0.5  # smooth: far from the bounds
    for push in (1.0, -1.0):
        length, ret, term, trunc, _ = run_episodes(
            make_env("cartpole", n, seed=5), lambda o: np.full((len(o), 1), push), 30
        )
        assert term.all() and np.all(length < 10) and np.all(ret < 5)
    # bang-bang on the pole angle, in the right direction (theta > 0 tilts the tip towards -x)
    length, ret, term, trunc, _ = run_episodes(
        make_env("cartpole", n, seed=5), lambda o: -np.sign(o[:, 2:3]), MAX_STEPS
    )
    assert term.all() and not trunc.any()
    assert np.median(length) < 100 and length.max() < 250
    assert np.all(ret < 0.5 * MAX_STEPS)
    # Full-state bang-bang (the sign of the LQR force) does survive, but the +-400 N chatter costs
    # return through the velocity terms of the reward (about 472 against 498.5 for the LQR).
    _, smooth_ret, _, _, _ = run_episodes(make_env("cartpole", n, seed=5), lqr_policy, MAX_STEPS)
    length, ret, term, trunc, _ = run_episodes(
        make_env("cartpole", n, seed=5), lambda o: np.sign(lqr_policy(o)), MAX_STEPS
    )
    assert trunc.all() and np.all(ret < smooth_ret.min() - 10)


def test_cartpole_determinism_and_different_seeds():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (150, 16, 1))  # random actions: many terminations and resets
    runs = []
    for seed in (11, 11, 12):
        env = make_env("cartpole", 16, seed=seed)
        traj = [env.reset()]
        for a in actions:
            s = env.step(a)
            traj += [s.obs, s.final_obs, s.reward, s.terminated, s.truncated]
        runs.append(traj)
    assert sum(bool(t.any()) for t in runs[0][4::5]) > 5  # there were resets
    assert all(np.array_equal(a, b) for a, b in zip(runs[0], runs[1]))
    assert not np.array_equal(runs[0][0], runs[2][0])


def test_cartpole_state_dict_round_trip():
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (120, 6, 1))
    env = make_env("cartpole", 6, seed=21)
    env.reset()
    for a in actions[:30]:
        env.step(a)
    state = pickle.loads(pickle.dumps(env.state_dict()))
    ref = [env.step(a) for a in actions[30:]]
    assert sum(s.done.sum() for s in ref) > 3  # resets (RNG draws) happen after the snapshot

    other = make_env("cartpole", 6, seed=999)  # different seed, different states
    other.reset()
    other.load_state_dict(state)
    assert all(steps_equal(r, other.step(a)) for r, a in zip(ref, actions[30:]))
    env.load_state_dict(state)  # and back into the original
    assert all(steps_equal(r, env.step(a)) for r, a in zip(ref, actions[30:]))
    with pytest.raises(ValueError):
        make_env("cartpole", 5, seed=0).load_state_dict(state)


def test_cartpole_batched_equals_single_envs():
    n = 5
    batch = make_env("cartpole", n, seed=2)
    batch.reset()
    qpos = np.array([[0.05, 0.08], [-0.1, -0.02], [2.0, 0.3], [0.0, 1.2], [-0.5, 0.0]])
    qvel = np.array([[0.1, -0.2], [0.2, 0.1], [3.0, 0.5], [0.0, 2.0], [-0.3, 0.2]])
    batch.set_state(qpos, qvel)
    singles = []
    for i in range(n):
        e = make_env("cartpole", 1, seed=100 + i)
        e.reset()
        e.set_state(qpos[i : i + 1], qvel[i : i + 1])
        singles.append(e)
    rng = np.random.default_rng(3)
    alive = np.ones(n, bool)  # compare each env up to its first reset (reset draws differ)
    n_done = 0
    obs = batch.set_state(qpos, qvel)
    for _ in range(100):
        a = lqr_policy(obs) + rng.uniform(-0.1, 0.1, (n, 1))  # a noisy balancing controller
        sb = batch.step(a)
        obs = sb.obs
        for i, e in enumerate(singles):
            if not alive[i]:
                continue
            si = e.step(a[i : i + 1])
            for f in ("reward", "terminated", "truncated", "final_obs"):
                np.testing.assert_array_equal(getattr(sb, f)[i], getattr(si, f)[0])
            if si.done[0]:
                alive[i] = False
                n_done += 1
            else:
                np.testing.assert_array_equal(sb.obs[i], si.obs[0])
    assert 1 <= n_done < n  # some envs terminated inside the batch, others went on


def test_cartpole_thread_pool_gives_identical_results():
    actions = np.random.default_rng(4).uniform(-1, 1, (50, 64, 1))
    envs = [make_env("cartpole", 64, seed=8, nthread=k) for k in (0, 2)]
    for e in envs:
        e.reset()
    for a in actions:
        s0, s2 = (e.step(a) for e in envs)
        assert steps_equal(s0, s2)
    for e in envs:
        e.close()


# -- Gymnasium wrapper -------------------------------------------------------------------------------


def _plain_rollout(env_id, seeds, actions, **kwargs):
    """Reference: plain gymnasium.make envs, reset(seed) once, reset() at each episode end."""
    import gymnasium as gym

    envs = [gym.make(env_id, **kwargs) for _ in seeds]
    first = [env.reset(seed=s)[0] for env, s in zip(envs, seeds)]
    out = []
    for a in actions:
        rows = []
        for env, ai in zip(envs, a):
            o, r, term, trunc, _ = env.step(ai)
            nxt = env.reset()[0] if (term or trunc) else o
            rows.append((nxt, o, r, term, trunc))
        out.append(rows)
    for env in envs:
        env.close()
    return np.asarray(first, dtype=np.float32), out


def _compare_with_plain(batched_first, batched_steps, plain_first, plain_steps):
    np.testing.assert_array_equal(batched_first, plain_first)
    for sb, rows in zip(batched_steps, plain_steps):
        for i, (nxt, o, r, term, trunc) in enumerate(rows):
            np.testing.assert_array_equal(sb.obs[i], np.float32(nxt))
            np.testing.assert_array_equal(sb.final_obs[i], np.float32(o))
            assert sb.reward[i] == np.float32(r)
            assert sb.terminated[i] == term and sb.truncated[i] == trunc


def test_ant_matches_plain_gymnasium_across_truncation_resets():
    seed, n = 7, 2
    actions = np.random.default_rng(5).uniform(-1, 1, (12, n, 8)).astype(np.float32)
    env = make_env("ant", n, seed, max_episode_steps=5)
    assert isinstance(env, AntBatchedEnv) and env.name == "Ant-v5"  # the batched fast path
    assert (env.obs_dim, env.act_dim, env.max_episode_steps) == (105, 8, 5)
    first = env.reset()
    steps = [env.step(a) for a in actions]
    plain_first, plain = _plain_rollout("Ant-v5", [seed + i for i in range(n)], actions, max_episode_steps=5)
    _compare_with_plain(first, steps, plain_first, plain)
    trunc = np.array([s.truncated for s in steps])
    assert trunc[[4, 9]].all() and trunc.sum() == 4  # steps 5 and 10 of each env
    assert not any(s.terminated.any() for s in steps)
    assert not np.array_equal(steps[4].obs, steps[4].final_obs)
    assert not np.array_equal(first[0], first[1])  # env i seeded with seed + i
    env.close()


def test_ant_matches_plain_gymnasium_across_termination_resets():
    seed, n = 3, 2
    kwargs = dict(healthy_z_range=(0.7, 1.0))  # unhealthy as soon as the torso drops below 0.7
    actions = np.random.default_rng(6).uniform(-1, 1, (25, n, 8)).astype(np.float32)
    env = make_env("ant", n, seed, **kwargs)
    first = env.reset()
    steps = [env.step(a) for a in actions]
    plain_first, plain = _plain_rollout("Ant-v5", [seed + i for i in range(n)], actions, **kwargs)
    _compare_with_plain(first, steps, plain_first, plain)
    assert sum(s.terminated.sum() for s in steps) >= 2
    env.close()


def test_ant_state_dict_round_trip():
    n = 2
    actions = np.random.default_rng(7).uniform(-1, 1, (20, n, 8))
    env = make_env("ant", n, seed=1, max_episode_steps=10)
    env.reset()
    for a in actions[:7]:
        env.step(a)
    state = pickle.loads(pickle.dumps(env.state_dict()))
    ref = [env.step(a) for a in actions[7:]]
    assert sum(s.truncated.sum() for s in ref) == 2 * n  # auto-resets after the snapshot

    other = make_env("ant", n, seed=50, max_episode_steps=10)
    other.reset()
    for a in actions[:3]:
        other.step(a)
    other.load_state_dict(state)
    assert all(steps_equal(r, other.step(a)) for r, a in zip(ref, actions[7:]))
    env.close()
    other.close()


def test_humanoid_action_scaling_to_real_bounds():
    env = make_env("humanoid", 1, seed=0, backend="gymnasium")
    assert env.name == "Humanoid-v5" and env.act_dim == 17
    np.testing.assert_allclose(env.action_high, 0.4)
    env.reset()
    a = np.linspace(-2.0, 2.0, 17)[None]
    env.step(a)
    ctrl = env.envs[0].unwrapped.data.ctrl
    np.testing.assert_allclose(ctrl, 0.4 * np.clip(a[0], -1, 1), atol=1e-7)
    env.close()


def test_bad_names_raise_value_error():
    with pytest.raises(ValueError, match="NoSuchEnv-v0"):
        make_env("NoSuchEnv-v0", 1, 0)
    with pytest.raises(ValueError, match="CartPole-v1"):  # Gymnasium's: Discrete actions
        make_env("CartPole-v1", 1, 0)
    with pytest.raises(ValueError):
        make_env("", 1, 0)
    with pytest.raises(ValueError):
        make_env("cartpole", 0, 0)


# -- batched Ant-v5 (agents/envs/mujoco_batch.py) against Gymnasium's ------------------------------------

REWARD_TERMS = (
    "reward_forward",
    "reward_ctrl",
    "reward_contact",
    "reward_survive",
    "x_velocity",
    "y_velocity",
    "x_position",
    "y_position",
)


def _ant_parity(n, seed, n_steps, action_seed, nthread, cls=AntBatchedEnv, **kwargs):
    """Step the batched env (AntBatchedEnv) and plain gymnasium.make(cls.name) envs (reset(seed + i)
    once, reset() at each episode end) with the same actions; require bit-identical results (obs,
    final obs, float32 reward, terminated, truncated; each float64 reward term of Gymnasium's info).
    Returns the counts of terminations and truncations seen."""
    import gymnasium as gym

    env = cls(n, seed, nthread=nthread, **kwargs)
    plain = [gym.make(cls.name, **kwargs) for _ in range(n)]
    first = env.reset()
    ref_first = np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(plain)], dtype=np.float32)
    np.testing.assert_array_equal(first, ref_first)
    rng = np.random.default_rng(action_seed)
    n_term = n_trunc = 0
    for t in range(n_steps):
        a = rng.uniform(-1.2, 1.2, (n, env.act_dim))  # some out of [-1, 1]: clipped by both
        s = env.step(a)
        act = env.scale_action(a)
        for i, e in enumerate(plain):
            o, r, term, trunc, info = e.step(act[i])
            nxt = e.reset()[0] if (term or trunc) else o
            where = f"step {t} env {i}"
            np.testing.assert_array_equal(s.final_obs[i], np.float32(o), err_msg=where)
            np.testing.assert_array_equal(s.obs[i], np.float32(nxt), err_msg=where)
            assert s.reward[i] == np.float32(r), where
            assert (s.terminated[i], s.truncated[i]) == (term, trunc), where
            for k in REWARD_TERMS:  # float64, exactly Gymnasium's
                assert env.last_info[k][i] == info[k], (where, k, env.last_info[k][i], info[k])
        n_term += int(s.terminated.sum())
        n_trunc += int(s.truncated.sum())
    env.close()
    for e in plain:
        e.close()
    return n_term, n_trunc


def test_batched_ant_parity_with_gymnasium_default_options_and_time_limit():
    """Default Ant-v5 options (105-dim observation with contact forces); 300 steps with a 60-step
    time limit (5 auto-resets per env), 2 threads."""
    n_term, n_trunc = _ant_parity(3, seed=11, n_steps=300, action_seed=1, nthread=2, max_episode_steps=60)
    assert n_trunc >= 3 and n_term >= 1  # random actions also flip the torso above z = 1


def test_batched_ant_parity_with_gymnasium_across_terminations():
    """A narrow healthy z range: many unhealthy terminations and resets within 300 steps."""
    n_term, n_trunc = _ant_parity(4, seed=2, n_steps=300, action_seed=2, nthread=2, healthy_z_range=(0.6, 1.0))
    assert n_term >= 20 and n_trunc == 0


def test_batched_ant_parity_with_other_options():
    kwargs = dict(
        exclude_current_positions_from_observation=False,
        include_cfrc_ext_in_observation=False,
        ctrl_cost_weight=0.1,
        contact_cost_weight=1e-3,
        healthy_reward=0.5,
        reset_noise_scale=0.3,
        terminate_when_unhealthy=False,
        healthy_z_range=(0.6, 1.0),
        max_episode_steps=40,
    )
    env = AntBatchedEnv(1, 0, **kwargs)
    assert env.obs_dim == 15 + 14
    env.close()
    _ant_parity(2, seed=5, n_steps=100, action_seed=3, nthread=1, **kwargs)


def test_batched_ant_results_do_not_depend_on_threads():
    actions = np.random.default_rng(4).uniform(-1, 1, (40, 7, 8))
    outs = []
    for nthread in (1, 2, 3):
        env = AntBatchedEnv(7, 9, nthread=nthread, max_episode_steps=15)
        outs.append([env.reset()] + [env.step(a) for a in actions])
        env.close()
    for other in outs[1:]:
        np.testing.assert_array_equal(outs[0][0], other[0])
        assert all(steps_equal(a, b) for a, b in zip(outs[0][1:], other[1:]))


def test_batched_humanoid_parity_with_gymnasium():
    """Humanoid-v5 (348-dim observation: cinert, cvel, qfrc_actuator, cfrc_ext; centre-of-mass
    forward reward): 300 steps, falls (terminations) and a 22-step time limit, 2 threads."""
    n_term, n_trunc = _ant_parity(
        3, seed=4, n_steps=300, action_seed=8, nthread=2, cls=HumanoidBatchedEnv, max_episode_steps=22
    )
    assert n_term >= 3 and n_trunc >= 1


def test_batched_humanoid_parity_with_other_options():
    kwargs = dict(
        include_cinert_in_observation=False,
        include_cvel_in_observation=False,
        include_qfrc_actuator_in_observation=False,
        exclude_current_positions_from_observation=False,
        contact_cost_weight=1e-3,
        contact_cost_range=(0.0, 0.5),
        healthy_z_range=(0.8, 2.0),
        reset_noise_scale=0.05,
    )
    _ant_parity(2, seed=1, n_steps=100, action_seed=9, nthread=1, cls=HumanoidBatchedEnv, **kwargs)


def test_make_env_humanoid_backends():
    env = make_env("humanoid", 2, 0)
    assert isinstance(env, HumanoidBatchedEnv) and (env.obs_dim, env.act_dim) == (348, 17)
    np.testing.assert_allclose(env.action_high, 0.4)
    env.reset()
    env.step(np.linspace(-2.0, 2.0, 17)[None].repeat(2, 0))
    np.testing.assert_allclose(env.datas[1].ctrl, 0.4 * np.clip(np.linspace(-2, 2, 17), -1, 1), atol=1e-7)
    env.close()
    for name, kwargs in [("Humanoid-v5", {}), ("humanoid", {"backend": "gymnasium"})]:
        env = make_env(name, 1, 0, **kwargs)
        assert isinstance(env, GymnasiumBatchedEnv) and env.name == "Humanoid-v5"
        env.close()


def test_make_env_ant_backends():
    env = make_env("ant", 2, 0)
    assert isinstance(env, AntBatchedEnv) and (env.obs_dim, env.act_dim) == (105, 8)
    assert env.max_episode_steps == 1000
    np.testing.assert_array_equal(env.action_low, -1.0)
    env.close()
    for name, kwargs in [
        ("Ant-v5", {}),
        ("ant", {"backend": "gymnasium"}),
        ("ant", {"xml_file": "ant.xml"}),
    ]:  # an option the batched Ant lacks
        env = make_env(name, 2, 0, **kwargs)
        assert isinstance(env, GymnasiumBatchedEnv) and env.name == "Ant-v5", (name, kwargs)
        env.close()
    with pytest.raises(ValueError, match="backend"):
        make_env("ant", 1, 0, backend="jax")
    with pytest.raises(TypeError, match="xml_file"):
        make_env("ant", 1, 0, backend="mujoco_batch", xml_file="ant.xml")


def test_batched_ant_refuses_a_gymnasium_state():
    gym_env = make_env("Ant-v5", 2, 0)
    gym_env.reset()
    env = make_env("ant", 2, 0)
    with pytest.raises(ValueError, match="backend"):
        env.load_state_dict(gym_env.state_dict())
    gym_env.close()
    env.close()


def test_batched_ant_step_before_reset_and_after_close_raise():
    env = AntBatchedEnv(2, 0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 8)))
    env.reset()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 8)))
    env.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()
