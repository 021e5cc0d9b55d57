"""The exploration strategies, batched over states: the five built-ins, and the dispatch that
runs a plug-in's (declared in agents.schema's registry, docs/strategies.md) by the same contract.

Every strategy takes the target policy pi_T as its pre-tanh diagonal Gaussian
(`mu_t`, `sigma_t`, both (N, d)) and a critic function `q_fn` that maps pre-tanh actions
of shape (S, N, d) (S samples for each of the N states) to the two critics' values
(Q1, Q2), each (S, N); the critics themselves are evaluated at tanh(a) inside `q_fn`.
It returns the exploration policy pi_E as another pre-tanh diagonal Gaussian plus
diagnostics, in an `Exploration` (`diagnostics` makes one and computes its KL), whose `sample()`
draws the actions in [-1, 1]. Its settings come in `cfg` (an ExplorationConfig: beta_ub, delta, ...,
and a plug-in's own parameters), its Monte-Carlo draws from `noise` (a Noise: `noise(shape)`).

    sac            pi_E = pi_T
    oac            eq. 3.8: mean shift along Sigma_T grad Q_UCB at mu_T, KL exactly delta
    ngoac          eq. 4.2/4.3: natural-gradient step with Stein's-lemma Hessian, and a
                   safeguarded line search on beta per state (Sigma PD, KL <= delta)
    oac_reptrick   eq. 5.2 / Alg. 4: SGD on E[Q_UCB] - lambda KL with the reparameterization trick
    sac_bangbang   eq. 5.3: the action bound nearest to a sample of pi_T (argmin, erratum 4)

Readings chosen where the thesis is ambiguous (see ../shared/thesis/README.md):
- NGOAC uses eq. 4.3 (grad_mu J = E[grad_a Q_UCB], grad_Sigma J = 1/2 E[Sigma^-1 (a-mu)
  grad_a Q_UCB^T]), not Algorithm 3's swapped labels (erratum 1). Sigma is diagonal, so
  only the diagonal of the Stein estimate is used. Both expectations are taken under
  pi_T: one natural-gradient step from the target policy, as in eq. 4.2.
- NGOAC's step beta starts at Algorithm 3's initial length beta_max (default 1): the
  line search returns the largest beta in (0, beta_max] that keeps Sigma positive
  definite and KL <= delta (found by safeguarded Newton steps on log KL in log beta).
- OAC-RepTrick optimizes (mu, sigma) (the standard deviation, not the variance), with
  sigma kept above 1e-3 sigma_T. With one step (the thesis's Alg. 4) lambda has no effect,
  since grad KL = 0 at pi_T (erratum 5); `reptrick_steps` > 1 makes lambda matter.
- SAC-Bang-Bang's pi_E is pi_T (KL 0); only its samples are projected onto the bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import torch
from torch import Tensor

from agents import schema
from agents.config import ExplorationConfig  # the strategy and its settings (RunConfig's exploration fields)

# pre-tanh actions (S, N, d) -> (Q1, Q2), each (S, N). A q_fn may also offer
# `ucb_and_grad(actions, beta_ub) -> (Q_UCB, its gradient)`, computed by hand (SAC.q_fn does).
QFn = Callable[[Tensor], tuple[Tensor, Tensor]]


@dataclass
class Exploration:
    """pi_E as a pre-tanh diagonal Gaussian, with per-state diagnostics."""

    mu: Tensor  # (N, d)
    sigma: Tensor  # (N, d)
    kl: Tensor  # (N,) KL(pi_E || pi_T)
    step: Tensor  # (N,) step length: OAC's multiplier of Sigma g, NGOAC's beta, RepTrick's lr * steps
    iterations: Tensor  # (N,) line-search iterations (NGOAC) or gradient steps (RepTrick)
    bang_bang: bool = False
    binds: Tensor | None = None  # (N,) bool: the KL bound limited the step (OAC: always; NGOAC: beta below its ceiling)

    def sample(self, generator: torch.Generator | None = None) -> Tensor:
        """Exploration actions in [-1, 1], (N, d)."""
        eps = torch.randn(self.mu.shape, generator=generator, device=self.mu.device, dtype=self.mu.dtype)
        action = torch.tanh(self.mu + self.sigma * eps)
        if self.bang_bang:  # eq. 5.3: argmin over {-1, 1} of (a - a_pi)^2
            action = torch.where(action >= 0, torch.ones_like(action), -torch.ones_like(action))
        return action


# ----------------------------------------------------------------------------- pieces
def confidence_bound(q1: Tensor, q2: Tensor, beta: float) -> Tensor:
    """mu_Q + beta sigma_Q of the twin critics (eq. 3.6 with beta_UB; SAC's target, eq. 3.9, with beta_LB)."""
    return 0.5 * (q1 + q2) + beta * 0.5 * (q1 - q2).abs()


q_ucb = confidence_bound  # Q_UCB(a) = confidence_bound(Q1(a), Q2(a), beta_UB), eq. 3.6


def gaussian_kl(mu: Tensor, sigma: Tensor, mu_t: Tensor, sigma_t: Tensor) -> Tensor:
    """KL(N(mu, sigma^2) || N(mu_t, sigma_t^2)) of diagonal Gaussians, summed over the last dim."""
    var_ratio = (sigma / sigma_t) ** 2
    return 0.5 * (var_ratio + ((mu - mu_t) / sigma_t) ** 2 - 1.0 - torch.log(var_ratio)).sum(-1)


# Rows (samples x states) of critic evaluations per chunk in `ucb_and_grad`: the critics'
# activations of one chunk (2 critics x rows x hidden floats) then stay in the CPU's caches;
# one pass over n_mc x num_envs rows at once (e.g. 51,200 at 512 envs) spills them to memory
# and the element-wise ops (ReLU and its backward, tanh) become memory-bound. Each sample's
# gradient depends on that sample alone, so chunking changes no result.
CHUNK_ROWS = 2048


def ucb_and_grad(q_fn: QFn, action: Tensor, beta_ub: float, chunk_rows: int | None = None) -> tuple[Tensor, Tensor]:
    """Q_UCB (S, N) and its gradient w.r.t. the pre-tanh action (S, N, d); no parameter grads.
    Evaluated in chunks of samples of about `chunk_rows` (default CHUNK_ROWS) rows."""
    per_chunk = max(1, (chunk_rows or CHUNK_ROWS) // max(1, action.shape[1]))
    if action.shape[0] <= per_chunk:
        return _ucb_and_grad(q_fn, action, beta_ub)
    parts = [_ucb_and_grad(q_fn, a, beta_ub) for a in action.split(per_chunk, dim=0)]
    return torch.cat([u for u, _ in parts]), torch.cat([g for _, g in parts])


def _ucb_and_grad(q_fn: QFn, action: Tensor, beta_ub: float) -> tuple[Tensor, Tensor]:
    by_hand = getattr(q_fn, "ucb_and_grad", None)  # SAC's critics: the same gradient without autograd
    if by_hand is not None:
        ucb, grad = by_hand(action, beta_ub)
        if ucb.shape != action.shape[:-1] or grad.shape != action.shape:
            raise ValueError(
                f"q_fn.ucb_and_grad returned shapes {tuple(ucb.shape)}, {tuple(grad.shape)} for actions "
                f"{tuple(action.shape)}"
            )
        return ucb, grad
    with torch.enable_grad():
        a = action.detach().requires_grad_(True)
        ucb = q_ucb(*_checked(q_fn(a), a), beta_ub)
        if not ucb.requires_grad:  # a critic that ignores the action
            return ucb.detach(), torch.zeros_like(a)
        (grad,) = torch.autograd.grad(ucb.sum(), a, materialize_grads=True)
    return ucb.detach(), grad


def _checked(q: tuple[Tensor, Tensor], a: Tensor) -> tuple[Tensor, Tensor]:
    q1, q2 = q
    if q1.shape != a.shape[:-1] or q2.shape != a.shape[:-1]:
        raise ValueError(
            f"q_fn returned shapes {tuple(q1.shape)}, {tuple(q2.shape)} for actions "
            f"{tuple(a.shape)}; expected {tuple(a.shape[:-1])} each"
        )
    return q1, q2


def _check_policy(mu_t: Tensor, sigma_t: Tensor) -> None:
    if mu_t.ndim != 2 or mu_t.shape != sigma_t.shape:
        raise ValueError(f"mu_t and sigma_t must both be (N, d); got {tuple(mu_t.shape)} and {tuple(sigma_t.shape)}")
    if not (torch.isfinite(mu_t).all() and torch.isfinite(sigma_t).all()):
        raise ValueError("mu_t or sigma_t holds NaN or inf")
    if not (sigma_t > 0).all():
        raise ValueError("sigma_t must be > 0 everywhere")


def diagnostics(
    mu: Tensor,
    sigma: Tensor,
    mu_t: Tensor,
    sigma_t: Tensor,
    step: Tensor | float,
    iterations: Tensor | int,
    bang_bang: bool = False,
    binds: Tensor | bool = False,
) -> Exploration:
    """pi_E = N(mu, sigma^2) with the diagnostics the analysis reads, each (N,) (a number is taken
    for every state): KL(pi_E || pi_T) computed here, the step length, the iterations and whether
    the KL bound limited the step (`binds`). What a plug-in strategy returns (docs/strategies.md)."""
    n = mu.shape[0]
    step = torch.as_tensor(step, dtype=mu.dtype, device=mu.device).expand(n).clone()
    iterations = torch.as_tensor(iterations, dtype=torch.long, device=mu.device).expand(n).clone()
    binds = torch.as_tensor(binds, dtype=torch.bool, device=mu.device).expand(n).clone()
    return Exploration(mu, sigma, gaussian_kl(mu, sigma, mu_t, sigma_t), step, iterations, bang_bang, binds)


class Noise:
    """Standard-normal draws for the Monte-Carlo estimates: from a generator, or handed out
    in order from a given tensor whose leading dimension counts the draws."""

    def __init__(self, like: Tensor, generator: torch.Generator | None, given: Tensor | None = None):
        self.like, self.generator, self.given, self.used = like, generator, given, 0

    def __call__(self, shape: tuple[int, ...]) -> Tensor:
        if self.given is None:
            return torch.randn(shape, generator=self.generator, device=self.like.device, dtype=self.like.dtype)
        if tuple(self.given.shape) == shape:  # one draw (NGOAC)
            return self.given.to(self.like)
        if tuple(self.given.shape[1:]) == shape and self.used < self.given.shape[0]:  # one per step (RepTrick)
            self.used += 1
            return self.given[self.used - 1].to(self.like)
        raise ValueError(f"noise of shape {tuple(self.given.shape)} does not fit draws of shape {shape}")


# The contract of a strategy, built-in or plug-in (docs/strategies.md, "Your own strategy"):
# (mu_t, sigma_t, q_fn, cfg, noise) -> Exploration, batched over the N states.
StrategyFn = Callable[[Tensor, Tensor, QFn, ExplorationConfig, Noise], Exploration]


# ----------------------------------------------------------------------------- strategies
def sac(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg: ExplorationConfig, noise: Noise) -> Exploration:
    return diagnostics(mu_t, sigma_t, mu_t, sigma_t, 0.0, 0)


def sac_bangbang(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg: ExplorationConfig, noise: Noise) -> Exploration:
    return diagnostics(mu_t, sigma_t, mu_t, sigma_t, 0.0, 0, bang_bang=True)


def oac(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg: ExplorationConfig, noise: Noise) -> Exploration:
    _, grad = ucb_and_grad(q_fn, mu_t.unsqueeze(0), cfg.beta_ub)
    grad = grad.squeeze(0)  # grad_a Q_UCB at a = mu_T
    var_t = sigma_t**2
    norm = torch.sqrt((grad * grad * var_t).sum(-1, keepdim=True))  # ||g||_Sigma_T
    step = torch.where(norm > 0, math.sqrt(2.0 * cfg.delta) / norm.clamp_min(1e-30), torch.zeros_like(norm))
    mu_e = mu_t + step * var_t * grad  # eq. 3.8; Sigma_E = Sigma_T
    return diagnostics(mu_e, sigma_t, mu_t, sigma_t, step.squeeze(-1), 1, binds=(norm > 0).squeeze(-1))


def natural_gradient(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, beta_ub: float, eps: Tensor) -> tuple[Tensor, Tensor]:
    """Monte-Carlo estimates under pi_T of grad_mu J and the diagonal of grad_Sigma J (eq. 4.3),
    from the standard-normal draws `eps` (n_mc, N, d)."""
    _, grad = ucb_and_grad(q_fn, mu_t + sigma_t * eps, beta_ub)
    grad_mu = grad.mean(0)  # E[grad_a Q_UCB]
    grad_sigma = 0.5 * (eps / sigma_t * grad).mean(0)  # 1/2 E[Sigma^-1 (a - mu) grad_a Q_UCB^T], diagonal
    return grad_mu, grad_sigma


def ngoac(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg: ExplorationConfig, noise: Noise) -> Exploration:
    grad_mu, grad_sigma = natural_gradient(mu_t, sigma_t, q_fn, cfg.beta_ub, noise((cfg.n_mc, *mu_t.shape)))
    prec_t = sigma_t**-2

    def policy(beta: Tensor) -> tuple[Tensor, Tensor]:  # eq. 4.2, beta (N, 1): Sigma first, then mu with the new Sigma
        prec = prec_t - 2.0 * beta * grad_sigma
        return mu_t + beta * grad_mu / prec, prec.rsqrt()

    # The search runs in float64 whatever the networks' dtype: in float32 KL's r - 1 - log r
    # cancels for small steps (~1e-4 of a small delta), which no search can see through; the
    # tensors are (N, d), a few dozen element-wise ops an iteration.
    prec64, g_mu64, g_sigma64 = (t.double() for t in (prec_t, grad_mu, grad_sigma))

    def kl_and_slope(beta: Tensor) -> tuple[Tensor, Tensor]:
        """KL(pi_E(beta) || pi_T) and dKL/dbeta, both (N,). With P = Sigma_T^-1 - 2 beta grad_Sigma J
        (per dimension), dKL/dbeta = sum 2 beta grad_Sigma^2 / P^2 + beta grad_mu^2 Sigma_T^-2 / P^3,
        which is >= 0 where Sigma is PD: KL grows with beta, so the feasible betas are an interval."""
        b = beta.unsqueeze(-1)
        prec = prec64 - 2.0 * b * g_sigma64
        shift = b * g_mu64 / prec  # mu_E - mu_T
        # r - 1 - log r with r = Sigma_T^-1 / P (eq. in gaussian_kl), without its cancellations: r - 1
        # from the step itself, log r by log1p near r = 1 and from the precisions far from it
        excess = 2.0 * b * g_sigma64 / prec  # r - 1
        log_r = torch.where(excess.abs() < 0.5, torch.log1p(excess), torch.log(prec64) - torch.log(prec))
        kl = 0.5 * (excess - log_r + prec64 * shift**2).sum(-1)
        slope = (2.0 * b * g_sigma64**2 / prec**2 + b * g_mu64**2 * prec64**2 / prec**3).sum(-1)
        return kl, slope

    beta, iterations, binds = line_search(kl_and_slope, prec64, g_sigma64, cfg)
    beta = beta.to(mu_t.dtype)
    mu_e, sigma_e = policy(beta.unsqueeze(-1))
    return diagnostics(mu_e, sigma_e, mu_t, sigma_t, beta, iterations, binds=binds)


# The largest NGOAC step the line search tries when beta_max = inf: far beyond any step that
# changes pi_E in float32 (Sigma^-1 = Sigma_T^-1 + 2 beta |grad_Sigma J| ~ 1e30: sigma ~ 1e-15
# sigma_T, the mean at the Newton point), and far below float32's overflow (3.4e38).
BETA_CEILING = 1e30

# delta = inf (no trust region): where Q_UCB is convex it has no maximum, and a step up to
# the PD limit widens Sigma_E without end (sigma_E -> inf as beta -> beta_PD; at 1 - 1e-6 of
# it, 1000 sigma_T and pre-tanh means of ~1e6). With no KL bound to stop it, the step stops
# at this share of the PD limit: Sigma_E^-1 >= Sigma_T^-1 / 2 there, sigma_E <= sqrt(2) sigma_T.
PD_SHARE_WITHOUT_BOUND = 0.5

# The factor a safeguarded step falls back on: the bracket [0, hi] shrinks hi by it, an
# unbounded search grows by it, where the Newton step is not finite.
FALLBACK_FACTOR = 16.0


def line_search(
    kl_and_slope: Callable[[Tensor], tuple[Tensor, Tensor]],
    prec_t: Tensor,
    grad_sigma: Tensor,
    cfg: ExplorationConfig,
    rtol: float = 1e-6,
) -> tuple[Tensor, Tensor, Tensor]:
    """Per state, the largest beta in (0, beta_max] with Sigma PD (with delta = inf: at most
    PD_SHARE_WITHOUT_BOUND of the PD limit) and KL <= delta, to a relative tolerance `rtol`
    (a feasible lo and an infeasible hi with hi <= lo (1 + rtol)); the line-search iterations
    (evaluations of KL); and whether the KL bound limited beta (`binds`: beta stopped below
    min(beta_max, the PD limit)).

    All states at once. KL grows with beta (kl_and_slope's dKL/dbeta >= 0), and log KL is
    close to linear in log beta (KL ~ beta^2 for small steps, ~ log beta / 2 per concave
    dimension for large ones), so each iteration takes a Newton step on log KL(log beta) =
    log delta from the last point evaluated, safeguarded: a step that leaves the bracket
    [lo, hi] (lo feasible, 0 at first; hi infeasible) or is not finite is replaced by the
    geometric midpoint (hi / FALLBACK_FACTOR while lo = 0), and a step shorter than rtol / 2
    is lengthened to rtol / 2, so that the last one crosses the root and closes the bracket
    (where it does not cross, KL's rounding misled it, and the next step bisects). This needs
    ~3 to 6 iterations where the geometric bisection it replaced needed ~25.

    A state with no finite ceiling (beta_max = inf and Q_UCB concave in every direction, so
    Sigma stays PD for any beta) has no hi at first: its Newton steps go up (at least by
    rtol / 2, FALLBACK_FACTOR where not finite) until KL > delta. KL grows without limit
    there (Sigma -> 0), but only like log(beta) / 2 per dimension, so a large delta may need
    a beta beyond float range: the steps stop at BETA_CEILING, where pi_E already is the
    Newton step to the maximum of Q_UCB with Sigma ~ 0, and a state still feasible there
    keeps beta = BETA_CEILING (the bound does not bind). At most n_bs iterations; states
    that converge stop early, and the loop ends when all have.

    Public, apart from `ngoac`, as a unit worth testing on its own: tests/test_exploration.py
    spies on it for the KL and dKL/dbeta it is handed, and checks the slope against autograd."""
    # Sigma^-1 = Sigma_T^-1 - 2 beta grad_sigma stays PD for beta below this bound (eq. 4.2)
    ratio = torch.where(grad_sigma > 0, prec_t / (2.0 * grad_sigma.clamp_min(1e-30)), torch.full_like(prec_t, math.inf))
    beta_pd = ratio.min(-1).values
    hi = torch.clamp(beta_pd * (PD_SHARE_WITHOUT_BOUND if math.isinf(cfg.delta) else 1.0 - 1e-6), max=cfg.beta_max)
    has_pd = torch.isfinite(beta_pd)

    def to_y(beta: Tensor) -> Tensor:  # log(beta / (1 - beta / beta_PD)), or log beta without a PD limit
        return torch.log(beta) - torch.where(has_pd, torch.log1p(-beta / beta_pd), torch.zeros_like(beta))

    def from_y(y: Tensor) -> Tensor:
        return torch.where(has_pd, beta_pd * torch.sigmoid(y - torch.log(beta_pd)), torch.exp(y))

    unbounded = torch.isinf(hi)  # no infeasible point known yet: the search grows
    x = torch.where(unbounded, torch.ones_like(hi), hi)  # the first point evaluated
    kl, slope = kl_and_slope(x)
    feasible = kl <= cfg.delta
    lo = torch.where(feasible, x, torch.zeros_like(x))
    hi = torch.where(unbounded & feasible, torch.full_like(hi, math.inf), x)
    iterations = torch.ones_like(x, dtype=torch.long)
    ceiling = torch.full_like(x, BETA_CEILING)
    done = feasible & ~unbounded  # the ceiling itself keeps KL <= delta
    binds = ~done
    active = ~done
    bisect = torch.zeros_like(done)  # the next step bisects (the last Newton step stalled)
    # the lengths in y (below) of the last two steps: a Newton step longer than half of the one
    # before the last does not converge fast enough (Numerical Recipes' rtsafe rule), and bisects
    step_1 = step_2 = torch.full_like(x, math.inf)
    log_delta = math.log(cfg.delta) if cfg.delta > 0 else -math.inf
    for _ in range(cfg.n_bs - 1):
        if not bool(active.any()):
            break
        # Newton on log KL = log delta in y = log(beta / (1 - beta / beta_PD)) (log beta without a
        # PD limit): log KL is close to linear in y at both ends, KL ~ beta^2 for small steps and
        # KL ~ (beta_PD - beta)^-2 at the PD limit, where a step in log beta crawls
        dy_dbeta = 1.0 / x + torch.where(has_pd, 1.0 / (beta_pd - x), torch.zeros_like(x))
        newton_step = -(torch.log(kl) - log_delta) / (slope / kl / dy_dbeta)
        up = kl <= cfg.delta
        # at least rtol / 2, so that a step that converged crosses the root and closes the bracket
        nudged = newton_step.abs() < 0.5 * rtol
        newton_step = torch.where(nudged, torch.where(up, 0.5 * rtol, -0.5 * rtol), newton_step)
        newton = from_y(to_y(x) + newton_step)
        growing = torch.isinf(hi)
        newton = torch.where(growing, torch.minimum(newton, ceiling), newton)
        fallback = torch.where(
            growing, x * FALLBACK_FACTOR, torch.where(lo > 0, torch.sqrt(lo * hi), hi / FALLBACK_FACTOR)
        )
        # (the rtsafe rule holds inside a bracket: while growing, a long step only finds hi sooner)
        slow = (newton_step.abs() > 0.5 * step_2) & ~growing
        use_newton = torch.isfinite(newton) & (newton > lo) & (newton < hi) & ~bisect & ~slow
        c = torch.where(use_newton, newton, fallback)
        c = torch.where(growing, torch.minimum(c, ceiling), c)
        kl_c, slope_c = kl_and_slope(c)
        ok = kl_c <= cfg.delta
        # a Newton step that thought the root within rtol / 2 and did not cross it: KL's rounding
        # misleads the steps there, so the next one bisects
        bisect = use_newton & nudged & (ok == up)
        lo = torch.where(active & ok, c, lo)
        hi = torch.where(active & ~ok, c, hi)
        step_2 = torch.where(active, step_1, step_2)
        step_1 = torch.where(active, (to_y(c) - to_y(x)).abs(), step_1)
        x = torch.where(active, c, x)
        kl = torch.where(active, kl_c, kl)
        slope = torch.where(active, slope_c, slope)
        iterations = iterations + active.long()
        at_ceiling = active & growing & ok & (c >= BETA_CEILING)  # feasible at the float ceiling: stop there
        binds = binds & ~at_ceiling
        active = active & ~at_ceiling & ~((lo > 0) & (hi <= lo * (1.0 + rtol)))
    return lo, iterations, binds


def oac_reptrick(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg: ExplorationConfig, noise: Noise) -> Exploration:
    mu, sigma = mu_t, sigma_t
    sigma_floor = 1e-3 * sigma_t
    for _ in range(cfg.reptrick_steps):  # gradient steps (Alg. 4 takes one)
        eps = noise((cfg.n_mc, *mu_t.shape))
        # the gradient of E[Q_UCB(mu + sigma eps)] (eq. 5.2, reparameterization) from the samples'
        # action gradients: d/dmu = E[grad_a Q_UCB], d/dsigma = E[grad_a Q_UCB * eps]
        _, grad = ucb_and_grad(q_fn, mu + sigma * eps, cfg.beta_ub)
        g_mu, g_sigma = grad.mean(0), (grad * eps).mean(0)
        if cfg.lambda_ != 0:  # minus lambda grad KL (zero at pi_T: erratum 5)
            with torch.enable_grad():
                mu_, sigma_ = mu.detach().requires_grad_(True), sigma.detach().requires_grad_(True)
                k_mu, k_sigma = torch.autograd.grad(gaussian_kl(mu_, sigma_, mu_t, sigma_t).sum(), (mu_, sigma_))
            g_mu, g_sigma = g_mu - cfg.lambda_ * k_mu, g_sigma - cfg.lambda_ * k_sigma
        mu = mu.detach() + cfg.lr_explore * g_mu
        sigma = torch.maximum(sigma.detach() + cfg.lr_explore * g_sigma, sigma_floor)
    return diagnostics(mu, sigma, mu_t, sigma_t, cfg.lr_explore * cfg.reptrick_steps, cfg.reptrick_steps)


# ----------------------------------------------------------------------------- dispatch
# A strategy's function, imported once from its "module:function" (agents.schema's registry holds
# the built-ins' and the plug-ins' declarations: one table), and the plug-ins whose first result
# was checked in this process.
_FUNCTIONS: dict[schema.Strategy, StrategyFn] = {}
_CHECKED: set[schema.Strategy] = set()


def strategy_function(name: str) -> StrategyFn:
    """The function that computes pi_E for the strategy called `name`; a plug-in whose function
    cannot be found or imported is a StrategyError naming it."""
    found = schema.find_strategy(name)
    if found is None:
        raise schema.StrategyError(f"unknown strategy {name!r}; choose one of {', '.join(schema.strategy_names())}")
    if found not in _FUNCTIONS:
        fn = found.explore
        if fn is None and found.source:  # a recorded declaration (analysis registered it): load the real one
            found = schema.load_strategy(found.source)
            fn = found.explore
        if isinstance(fn, str):
            fn = schema.import_ref(fn, f"{_who(found)}, its explore")
        if not callable(fn):
            raise schema.StrategyError(f"{_who(found)}: its explore {fn!r} is not a function")
        _FUNCTIONS[found] = fn
    return _FUNCTIONS[found]


def _who(strategy: schema.Strategy) -> str:
    return f"strategy {strategy.name!r}" + (f" ({strategy.source})" if strategy.source else "")


def _plugin(
    strategy: schema.Strategy, fn: StrategyFn, mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg, noise: Noise
) -> Exploration:
    """A plug-in's pi_E: any exception it raises names it, and its first result is checked."""
    try:
        result = fn(mu_t, sigma_t, q_fn, cfg, noise)
    except Exception as e:
        raise schema.StrategyError(f"{_who(strategy)} raised {type(e).__name__}: {e}") from e
    if strategy not in _CHECKED:
        _check_result(result, mu_t, _who(strategy))
        _CHECKED.add(strategy)
    return result


def _check_result(e: Any, mu_t: Tensor, who: str) -> None:
    """The Exploration contract, checked once (a few whole-tensor ops, not a loop over states):
    mu and sigma (N, d) like mu_t, finite, sigma > 0; kl, step, iterations, binds (N,), finite."""
    n, d = mu_t.shape
    if not isinstance(e, Exploration):
        raise schema.StrategyError(f"{who}: returned {type(e).__name__}, expected an agents.exploration.Exploration")
    expected = {"mu": (n, d), "sigma": (n, d), "kl": (n,), "step": (n,), "iterations": (n,), "binds": (n,)}
    for name, shape in expected.items():
        value = getattr(e, name)
        if not isinstance(value, Tensor) or tuple(value.shape) != shape:
            got = tuple(value.shape) if isinstance(value, Tensor) else type(value).__name__
            raise schema.StrategyError(f"{who}: returned {name} of shape {got}, expected {shape} (N states, d dims)")
        if name != "binds" and not bool(torch.isfinite(value).all()):
            raise schema.StrategyError(f"{who}: returned {name} with NaN or inf (from a finite pi_T)")
    if not bool((e.sigma > 0).all()):
        raise schema.StrategyError(f"{who}: returned sigma <= 0")


def explore(
    mu_t: Tensor,
    sigma_t: Tensor,
    q_fn: QFn,
    cfg: ExplorationConfig,
    generator: torch.Generator | None = None,
    noise: Tensor | None = None,
) -> Exploration:
    """The exploration policy of `cfg.strategy` for the target policy (mu_t, sigma_t).

    Monte-Carlo draws come from `generator`, or from `noise` if given (common random
    numbers): standard-normal draws of shape (n_mc, N, d) for NGOAC and
    (reptrick_steps, n_mc, N, d) for OAC-RepTrick."""
    _check_policy(mu_t, sigma_t)
    fn, noise_ = strategy_function(cfg.strategy), Noise(mu_t, generator, noise)
    if cfg.plugin is None:  # a built-in: trusted, and checked by its tests
        result = fn(mu_t, sigma_t, q_fn, cfg, noise_)
    else:
        result = _plugin(cfg.plugin, fn, mu_t, sigma_t, q_fn, cfg, noise_)
    if not (torch.isfinite(result.mu).all() and torch.isfinite(result.sigma).all()):
        raise FloatingPointError(f"{cfg.strategy}: the exploration policy is not finite (do the critics return NaN?)")
    return result
