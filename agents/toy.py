"""The 1-D toy example of Figures 3.1, 4.1 to 4.4 and 5.1: OAC, NGOAC and OAC-RepTrick
on two synthetic critics for delta in {0.1, 1, 10, 100, 1000}.

The critics, over the squashed action x = tanh(a) in [-1, 1]:
    Q1(x) = c (-x^2) + c/3 (x + 1),   Q2(x) = c (-x^2) - c/3 (x + 1),   c = 100,
so mu_Q = -c x^2 peaks at the target policy's mean x = 0, and their disagreement
sigma_Q = c/3 (x + 1) grows to the right: with beta_UB = 3, Q_UCB = c (1 + x - x^2) has its
maximum at x = 0.5, an optimistic region away from pi_T = N(0, 0.3^2) (pre-tanh).

OAC-RepTrick has no KL bound (lambda is a soft penalty, eq. 5.2): it is run once, with
lambda = 1 and enough SGD steps to converge (300, lr 0.002, which is stable for this
curvature), and shown in every delta panel as the same policy.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from agents.exploration import ExplorationConfig, explore, q_ucb
from agents.schema import BOUND_THRESHOLD, write_json

DELTAS = (0.1, 1.0, 10.0, 100.0, 1000.0)
STRATEGIES = ("oac", "ngoac", "oac_reptrick")
SCALE = 100.0
BETA_UB = 3.0
MU_T, SIGMA_T = 0.0, 0.3
REPTRICK = dict(lambda_=1.0, lr_explore=0.002, reptrick_steps=300)
LABELS = {"oac": "OAC", "ngoac": "NGOAC", "oac_reptrick": "OAC-RepTrick"}
COLORS = {"oac": "tab:red", "ngoac": "tab:blue", "oac_reptrick": "tab:green", "target": "black"}


def critics(a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(Q1, Q2) at pre-tanh actions a (..., 1), evaluated at tanh(a)."""
    x = torch.tanh(a[..., 0])
    mean, spread = -SCALE * x**2, SCALE / 3 * (x + 1)
    return mean + spread, mean - spread


def expected_ucb(mu: float, sigma: float, beta_ub: float, nodes: int = 200) -> float:
    """E[Q_UCB(tanh(a))] under a ~ N(mu, sigma^2), by Gauss-Hermite quadrature."""
    z, w = np.polynomial.hermite_e.hermegauss(nodes)
    a = torch.as_tensor(mu + sigma * z, dtype=torch.float64)[:, None]
    return float((q_ucb(*critics(a), beta_ub).numpy() * w).sum() / w.sum())


def bound_fraction(mu: float, sigma: float) -> float:
    """P(|tanh(a)| > 0.95) for a ~ N(mu, sigma^2), in closed form."""
    edge = math.atanh(BOUND_THRESHOLD)
    cdf = lambda v: 0.5 * (1 + math.erf((v - mu) / (sigma * math.sqrt(2))))  # noqa: E731
    return (1 - cdf(edge)) + cdf(-edge)


def solve(beta_ub: float = BETA_UB, seed: int = 0, n_mc: int = 1000) -> list[dict]:
    """One row per (strategy, delta): the exploration policy and what it achieves."""
    mu_t = torch.full((1, 1), MU_T, dtype=torch.float64)
    sigma_t = torch.full((1, 1), SIGMA_T, dtype=torch.float64)
    rows = []
    for strategy in STRATEGIES:
        for delta in DELTAS:
            extra = REPTRICK if strategy == "oac_reptrick" else {}
            cfg = ExplorationConfig(strategy, beta_ub=beta_ub, delta=delta, n_mc=n_mc, **extra)
            e = explore(mu_t, sigma_t, critics, cfg, torch.Generator().manual_seed(seed))
            mu, sigma = float(e.mu), float(e.sigma)
            rows.append(
                dict(
                    strategy=strategy,
                    delta=delta,
                    mu_E=mu,
                    sigma_E=sigma,
                    tanh_mu_E=math.tanh(mu),
                    kl=float(e.kl),
                    expected_q_ucb=expected_ucb(mu, sigma, beta_ub),
                    bound_fraction=bound_fraction(mu, sigma),
                    step=float(e.step),
                    iterations=int(e.iterations),
                )
            )
    return rows


def _density(a: np.ndarray, mu: float, sigma: float) -> np.ndarray:
    return np.exp(-0.5 * ((a - mu) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))


def plot(rows: list[dict], beta_ub: float, out: Path, space: str) -> list[Path]:
    """One panel per delta: Q1, Q2, Q_UCB and the policies, in raw (pre-tanh) or tanh space."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(DELTAS), figsize=(4.2 * len(DELTAS), 3.8), sharey=True)
    rng = np.random.default_rng(0)
    for ax, delta in zip(axes, DELTAS):
        here = [r for r in rows if r["delta"] == delta]
        policies = [("target", MU_T, SIGMA_T)] + [(r["strategy"], r["mu_E"], r["sigma_E"]) for r in here]
        if space == "raw":
            hi = max(3.0, max(m + 3 * s for _, m, s in policies))
            grid = np.linspace(-3.0, hi, 800)
            x_label = "pre-tanh action a"
        else:
            grid = np.linspace(-0.999, 0.999, 800)
            x_label = "action tanh(a)"
        a = torch.as_tensor(np.arctanh(grid) if space == "tanh" else grid)[:, None]
        q1, q2 = critics(a)
        ax.plot(grid, q1, color="0.6", lw=1, ls="--", label="$Q_1$")
        ax.plot(grid, q2, color="0.6", lw=1, ls=":", label="$Q_2$")
        ax.plot(grid, q_ucb(q1, q2, beta_ub), color="tab:purple", lw=2, label=r"$Q_{UCB}$")
        ax.set_title(f"δ = {delta:g}")
        ax.set_xlabel(x_label)
        dens = ax.twinx()
        for name, m, s in policies:
            label = "π_T" if name == "target" else f"π_E {LABELS[name]}"
            style = dict(color=COLORS[name], lw=1.6 if name != "target" else 1.2, label=label)
            if space == "raw":
                dens.plot(grid, _density(grid, m, s), **style)
            else:  # the squashed policy: a histogram of tanh samples shows the mass at the bounds
                samples = np.tanh(m + s * rng.standard_normal(20000))
                dens.hist(samples, bins=np.linspace(-1, 1, 81), density=True, histtype="step", **style)
        dens.set_yticks([])
        dens.set_ylim(bottom=0)
        if delta == DELTAS[0]:
            ax.set_ylabel("Q value")
            h1, l1 = ax.get_legend_handles_labels()
            h2, l2 = dens.get_legend_handles_labels()
    fig.legend(h1 + h2, l1 + l2, loc="lower center", ncol=len(l1 + l2), frameon=False)
    fig.suptitle(
        f"Toy example, β_UB = {beta_ub:g}: exploration policies in {'raw (pre-tanh)' if space == 'raw' else 'tanh'}"
        " action space (policy densities on a free scale)",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    paths = [out / f"toy_{space}.png", out / f"toy_{space}.pdf"]
    for p in paths:
        fig.savefig(p, dpi=110)
    plt.close(fig)
    return paths


def run_toy(out: Path, beta_ub: float = BETA_UB, seed: int = 0) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = solve(beta_ub, seed)
    import pandas as pd

    table = pd.DataFrame(rows)
    csv = out / "toy.csv"
    table.to_csv(csv, index=False, float_format="%.6g")
    write_json(
        out / "toy.json",
        {"beta_ub": beta_ub, "seed": seed, "mu_T": MU_T, "sigma_T": SIGMA_T, "reptrick": REPTRICK, "rows": rows},
    )
    return [csv, out / "toy.json"] + plot(rows, beta_ub, out, "raw") + plot(rows, beta_ub, out, "tanh")
