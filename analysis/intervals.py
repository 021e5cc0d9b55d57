"""Intervals for any sweep's results, on plain numpy: the bootstrap band of a mean curve over
runs, the bootstrap interval of a mean over runs, of the cell means of a grid (each cell's
seeds resampled), of the delta effect (large-delta cells minus small-delta cells, and their
ratio) and of a ratio of means (a strategy's scores as a share of SAC's), and
success shares with their Wilson intervals, and whether an interval rules out the effects
that would matter (a claim of "no effect" rests on that). The documents of evidence (REPRODUCTION.md,
PRUNING.md) and the figures and tables call them; nothing here reads run files.

Returns that are bimodal (a Cartpole seed either solves, ~497, or stays on the ~200 plateau)
make a mean over seeds count how many seeds escaped; a share of seeds that solved, with its
interval, says that directly (solved_share, tables.success_table).
"""

from __future__ import annotations

import statistics

import numpy as np
import pandas as pd

from .thesis import LARGE_DELTA, SMALL_DELTA  # delta_effect's small and large deltas, of the thesis's grid

BOOTSTRAP_REPS = 2000  # the bootstrap replicates of mean_interval, cell_bootstrap and delta_effect
SEED = 0


# ----------------------------------------------------------------------------- curves
def mean_band(
    values: np.ndarray, *, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of a (runs, points) array (NaN where a run has no value): the mean over runs
    and the percentile bootstrap interval of that mean (each column's runs resampled with
    replacement, `reps` times; rliable's choice for curves). A column with fewer than two runs
    has no interval (NaN). Unlike a t-interval the band never leaves the observed range: a
    resample's mean lies between the column's smallest and largest value. All columns at once."""
    a = np.asarray(values, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    runs, points = a.shape
    n = (~np.isnan(a)).sum(0)
    compact = np.take_along_axis(a, np.argsort(np.isnan(a), axis=0, kind="stable"), axis=0)  # values first
    rng = np.random.default_rng(seed)
    pick = np.floor(rng.random((reps, runs, points)) * np.maximum(n, 1)).astype(int)  # < n in each column
    drawn = compact[pick, np.arange(points)]
    counted = np.arange(runs)[None, :, None] < n[None, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counted, drawn, 0.0).sum(1) / n
        mean = np.where(n > 0, np.nansum(a, 0) / n, np.nan)
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(means, [tail, 100.0 - tail], axis=0) if reps else (np.full(points, np.nan),) * 2
    few = n < 2
    return mean, np.where(few, np.nan, low), np.where(few, np.nan, high)


# ----------------------------------------------------------------------------- means over runs
def mean_interval(x, reps: int = BOOTSTRAP_REPS, seed: int = SEED) -> tuple[float, float, float]:
    """Mean and 95% percentile bootstrap interval over the values (NaN interval for fewer than
    two). Unlike a t-interval it stays inside the values' range (returns lie in [-2, 499])."""
    x = np.asarray(x, float)
    x = x[~np.isnan(x)]
    if len(x) == 0:
        return np.nan, np.nan, np.nan
    if len(x) < 2:
        return float(x.mean()), np.nan, np.nan
    boot = x[np.random.default_rng(seed).integers(0, len(x), size=(reps, len(x)))].mean(1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return float(x.mean()), float(low), float(high)


def cell_bootstrap(
    runs: pd.DataFrame, keys: list[str], value: str = "score", reps: int = BOOTSTRAP_REPS, seed: int = SEED
) -> tuple[pd.DataFrame, np.ndarray]:
    """The cells of `keys` (their means of `value` over seeds, n) and (cells, reps) bootstrap
    replicates of those means, each cell's seeds resampled with replacement."""
    g = runs.dropna(subset=[value]).groupby(keys)[value]
    cells = g.agg(["mean", "count"]).reset_index().rename(columns={"count": "n"})
    rng = np.random.default_rng(seed)
    boot = (
        np.stack([s.to_numpy(float)[rng.integers(0, len(s), size=(reps, len(s)))].mean(1) for _, s in g])
        if len(cells)
        else np.empty((0, reps))
    )
    return cells, boot


def delta_effect(
    runs: pd.DataFrame,
    keys: list[str],
    value: str = "score",
    small: tuple[float, ...] = SMALL_DELTA,
    large: tuple[float, ...] = LARGE_DELTA,
) -> dict:
    """Mean over the large-delta cells minus mean over the small-delta cells of `value`, with
    its bootstrap interval (cell_bootstrap); also both means, and their ratio large / small
    with its interval from the same replicates (ratio, ratio_low, ratio_high: the relative
    measure, for scores of rewards that differ between implementations of an environment).
    `keys` must include delta; every other key's cells weigh the same."""
    cells, boot = cell_bootstrap(runs, keys, value)
    lo_d = cells["delta"].isin(small).to_numpy()
    hi_d = cells["delta"].isin(large).to_numpy()
    if not lo_d.any() or not hi_d.any():
        return dict.fromkeys(("small", "large", "effect", "low", "high", "ratio", "ratio_low", "ratio_high"), np.nan)
    point = cells["mean"].to_numpy()
    low, high = np.percentile(boot[hi_d].mean(0) - boot[lo_d].mean(0), [2.5, 97.5])
    ratio, ratio_low, ratio_high = _ratio(
        point[hi_d].mean(), point[lo_d].mean(), boot[hi_d].mean(0), boot[lo_d].mean(0)
    )
    return dict(
        small=float(point[lo_d].mean()),
        large=float(point[hi_d].mean()),
        effect=float(point[hi_d].mean() - point[lo_d].mean()),
        low=float(low),
        high=float(high),
        ratio=ratio,
        ratio_low=ratio_low,
        ratio_high=ratio_high,
    )


def mean_ratio(x, y, reps: int = BOOTSTRAP_REPS, seed: int = SEED) -> tuple[float, float, float]:
    """mean(x) / mean(y) and its 95% percentile bootstrap interval, x and y resampled each on
    its own (independent runs: a strategy's scores as a share of SAC's). NaN interval where
    either has fewer than two values; NaN throughout where the ratio is not defined (_ratio)."""
    x, y = (np.asarray(v, float) for v in (x, y))
    x, y = x[~np.isnan(x)], y[~np.isnan(y)]
    if len(x) == 0 or len(y) == 0:
        return np.nan, np.nan, np.nan
    rng = np.random.default_rng(seed)
    bx, by = (v[rng.integers(0, len(v), size=(reps, len(v)))].mean(1) for v in (x, y))
    ratio, low, high = _ratio(x.mean(), y.mean(), bx, by)
    return (ratio, np.nan, np.nan) if min(len(x), len(y)) < 2 else (ratio, low, high)


def _ratio(top: float, bottom: float, top_reps: np.ndarray, bottom_reps: np.ndarray) -> tuple[float, float, float]:
    """A ratio of means with the percentile interval of its replicates; NaN unless the
    denominator and every replicate of it are positive: a mean near or below zero (a reward
    that can be negative) makes a ratio's size, even its sign, meaningless."""
    if not bottom > 0 or not (bottom_reps > 0).all():
        return np.nan, np.nan, np.nan
    low, high = np.percentile(top_reps / bottom_reps, [2.5, 97.5])
    return float(top / bottom), float(low), float(high)


# ----------------------------------------------------------------------------- success shares
def wilson_interval(successes, n, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The share successes / n and its Wilson score interval (Wilson 1927), element-wise. Unlike
    the normal approximation it stays inside [0, 1] and is not empty at 0 or n of n (10 of 10
    solved: [0.72, 1.00]); NaN where n = 0."""
    k, n = np.asarray(successes, dtype=float), np.asarray(n, dtype=float)
    z = statistics.NormalDist().inv_cdf(0.5 + confidence / 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = k / n
        center = (share + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * np.sqrt(share * (1 - share) / n + z * z / (4 * n * n))
    low = np.where(k == 0, 0.0, np.clip(center - half, 0.0, 1.0))  # exactly, not up to rounding
    high = np.where(k == n, 1.0, np.clip(center + half, 0.0, 1.0))
    return share, np.where(n > 0, low, np.nan), np.where(n > 0, high, np.nan)


def solved_share(scores, threshold: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """The share of runs whose score is at least `threshold` (NaNs left out), with its Wilson
    interval: returns that are bimodal (a seed solves or stays on a plateau) are read better as
    a success rate than as a mean."""
    x = np.asarray(scores, dtype=float)
    x = x[~np.isnan(x)]
    share, low, high = wilson_interval(int((x >= threshold).sum()), len(x), confidence)
    return float(share), float(low), float(high)


# ----------------------------------------------------------------------------- claims of no effect
def rules_out(low: float, high: float, *, below: float | None = None, above: float | None = None) -> bool:
    """Whether the interval [low, high] of an effect rules out every effect below `below` and
    every effect above `above` (the smallest effects that would matter, fixed before the data:
    a margin). A claim of "no effect" rests on this, not on an interval that merely holds zero:
    with few seeds an interval holds zero and large effects alike. NaN rules out nothing."""
    if pd.isna(low) or pd.isna(high):
        return False
    return (below is None or low > below) and (above is None or high < above)
