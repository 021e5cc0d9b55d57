"""Capped OAC's exploration policy, batched over states (no loop over states or samples)."""

import math

import torch
from torch import Tensor

from agents.exploration import Exploration, Noise, QFn, diagnostics, ucb_and_grad

# tanh(mu) is kept this far inside the bounds, so that atanh stays finite
EDGE = 1e-6


def explore(mu_t: Tensor, sigma_t: Tensor, q_fn: QFn, cfg, noise: Noise) -> Exploration:
    """OAC's shift along Sigma_T grad Q_UCB with KL delta, then each squashed action tanh(mu_E)
    clamped to within `cfg.cap` of tanh(mu_T); Sigma_E = Sigma_T. `binds`: the cap limited it."""
    if not cfg.cap > 0:
        raise ValueError(f"cap = {cfg.cap}: must be > 0")
    _, grad = ucb_and_grad(q_fn, mu_t.unsqueeze(0), cfg.beta_ub)
    grad = grad.squeeze(0)  # grad_a Q_UCB at a = mu_T, (N, d)
    var_t = sigma_t**2
    norm = torch.sqrt((grad * grad * var_t).sum(-1, keepdim=True))  # ||g||_Sigma_T
    step = torch.where(norm > 0, math.sqrt(2.0 * cfg.delta) / norm.clamp_min(1e-30), torch.zeros_like(norm))
    mu_oac = mu_t + step * var_t * grad  # eq. 3.8
    a_t = torch.tanh(mu_t)
    a_e = torch.minimum(torch.maximum(torch.tanh(mu_oac), a_t - cfg.cap), a_t + cfg.cap).clamp(-1 + EDGE, 1 - EDGE)
    mu_e = torch.where(a_e == torch.tanh(mu_oac), mu_oac, torch.atanh(a_e))  # OAC's own mean where the cap did not bind
    capped = (mu_e != mu_oac).any(-1)
    return diagnostics(mu_e, sigma_t, mu_t, sigma_t, step.squeeze(-1), 1, binds=capped)
