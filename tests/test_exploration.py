"""The exploration strategies against closed forms and autograd, not only shapes."""

import dataclasses
import math

import pytest
import torch

from agents import schema
from agents.config import EXPLORATION_FIELDS, RunConfig, preset
from agents.exploration import (
    Exploration,
    ExplorationConfig,
    explore,
    gaussian_kl,
    natural_gradient,
    q_ucb,
    ucb_and_grad,
)


@pytest.fixture(autouse=True)
def float64():
    """Closed forms are checked in double precision (restored after each test)."""
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


def gen(seed=0):
    return torch.Generator().manual_seed(seed)


def quadratic(A, c, spread=None):
    """Q1 = Q2 = -1/2 sum A (a - c)^2 (+- a linear spread): a concave quadratic Q_UCB in closed form."""

    def q_fn(a):
        q = -0.5 * (A * (a - c) ** 2).sum(-1)
        if spread is None:
            return q, q
        s = 10.0 + (spread * a).sum(-1)  # > 0 on the region sampled: |Q1 - Q2| / 2 = s
        return q + s, q - s

    return q_fn


def toy_critics(a):
    """Non-quadratic critics evaluated at tanh(a)."""
    x = torch.tanh(a)
    q0 = -(30 * x**2).sum(-1)
    u = (10 * (x + 1) + 3 * torch.sin(3 * x)).sum(-1)
    return q0 + u, q0 - u


def matched_noise(n_mc, n, d, seed=0):
    """Antithetic standard-normal draws with sample mean 0 and sample variance 1 exactly:
    the Monte-Carlo estimates of eq. 4.3 are then exact for a quadratic Q_UCB."""
    eps = torch.randn(n_mc // 2, n, d, generator=gen(seed))
    eps = torch.cat([eps, -eps])
    return eps / eps.pow(2).mean(0).sqrt()


def policy(n=5, d=3, seed=1):
    g = gen(seed)
    return torch.randn(n, d, generator=g) * 0.5, torch.rand(n, d, generator=g) * 0.5 + 0.2


# ----------------------------------------------------------------------------- pieces
def test_q_ucb_is_mean_plus_beta_times_half_disagreement():
    q1, q2 = torch.tensor([3.0, -1.0]), torch.tensor([1.0, 2.0])
    assert torch.allclose(q_ucb(q1, q2, 0.0), torch.tensor([2.0, 0.5]))
    assert torch.allclose(q_ucb(q1, q2, 2.0), torch.tensor([2.0 + 2.0, 0.5 + 3.0]))


def test_gaussian_kl_matches_torch_distributions():
    mu, sigma = policy(7, 4, seed=2)
    mu_t, sigma_t = policy(7, 4, seed=3)
    ref = torch.distributions.kl_divergence(
        torch.distributions.Independent(torch.distributions.Normal(mu, sigma), 1),
        torch.distributions.Independent(torch.distributions.Normal(mu_t, sigma_t), 1),
    )
    assert torch.allclose(gaussian_kl(mu, sigma, mu_t, sigma_t), ref)


def test_ucb_gradient_matches_closed_form():
    A, c, w = torch.tensor([1.0, 4.0]), torch.tensor([0.3, -0.2]), torch.tensor([0.5, -1.0])
    a = torch.randn(6, 3, 2, generator=gen())
    _, grad = ucb_and_grad(quadratic(A, c, spread=w), a, beta_ub=2.0)
    assert torch.allclose(grad, -A * (a - c) + 2.0 * w)


# ----------------------------------------------------------------------------- sac, bang-bang
def test_sac_is_the_target_policy():
    mu_t, sigma_t = policy()
    e = explore(mu_t, sigma_t, toy_critics, ExplorationConfig("sac"))
    assert torch.equal(e.mu, mu_t) and torch.equal(e.sigma, sigma_t)
    assert torch.allclose(e.kl, torch.zeros(5))


def test_sac_bangbang_takes_the_bound_nearest_to_a_target_sample():
    mu_t, sigma_t = policy(200, 2)
    sac_actions = explore(mu_t, sigma_t, toy_critics, ExplorationConfig("sac")).sample(gen(5))
    bang = explore(mu_t, sigma_t, toy_critics, ExplorationConfig("sac_bangbang")).sample(gen(5))
    assert set(bang.unique().tolist()) == {-1.0, 1.0}
    nearest = torch.where((sac_actions - 1) ** 2 <= (sac_actions + 1) ** 2, 1.0, -1.0)  # eq. 5.3, argmin
    assert torch.equal(bang, nearest)


# ----------------------------------------------------------------------------- OAC
@pytest.mark.parametrize("delta", [0.1, 1.0, 10.0, 1000.0])
def test_oac_kl_is_exactly_delta(delta):
    mu_t, sigma_t = policy(8, 3)
    e = explore(mu_t, sigma_t, toy_critics, ExplorationConfig("oac", beta_ub=2.0, delta=delta))
    assert torch.allclose(e.kl, torch.full((8,), delta), rtol=1e-9)
    assert torch.equal(e.sigma, sigma_t)


def test_oac_mean_shift_closed_form_for_a_linear_ucb():
    w = torch.tensor([1.0, -2.0, 0.5])
    q_fn = lambda a: ((a * w).sum(-1),) * 2  # noqa: E731, grad = w everywhere
    mu_t, sigma_t = policy(4, 3)
    e = explore(mu_t, sigma_t, q_fn, ExplorationConfig("oac", delta=2.0))
    var = sigma_t**2
    expected = mu_t + math.sqrt(4.0) * var * w / torch.sqrt((w * w * var).sum(-1, keepdim=True))  # eq. 3.8
    assert torch.allclose(e.mu, expected)


def test_oac_with_zero_gradient_keeps_the_target():
    mu_t, sigma_t = policy()
    flat = lambda a: (torch.zeros(a.shape[:-1]),) * 2  # noqa: E731
    e = explore(mu_t, sigma_t, flat, ExplorationConfig("oac", delta=5.0))
    assert torch.equal(e.mu, mu_t) and torch.allclose(e.kl, torch.zeros(5))


# ----------------------------------------------------------------------------- NGOAC
def test_stein_hessian_agrees_with_autograd_hessian():
    """2 grad_Sigma J (Stein, eq. 4.3) estimates E[diag Hessian of Q_UCB] under pi_T."""
    mu_t, sigma_t = policy(3, 2)
    n_mc = 200_000
    eps = torch.randn(n_mc, 3, 2, generator=gen(9))
    grad_mu, grad_sigma = natural_gradient(mu_t, sigma_t, toy_critics, 1.5, eps)
    a = (mu_t + sigma_t * eps).requires_grad_(True)
    ucb = q_ucb(*toy_critics(a), 1.5)
    (g,) = torch.autograd.grad(ucb.sum(), a, create_graph=True)
    hess_diag = torch.stack(
        [torch.autograd.grad(g[..., i].sum(), a, retain_graph=True)[0][..., i] for i in range(2)], -1
    )  # per sample, (S, N, d)
    ref, sem = hess_diag.mean(0), hess_diag.std(0) / math.sqrt(n_mc)
    stein = 2 * grad_sigma
    stein_sem = (eps / sigma_t * g.detach()).std(0) / math.sqrt(n_mc)
    assert ((stein - ref).abs() < 5 * (sem + stein_sem)).all(), (stein, ref)
    assert torch.allclose(grad_mu, g.detach().mean(0))


def test_ngoac_without_a_bound_tends_to_the_newton_step():
    """Concave quadratic: Sigma^-1 = Sigma_T^-1 + beta A and mu -> argmax Q_UCB as beta grows."""
    A, c, w = torch.tensor([2.0, 8.0, 1.0]), torch.tensor([1.0, -0.5, 0.3]), torch.tensor([0.2, 0.0, -0.1])
    target = c + 2.0 * w / A  # argmax of -1/2 A (a-c)^2 + 2 (10 + w a)
    mu_t, sigma_t = torch.zeros(1, 3), torch.full((1, 3), 0.3)
    errors = []
    for beta_max in (0.1, 1.0, 10.0, 1e3, 1e6):
        cfg = ExplorationConfig("ngoac", beta_ub=2.0, delta=math.inf, beta_max=beta_max, n_mc=64)
        e = explore(mu_t, sigma_t, quadratic(A, c, spread=w), cfg, noise=matched_noise(64, 1, 3))
        assert torch.allclose(e.step, torch.tensor([beta_max]))  # unbounded: beta = cap
        assert torch.allclose(e.sigma**-2, sigma_t**-2 + beta_max * A)  # eq. 4.2: the covariance shrinks
        errors.append((e.mu - target).norm().item())
    assert errors == sorted(errors, reverse=True) and errors[-1] < 1e-5 < 0.1 < errors[0]


@pytest.mark.parametrize("delta", [0.01, 0.5, 3.0])
def test_ngoac_respects_the_kl_bound_and_uses_it(delta):
    A, c = torch.tensor([40.0, 60.0]), torch.tensor([1.5, -1.0])
    mu_t, sigma_t = policy(16, 2)
    cfg = ExplorationConfig("ngoac", delta=delta, beta_max=1.0, n_mc=256)
    e = explore(mu_t, sigma_t, quadratic(A, c), cfg, gen(4))
    assert (e.kl <= delta * (1 + 1e-9)).all()
    capped = e.step >= 1.0
    # where the cap does not bind, the search ends on the bound
    assert torch.allclose(e.kl[~capped], torch.full_like(e.kl[~capped], delta), rtol=1e-4)
    assert (~capped).any()
    assert (e.iterations < cfg.n_bs).all()  # converged searches stop early


def test_ngoac_keeps_sigma_positive_definite_in_convex_directions():
    """Q_UCB convex in one dimension: grad_Sigma J > 0 there, beta must stay below the PD bound."""
    q_fn = lambda a: ((5.0 * a[..., 0] ** 2 - 50.0 * a[..., 1] ** 2),) * 2  # noqa: E731
    mu_t, sigma_t = torch.zeros(4, 2), torch.full((4, 2), 0.5)
    e = explore(
        mu_t, sigma_t, q_fn, ExplorationConfig("ngoac", delta=1e6, beta_max=1.0, n_mc=64), noise=matched_noise(64, 4, 2)
    )
    assert torch.isfinite(e.sigma).all() and (e.sigma > 0).all()
    assert (e.sigma[:, 0] > sigma_t[:, 0]).all()  # widened along the convex direction
    assert (e.step < 1.0 / (2 * 5.0 * 0.25)).all()  # below the PD bound beta < Sigma^-1 / (2 grad_Sigma J)


def test_ngoac_without_a_kl_bound_stays_sane_in_convex_directions():
    """delta = inf: no trust region, so in a direction where Q_UCB is convex only the PD
    limit would stop beta, and Sigma_E would widen without end (1000 sigma_T at the PD
    margin of 1e-6, pre-tanh means ~1e5). The step stops at half the PD limit instead:
    Sigma_E^-1 >= Sigma_T^-1 / 2 there, so sigma_E <= sqrt(2) sigma_T."""
    q_fn = lambda a: ((5.0 * a[..., 0] ** 2 - 50.0 * a[..., 1] ** 2 + 30.0 * a[..., 0]),) * 2  # noqa: E731
    mu_t, sigma_t = torch.zeros(4, 2), torch.full((4, 2), 0.5)
    e = explore(
        mu_t,
        sigma_t,
        q_fn,
        ExplorationConfig("ngoac", delta=math.inf, beta_max=1.0, n_mc=64),
        noise=matched_noise(64, 4, 2),
    )
    beta_pd = 1.0 / (2 * 5.0 * 0.25)  # Sigma_T^-1 / (2 grad_Sigma J), grad_Sigma J = 5 (Stein, exact noise)
    assert torch.allclose(e.step, torch.full_like(e.step, beta_pd / 2))
    assert (e.sigma[:, 0] <= math.sqrt(2) * sigma_t[:, 0] * (1 + 1e-9)).all() and (e.sigma[:, 0] > sigma_t[:, 0]).all()
    assert (e.mu.abs() < 10).all() and torch.isfinite(e.kl).all()
    # a concave Q_UCB has no PD limit: there delta = inf still takes the cap, as before
    concave = explore(
        mu_t,
        sigma_t,
        quadratic(torch.tensor([2.0, 8.0]), torch.tensor([1.0, -0.5])),
        ExplorationConfig("ngoac", delta=math.inf, beta_max=1.0, n_mc=64),
        noise=matched_noise(64, 4, 2),
    )
    assert torch.allclose(concave.step, torch.ones_like(concave.step))


def test_ngoac_without_a_cap_is_limited_by_the_kl_bound_alone():
    """beta_max = inf on a concave Q_UCB (no PD limit): the search grows beta until KL = delta,
    far beyond Algorithm 3's beta = 1, and every state reports the bound as binding."""
    A, c = torch.tensor([2.0, 8.0, 1.0]), torch.tensor([1.0, -0.5, 0.3])
    mu_t, sigma_t = policy(8, 3)
    for delta in (0.01, 1.0, 50.0):
        e = explore(
            mu_t,
            sigma_t,
            quadratic(A, c),
            ExplorationConfig("ngoac", delta=delta, beta_max=math.inf, n_mc=64),
            noise=matched_noise(64, 8, 3),
        )
        assert torch.allclose(e.kl, torch.full_like(e.kl, delta), rtol=1e-4)
        assert e.binds.all() and torch.isfinite(e.step).all()
    assert (e.step > 1.0).all()  # delta = 50 needs steps no cap of 1 allows
    capped = explore(
        mu_t,
        sigma_t,
        quadratic(A, c),
        ExplorationConfig("ngoac", delta=50.0, beta_max=1.0, n_mc=64),
        noise=matched_noise(64, 8, 3),
    )
    assert not capped.binds.any() and (capped.kl < 50.0).all()  # at beta = 1 the bound is slack


def test_ngoac_without_a_cap_reaches_the_newton_limit_when_delta_is_never_reached():
    """In one concave dimension KL grows only like log(beta) / 2, so a large delta needs a beta
    beyond float range (delta = 100: beta ~ e^200): the search stops growing at BETA_CEILING,
    where pi_E is the Newton step to the maximum of Q_UCB with Sigma ~ 0, in a few dozen
    iterations (not n_bs), finite, with KL < delta and the bound reported as not binding."""
    from agents.exploration import BETA_CEILING

    A, c = torch.tensor([4.0]), torch.tensor([0.7])
    mu_t, sigma_t = torch.zeros(3, 1), torch.full((3, 1), 0.4)
    for dtype in (torch.float32, torch.float64):
        e = explore(
            mu_t.to(dtype),
            sigma_t.to(dtype),
            quadratic(A.to(dtype), c.to(dtype)),
            ExplorationConfig("ngoac", delta=100.0, beta_max=math.inf, n_mc=64),
            noise=matched_noise(64, 3, 1).to(dtype),
        )
        assert torch.isfinite(e.mu).all() and torch.isfinite(e.sigma).all() and (e.sigma > 0).all()
        assert torch.allclose(e.step, torch.full_like(e.step, BETA_CEILING))
        assert torch.allclose(e.mu, c.to(dtype).expand(3, 1), atol=1e-4)  # the maximum of Q_UCB
        assert (e.kl < 100.0).all() and not e.binds.any() and (e.iterations < 60).all()


def test_ngoac_binds_reports_where_the_kl_bound_limited_the_step():
    A, c = torch.tensor([40.0, 60.0]), torch.tensor([1.5, -1.0])
    mu_t, sigma_t = policy(16, 2)
    e = explore(mu_t, sigma_t, quadratic(A, c), ExplorationConfig("ngoac", delta=10.0, beta_max=1.0, n_mc=256), gen(4))
    assert torch.equal(e.binds, e.step < 1.0) and e.binds.any() and (~e.binds).any()
    oac = explore(mu_t, sigma_t, quadratic(A, c), ExplorationConfig("oac", delta=0.5))
    assert oac.binds.all()  # OAC always steps to KL = delta
    for strategy in ("sac", "sac_bangbang", "oac_reptrick"):
        assert not explore(mu_t, sigma_t, quadratic(A, c), ExplorationConfig(strategy, n_mc=8), gen(1)).binds.any()


def exact_beta(mu_t, sigma_t, grad_mu, grad_sigma, delta, beta_max, rtol=1e-13):
    """The reference answer of NGOAC's line search, per state and in float64: the largest beta in
    (0, min(beta_max, (1 - 1e-6) beta_PD)] with KL(pi_E(beta) || pi_T) <= delta, by a plain
    bisection run to 1e-13 (KL grows with beta, so the feasible betas are an interval)."""
    mu_t, sigma_t, grad_mu, grad_sigma = (t.double() for t in (mu_t, sigma_t, grad_mu, grad_sigma))
    prec_t = sigma_t**-2

    def kl(beta):
        prec = prec_t - 2.0 * beta.unsqueeze(-1) * grad_sigma
        return gaussian_kl(mu_t + beta.unsqueeze(-1) * grad_mu / prec, prec.rsqrt(), mu_t, sigma_t)

    pd = torch.where(grad_sigma > 0, prec_t / (2 * grad_sigma.clamp_min(1e-300)), math.inf).min(-1).values
    top = torch.clamp(pd * (1 - 1e-6), max=beta_max)
    lo, hi = torch.zeros_like(top), top.clone()
    inside = kl(top) <= delta
    lo[inside] = top[inside]
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        ok = kl(mid) <= delta
        lo, hi = torch.where(ok & ~inside, mid, lo), torch.where(~ok & ~inside, mid, hi)
    return lo


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_ngoac_line_search_finds_the_exact_beta_in_a_few_iterations(dtype):
    """The safeguarded Newton search returns the same beta as an exact bisection, to its relative
    tolerance (1e-6), with KL <= delta, in a handful of iterations where the geometric bisection
    it replaced took ~25: concave and convex directions (the PD limit), the cap beta_max = 1 and
    no cap, small and large delta, float32 networks (the search runs in float64) and float64."""
    g = gen(7)
    n, d = 64, 3
    mu_t, sigma_t = torch.randn(n, d, generator=g) * 0.5, torch.rand(n, d, generator=g) * 0.5 + 0.1
    curvature = torch.tensor([40.0, 5.0, -3.0])  # -3: Q_UCB convex in the last dimension (a PD limit)
    peak = torch.tensor([0.8, -0.4, 0.2])
    q_fn = lambda a: (-0.5 * (curvature * (a - peak) ** 2).sum(-1),) * 2  # noqa: E731
    noise = matched_noise(64, n, d)
    mu_t, sigma_t, noise = mu_t.to(dtype), sigma_t.to(dtype), noise.to(dtype)
    grad_mu, grad_sigma = natural_gradient(mu_t, sigma_t, q_fn, 0.0, noise)  # what the search sees
    checked = 0
    for delta in (1e-3, 0.1, 1.0, 10.0, 1000.0):
        for beta_max in (1.0, math.inf):
            cfg = ExplorationConfig("ngoac", delta=delta, beta_max=beta_max, n_mc=64)
            e = explore(mu_t, sigma_t, q_fn, cfg, noise=noise)
            ref = exact_beta(mu_t, sigma_t, grad_mu, grad_sigma, delta, beta_max)
            assert ((e.step.double() / ref - 1).abs() <= 1.2e-6).all(), (delta, beta_max)  # rtol + float32's cast
            # the KL reported in float32 cancels in r - 1 - log r for small steps (~1e-4 of a small
            # delta); the search itself runs in float64
            assert (e.kl <= delta * (1 + (1e-9 if dtype == torch.float64 else 1e-3))).all()
            # the bisection it replaced: ~25 (bracketing by 16x, then halving log(hi / lo) to 1e-6)
            assert e.iterations.double().median() <= 8 and (e.iterations <= 16).all(), (delta, beta_max)
            checked += int(e.binds.sum())
    assert checked > 0  # the bound did bind in many states, so the search itself was checked


def test_ngoac_line_search_grows_in_a_few_newton_steps_where_nothing_caps_beta():
    """beta_max = inf and Q_UCB concave in every direction: no PD limit, so the search grows beta
    until KL passes delta, or to BETA_CEILING where KL grows only like log(beta) / 2 and never gets
    there. Newton's long steps get there in a few iterations (the x16 growth took ~25), for the
    states where the bound binds and those that end at the ceiling alike."""
    from agents.exploration import BETA_CEILING

    g = gen(11)
    mu_t, sigma_t = torch.randn(64, 2, generator=g) * 0.3, torch.rand(64, 2, generator=g) * 0.5 + 0.1
    q_fn = quadratic(torch.tensor([3.0, 0.5]), torch.tensor([0.4, -0.2]))
    e = explore(
        mu_t,
        sigma_t,
        q_fn,
        ExplorationConfig("ngoac", delta=68.0, beta_max=math.inf, n_mc=64),
        noise=matched_noise(64, 64, 2),
    )
    at_ceiling = e.step >= BETA_CEILING
    assert at_ceiling.any() and e.binds.any() and torch.equal(at_ceiling, ~e.binds)
    assert (e.iterations <= 10).all(), int(e.iterations.max())
    assert (e.kl[e.binds] - 68.0).abs().max() < 1e-4 and (e.kl[at_ceiling] < 68.0).all()


def test_ngoac_kl_slope_is_the_derivative_of_kl_in_beta():
    """The Newton step's dKL/dbeta (closed form) agrees with autograd's."""
    from agents import exploration

    seen = {}
    real = exploration.line_search

    def spy(kl_and_slope, *args, **kwargs):
        seen["f"] = kl_and_slope
        return real(kl_and_slope, *args, **kwargs)

    mu_t, sigma_t = policy(8, 3)
    q_fn = lambda a: (-0.5 * (torch.tensor([4.0, 1.0, -0.5]) * (a - 0.3) ** 2).sum(-1),) * 2  # noqa: E731
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(exploration, "line_search", spy)
        explore(mu_t, sigma_t, q_fn, ExplorationConfig("ngoac", delta=0.5, n_mc=64), gen(2))
    beta = torch.full((8,), 0.05, requires_grad=True)
    kl, slope = seen["f"](beta)
    (auto,) = torch.autograd.grad(kl.sum(), beta)
    assert torch.allclose(slope, auto, rtol=1e-10) and (slope > 0).all()


def test_ngoac_line_search_iteration_cap():
    A, c = torch.tensor([40.0, 60.0]), torch.tensor([1.5, -1.0])
    mu_t, sigma_t = policy(6, 2)
    e = explore(mu_t, sigma_t, quadratic(A, c), ExplorationConfig("ngoac", delta=0.05, n_bs=3), gen(4))
    assert (e.iterations <= 3).all() and (e.kl <= 0.05 * (1 + 1e-9)).all()


# ----------------------------------------------------------------------------- OAC-RepTrick
def test_reptrick_gradient_agrees_with_the_analytic_one():
    A, c = torch.tensor([2.0, 5.0]), torch.tensor([0.4, -0.3])
    mu_t, sigma_t = policy(3, 2)
    n_mc, lr = 100_000, 0.01
    eps = torch.randn(n_mc, 3, 2, generator=gen(7))
    e = explore(mu_t, sigma_t, quadratic(A, c), ExplorationConfig("oac_reptrick", n_mc=n_mc, lr_explore=lr), noise=eps)
    # the reparameterized estimate, exactly
    grad_mu = (-A * (mu_t + sigma_t * eps - c)).mean(0)
    grad_sigma = (-A * (mu_t + sigma_t * eps - c) * eps).mean(0)
    assert torch.allclose(e.mu, mu_t + lr * grad_mu) and torch.allclose(e.sigma, sigma_t + lr * grad_sigma)
    # and the analytic gradient of E[Q] = -1/2 sum A ((mu - c)^2 + sigma^2), within MC error
    assert torch.allclose(e.mu, mu_t + lr * (-A * (mu_t - c)), atol=lr * 5 * (A * sigma_t).max() / math.sqrt(n_mc))
    assert torch.allclose(e.sigma, sigma_t + lr * (-A * sigma_t), atol=lr * 10 * A.max() / math.sqrt(n_mc))


def test_reptrick_lambda_has_no_effect_with_one_step_and_does_with_more():
    """Erratum 5: grad KL = 0 at pi_T, so one step from pi_T ignores lambda."""
    mu_t, sigma_t = policy(4, 2)

    def run(lam, steps):
        cfg = ExplorationConfig(
            "oac_reptrick", lambda_=lam, reptrick_steps=steps, n_mc=64, lr_explore=0.01, beta_ub=1.0
        )
        return explore(mu_t, sigma_t, toy_critics, cfg, gen(11))

    one_small, one_large = run(0.01, 1), run(5.0, 1)
    assert torch.equal(one_small.mu, one_large.mu) and torch.equal(one_small.sigma, one_large.sigma)
    many_small, many_large = run(0.01, 5), run(5.0, 5)
    assert not torch.allclose(many_small.mu, many_large.mu)
    assert (many_large.kl < many_small.kl).all()  # a larger penalty keeps pi_E nearer pi_T


def test_reptrick_multi_step_includes_the_kl_gradient():
    A, c = torch.tensor([2.0]), torch.tensor([1.0])
    mu_t, sigma_t = torch.zeros(1, 1), torch.full((1, 1), 0.5)
    lam, lr = 3.0, 0.05
    eps = torch.randn(2, 10, 1, 1, generator=gen(8))
    e = explore(
        mu_t,
        sigma_t,
        quadratic(A, c),
        ExplorationConfig("oac_reptrick", lambda_=lam, lr_explore=lr, n_mc=10, reptrick_steps=2),
        noise=eps,
    )
    mu, sigma = mu_t.clone(), sigma_t.clone()
    for k in range(2):  # by hand: reparameterized E[Q] gradient minus lambda times the KL gradient
        a = mu + sigma * eps[k]
        g_mu = (-A * (a - c)).mean(0) - lam * (mu - mu_t) / sigma_t**2
        g_sigma = (-A * (a - c) * eps[k]).mean(0) - lam * (sigma / sigma_t**2 - 1 / sigma)
        mu, sigma = mu + lr * g_mu, sigma + lr * g_sigma
    assert torch.allclose(e.mu, mu) and torch.allclose(e.sigma, sigma)


# ----------------------------------------------------------------------------- batching, seeds, errors
@pytest.mark.parametrize("strategy", ["oac", "ngoac", "oac_reptrick"])
def test_batched_equals_per_state(strategy):
    mu_t, sigma_t = policy(6, 3)
    cfg = ExplorationConfig(strategy, beta_ub=2.0, delta=0.7, n_mc=32, reptrick_steps=2, lr_explore=0.01)
    shape = (2, 32, 6, 3) if strategy == "oac_reptrick" else (32, 6, 3)
    noise = torch.randn(shape, generator=gen(12))
    batch = explore(mu_t, sigma_t, toy_critics, cfg, noise=noise)
    for i in range(6):
        one = explore(mu_t[i : i + 1], sigma_t[i : i + 1], toy_critics, cfg, noise=noise[..., i : i + 1, :])
        for name in ("mu", "sigma", "kl", "step"):
            assert torch.allclose(getattr(batch, name)[i : i + 1], getattr(one, name), rtol=1e-9, atol=1e-12), name


@pytest.mark.parametrize("strategy", ["ngoac", "oac_reptrick"])
def test_reproducible_by_seed(strategy):
    mu_t, sigma_t = policy()
    cfg = ExplorationConfig(strategy, beta_ub=1.0, delta=1.0, n_mc=16)
    a, b, c = (explore(mu_t, sigma_t, toy_critics, cfg, gen(s)) for s in (1, 1, 2))
    assert torch.equal(a.mu, b.mu) and torch.equal(a.sigma, b.sigma)
    assert not torch.equal(a.mu, c.mu)
    assert torch.equal(a.sample(gen(3)), b.sample(gen(3)))


def test_sample_is_tanh_of_the_gaussian():
    mu, sigma = torch.tensor([[0.5, -2.0]]), torch.tensor([[0.1, 0.3]])
    e = Exploration(mu, sigma, torch.zeros(1), torch.zeros(1), torch.zeros(1, dtype=torch.long))
    eps = torch.randn(1, 2, generator=gen(4))
    assert torch.allclose(e.sample(gen(4)), torch.tanh(mu + sigma * eps))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(strategy="ngoa"), "strategy"),
        (dict(strategy="oac", delta=0.0), "delta"),
        (dict(strategy="oac", delta=-1.0), "delta"),
        (dict(strategy="oac", delta=math.nan), "delta"),
        (dict(strategy="oac", delta=math.inf), "delta"),
        (dict(strategy="ngoac", delta=math.inf, beta_max=math.inf), "beta_max"),
        (dict(strategy="ngoac", beta_max=math.nan), "beta_max"),
        (dict(strategy="ngoac", n_mc=-3), "n_mc"),
        (dict(strategy="ngoac", n_bs=0), "n_bs"),
        (dict(strategy="oac", beta_ub=-1.0), "beta_ub"),
        (dict(strategy="oac_reptrick", lambda_=-0.1), "lambda_"),
    ],
)
def test_bad_config_raises_a_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ExplorationConfig(**kwargs)


def test_exploration_config_is_run_configs_exploration_fields():
    """One source: ExplorationConfig has RunConfig's exploration fields, their types and defaults,
    and RunConfig.exploration() carries a run's values over."""
    mine = {f.name: (f.type, f.default) for f in dataclasses.fields(ExplorationConfig)}
    runs = {f.name: (f.type, f.default) for f in dataclasses.fields(RunConfig) if f.name in EXPLORATION_FIELDS}
    assert mine == {"strategy": ("str", "sac"), **runs}
    cfg = preset("grid", "cartpole", algorithm="ngoac", delta=5.0, beta_ub=2.0, beta_max=math.inf)
    assert cfg.exploration() == ExplorationConfig("ngoac", **cfg.exploration_fields())
    assert (cfg.exploration().delta, cfg.exploration().n_mc, cfg.exploration().beta_max) == (5.0, 32, math.inf)
    with pytest.raises(ValueError, match="n_mc"):
        ExplorationConfig("ngoac", n_mc=2.5)  # RunConfig's types: an int field takes no float


@pytest.mark.parametrize("strategy", schema.STRATEGIES)
def test_every_strategy_of_the_one_list_explores(strategy):
    mu_t, sigma_t = policy(4, 2)
    e = explore(mu_t, sigma_t, toy_critics, ExplorationConfig(strategy, beta_ub=1.0, n_mc=8), gen(2))
    assert e.mu.shape == e.sigma.shape == (4, 2) and e.sample(gen(3)).abs().max() <= 1


def test_bad_inputs_raise_clear_errors():
    mu_t, sigma_t = policy(4, 2)
    cfg = ExplorationConfig("ngoac", n_mc=8)
    with pytest.raises(ValueError, match="must both be"):
        explore(mu_t, sigma_t[:, :1], toy_critics, cfg)
    with pytest.raises(ValueError, match="NaN"):
        explore(mu_t.clone().fill_(math.nan), sigma_t, toy_critics, cfg)
    with pytest.raises(ValueError, match="> 0"):
        explore(mu_t, -sigma_t, toy_critics, cfg)
    with pytest.raises(ValueError, match="q_fn returned shapes"):
        explore(mu_t, sigma_t, lambda a: (a.sum(-1).sum(0),) * 2, cfg)
    with pytest.raises(FloatingPointError, match="NaN"):
        explore(mu_t, sigma_t, lambda a: (a.sum(-1) * math.nan,) * 2, cfg)


def test_chunked_critic_evaluation_changes_nothing():
    a = torch.randn(50, 7, 3, generator=gen(13))
    whole = ucb_and_grad(toy_critics, a, 2.0, chunk_rows=10**9)
    chunked = ucb_and_grad(toy_critics, a, 2.0, chunk_rows=20)  # 2 samples x 7 states per chunk
    assert torch.equal(whole[0], chunked[0]) and torch.equal(whole[1], chunked[1])
