"""Inference over seeds that a referee would accept, for any sweep, on plain numpy: intervals
that cover at n = 3, effects paired by seed where the cells compared share seeds, one rule for
an effect and for its absence, and identical runs counted once. Nothing here reads run files.

    mean_interval(x)                        # Student-t interval of a mean over a few seeds
    bounded_interval(x, (-2, 499))          # covers at any n for values known to lie in a range
    difference(x, y, paired=True)           # Effect of mean(x) - mean(y): paired t or Welch t
    ratio(x, y, paired=True)                # Effect of mean(x) / mean(y): Fieller's interval
    grid_effect(runs, ["beta_ub", "delta"]) # large- minus small-delta cells, seed by seed where paired
    judge(effect, margin=50)                # "an effect that matters", "no effect that matters", ...
    identical_runs(metrics)                 # run -> the first run whose metrics are the same

Why these and not the percentile bootstrap (analysis.intervals): at n = 3 a percentile
bootstrap interval of a mean is nearly the sample's range, and it covers far less than 95 %
at n <= 5. Student-t covers on data that are roughly normal at any n. No interval computed
from the data alone covers on Cartpole's bimodal scores at small n (three seeds that all
solved say nothing of the plateau): where the values' range is known, bounded_interval uses it
(the Dvoretzky-Kiefer-Wolfowitz band of the distribution, Massart's constant, and the means of
its extreme distributions: Anderson 1969), which covers at any n and is wide, as it should be.
tests/test_analysis_inference.py simulates the coverage of both.

The rule (judge), with a margin fixed before the data (the smallest effect that matters):
- the 95 % interval lies beyond the margin on one side: "an effect that matters";
- the 90 % interval lies inside the margin (equivalence by two one-sided tests at 5 %): "no
  effect that matters" where the 95 % interval holds no effect, else "an effect smaller than
  the margin";
- anything else: "inconclusive" (the interval holds effects that matter and effects that do not).
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from .thesis import LARGE_DELTA, SMALL_DELTA

MATTERS = "an effect that matters"
NONE = "no effect that matters"
SMALL = "an effect smaller than the margin"
INCONCLUSIVE = "inconclusive"
LABELS = (MATTERS, NONE, SMALL, INCONCLUSIVE)

T_METHOD = "Student-t over seeds"
PAIRED_METHOD = "paired by seed, Student-t over seeds"
WELCH_METHOD = "unpaired, Welch's t"
FIELLER_METHOD = "unpaired, Fieller's interval"
BOUNDED_METHOD = "DKW band of scores in their known range (Anderson)"
# metrics columns that record how long a run took, not what it learned: they differ between
# two copies of the same run
TIMING = ("wall_seconds",)


# ----------------------------------------------------------------------------- Student's t
def _betainc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), by its continued fraction
    (Lentz's method, as Numerical Recipes' betacf)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    if x > (a + 1.0) / (a + b + 2.0):  # the fraction converges fast only below this point
        return 1.0 - _betainc(b, a, 1.0 - x)
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)) / a
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    f = d
    for m in range(1, 500):
        for num in (
            m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1)),
        ):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            f *= c * d
        if abs(c * d - 1.0) < 1e-15:
            break
    return front * f


def t_cdf(t: float, df: float) -> float:
    """P(T <= t) for Student's t with df degrees of freedom (any df > 0)."""
    tail = 0.5 * _betainc(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


@functools.lru_cache(maxsize=4096)  # the documents ask for a few (p, df) pairs many times
def t_quantile(p: float, df: float) -> float:
    """The p-quantile of Student's t with df degrees of freedom (bisection on t_cdf, to 1e-12)."""
    if not 0.0 < p < 1.0 or not df > 0:
        raise ValueError(f"t_quantile: need 0 < p < 1 and df > 0, got p = {p}, df = {df}")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    low, high = 0.0, 1.0
    while t_cdf(high, df) < p:
        high *= 2.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if t_cdf(mid, df) < p else (low, mid)
        if high - low < 1e-12 * max(1.0, high):
            break
    return 0.5 * (low + high)


def _clean(x) -> np.ndarray:
    x = np.asarray(x, dtype=float).ravel()
    return x[~np.isnan(x)]


# ----------------------------------------------------------------------------- means
def mean_interval(x, confidence: float = 0.95, within: tuple[float, float] | None = None) -> tuple[float, float, float]:
    """The mean of the values and its Student-t interval (NaN interval for fewer than two).
    Unlike a percentile bootstrap it is not confined to the sample's range, so it covers at
    n = 3 on roughly normal data; it may leave the range the values can take, unless cut to
    `within` (a share's (0, 1)), which costs no coverage."""
    x = _clean(x)
    if len(x) == 0:
        return np.nan, np.nan, np.nan
    if len(x) < 2:
        return float(x.mean()), np.nan, np.nan
    half = t_quantile(0.5 + confidence / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    low, high = x.mean() - half, x.mean() + half
    if within is not None:
        low, high = max(low, within[0]), min(high, within[1])
    return float(x.mean()), float(low), float(high)


def bounded_interval(x, bounds: tuple[float, float], confidence: float = 0.95) -> tuple[float, float, float]:
    """The mean of values known to lie in `bounds` = (a, b), with an interval that covers at
    least `confidence` at any n and for any distribution on [a, b] (bimodal returns included):
    the distributions inside the DKW band around the empirical CDF (half-width
    sqrt(log(2 / alpha) / (2 n)), Massart's constant) have means between the two returned
    (Anderson 1969). Wide at small n: with 3 values the band is 0.78 wide."""
    x = _clean(x)
    a, b = map(float, bounds)
    if len(x) == 0:
        return np.nan, np.nan, np.nan
    if (x < a).any() or (x > b).any():
        raise ValueError(f"bounded_interval: values outside the bounds {bounds}: {x[(x < a) | (x > b)][:3]}")
    n = len(x)
    eps = math.sqrt(math.log(2.0 / (1.0 - confidence)) / (2.0 * n))
    edges = np.concatenate([[a], np.sort(x), [b]])
    widths = np.diff(edges)  # [a, x1], [x1, x2], ..., [xn, b]
    cdf = np.arange(n + 1) / n  # the empirical CDF on each of those pieces
    low = a + float((widths * (1.0 - np.minimum(1.0, cdf + eps))).sum())  # mass moved down to a
    high = a + float((widths * (1.0 - np.maximum(0.0, cdf - eps))).sum())  # mass moved up to b
    return float(x.mean()), low, high


# ----------------------------------------------------------------------------- effects
@dataclass(frozen=True)
class Effect:
    """An effect with its 95 % and 90 % intervals (the 90 % one is what equivalence is tested
    on: two one-sided tests at 5 %), over `n` units (seeds where paired, else the smaller
    group's runs), and how it was computed (`method`, named in every table)."""

    estimate: float
    low: float
    high: float
    low90: float
    high90: float
    n: int
    paired: bool
    method: str
    null: float = 0.0  # the value of no effect: 0 for a difference, 1 for a ratio, 0.5 for a P

    def ci(self) -> tuple[float, float, float]:
        """(estimate, low, high) with the 95 % interval, as the documents' fmt_ci takes it."""
        return self.estimate, self.low, self.high

    @property
    def unbounded(self) -> bool:
        """An interval there is data for (n >= 2) that holds values of any size: Fieller's set
        where the denominator's mean is not surely away from zero (ratio). Every other effect
        with n >= 2 has a bounded interval; with n < 2 there is none."""
        return self.n >= 2 and not pd.isna(self.estimate) and pd.isna(self.low)

    def within(self, low: float, high: float) -> "Effect":
        """The effect with its intervals cut to [low, high], the values it can take (a
        difference of two shares lies in [-1, 1]): the true value lies there, so cutting an
        interval to it costs no coverage."""

        def cut(v: float) -> float:
            return v if pd.isna(v) else float(min(max(v, low), high))

        return replace(self, low=cut(self.low), high=cut(self.high), low90=cut(self.low90), high90=cut(self.high90))


NO_EFFECT = Effect(np.nan, np.nan, np.nan, np.nan, np.nan, 0, False, "no data")


def _t_effect(estimate: float, se: float, df: float, n: int, paired: bool, method: str) -> Effect:
    if not df > 0 or np.isnan(se):
        return Effect(float(estimate), np.nan, np.nan, np.nan, np.nan, n, paired, method)
    h95, h90 = (t_quantile(q, df) * se for q in (0.975, 0.95))
    e = float(estimate)
    return Effect(e, e - h95, e + h95, e - h90, e + h90, n, paired, method)


def difference(x, y, paired: bool) -> Effect:
    """mean(x) - mean(y). Paired: x[i] and y[i] are the same seed, and the interval is the
    Student-t interval of the per-seed differences (NaN pairs dropped). Unpaired: Welch's t
    interval (Welch-Satterthwaite degrees of freedom)."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if paired:
        if len(x) != len(y):
            raise ValueError(f"difference: paired samples of different lengths ({len(x)}, {len(y)})")
        d = (x - y)[~(np.isnan(x) | np.isnan(y))]
        if len(d) == 0:
            return replace(NO_EFFECT, paired=True, method=PAIRED_METHOD)
        se = d.std(ddof=1) / math.sqrt(len(d)) if len(d) > 1 else np.nan
        return _t_effect(d.mean(), se, len(d) - 1, len(d), True, PAIRED_METHOD)
    x, y = _clean(x), _clean(y)
    if len(x) == 0 or len(y) == 0:
        return replace(NO_EFFECT, method=WELCH_METHOD)
    if min(len(x), len(y)) < 2:
        return _t_effect(x.mean() - y.mean(), np.nan, 0, min(len(x), len(y)), False, WELCH_METHOD)
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    se = math.sqrt(vx + vy)
    df = (vx + vy) ** 2 / (vx**2 / (len(x) - 1) + vy**2 / (len(y) - 1)) if vx + vy > 0 else len(x) + len(y) - 2
    return _t_effect(x.mean() - y.mean(), se, df, min(len(x), len(y)), False, WELCH_METHOD)


def _fieller(mx: float, my: float, vxx: float, vyy: float, vxy: float, df: float) -> tuple[float, ...]:
    """Fieller's 95 % and 90 % intervals (low, high, low90, high90) of mx / my, from the means'
    variances and covariance: the r with (mx - r my)^2 <= t^2 var(mx - r my), a quadratic in r.
    NaN where the denominator's mean is not surely away from zero (the set is unbounded)."""
    out = []
    for q in (0.975, 0.95):
        t2 = t_quantile(q, df) ** 2
        qa, qb, qc = my * my - t2 * vyy, mx * my - t2 * vxy, mx * mx - t2 * vxx
        disc = qb * qb - qa * qc
        if qa <= 0 or disc < 0:
            out += [np.nan, np.nan]
        else:
            out += [(qb - math.sqrt(disc)) / qa, (qb + math.sqrt(disc)) / qa]
    return tuple(float(v) for v in out)


def ratio(x, y, paired: bool) -> Effect:
    """mean(x) / mean(y) with Fieller's interval: the ratios r for which mean(x) - r mean(y) = 0
    is not rejected by a t test (paired: on the per-seed x - r y, n - 1 degrees of freedom;
    unpaired: the two means' variances added, min(n_x, n_y) - 1 degrees of freedom, which is
    conservative). Exact for normal data, unlike a delta-method or bootstrap interval of a
    ratio; unbounded (NaN) where mean(y)'s own interval holds 0, a ratio whose size, even its
    sign, the data cannot tell."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    method = "paired by seed, Fieller's interval" if paired else FIELLER_METHOD
    if paired:
        keep = ~(np.isnan(x) | np.isnan(y))
        x, y = x[keep], y[keep]
        n = len(x)
        if n < 2:
            est = x.mean() / y.mean() if n and y.mean() != 0 else np.nan
            return Effect(float(est), np.nan, np.nan, np.nan, np.nan, n, True, method, 1.0)
        cov = np.cov(x, y, ddof=1) / n
        vxx, vyy, vxy, df = cov[0, 0], cov[1, 1], cov[0, 1], n - 1
    else:
        x, y = _clean(x), _clean(y)
        n = min(len(x), len(y))
        if n < 2:
            est = x.mean() / y.mean() if n and y.mean() != 0 else np.nan
            return Effect(float(est), np.nan, np.nan, np.nan, np.nan, n, False, method, 1.0)
        vxx, vyy, vxy, df = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y), 0.0, n - 1
    mx, my = x.mean(), y.mean()
    estimate = mx / my if my != 0 else np.nan
    return Effect(float(estimate), *_fieller(mx, my, vxx, vyy, vxy, df), n, paired, method, 1.0)


@dataclass(frozen=True)
class GridEffect:
    """The effect of a grid parameter (delta): the mean over its large-value cells minus the
    mean over its small-value cells (every other key's cells weighted the same), both means,
    their ratio, and the seeds and runs behind them."""

    small: float
    large: float
    difference: Effect
    ratio: Effect
    seeds: int
    runs: int


def grid_effect(
    runs: pd.DataFrame,
    keys: list[str],
    value: str = "score",
    small: tuple[float, ...] = SMALL_DELTA,
    large: tuple[float, ...] = LARGE_DELTA,
    param: str = "delta",
    unit: str = "seed",
) -> GridEffect:
    """The effect of `param` over the cells of `keys` (which include it). Where every cell has
    the same seeds (`unit`), the cells share seeds and the seed is the unit: the effect is
    computed seed by seed (that seed's large cells' mean minus its small cells' mean) and its
    interval is over seeds; otherwise it is unpaired (the cell means' variances added, Welch)."""
    r = runs.dropna(subset=[value])
    r = r[r[param].isin(list(small) + list(large))]
    if r.empty or not r[param].isin(small).any() or not r[param].isin(large).any():
        return GridEffect(np.nan, np.nan, NO_EFFECT, replace(NO_EFFECT, null=1.0), 0, 0)
    table = r.pivot_table(index=unit, columns=keys, values=value, aggfunc="mean")
    cols = table.columns.to_frame(index=False)
    is_small = cols[param].isin(small).to_numpy()
    is_large = cols[param].isin(large).to_numpy()
    cells = table.to_numpy(float)
    paired = len(table) >= 2 and not np.isnan(cells).any()
    means = np.nanmean(cells, axis=0)
    lo, hi = float(means[is_small].mean()), float(means[is_large].mean())
    if paired:
        per_large, per_small = cells[:, is_large].mean(1), cells[:, is_small].mean(1)
        diff, rat = difference(per_large, per_small, True), ratio(per_large, per_small, True)
    else:
        diff, rat = _unpaired_grid(r, keys, value, is_small, is_large, table.columns, lo, hi)
    return GridEffect(lo, hi, diff, rat, int(r[unit].nunique()), len(r))


def _unpaired_grid(r, keys, value, is_small, is_large, columns, lo, hi) -> tuple[Effect, Effect]:
    """Welch's interval of (mean of large cells) - (mean of small cells) from the cells' own
    variances, and the ratio's Fieller interval with the same variances (no covariance)."""
    g = r.groupby(keys)[value]
    var, count = g.var(ddof=1).reindex(columns), g.count().reindex(columns)
    v = (var / count).to_numpy(float)
    k_small, k_large = is_small.sum(), is_large.sum()
    v_small, v_large = v[is_small].sum() / k_small**2, v[is_large].sum() / k_large**2
    counts = count.to_numpy(float)
    if np.isnan(v).any() or (counts < 2).any():
        return (
            Effect(hi - lo, np.nan, np.nan, np.nan, np.nan, int(counts.min()), False, WELCH_METHOD),
            Effect(
                hi / lo if lo else np.nan, np.nan, np.nan, np.nan, np.nan, int(counts.min()), False, FIELLER_METHOD, 1.0
            ),
        )
    parts = np.concatenate([v[is_small] / k_small**2, v[is_large] / k_large**2])
    dfs = np.concatenate([counts[is_small], counts[is_large]]) - 1
    df = (parts.sum()) ** 2 / (parts**2 / dfs).sum() if parts.sum() > 0 else dfs.sum()
    diff = _t_effect(hi - lo, math.sqrt(v_small + v_large), df, int(counts.min()), False, WELCH_METHOD)
    rat = Effect(
        hi / lo if lo else np.nan,
        *_fieller(hi, lo, v_large, v_small, 0.0, df),
        int(counts.min()),
        False,
        FIELLER_METHOD,
        1.0,
    )
    return diff, rat


# ----------------------------------------------------------------------------- the rule
def margin_bounds(effect: Effect, margin: float | tuple[float, float]) -> tuple[float, float]:
    """The bounds (low, high) of the effects that do not matter: null ± margin for a number, the
    margin itself for a pair (a ratio's (0.9, 1 / 0.9)); they must hold the effect's null."""
    lo, hi = (effect.null - margin, effect.null + margin) if np.isscalar(margin) else margin
    if not lo < effect.null < hi:
        raise ValueError(f"judge: the margin's bounds ({lo}, {hi}) must hold the null {effect.null}")
    return lo, hi


def judge(effect: Effect, margin: float | tuple[float, float]) -> str:
    """The effect's reading by one rule (the module's docstring), against a margin fixed
    before the data: a number m (effects within null ± m do not matter) or the bounds
    (low, high) of the effects that do not matter (margin_bounds)."""
    lo, hi = margin_bounds(effect, margin)
    if any(pd.isna(v) for v in (effect.low, effect.high, effect.low90, effect.high90)):
        return INCONCLUSIVE
    if effect.high < lo or effect.low > hi:
        return MATTERS
    if lo < effect.low90 and effect.high90 < hi:
        return NONE if effect.low <= effect.null <= effect.high else SMALL
    return INCONCLUSIVE


def direction(effect: Effect) -> str:
    """'falls' or 'rises' (the estimate against the null), for the wording of a judged effect."""
    return "falls" if effect.estimate < effect.null else "rises"


# ----------------------------------------------------------------------------- identical runs
def identical_runs(metrics: pd.DataFrame, ignore: tuple[str, ...] = TIMING) -> pd.Series:
    """Per run of `metrics` (one row per run and epoch), the first run (in sort order of the
    run names) whose metrics are identical, column by column and epoch by epoch, but for the
    `ignore`d columns (timings): itself where it has no twin. Runs of configs that cannot
    differ (NGOAC at a beta_UB where its KL bound never binds, at every delta) are the same
    run under other names, and count once as evidence."""
    if metrics.empty:
        return pd.Series(dtype=str, name="twin_of")
    cols = [c for c in metrics.columns if c not in ignore and c != "run"]
    m = metrics.assign(run=metrics["run"].astype(str)).sort_values(["run", "epoch"], kind="stable")
    values = m[cols].copy()
    for c in values.select_dtypes(include="object").columns:  # per-dimension columns (obs_mean) hold arrays
        values[c] = values[c].map(lambda v: repr(np.asarray(v).tolist()) if isinstance(v, (np.ndarray, list)) else v)
    hashes = pd.util.hash_pandas_object(values, index=False).to_numpy()  # one per row
    bounds = np.flatnonzero(np.r_[True, m["run"].to_numpy()[1:] != m["run"].to_numpy()[:-1], True])
    digests = {m["run"].iloc[a]: hashlib.sha1(hashes[a:b].tobytes()).digest() for a, b in zip(bounds[:-1], bounds[1:])}
    first = {}
    twin = {run: first.setdefault(d, run) for run, d in digests.items()}
    return pd.Series(twin, name="twin_of").rename_axis("run")


def distinct_runs(runs: pd.DataFrame, twins: pd.Series) -> int:
    """How many of `runs` (a frame with a `run` column) are distinct by `twins` (identical_runs)."""
    names = runs["run"].astype(str)
    return int(names.map(twins).fillna(names).nunique())


# ----------------------------------------------------------------------------- a sweep's effects
def effect_table(
    runs: pd.DataFrame,
    param: str,
    by: str = "beta_ub",
    value: str = "score",
    twins: pd.Series | None = None,
    margin: float | None = None,
) -> pd.DataFrame:
    """The effect of `param` (delta or lambda_) on `value` in any grid: from its smallest to its
    largest value, in each `by` column and pooled over them (every column weighted the same),
    paired by seed where the cells ran the same seeds (grid_effect). One row per column and one
    "all" row: smallest, largest (their means), effect with its 95 % interval, ratio, method,
    seeds and distinct runs (by `twins`, identical_runs; all runs where not given), and, with
    a `margin`, the reading by the one rule (judge)."""
    r = runs.dropna(subset=[value, param])
    values = sorted(r[param].unique())
    if len(values) < 2:
        return pd.DataFrame()
    lo, hi = (values[0],), (values[-1],)
    rows = []
    for name, part, keys in [(b, r[r[by] == b], [param]) for b in sorted(r[by].unique())] + [("all", r, [by, param])]:
        e = grid_effect(part, keys, value, small=lo, large=hi, param=param)
        d = e.difference
        row = {
            by: name,
            f"{param} {values[0]:g}": e.small,
            f"{param} {values[-1]:g}": e.large,
            "effect": d.estimate,
            "low": d.low,
            "high": d.high,
            "ratio": e.ratio.estimate,
            "method": d.method,
            "seeds": e.seeds,
            "distinct runs": len(part) if twins is None else distinct_runs(part, twins),
            "runs": len(part),
        }
        if margin is not None:
            row["reading"] = judge(d, margin)
        rows.append(row)
    return pd.DataFrame(rows)
