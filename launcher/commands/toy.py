"""The 1-D toy example (agents.toy): OAC, NGOAC and OAC-RepTrick on two synthetic critics for
delta in {0.1, 1, 10, 100, 1000} (Figures 3.1, 4.1 to 4.4, 5.1). Writes toy.csv, toy.json and
the figures toy_raw and toy_tanh (PNG and PDF) into --out, and prints the table: per strategy
and delta the exploration policy, its KL, E[Q_UCB] and its share of actions at the bounds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from . import error


def add_arguments(p: argparse.ArgumentParser) -> None:
    from agents.toy import BETA_UB

    p.add_argument("--out", type=Path, default=Path("results/toy"), help="output folder (default: results/toy)")
    p.add_argument("--beta-ub", type=float, default=BETA_UB, help=f"level of optimism beta_UB (default {BETA_UB:g})")
    p.add_argument("--seed", type=int, default=0, help="seed of the Monte-Carlo draws (default 0)")


def main(args: argparse.Namespace) -> int:
    from agents.exploration import ExplorationConfig
    from agents.toy import run_toy

    try:
        ExplorationConfig("oac", beta_ub=args.beta_ub)
    except ValueError as e:
        return error("toy", f"--beta-ub: {e}")
    if args.out.exists() and not args.out.is_dir():
        return error("toy", f"--out {args.out}: not a folder")
    paths = run_toy(args.out, args.beta_ub, args.seed)
    rows = json.loads((args.out / "toy.json").read_text())["rows"]
    print(f"{'strategy':<13} {'delta':>7} {'tanh(mu_E)':>10} {'sigma_E':>8} {'KL':>8} {'E[Q_UCB]':>9} {'|a|>0.95':>9}")
    for r in rows:
        print(
            f"{r['strategy']:<13} {r['delta']:>7g} {r['tanh_mu_E']:>10.3f} {r['sigma_E']:>8.3f} {r['kl']:>8.3g} "
            f"{r['expected_q_ucb']:>9.2f} {r['bound_fraction']:>9.3f}"
        )
    print("wrote:")
    for p in paths:
        print(f"  {p}")
    return 0
