"""Benchmark 8: NGOAC's line search, the safeguarded Newton steps against the geometric bisection
they replaced (issue 18, item 7), side by side in one process.

The critics and states are a learner's, not random ones: a short NGOAC run at the `grid`
preset on Cartpole (--epochs, beta_UB 4 and 64, delta 10) gives each beta_UB its trained actor
and critics, and rolling its policy out in 32 environments gives the states. At each
(beta_UB, delta) both versions of agents/exploration.py (this tree's and the one at
--baseline) compute the exploration policy of the same states with the same Monte-Carlo
draws: the line-search iterations (mean and max over the states whose step the KL bound
limited), the milliseconds per vectorized step (interleaved round by round, 1 thread), and
the largest relative difference between the two betas (both searches stop at a relative
tolerance of 1e-6).

    .venv/bin/python tests/benchmarks/bench_ngoac_step.py [--baseline e02ea33] [--epochs 200] [--markdown FILE]
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import _common  # noqa: F401
import torch

from _common import emit, interleaved, machine, parser, table, timed
from bench_before_after import baseline_module

BETA_UBS = (4.0, 64.0)
BETA_MAXES = {4.0: (1.0,), 64.0: (1.0, float("inf"))}  # the cap lifted: the bound binds far more often
DELTAS = (0.1, 1.0, 10.0, 100.0, 1000.0)
NUM_ENVS, N_MC = 32, 32  # the grid preset's


def learner(beta_ub: float, epochs: int, out: Path):
    """A short NGOAC run's actor and critics, and 32 states its policy visits."""
    from agents.config import preset
    from agents.envs import make_env
    from agents.policy import load_policy
    from agents.train import train

    cfg = preset("grid", "cartpole", algorithm="ngoac", beta_ub=beta_ub, delta=10.0, epochs=epochs, eval_interval=50)
    train(cfg, out / f"beta-ub-{beta_ub:g}", progress=False)
    policy = load_policy(out / f"beta-ub-{beta_ub:g}")
    env = make_env("cartpole", NUM_ENVS, seed=1)
    obs = env.reset()
    for _ in range(60):  # into the episodes, where the policy balances
        obs = env.step(policy.act(obs)).obs
    return policy.sac, torch.as_tensor(obs, dtype=torch.float32)


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--baseline", default="e02ea33", help="the revision whose line search is compared")
    p.add_argument("--epochs", type=int, default=200, help="epochs of the runs whose critics are used")
    p.add_argument("--rounds", type=int, default=7)
    args = p.parse_args()
    if args.quick:
        args.rounds, args.epochs = 2, 20
    torch.set_num_threads(1)
    from agents import exploration as this_tree
    from agents.config import ExplorationConfig

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        before = baseline_module(args.baseline, "agents/exploration.py", f"exploration_{args.baseline}", Path(tmp))
        versions = {"before": before, "after": this_tree}
        for beta_ub in BETA_UBS:
            sac, obs = learner(beta_ub, args.epochs, Path(tmp))
            with torch.no_grad():
                mu, sigma = sac.policy(obs)
            q = sac.q_fn(obs)
            noise = torch.randn(N_MC, *mu.shape, generator=torch.Generator().manual_seed(0))
            for beta_max, delta in ((m, d) for m in BETA_MAXES[beta_ub] for d in DELTAS):
                fields = dict(beta_ub=beta_ub, delta=delta, n_mc=N_MC, beta_max=beta_max)
                result = {
                    v: ex.explore(mu, sigma, q, ex.ExplorationConfig("ngoac", **fields), noise=noise)
                    for v, ex in versions.items()
                }
                binds = result["after"].binds
                times = interleaved(
                    {
                        v: timed(
                            lambda ex=ex: [
                                ex.explore(mu, sigma, q, ExplorationConfig("ngoac", **fields), noise=noise)
                                for _ in range(20)
                            ],
                            20,
                        )
                        for v, ex in versions.items()
                    },
                    args.rounds,
                )
                its = {v: r.iterations[binds].double() for v, r in result.items()}
                agree = (result["after"].step[binds] / result["before"].step[binds] - 1).abs()
                rows.append(
                    [
                        f"{beta_ub:g}",
                        f"{beta_max:g}",
                        f"{delta:g}",
                        f"{binds.double().mean().item():.2f}",
                        *(
                            f"{its[v].mean().item():.1f} ({int(its[v].max().item())})" if binds.any() else "–"
                            for v in versions
                        ),
                        *(times[v] * 1e3 for v in versions),
                        times["before"] / times["after"],
                        f"{agree.max().item():.1e}" if binds.any() else "–",
                    ]
                )
                print(rows[-1], flush=True)
    header = [
        "β_UB",
        "β_max",
        "δ",
        "share of states the bound limits",
        "iterations before: mean (max)",
        "iterations after: mean (max)",
        "ms per step before",
        "ms per step after",
        "before / after",
        "largest relative difference of β",
    ]
    emit(
        args,
        "## 8. NGOAC's line search: safeguarded Newton steps against the geometric bisection\n\n"
        f"`tests/benchmarks/bench_ngoac_step.py`, {machine()}, 1 thread. The exploration policy of "
        f"{NUM_ENVS} Cartpole states (n_mc {N_MC}, the grid preset's) from the critics of a {args.epochs}-epoch "
        f"NGOAC run at each β_UB, by agents/exploration.py at {args.baseline} (before) and this tree's (after), "
        "the same draws; iterations counted over the states whose step the KL bound limited (β below its cap).\n\n"
        + table(header, rows),
    )


if __name__ == "__main__":
    main()
