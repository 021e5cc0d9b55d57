"""The thesis's facts that the analysis compares against ("Natural Gradient Optimistic Actor
Critic"), defined once here; the general modules take them from here (names, tables, load,
intervals, inference, report) and keep their old names importable.

    THESIS_DIR                 results/thesis/: the thesis's own numbers, a reference folder that
                               analysis.load reads like results (grid_tables.csv: Tables C.2 to
                               C.10; best_pairs.csv: Tables 5.2, 5.3, C.1; 5 seeds a cell)
    THESIS_GRID_TABLES         which table holds which grid, (strategy, env) -> "C.2" ... "C.10"
    THESIS_BEST_PAIR_TABLES    which table holds a strategy's best pairs: 5.2, 5.3, C.1
    printed_best_pairs("oac")  Table 5.2 (5.3, C.1) as printed, from best_pairs.csv (as a
                               tables.BestPairs: tables.thesis_best_pairs)
    SMALL_DELTA, LARGE_DELTA   the thesis grid's small and large deltas: the two sides of the
                               delta effect (intervals.delta_effect, inference.grid_effect)
    ERRATUM_7                  the environments differ in reward scale (erratum 7): the note
                               `sweep report` puts above every comparison with the thesis

Importable without torch, pandas or any other analysis module (names, tables and the rest import
this module; it imports none of them).
"""

from __future__ import annotations

import os
from pathlib import Path

THESIS_DIR = Path(__file__).resolve().parents[1] / "results" / "thesis"

# Which thesis table holds which grid (for titles: "cf. Table C.2").
THESIS_GRID_TABLES = {
    ("oac", "cartpole"): "C.2",
    ("ngoac", "cartpole"): "C.3",
    ("oac_reptrick", "cartpole"): "C.4",
    ("oac", "ant"): "C.5",
    ("ngoac", "ant"): "C.6",
    ("oac_reptrick", "ant"): "C.7",
    ("oac", "humanoid"): "C.8",
    ("ngoac", "humanoid"): "C.9",
    ("oac_reptrick", "humanoid"): "C.10",
}
THESIS_BEST_PAIR_TABLES = {"oac": "5.2", "ngoac": "5.3", "oac_reptrick": "C.1"}

SMALL_DELTA = (0.1, 1.0)  # delta_effect's small and large deltas, of the thesis's grid
LARGE_DELTA = (100.0, 200.0, 1000.0)

ERRATUM_7 = (
    "**The environments differ in reward scale (erratum 7).** The thesis ran Isaac Gym's Cartpole, Ant and "
    "Humanoid; this platform's Ant and Humanoid are Gymnasium's MuJoCo tasks (different observations, "
    "rewards and episode lengths) and its Cartpole reimplements the Isaac Gym reward (erratum 6). Compare "
    "patterns (which δ, λ and β_UB work, how the reward falls with δ), not the numbers: a difference "
    "below is reproduced − thesis in each environment's own reward units."
)


def printed_best_pairs(algorithm: str, path: str | os.PathLike = THESIS_DIR):
    """Tables 5.2, 5.3 or C.1 as printed in the thesis (two decimals), from best_pairs.csv: the
    parameter its pairs vary beside beta_ub ("delta" or "lambda_"), the table's number, and one row
    per pair (env, rank, beta_ub, value, mean) in the file's order. tables.thesis_best_pairs makes
    it a BestPairs (sorted, titled)."""
    import pandas as pd

    from agents.schema import RunFileError

    f = Path(path) / "best_pairs.csv"
    try:
        bp = pd.read_csv(f)
    except FileNotFoundError:
        raise RunFileError(f"{f}: missing") from None
    bp = bp[bp["algorithm"] == algorithm]
    if bp.empty:
        raise ValueError(f"{f}: no best pairs of {algorithm}")
    pairs = pd.DataFrame(
        {
            "env": bp["env"],
            "rank": bp["rank"].astype(int),
            "beta_ub": bp["beta_ub"].astype(float),
            "value": bp["value"].astype(float),
            "mean": bp["mean_reward"].astype(float),
        }
    )
    return bp["param"].iloc[0].replace("lambda", "lambda_"), bp["table"].iloc[0], pairs
