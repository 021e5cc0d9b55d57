"""Benchmark 6: the optimizations of issue 7 against the code before them, side by side.

Loads agents/sac.py and agents/exploration.py as they were at --baseline (a git revision;
default d48ed82, the last commit before the optimizations) next to the working tree's, and
interleaves them round by round in one process, 1 torch thread:
- one SAC update (replay sampling included) at the benchmark-1 shape (batch 256, 256-256,
  obs 3, action 1) and at the laptop preset's (batch 512, 256-256, cartpole);
- the exploration policy of NGOAC and OAC-RepTrick (n_mc 100) at 512 environments and at
  the laptop preset's 32 environments (n_mc 32), both versions on the same critics.

    .venv/bin/python tests/benchmarks/bench_before_after.py [--baseline REV]"""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

import _common  # noqa: F401
import torch

from _common import ROOT, emit, interleaved, parser, table, timed


def baseline_module(rev: str, path: str, name: str, tmp: Path):
    src = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, check=True, capture_output=True, text=True).stdout
    f = tmp / f"{name}.py"
    f.write_text(src)
    spec = importlib.util.spec_from_file_location(name, f)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--baseline", default="d48ed82")
    p.add_argument("--rounds", type=int, default=7)
    args = p.parse_args()
    if args.quick:
        args.rounds = 2
    torch.set_num_threads(1)
    from agents import exploration as new_ex, sac as new_sac
    from agents.config import preset
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old_sac = baseline_module(args.baseline, "agents/sac.py", "baseline_sac", Path(tmp))
        old_ex = baseline_module(args.baseline, "agents/exploration.py", "baseline_exploration", Path(tmp))

        for label, obs_dim, env, batch in (("update, batch 256 (benchmark 1)", 3, "Pendulum-v1", 256),
                                           ("update, batch 512 (laptop preset)", 4, "cartpole", 512)):
            cfg = preset("laptop", env, hidden=(256, 256), batch_size=batch)

            def maker(mod):
                sac = mod.SAC(obs_dim, 1, cfg)
                buf = mod.ReplayBuffer(5000, obs_dim, 1, torch.device("cpu"))
                g = torch.Generator().manual_seed(0)
                buf.add(torch.randn(5000, obs_dim, generator=g), torch.rand(5000, 1, generator=g) * 2 - 1,
                        torch.randn(5000, generator=g), torch.randn(5000, obs_dim, generator=g), torch.zeros(5000))

                def k() -> None:
                    for _ in range(20):
                        sac.update(buf.sample(batch, g), g)
                k()
                return timed(k, 20)
            t = interleaved({"before": maker(old_sac), "after": maker(new_sac)}, args.rounds)
            rows.append([label, t["before"] * 1e3, t["after"] * 1e3, t["before"] / t["after"]])
            print(rows[-1], flush=True)

        for n, mc in ((512, 100), (32, 32)):
            for alg in ("ngoac", "oac_reptrick"):
                cfg = preset("laptop", "cartpole", algorithm=alg, num_envs=n, n_mc=mc, beta_ub=4.0)
                sac = new_sac.SAC(4, 1, cfg)
                obs = torch.randn(n, 4, generator=torch.Generator().manual_seed(0))
                with torch.no_grad():
                    mu, sd = sac.policy(obs)
                q = sac.q_fn(obs)

                def maker(mod):
                    ecfg = mod.ExplorationConfig(alg, **cfg.exploration_fields())
                    g = torch.Generator().manual_seed(0)
                    reps = 1 if n > 100 else 10
                    f = timed(lambda: [mod.explore(mu, sd, q, ecfg, g) for _ in range(reps)], reps)
                    f()
                    return f
                t = interleaved({"before": maker(old_ex), "after": maker(new_ex)}, args.rounds)
                rows.append([f"{alg} exploration, {n} envs, n_mc {mc}", t["before"] * 1e3, t["after"] * 1e3,
                             t["before"] / t["after"]])
                print(rows[-1], flush=True)
    emit(args, "\n".join([
        "## 6. The optimizations against the code before them", "",
        f"`agents/sac.py` and `agents/exploration.py` at `{args.baseline}` (before) and in this tree (after), "
        f"interleaved, median of {args.rounds} rounds, 1 torch thread; exploration on the same critics.", "",
        table(["what", "before ms", "after ms", "speed-up"], rows)]))


if __name__ == "__main__":
    main()
