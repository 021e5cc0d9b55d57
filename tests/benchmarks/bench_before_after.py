"""Benchmark 6: the optimizations of issue 7 against the code before them, side by side.

Loads agents/sac.py and agents/exploration.py as they were at each --baselines revision
(default: d48ed82, the last commit before any of them, and 9f5aa43, before the learner's
gradients by hand) next to the working tree's, and interleaves them round by round in one
process:
- one SAC update (replay sampling included) at the benchmark-1 shape (batch 256, 256-256,
  obs 3, action 1) at 1 and 2 torch threads, and at the laptop preset's (batch 512,
  cartpole) at 1 thread;
- the exploration policy of NGOAC and OAC-RepTrick (n_mc 100) at 512 environments and at
  the laptop preset's 32 environments (n_mc 32), all versions on the same critics, 1 thread.
The allocator setting (`keep_freed_memory`, process-wide, on in the rows above) is measured
apart: this tree's update at batch 256, 1 thread, in fresh processes with and without it,
alternating.

    .venv/bin/python tests/benchmarks/bench_before_after.py [--baselines REV ...]"""

from __future__ import annotations

import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import _common  # noqa: F401
import torch

from _common import ROOT, emit, interleaved, learner_updates, parser, table, timed


def baseline_module(rev: str, path: str, name: str, tmp: Path):
    src = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, check=True, capture_output=True, text=True).stdout
    f = tmp / f"{name}.py"
    f.write_text(src)
    spec = importlib.util.spec_from_file_location(name, f)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def update_timer(mod, obs_dim: int, env: str, batch: int, k: int = 20):
    from agents.config import preset

    cfg = preset("laptop", env, hidden=(256, 256), batch_size=batch)
    updates = learner_updates(mod, cfg, obs_dim, 1, 5000)
    updates(k)
    return timed(lambda: updates(k), k)


ALLOCATOR_CHILD = """
import sys, json, statistics
sys.path.insert(0, {root!r}); sys.path.insert(0, {here!r})
import torch
torch.set_num_threads(1)
from agents import sac
if {keep}:
    sac.keep_freed_memory()
from bench_before_after import update_timer
t = update_timer(sac, 3, "Pendulum-v1", 256)
print(json.dumps(statistics.median(t() for _ in range(5))))
"""


def allocator_rows(rounds: int) -> list[list[object]]:
    times: dict[bool, list[float]] = {False: [], True: []}
    for r in range(rounds):
        for keep in (False, True) if r % 2 == 0 else (True, False):
            code = ALLOCATOR_CHILD.format(root=str(ROOT), here=str(Path(__file__).parent), keep=keep)
            out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
            times[keep].append(json.loads(out.strip().splitlines()[-1]))
    off, on = statistics.median(times[False]), statistics.median(times[True])
    return [
        ["update, batch 256, 1 thread: glibc's default allocator / keep_freed_memory()", off * 1e3, on * 1e3, off / on]
    ]


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--baselines", nargs="+", default=["d48ed82", "9f5aa43"])
    p.add_argument("--rounds", type=int, default=7)
    args = p.parse_args()
    if args.quick:
        args.rounds = 2
    from agents import exploration as new_ex, sac as new_sac
    from agents.config import preset

    new_sac.keep_freed_memory()
    revs = list(args.baselines)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        mods = {
            rev: (
                baseline_module(rev, "agents/sac.py", f"sac_{rev}", Path(tmp)),
                baseline_module(rev, "agents/exploration.py", f"exploration_{rev}", Path(tmp)),
            )
            for rev in revs
        }
        mods["this tree"] = (new_sac, new_ex)

        def add(label: str, t: dict[str, float]) -> None:
            rows.append([label, *(t[v] * 1e3 for v in mods), *(t[rev] / t["this tree"] for rev in revs)])
            print(rows[-1], flush=True)

        for label, obs_dim, env, batch, threads in (
            ("update, batch 256 (benchmark 1), 1 thread", 3, "Pendulum-v1", 256, 1),
            ("update, batch 256 (benchmark 1), 2 threads", 3, "Pendulum-v1", 256, 2),
            ("update, batch 512 (laptop preset), 1 thread", 4, "cartpole", 512, 1),
        ):
            torch.set_num_threads(threads)
            add(
                label, interleaved({v: update_timer(s, obs_dim, env, batch) for v, (s, _) in mods.items()}, args.rounds)
            )

        torch.set_num_threads(1)
        for n, mc in ((512, 100), (32, 32)):
            for alg in ("ngoac", "oac_reptrick"):
                cfg = preset("laptop", "cartpole", algorithm=alg, num_envs=n, n_mc=mc, beta_ub=4.0)
                sac = new_sac.SAC(4, 1, cfg)
                obs = torch.randn(n, 4, generator=torch.Generator().manual_seed(0))
                with torch.no_grad():
                    mu, sd = sac.policy(obs)
                q = sac.q_fn(obs)

                def maker(ex):
                    ecfg = ex.ExplorationConfig(alg, **cfg.exploration_fields())
                    g = torch.Generator().manual_seed(0)
                    reps = 1 if n > 100 else 10
                    f = timed(lambda: [ex.explore(mu, sd, q, ecfg, g) for _ in range(reps)], reps)
                    f()
                    return f

                add(
                    f"{alg} exploration, {n} envs, n_mc {mc}, 1 thread",
                    interleaved({v: maker(ex) for v, (_, ex) in mods.items()}, args.rounds),
                )
    alloc = allocator_rows(max(2, args.rounds // 2 * 2))
    emit(
        args,
        "\n".join(
            [
                "## 6. The optimizations against the code before them",
                "",
                f"`agents/sac.py` and `agents/exploration.py` at {', '.join(f'`{r}`' for r in revs)} and in this tree, "
                f"interleaved in one process, median of {args.rounds} rounds; exploration on the same critics. "
                "The allocator setting is on for all of them (it is process-wide).",
                "",
                table(["what", *(f"{v} ms" for v in mods), *(f"speed-up over {r}" for r in revs)], rows),
                "",
                "The allocator setting alone: this tree's update in fresh processes without and with "
                f"`keep_freed_memory()`, alternating, {len(alloc) and max(2, args.rounds // 2 * 2)} processes each:",
                "",
                table(["what", "default ms", "kept ms", "speed-up"], alloc),
            ]
        ),
    )


if __name__ == "__main__":
    main()
