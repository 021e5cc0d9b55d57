"""The learner's update, whose gradients are computed by hand, against the same step by
autograd and torch.optim.Adam (in float64, so only summation order separates them)."""

import copy

import pytest
import torch
import torch.nn.functional as F

from agents.config import preset
from agents.sac import SAC, UPDATE_STATS, EnsembleMLP, ReplayBuffer, confidence_bound, tanh_gaussian

OBS, ACT, BATCH = 5, 2, 64


def learner(**kw) -> SAC:
    cfg = preset("laptop", "cartpole", hidden=(16, 12), batch_size=BATCH, init_alpha=0.3, **kw)
    torch.manual_seed(0)
    sac = SAC(OBS, ACT, cfg).double()
    g = torch.Generator().manual_seed(1)
    sac.normalizer.update(torch.randn(500, OBS, generator=g, dtype=torch.float64) * 3 + 1)
    return sac


def batch(seed: int) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    terminated = (torch.rand(BATCH, generator=g) < 0.3).double()
    return (
        torch.randn(BATCH, OBS, generator=g, dtype=torch.float64),
        torch.rand(BATCH, ACT, generator=g, dtype=torch.float64) * 2 - 1,
        torch.randn(BATCH, generator=g, dtype=torch.float64),
        torch.randn(BATCH, OBS, generator=g, dtype=torch.float64),
        terminated,
    )


def reference_step(ref: SAC, data: tuple[torch.Tensor, ...], eps: torch.Tensor, opts: dict) -> dict:
    """Algorithm 1's lines 11-13 written the plain way: losses, autograd, torch.optim.Adam."""
    cfg = ref.cfg
    obs, action, reward, next_obs, terminated = data
    n = obs.shape[0]
    alpha = ref.log_alpha.detach().exp()
    x = ref.normalizer(torch.cat([obs, next_obs]))
    mu, std = ref.actor(x)
    a, log_prob = tanh_gaussian(mu, std, eps)
    with torch.no_grad():  # eq. 3.10
        q_lcb = confidence_bound(*ref.target_critics(x[n:], a[n:]), cfg.beta_lb)
        target = reward + cfg.gamma * (1 - terminated) * (q_lcb - alpha * log_prob[n:])
    q1, q2 = ref.critics(x[:n], action)
    critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)  # eq. 3.3
    q = torch.stack([q1, q2]).detach()
    stats = {  # UPDATE_STATS, the plain way
        "q_mean": q.mean(),
        "q_gap": (q1 - q2).abs().mean().detach(),
        "td_abs": (q - target).abs().mean(),
        "entropy": -log_prob[:n].mean().detach(),
        "sigma": std[:n].mean().detach(),
        "obs_clip_fraction": (x.abs() >= ref.normalizer.clip).double().mean(),
        "terminal_fraction": terminated.mean(),
    }
    grads = {"critic": torch.autograd.grad(critic_loss, ref.critics.net.flat)[0]}

    def step(name, param, grad):
        param.grad = grad.clone()
        if cfg.grad_clip > 0 and name != "alpha":  # the networks' gradients are clipped, not the temperature's
            torch.nn.utils.clip_grad_norm_(param, cfg.grad_clip)
        opts[name].step()

    step("critic", ref.critics.net.flat, grads["critic"])
    actor_loss = (alpha * log_prob[:n] - confidence_bound(*ref.critics(x[:n], a[:n]), cfg.beta_lb)).mean()  # eq. 3.4
    grads["actor"] = torch.autograd.grad(actor_loss, ref.actor.net.flat)[0]
    step("actor", ref.actor.net.flat, grads["actor"])
    alpha_loss = -(ref.log_alpha * (log_prob[:n].detach() + ref.target_entropy)).mean()
    grads["alpha"] = torch.autograd.grad(alpha_loss, ref.log_alpha)[0]
    step("alpha", ref.log_alpha, grads["alpha"])
    with torch.no_grad():
        for p, t in zip(ref.critics.parameters(), ref.target_critics.parameters()):
            t.mul_(1 - cfg.tau).add_(cfg.tau * p)
    return {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(), "stats": stats, **grads}


def params(sac: SAC) -> dict[str, torch.Tensor]:
    return {
        "critics": sac.critics.net.flat,
        "actor": sac.actor.net.flat,
        "log_alpha": sac.log_alpha,
        "target": sac.target_critics.net.flat,
    }


@pytest.mark.parametrize(
    "overrides",
    [dict(), dict(beta_lb=0.4, grad_clip=0.05, gamma=0.9), dict(lr_alpha=0.0)],
    ids=["min-of-two", "beta_lb-0.4-clipped", "fixed-temperature"],
)
def test_update_equals_autograd_and_torch_adam(overrides):
    sac = learner(**overrides)
    ref = copy.deepcopy(sac)
    opts = {
        "critic": torch.optim.Adam([ref.critics.net.flat], lr=ref.cfg.lr_critic),
        "actor": torch.optim.Adam([ref.actor.net.flat], lr=ref.cfg.lr_actor),
        "alpha": torch.optim.Adam([ref.log_alpha], lr=ref.cfg.lr_alpha),
    }
    initial_log_alpha = sac.log_alpha.detach().clone()
    for seed in range(3):  # three steps: Adam's moments and the target critics carry over
        data = batch(seed)
        data = (data[0] * (1 + 9 * seed), *data[1:])  # the later batches reach the normalizer's clip
        losses = sac.update(data, g := torch.Generator().manual_seed(10 + seed))
        eps = torch.randn(
            (2 * BATCH, ACT), generator=(g_ref := torch.Generator().manual_seed(10 + seed)), dtype=torch.float64
        )
        assert torch.equal(g.get_state(), g_ref.get_state())  # one draw, the noise: the stats draw nothing
        expected = reference_step(ref, data, eps, opts)
        torch.testing.assert_close(losses.critic, expected["critic_loss"], rtol=1e-10, atol=0)
        assert losses.stats.shape == (len(UPDATE_STATS),)
        for name, value in zip(UPDATE_STATS, losses.stats):
            torch.testing.assert_close(
                value, expected["stats"][name], rtol=1e-10, atol=1e-14, msg=lambda m: f"{name}: {m}"
            )
        assert (expected["stats"]["obs_clip_fraction"] > 0) == (seed > 0)
        torch.testing.assert_close(losses.actor, expected["actor_loss"], rtol=1e-10, atol=0)
        if overrides.get("grad_clip", 0) == 0:  # clipping rescales .grad in place
            torch.testing.assert_close(sac.critics.net.flat.grad, expected["critic"], rtol=1e-9, atol=1e-12)
            torch.testing.assert_close(sac.actor.net.flat.grad, expected["actor"], rtol=1e-9, atol=1e-12)
        torch.testing.assert_close(sac.log_alpha.grad, expected["alpha"], rtol=1e-10, atol=1e-14)
        for name, p in params(sac).items():
            torch.testing.assert_close(p, params(ref)[name], rtol=1e-9, atol=1e-12, msg=lambda m: f"{name}: {m}")
        assert not torch.equal(sac.critics.net.flat, sac.target_critics.net.flat)
        # lr_alpha = 0 holds the temperature at init_alpha, bit for bit; otherwise it learns
        assert torch.equal(sac.log_alpha, initial_log_alpha) == (sac.cfg.lr_alpha == 0)


def test_ensemble_backward_equals_autograd_for_every_member():
    torch.manual_seed(3)
    net = EnsembleMLP([4, 7, 5, 3], ensemble=3).double()
    x = torch.randn(3, 11, 4, dtype=torch.float64, requires_grad=True)  # a different input per member
    d_out = torch.randn(3, 11, 3, dtype=torch.float64)
    out, inputs = net.forward_cached(x)
    flat_grad, x_grad = torch.autograd.grad((out * d_out).sum(), [net.flat, x])
    with torch.no_grad():
        d_x = net.backward(inputs, d_out, input_grad=True)
    torch.testing.assert_close(net.flat.grad, flat_grad, rtol=1e-12, atol=1e-14)
    torch.testing.assert_close(d_x, x_grad, rtol=1e-12, atol=1e-14)
    # members are independent: member 1's weights do not see member 0's gradient
    ((w0, _),) = net.layers(net.flat.grad)[:1]
    assert w0.shape == (3, 4, 7) and not torch.equal(w0[0], w0[1])


def test_ensemble_is_initialized_like_linear_layers():
    torch.manual_seed(0)
    net = EnsembleMLP([300, 50, 1], ensemble=2)
    (w1, b1), (w2, b2) = net.layers(net.flat.detach())
    for w, b, fan_in in ((w1, b1, 300), (w2, b2, 50)):
        bound = fan_in**-0.5
        assert w.abs().max() <= bound and b.abs().max() <= bound
        assert w.abs().max() > 0.95 * bound and abs(w.std().item() - bound / 3**0.5) < 0.05 * bound
    assert net.flat.numel() == 2 * (300 * 50 + 50 + 50 * 1 + 1)


def test_replay_buffer_rows_keep_each_transition_together():
    buf = ReplayBuffer(50, 2, 1, torch.device("cpu"))
    ids = torch.arange(30, dtype=torch.float64)  # float64 rewards (numpy's) are stored as float32
    buf.add(
        torch.stack([ids, -ids], 1).float(),
        ids[:, None].float() / 100,
        ids,
        ids[:, None].repeat(1, 2).float() + 0.5,
        (ids % 2 == 0).float(),
    )
    obs, action, reward, next_obs, terminated = buf.sample(200, torch.Generator().manual_seed(0))
    assert obs.shape == (200, 2) and action.shape == (200, 1) and reward.shape == (200,) and terminated.shape == (200,)
    assert reward.dtype == torch.float32
    torch.testing.assert_close(obs[:, 0], reward)
    torch.testing.assert_close(obs[:, 1], -reward)
    torch.testing.assert_close(action[:, 0], reward / 100)
    torch.testing.assert_close(next_obs, reward[:, None].repeat(1, 2) + 0.5)
    torch.testing.assert_close(terminated, (reward % 2 == 0).float())
    assert len(buf.state_dict()["data"].untyped_storage()) == 30 * 7 * 4  # only the filled rows are saved


def test_compiled_update_equals_the_eager_one_and_compiles_once():
    eager, compiled = learner(), learner(compile=True)
    g = torch.Generator().manual_seed(5)
    for seed in range(3):
        data = batch(seed)
        expected = eager.update(data, torch.Generator().manual_seed(20 + seed))
        with torch._dynamo.config.patch(error_on_recompile=seed > 0):  # one graph for every later update
            got = compiled.update(data, torch.Generator().manual_seed(20 + seed))
        for e, c in zip(
            (expected.critic, expected.actor, expected.alpha, expected.stats),
            (got.critic, got.actor, got.alpha, got.stats),
        ):
            torch.testing.assert_close(c, e, rtol=1e-9, atol=1e-12)
        for name, p in params(compiled).items():
            torch.testing.assert_close(p, params(eager)[name], rtol=1e-9, atol=1e-12, msg=lambda m: f"{name}: {m}")
        more = torch.randn(40, OBS, generator=g, dtype=torch.float64)  # as training does between updates
        eager.normalizer.update(more)
        compiled.normalizer.update(more)
    assert compiled.compiled_update is not None and eager.compiled_update is None


@pytest.mark.slow
def test_the_stats_change_no_bit_of_what_a_compiled_update_learns(monkeypatch):
    """The update's stats are computed apart from the compiled step (agents.sac.SAC.update): a compiled
    step that gave out more of its tensors (the TD target, say) would fuse its kernels otherwise and learn
    other last bits. Against the same compiled step without the stats (float32, as training runs)."""
    original = SAC.update_with_noise

    def without_stats(self, batch, eps):  # what the compiler is left with: the losses alone
        return (*original(self, batch, eps)[:3], ())

    def train(patched: bool) -> dict[str, torch.Tensor]:
        with monkeypatch.context() as m:
            if patched:
                m.setattr(SAC, "update_with_noise", without_stats)
                m.setattr(SAC, "update_stats", lambda self, *rest: torch.zeros(len(UPDATE_STATS)))
            torch.manual_seed(0)
            sac = SAC(4, 1, preset("study", "cartpole", compile=True))  # the kernels' sizes matter
            g = torch.Generator().manual_seed(1)
            replay = ReplayBuffer(4096, 4, 1, torch.device("cpu"))
            replay.add(*(torch.randn(4096, w, generator=g) * 2 for w in (4, 1, 1, 4)), torch.zeros(4096))
            sac.normalizer.update(torch.randn(1000, 4, generator=g))
            for _ in range(30):
                sac.update(replay.sample(256, g), g)
            return {k: v.clone() for k, v in sac.state_dict().items()}

    with_stats, alone = train(False), train(True)
    assert with_stats.keys() == alone.keys()
    assert all(torch.equal(with_stats[k], alone[k]) for k in with_stats), [
        k for k in with_stats if not torch.equal(with_stats[k], alone[k])
    ]


@pytest.mark.parametrize("beta_ub", [0.0, 3.0])
def test_critics_ucb_gradient_by_hand_equals_autograd(beta_ub):
    from agents import exploration

    sac = learner()
    obs = torch.randn(7, OBS, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    pre_tanh = torch.randn(5, 7, ACT, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * 2
    q_fn = sac.q_fn(obs)
    plain = lambda a: q_fn(a)  # noqa: E731  (no ucb_and_grad: exploration falls back to autograd)
    ucb, grad = exploration.ucb_and_grad(q_fn, pre_tanh, beta_ub, chunk_rows=14)  # by hand, in 3 chunks
    ucb_ref, grad_ref = exploration.ucb_and_grad(plain, pre_tanh, beta_ub)
    assert ucb.shape == (5, 7) and grad.shape == (5, 7, ACT)
    torch.testing.assert_close(ucb, ucb_ref, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(grad, grad_ref, rtol=1e-10, atol=1e-12)
    # and a whole NGOAC step is the same either way
    cfg = exploration.ExplorationConfig("ngoac", beta_ub=beta_ub, delta=5.0, n_mc=16)
    mu, std = sac.policy(obs)
    a = exploration.explore(mu.detach(), std.detach(), q_fn, cfg, torch.Generator().manual_seed(2))
    b = exploration.explore(mu.detach(), std.detach(), plain, cfg, torch.Generator().manual_seed(2))
    torch.testing.assert_close(a.mu, b.mu, rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(a.sigma, b.sigma, rtol=1e-9, atol=1e-12)
