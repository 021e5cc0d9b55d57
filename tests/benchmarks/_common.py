"""Shared helpers of the benchmarks: machine description, interleaved timing, markdown output.

Every figure the benchmarks report is a ratio of times measured side by side in one
process (the contenders interleaved round by round), since the machines are shared and
absolute times move; absolute times are printed too, for reference only."""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import torch

    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, torch {torch.__version__}"
    )


def interleaved(contenders: dict[str, Callable[[], float]], rounds: int) -> dict[str, float]:
    """Median over `rounds` of each contender's per-item time; each round runs every contender
    once, in an order rotated from round to round. A contender returns seconds per item."""
    names = list(contenders)
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(rounds):
        for n in names[r % len(names) :] + names[: r % len(names)]:
            times[n].append(contenders[n]())
    return {n: statistics.median(t) for n, t in times.items()}


def timed(fn: Callable[[], object], items: int) -> Callable[[], float]:
    def run() -> float:
        start = time.perf_counter()
        fn()
        return (time.perf_counter() - start) / items

    return run


def learner_updates(sac_module, cfg, obs_dim: int, act_dim: int, fill: int):
    """k -> k updates of a fresh `sac_module.SAC(obs_dim, act_dim, cfg)` on a replay buffer of
    `fill` random transitions (seed 0; the normalizer has seen their observations), each
    with its batch sampled as `train` does. `sac_module` is agents.sac or an older copy of it."""
    import torch

    sac = sac_module.SAC(obs_dim, act_dim, cfg)
    buf = sac_module.ReplayBuffer(fill, obs_dim, act_dim, torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(fill, obs_dim, generator=g)
    buf.add(
        obs,
        torch.rand(fill, act_dim, generator=g) * 2 - 1,
        torch.randn(fill, generator=g),
        torch.randn(fill, obs_dim, generator=g),
        torch.zeros(fill),
    )
    sac.normalizer.update(obs)

    def k_updates(k: int) -> None:
        for _ in range(k):
            sac.update(buf.sample(cfg.batch_size, g, cfg.online_fraction, cfg.online_size), g)

    return k_updates


def parser(doc: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--markdown", type=Path, default=None, help="write this benchmark's section of BENCHMARKS.md here")
    p.add_argument(
        "--quick", action="store_true", help="fewer rounds and shorter runs (a smoke test, not a measurement)"
    )
    return p


def interleaved_parser(doc: str) -> argparse.ArgumentParser:
    """parser() with the options of the benchmarks that interleave whole runs epoch by epoch
    (projected_runs): --epochs (3 with --quick) and --threads."""
    p = parser(doc)
    p.add_argument("--epochs", type=int, default=60, help="epochs measured after the warm-up")
    p.add_argument("--threads", type=int, default=1)
    return p


def projected_runs(configs: dict, args: argparse.Namespace) -> tuple[dict, dict]:
    """Seconds per epoch of each run of `configs` (interleaved_epochs, args.epochs after the
    warm-up, args.threads torch threads), and its whole run projected: seconds per epoch x epochs."""
    import tempfile

    import torch

    if args.quick:
        args.epochs = 3
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        per_epoch = interleaved_epochs(configs, args.epochs, Path(tmp))
    return per_epoch, {k: per_epoch[k] * cfg.epochs for k, cfg in configs.items()}


def table(header: list[str], rows: list[list[object]]) -> str:
    def fmt(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"
        return str(v)

    from analysis.tables import md_row  # the one writer of a Markdown row, its bars escaped

    return "\n".join(md_row(r) for r in [header, ["---"] * len(header), *[[fmt(v) for v in row] for row in rows]])


def emit(args: argparse.Namespace, text: str) -> None:
    print(text, flush=True)
    if args.markdown is not None:
        args.markdown.write_text(text + "\n")


def interleaved_epochs(configs: dict, epochs: int, out: Path, *, skip_warmup: bool = True) -> dict:
    """Seconds per epoch of each run of `configs` (key -> RunConfig), built as `train` builds
    them (in `out`), all advancing epoch by epoch in turn (the order rotated each epoch;
    evaluations included, file writes not) for `epochs` epochs; with skip_warmup the warm-up
    epochs (uniform actions, no updates) run first and are not counted."""
    import torch

    from agents.train import Training

    keys = list(configs)
    runs = {k: Training(configs[k], out / str(i), torch.device("cpu")) for i, k in enumerate(keys)}
    if skip_warmup:
        for t in runs.values():
            while t.epoch < t.cfg.warmup_epochs:
                t.train_epoch()
    spent = dict.fromkeys(keys, 0.0)
    for e in range(epochs):
        for k in keys[e % len(keys) :] + keys[: e % len(keys)]:
            t = runs[k]
            start = time.perf_counter()
            t.train_epoch()
            if t.epoch % t.cfg.eval_interval == 0:
                t.evaluate()
            spent[k] += time.perf_counter() - start
    return {k: spent[k] / epochs for k in keys}
