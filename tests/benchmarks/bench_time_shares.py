"""Benchmark 12: where a run's time goes, per strategy (issue 19, item 2: an Ant run's physics,
exploration step, updates, evaluation and writes, before cutting the largest share of ours).

Each strategy trains a run of --epochs epochs as `train` does (files written, evaluations at the
run's interval), with timers around the phases of an epoch, each moment counted once, in the
innermost phase it is in (an evaluation's physics and policy count as evaluation):
  physics      the training envs' step (MuJoCo and the env's Python around it)
  exploration  the target policy's forward pass and the strategy's step (agents.exploration.explore,
               its critic evaluations included) and its sampling
  updates      replay sampling and SAC's gradient updates
  compile      a compiled run's first update, in which torch.compile compiles it (once a run)
  evaluation   the deterministic evaluation episodes and their histograms
  writes       metrics, checkpoints, status and the policy file
  setup        config.json (the git commit and versions) and building the envs, networks and buffer
  other        the rest (replay insertion, input normalization, counting, the loop)
The settings are a sweep file's first run (default: Ant's calibration base) or a preset's, at
beta_UB 16 and delta 1000 (Ant's corner cell), with --set on top, one warm-up epoch and --epochs
epochs in all; with --compile both (the default) every strategy runs eager and then with its
update compiled, the cut item 2 asks for. The strategies run one after the other, each once;
shares within a run are what to read, the absolute seconds move with the machine's load.

    .venv/bin/python tests/benchmarks/bench_time_shares.py [--sweep FILE | --preset P --env E]
        [--epochs 10] [--algorithms sac oac ngoac] [--compile both|false|true] [--set FIELD=VALUE ...]
        [--markdown FILE]
    (or as section 12 of tests/benchmarks/run_all.py)
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from pathlib import Path

import _common  # noqa: F401

from _common import ROOT, emit, machine, parser, table

PHASES = ("setup", "physics", "exploration", "updates", "compile", "evaluation", "writes", "other")
DEFAULT_SWEEP = "sweeps/reproduction/ant-calibration.toml"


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

    def wrap(self, phase, fn):
        """fn timed as `phase`: a name, or a function of fn's arguments that gives one."""

        def timed(*args, **kwargs):
            if self.stack[-1] == "evaluation":
                return fn(*args, **kwargs)
            self._switch(phase(*args, **kwargs) if callable(phase) else phase)
            try:
                return fn(*args, **kwargs)
            finally:
                self._switch(None)

        return timed


def update_phases():
    """The phase of SAC.update's calls: a compiled learner's first update, in which torch.compile
    compiles it, is "compile"; every other update "updates"."""
    compiled = set()  # id() of the compiled learners that have updated

    def phase(learner, *args, **kwargs) -> str:
        if not learner.cfg.compile or id(learner) in compiled:
            return "updates"
        compiled.add(id(learner))
        return "compile"

    return phase


@contextlib.contextmanager
def timed_phases(clock: PhaseClock):
    """The training code's phases wrapped with the clock's timers, for the duration."""
    from agents import exploration, sac, train

    patches = [
        (train, "explore", "exploration"),
        (exploration.Exploration, "sample", "exploration"),
        (sac.SAC, "policy", "exploration"),
        (sac.ReplayBuffer, "sample", "updates"),
        (sac.SAC, "update", update_phases()),
        (train.Training, "evaluate", "evaluation"),
        (train.Training, "flush", "writes"),
        (train.Training, "save", "writes"),
        (train.Training, "write_status", "writes"),
        (train.Training, "write_policy", "writes"),
        (train, "write_config", "setup"),
    ]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    original_init = train.Training.__init__

    def init(self, *args, **kwargs):  # the env's class is known only once it is made
        original_init(self, *args, **kwargs)
        self.env.step = clock.wrap("physics", self.env.step)

    try:
        for owner, name, phase in patches:
            setattr(owner, name, clock.wrap(phase, getattr(owner, name)))
        train.Training.__init__ = clock.wrap("setup", init)
        yield
    finally:
        train.Training.__init__ = original_init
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


def settings(args) -> tuple[dict, str]:
    """The run config's fields (the sweep file's first run, or the preset's for args.env, with
    args.set on top) and where they came from, for the section's text."""
    import tomllib

    from agents.config import preset
    from launcher.sweepfile import load_sweep

    fields = {k: tomllib.loads(f"v = {v}")["v"] for k, v in (s.split("=", 1) for s in args.set)}
    if args.preset:
        base = preset(args.preset, args.env).to_dict()
        source = f"the `{args.preset}` preset on `{args.env}`"
    else:
        base = load_sweep(ROOT / args.sweep).runs[0].config.to_dict()
        source = f"the first run of `{args.sweep}`"
    epochs = 3 if args.quick else args.epochs
    short = dict(epochs=epochs, warmup_epochs=1, checkpoint_interval=max(1, epochs // 2))
    cell = dict(beta_ub=16.0, delta=1000.0)  # the thesis's strongest Ant cell at the corners' large delta
    return {**base, "seed": 0, **cell, **short, **fields}, source


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--sweep", default=DEFAULT_SWEEP, help="a sweep file whose first run gives the settings")
    p.add_argument("--preset", default=None, help="a preset's settings instead of a sweep file's (with --env)")
    p.add_argument("--env", default="ant")
    p.add_argument("--epochs", type=int, default=10, help="epochs in all, the first a warm-up of random actions")
    p.add_argument("--algorithms", nargs="+", default=["sac", "oac", "ngoac"])
    p.add_argument("--compile", choices=["both", "false", "true"], default="both")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a config field (TOML value)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    import torch

    from agents.config import make_config

    torch.set_num_threads(args.threads)
    base, source = settings(args)
    modes = [False, True] if args.compile == "both" else [args.compile == "true"]
    rows, updates = [], {}
    for algorithm in args.algorithms:
        for compiled in modes:
            cfg = make_config({**base, "algorithm": algorithm, "compile": compiled})
            seconds = shares(cfg)
            total = sum(seconds.values())
            updates[algorithm, compiled] = seconds["updates"]
            name = algorithm + (" (compiled)" if compiled else "")
            rows.append([name, total] + [seconds[ph] / total for ph in PHASES])
    shown = ("env", "num_envs", "n_steps", "updates_per_step", "batch_size", "hidden", "lr_actor", "lr_critic")
    shown += ("eval_interval", "eval_episodes", "beta_ub", "delta", "n_mc", "epochs", "warmup_epochs")
    text = ", ".join(f"{k} {base[k]}" for k in shown)
    cut = ""
    if len(modes) == 2:
        cut = (
            "\n\nThe update compiled (`compile = true`) against eager, the updates phase's seconds (its first, "
            "compiling update counted apart, as `compile`): "
            + ", ".join(f"{a} {updates[a, False] / updates[a, True]:.2f}x" for a in args.algorithms)
            + " faster."
        )
    emit(
        args,
        "## 12. Where a run's time goes\n\n"
        f"`tests/benchmarks/bench_time_shares.py`, {machine()}, {args.threads} torch thread(s). The settings of "
        f"{source} ({text}; the strategies' settings apply to OAC and NGOAC), one run per strategy trained as "
        "`train` does; each moment counted once, in its innermost phase (physics: the training envs' step; "
        "exploration: the policy's forward pass, the strategy's step with its critic evaluations, and sampling; "
        "updates: replay sampling and gradient updates; compile: a compiled run's first update; evaluation: the "
        "deterministic episodes; writes: metrics, checkpoints, status, policy).\n\n"
        + table(["strategy", "seconds"] + [f"{ph} share" for ph in PHASES], rows)
        + cut,
    )


if __name__ == "__main__":
    main()
