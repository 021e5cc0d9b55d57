"""Aggregate scores over seeds and tasks as Agarwal et al. (2021), "Deep Reinforcement Learning
at the Edge of the Statistical Precipice" (NeurIPS), recommend, with the estimators of their
`rliable` library, on plain numpy (rliable would pull arch, statsmodels, seaborn and scipy).

Scores are a dict strategy -> array of shape (runs, tasks): scores[n, m] is the score of run n
(a seed) on task m (an environment). A NaN is a missing run (a seed that failed or has not
finished): every estimator leaves NaNs out, task by task, and with no NaN each one equals
rliable's.

    m = score_matrix(runs)                         # per-env min-max normalized, tasks = envs
    iqm(m.scores["ngoac"])                         # interquartile mean over all runs and tasks
    interval_estimates(m.scores, iqm)              # IQM and its 95% stratified bootstrap CI
    interval_estimates({"NGOAC > OAC": (m.scores["ngoac"], m.scores["oac"])},
                       probability_of_improvement)
    performance_profile(m.scores)                  # fraction of runs above tau, with CI bands

Definitions (Agarwal et al. 2021):

- IQM: the mean of the middle 50% of all runs' scores (pooled over tasks): the bottom and top
  25% are discarded (floor(0.25 N) scores at each end of the N sorted scores, as
  scipy.stats.trim_mean(scores, 0.25, axis=None), which rliable's aggregate_iqm calls).
- Stratified bootstrap CI: resample the runs with replacement within each task (the tasks
  stay fixed; each task keeps its number of runs), recompute the statistic, and take the
  2.5% and 97.5% percentiles of the `reps` replicates (rliable's default "percentile"
  method; rliable's StratifiedBootstrap with task_bootstrap=False).
- Probability of improvement P(X > Y) = (1/M) sum_m P(X_m > Y_m), where P(X_m > Y_m) =
  (1/(N K)) sum_i sum_j S(x_{m,i}, y_{m,j}), S(x, y) = 1 if x > y, 1/2 if x = y, 0 otherwise:
  the Mann-Whitney U statistic of task m divided by N K, averaged over the M tasks. Its CI
  resamples the runs of X and of Y independently, each within each task
  (rliable's StratifiedIndependentBootstrap).
- Performance profile (score distribution): F(tau) = (1/M) sum_m (1/N_m) sum_n [x_{m,n} > tau],
  the fraction of runs whose score exceeds tau (tasks weighted equally), with pointwise
  stratified bootstrap bands.

Scores across tasks need a common scale (Cartpole's return is about 500, Ant's thousands):
score_matrix normalizes each environment by min-max over all runs of the comparison (every
strategy and seed), so 0 is the worst run and 1 the best run in that environment. IQM and
performance profiles depend on it; the probability of improvement does not (it compares
runs within a task only).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .names import ALGORITHM_COLORS, algorithm_name, env_name, sort_key_algorithm, sort_key_env, suptitle

FINISHED = ("finished",)
NORMALIZATION = {
    "minmax": "per environment, min-max over all runs of the comparison (0: the worst run of any strategy "
    "in that environment, 1: the best)",
    "none": "raw scores (no normalization)",
}


# ----------------------------------------------------------------------------- estimators
def _batched(func: Callable) -> Callable:
    """Mark an estimator that also takes a stack of resamples (..., runs, tasks)."""
    func.batched = True
    return func


@_batched
def iqm(scores: np.ndarray) -> float | np.ndarray:
    """Interquartile mean: the mean of the middle 50% of the scores of all runs and tasks
    (floor(0.25 N) of the N sorted non-NaN scores cut at each end, as scipy's trim_mean).

    scores: (runs, tasks) or (runs,); a stack (..., runs, tasks) gives one IQM per leading index."""
    a = np.asarray(scores, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    flat = a.reshape(a.shape[:-2] + (-1,))
    s = np.sort(flat, axis=-1)  # NaN sorts last
    n = np.sum(~np.isnan(flat), axis=-1)
    g = (0.25 * n).astype(int)  # floor, like int(0.25 * n) in trim_mean
    idx = np.arange(flat.shape[-1])
    keep = (idx >= g[..., None]) & (idx < (n - g)[..., None])
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(keep, np.nan_to_num(s), 0.0).sum(axis=-1) / (n - 2 * g)
    return float(out) if np.ndim(out) == 0 else out


@_batched
def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float | np.ndarray:
    """P(X > Y): per task the probability that a run of X scores higher than a run of Y (ties
    count 1/2; the Mann-Whitney U statistic over N K), averaged over the tasks.

    x: (runs_x, tasks), y: (runs_y, tasks), or 1-D for one task; stacks (..., runs, tasks) too."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if y.ndim == 1:
        y = y[:, None]
    if x.shape[-1] != y.shape[-1]:
        raise ValueError(f"probability_of_improvement: x has {x.shape[-1]} tasks, y has {y.shape[-1]}")
    d = x[..., :, None, :] - y[..., None, :, :]  # (..., runs_x, runs_y, tasks)
    valid = ~np.isnan(d)
    s = np.where(valid, (d > 0) + 0.5 * (d == 0), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_task = s.sum(axis=(-3, -2)) / valid.sum(axis=(-3, -2))
    out = np.nanmean(per_task, axis=-1) if np.isfinite(per_task).any() else np.mean(per_task, axis=-1)
    return float(out) if np.ndim(out) == 0 else out


@_batched
def iqm_difference(x: np.ndarray, y: np.ndarray) -> float | np.ndarray:
    """IQM(X) - IQM(Y): how much higher X's interquartile mean is (C4: a strategy against SAC);
    in interval_estimates each is resampled on its own, within tasks."""
    return iqm(x) - iqm(y)


def score_distribution(scores: np.ndarray, taus: Iterable[float]) -> np.ndarray:
    """F(tau): the fraction of runs whose score exceeds tau, averaged over tasks (each task's
    non-NaN runs), for every tau; a stack (..., runs, tasks) gives (..., len(taus))."""
    a = np.asarray(scores, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    t = np.asarray(list(taus), dtype=float)
    valid = ~np.isnan(a)
    above = (a[..., None] > t) & valid[..., None]  # (..., runs, tasks, taus)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_task = above.sum(axis=-3) / valid.sum(axis=-2)[..., None]
    return np.nanmean(per_task, axis=-2)


score_distribution.batched = True


# ----------------------------------------------------------------------------- bootstrap
def _rng(seed: int, key) -> np.random.Generator:
    """One generator per (seed, key): a strategy's interval does not depend on the others."""
    return np.random.default_rng([int(seed), zlib.crc32(str(key).encode())])


def stratified_bootstrap(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """`reps` resamples (reps, runs, tasks) of a (runs, tasks) array: in each task its non-NaN
    runs are drawn with replacement (as many as it has); NaNs stay where they are."""
    a = np.asarray(scores, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    out = np.full((reps,) + a.shape, np.nan)
    for m in range(a.shape[1]):
        rows = np.flatnonzero(~np.isnan(a[:, m]))
        if len(rows):
            pick = rng.integers(0, len(rows), size=(reps, len(rows)))
            out[:, rows, m] = a[rows[pick], m]
    return out


def _replicates(func: Callable, data: tuple, reps: int, rng: np.random.Generator) -> np.ndarray:
    boots = [stratified_bootstrap(d, reps, rng) for d in data]  # independent per argument
    if getattr(func, "batched", False):
        return np.asarray(func(*boots), dtype=float)
    return np.asarray([func(*(b[r] for b in boots)) for r in range(reps)], dtype=float)


def interval_estimates(
    scores: Mapping, func: Callable = iqm, *, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> pd.DataFrame:
    """Point estimate and stratified bootstrap percentile CI of `func` for every entry of
    `scores` (rliable's get_interval_estimates). An entry is an array (runs, tasks), or a
    tuple of arrays that `func` takes together, e.g. (x, y) for probability_of_improvement
    (each resampled independently, within tasks).

    Returns a DataFrame indexed by the keys: estimate, low, high, runs (non-NaN scores of the
    first array), tasks. `func` maps arrays to a float (iqm, probability_of_improvement, or
    any function of a (runs, tasks) array, called once per replicate)."""
    if not 0 < confidence < 1:
        raise ValueError(f"interval_estimates: confidence must lie in (0, 1), not {confidence}")
    tail = 100 * (1 - confidence) / 2
    rows = {}
    for key, value in scores.items():
        data = (
            tuple(np.asarray(v, dtype=float) for v in value)
            if isinstance(value, tuple)
            else (np.asarray(value, dtype=float),)
        )
        data = tuple(d[:, None] if d.ndim == 1 else d for d in data)
        point = float(func(*data))
        boot = _replicates(func, data, reps, _rng(seed, key))
        boot = boot[np.isfinite(boot)]
        low, high = np.percentile(boot, [tail, 100 - tail]) if len(boot) else (np.nan, np.nan)
        rows[key] = dict(
            estimate=point,
            low=float(low),
            high=float(high),
            runs=int(np.sum(~np.isnan(data[0]))),
            tasks=int(data[0].shape[1]),
        )
    out = pd.DataFrame.from_dict(rows, orient="index", columns=["estimate", "low", "high", "runs", "tasks"])
    out.index.name = "key"
    return out


def performance_profile(
    scores: Mapping[str, np.ndarray],
    taus: Iterable[float] | None = None,
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> pd.DataFrame:
    """Score distributions (rliable's create_performance_profile with use_score_distribution):
    for every strategy and threshold tau, the fraction of runs scoring above tau (tasks
    weighted equally) and its pointwise stratified bootstrap percentile band.

    taus: default 101 points from the lowest to the highest score of all strategies.
    Returns a long DataFrame: key, tau, fraction, low, high."""
    arrays = {
        k: (np.asarray(v, dtype=float)[:, None] if np.ndim(v) == 1 else np.asarray(v, dtype=float))
        for k, v in scores.items()
    }
    if taus is None:
        allv = np.concatenate([a[~np.isnan(a)] for a in arrays.values()]) if arrays else np.array([0.0, 1.0])
        taus = np.linspace(allv.min(), allv.max(), 101) if len(allv) else np.linspace(0, 1, 101)
    t = np.asarray(list(taus), dtype=float)
    tail = 100 * (1 - confidence) / 2
    parts = []
    for key, a in arrays.items():
        boot = score_distribution(stratified_bootstrap(a, reps, _rng(seed, key)), t)  # (reps, taus)
        low, high = np.nanpercentile(boot, [tail, 100 - tail], axis=0)
        parts.append(
            pd.DataFrame({"key": key, "tau": t, "fraction": score_distribution(a, t), "low": low, "high": high})
        )
    return (
        pd.concat(parts, ignore_index=True)
        if parts
        else pd.DataFrame(columns=["key", "tau", "fraction", "low", "high"])
    )


# ----------------------------------------------------------------------------- runs -> scores
@dataclass(frozen=True)
class ScoreMatrix:
    """What score_matrix returns. scores: strategy -> (runs, tasks), runs ordered by seed,
    NaN where a strategy has fewer scored runs on a task than its most; tasks: the
    environments (columns); bounds: env -> (low, high) that mapped to 0 and 1 (min-max);
    raw: the same arrays unnormalized; normalization: a key of NORMALIZATION."""

    scores: dict
    tasks: list
    raw: dict = field(repr=False)
    bounds: dict = field(default_factory=dict)
    normalization: str = "minmax"

    @property
    def runs(self) -> dict:
        """strategy -> number of scored runs on each task."""
        return {k: [int(n) for n in np.sum(~np.isnan(v), axis=0)] for k, v in self.scores.items()}


def score_matrix(
    runs: pd.DataFrame,
    algorithms: Iterable[str] | None = None,
    envs: Iterable[str] | None = None,
    *,
    normalize: str | Mapping = "minmax",
    statuses: Iterable[str] = FINISHED,
) -> ScoreMatrix:
    """The scored runs as strategy -> array (runs, tasks), tasks = the environments that every
    strategy ran (or `envs`). Each (strategy, environment) must have one hyperparameter
    setting (a benchmark); its runs are its seeds.

    normalize: "minmax" (per environment over all runs of all the strategies: the worst run
    0, the best 1), "none", or a dict env -> (low, high) mapping low to 0 and high to 1
    (e.g. a random policy's and a reference score)."""
    from .tables import varying_fields

    sel = runs[runs["status"].isin(list(statuses)) & runs["score"].notna()]
    algs = (
        list(algorithms)
        if algorithms is not None
        else sorted(sel["algorithm"].dropna().unique(), key=sort_key_algorithm)
    )
    if not algs:
        raise ValueError("score_matrix: no scored runs")
    have = {a: set(sel.loc[sel["algorithm"] == a, "env"].dropna()) for a in algs}
    if envs is None:
        common = set.intersection(*have.values())
        tasks = sorted(common, key=sort_key_env)
    else:
        tasks = list(envs)
    missing = [f"{algorithm_name(a)} on {env_name(e)}" for a in algs for e in tasks if e not in have[a]]
    if missing or not tasks:
        raise ValueError(
            "score_matrix: no environment that every strategy ran"
            if not tasks
            else f"score_matrix: no scored runs of {', '.join(missing)}"
        )
    raw = {}
    for a in algs:
        cols = []
        for e in tasks:
            g = sel[(sel["algorithm"] == a) & (sel["env"] == e)]
            multi = varying_fields(g)
            if multi:
                raise ValueError(
                    f"score_matrix: the runs of {algorithm_name(a)} on {env_name(e)} differ in "
                    f"{', '.join(multi)}; select one setting per strategy first"
                )
            order = g.sort_values("seed", kind="stable") if "seed" in g else g
            cols.append(order["score"].to_numpy(float))
        n = max(len(c) for c in cols)
        arr = np.full((n, len(tasks)), np.nan)
        for j, c in enumerate(cols):
            arr[: len(c), j] = c
        raw[a] = arr
    bounds = {}
    if isinstance(normalize, Mapping):
        bounds = {e: tuple(map(float, normalize[e])) for e in tasks}
        kind = "reference"
    elif normalize == "minmax":
        for j, e in enumerate(tasks):
            col = np.concatenate([raw[a][:, j] for a in algs])
            bounds[e] = (float(np.nanmin(col)), float(np.nanmax(col)))
        kind = "minmax"
    elif normalize == "none":
        kind = "none"
    else:
        raise ValueError(
            f"score_matrix: normalize must be 'minmax', 'none' or a dict env -> (low, high), not {normalize!r}"
        )
    if bounds:
        lo = np.array([bounds[e][0] for e in tasks])
        span = np.array([bounds[e][1] - bounds[e][0] for e in tasks])
        span = np.where(span > 0, span, 1.0)  # one score only: everything maps to 0
        scores = {a: (v - lo) / span for a, v in raw.items()}
    else:
        scores = {a: v.copy() for a, v in raw.items()}
    return ScoreMatrix(scores, tasks, raw, bounds, kind)


# ----------------------------------------------------------------------------- figures
def _label(key) -> str:
    return algorithm_name(key) if isinstance(key, str) else str(key)


def plot_interval_estimates(
    estimates: pd.DataFrame,
    *,
    xlabel: str = "IQM of the normalized score",
    title: str | None = None,
    reference: float | None = None,
) -> Figure:
    """One row per entry of interval_estimates' result: the CI as a bar, the estimate as a
    tick (rliable's plot_interval_estimates). reference: a vertical line (0.5 for P(X > Y))."""
    keys = list(estimates.index)
    fig = Figure(figsize=(5.4, 0.5 * len(keys) + 1.4), layout="constrained")
    ax = fig.subplots()
    for i, k in enumerate(keys):
        r = estimates.loc[k]
        color = ALGORITHM_COLORS.get(k, f"C{i}") if isinstance(k, str) else f"C{i}"
        ax.barh(i, r["high"] - r["low"], left=r["low"], height=0.6, color=color, alpha=0.75)
        ax.vlines(r["estimate"], i - 0.3, i + 0.3, color="black", lw=2)
        if r["high"] - r["low"] <= 0:  # no spread: show where the point is
            ax.plot([r["estimate"]], [i], "o", color=color, ms=7, mec="black")
    if reference is not None:
        ax.axvline(reference, color="0.4", ls="--", lw=1)
    vals = estimates[["low", "high", "estimate"]].to_numpy(float)
    lo, hi = np.nanmin(vals), np.nanmax(vals)
    if reference is not None:
        lo, hi = min(lo, reference), max(hi, reference)
    pad = 0.05 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1.0)
    ax.set_xlim(lo - pad, hi + pad)
    ax.set_yticks(range(len(keys)), [_label(k) for k in keys])
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3, axis="x")
    suptitle(fig, title or f"{xlabel} with 95% stratified bootstrap confidence intervals")
    return fig


def plot_performance_profiles(
    profiles: pd.DataFrame, *, xlabel: str = "normalized score τ", title: str | None = None
) -> Figure:
    """Fraction of runs with score > tau against tau, one line and band per strategy."""
    fig = Figure(figsize=(5.6, 3.9), layout="constrained")
    ax = fig.subplots()
    for i, (k, p) in enumerate(profiles.groupby("key", sort=False)):
        color = ALGORITHM_COLORS.get(k, f"C{i}")
        ax.plot(p["tau"], p["fraction"], color=color, lw=1.6, label=_label(k))
        ax.fill_between(p["tau"], p["low"], p["high"], color=color, alpha=0.2, lw=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of runs with score > τ")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    suptitle(fig, title or "Performance profiles (score distributions) with 95% stratified bootstrap bands")
    return fig
