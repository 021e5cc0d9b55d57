"""Benchmark 12: where a run's time goes, per strategy (issue 19, item 2: an Ant run's physics,
exploration step, updates, evaluation and writes, before cutting the largest share of ours).

Each strategy trains a run of --epochs epochs as `train` does (files written, evaluations at the
preset's interval), with timers around the phases of an epoch, each moment counted once, in the
innermost phase it is in (an evaluation's physics and policy count as evaluation):
  physics      the training envs' step (MuJoCo and the env's Python around it)
  exploration  the target policy's forward pass and the strategy's step (agents.exploration.explore,
               its critic evaluations included) and its sampling
  updates      replay sampling and SAC's gradient updates
  evaluation   the deterministic evaluation episodes and their histograms
  writes       metrics, checkpoints, status and the policy file
  setup        config.json (the git commit and versions) and building the envs, networks and buffer
  other        the rest (replay insertion, input normalization, counting, the loop)
The strategies run one after the other, each once; shares within a run are what to read, the
absolute seconds move with the machine's load.

    .venv/bin/python tests/benchmarks/bench_time_shares.py [--preset laptop] [--env ant] [--epochs 12]
        [--algorithms sac oac ngoac oac_reptrick] [--set FIELD=VALUE ...] [--markdown FILE]
    (or as section 12 of tests/benchmarks/run_all.py)
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from pathlib import Path

import _common  # noqa: F401

from _common import emit, machine, parser, table

PHASES = ("setup", "physics", "exploration", "updates", "evaluation", "writes", "other")


class PhaseClock:
    """Exclusive time per phase: entering a phase stops the clock of the one it interrupts;
    inside `evaluation` every other phase counts as evaluation."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self.stack = ["other"]
        self.mark = time.perf_counter()

    def _switch(self, to: str | None) -> None:
        self.stop()
        if to is None:
            self.stack.pop()
        else:
            self.stack.append(to)

    def stop(self) -> None:
        """Count the time since the last switch (to the phase open now)."""
        now = time.perf_counter()
        self.seconds[self.stack[-1]] += now - self.mark
        self.mark = now

    def wrap(self, phase: str, fn):
        def timed(*args, **kwargs):
            if self.stack[-1] == "evaluation":
                return fn(*args, **kwargs)
            self._switch(phase)
            try:
                return fn(*args, **kwargs)
            finally:
                self._switch(None)

        return timed


@contextlib.contextmanager
def timed_phases(clock: PhaseClock):
    """The training code's phases wrapped with the clock's timers, for the duration."""
    from agents import exploration, sac, train

    patches = [
        (train, "explore", "exploration"),
        (exploration.Exploration, "sample", "exploration"),
        (sac.SAC, "policy", "exploration"),
        (sac.ReplayBuffer, "sample", "updates"),
        (sac.SAC, "update", "updates"),
        (train._Training, "_evaluate", "evaluation"),
        (train._Training, "flush", "writes"),
        (train._Training, "save", "writes"),
        (train._Training, "write_status", "writes"),
        (train._Training, "write_policy", "writes"),
        (train, "_write_config", "setup"),
    ]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    original_init = train._Training.__init__

    def init(self, *args, **kwargs):  # the env's class is known only once it is made
        original_init(self, *args, **kwargs)
        self.env.step = clock.wrap("physics", self.env.step)

    try:
        for owner, name, phase in patches:
            setattr(owner, name, clock.wrap(phase, getattr(owner, name)))
        train._Training.__init__ = clock.wrap("setup", init)
        yield
    finally:
        train._Training.__init__ = original_init
        for owner, name, fn in saved:
            setattr(owner, name, fn)


def shares(cfg) -> dict[str, float]:
    """Seconds per phase of one run of `cfg`, trained in a temporary folder."""
    from agents.train import train

    clock = PhaseClock()
    with tempfile.TemporaryDirectory() as tmp, timed_phases(clock):
        clock.mark = time.perf_counter()
        train(cfg, Path(tmp) / "run", progress=False)
        clock.stop()
    return clock.seconds


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--preset", default="laptop")
    p.add_argument("--env", default="ant")
    p.add_argument("--epochs", type=int, default=12)
    p.add_argument("--algorithms", nargs="+", default=["sac", "oac", "ngoac", "oac_reptrick"])
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a config field (TOML value)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    import tomllib

    import torch

    from agents.config import preset

    torch.set_num_threads(args.threads)
    epochs = 3 if args.quick else args.epochs
    fields = {k: tomllib.loads(f"v = {v}")["v"] for k, v in (s.split("=", 1) for s in args.set)}
    fields = {"epochs": epochs, "checkpoint_interval": max(1, epochs // 2), **fields}
    rows = []
    for algorithm in args.algorithms:
        cfg = preset(args.preset, args.env, algorithm=algorithm, **fields)
        seconds = shares(cfg)
        total = sum(seconds.values())
        rows.append([algorithm, total] + [seconds[ph] / total for ph in PHASES])
    settings = ", ".join(f"{k} {v}" for k, v in fields.items())
    emit(
        args,
        "## 12. Where a run's time goes\n\n"
        f"`tests/benchmarks/bench_time_shares.py`, {machine()}, {args.threads} torch thread(s). The `{args.preset}` "
        f"preset on `{args.env}` ({settings}), one run per strategy trained as `train` does; each moment counted "
        "once, in its innermost phase (physics: the training envs' step; exploration: the policy's forward pass, "
        "the strategy's step with its critic evaluations, and sampling; updates: replay sampling and gradient "
        "updates; evaluation: the deterministic episodes; writes: metrics, checkpoints, status, policy).\n\n"
        + table(["strategy", "seconds"] + [f"{ph} share" for ph in PHASES], rows),
    )


if __name__ == "__main__":
    main()
