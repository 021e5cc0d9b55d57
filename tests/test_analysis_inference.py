"""analysis.inference: intervals that cover at small n (coverage simulated), paired and
unpaired effects against scipy, Fieller's ratio, the effect/equivalence rule on constructed
cases, the delta effect of a grid seed by seed, and identical runs counted once."""

import numpy as np
import pandas as pd
import pytest

from analysis import inference, intervals

REPS = 2000  # simulated samples per coverage check: a 95 % interval's coverage +- 0.01 (1 sd)
CARTPOLE = (-2.0, 499.0)  # the range of a Cartpole score (erratum 6: at most 499 an episode)


def _covers(method, samples, truth) -> float:
    hits = 0
    for x in samples:
        _, low, high = method(x)
        hits += low <= truth <= high
    return hits / len(samples)


def _bimodal(rng, p_solved: float, shape) -> tuple[np.ndarray, float]:
    """Scores like Cartpole's: a seed solves (~497) with probability p, else stays on the plateau
    (~220, spread 50); clipped to the score's range. Returns the samples and the true mean."""
    solved = rng.random(shape) < p_solved
    plateau = np.clip(rng.normal(220.0, 50.0, shape), *CARTPOLE)
    top = np.clip(rng.normal(497.0, 1.5, shape), *CARTPOLE)
    return np.where(solved, top, plateau), p_solved * 497.0 + (1 - p_solved) * 220.0  # clipping moves < 0.01


@pytest.mark.parametrize("n", [3, 5, 10])
def test_the_t_interval_covers_on_normal_data_where_the_percentile_bootstrap_does_not(n):
    rng = np.random.default_rng(n)
    samples = rng.normal(100.0, 20.0, (REPS, n))
    assert _covers(inference.mean_interval, samples, 100.0) >= 0.92
    if n == 3:  # the defect this replaces: at n = 3 the percentile bootstrap is about the sample's range
        old = _covers(lambda x: intervals.mean_interval(x, reps=400), samples[:500], 100.0)
        assert old < 0.85


@pytest.mark.parametrize("n", [3, 5, 10])
@pytest.mark.parametrize("p_solved", [0.5, 0.9])
def test_the_bounded_interval_covers_on_bimodal_scores_where_no_interval_from_the_data_alone_does(n, p_solved):
    rng = np.random.default_rng([n, int(10 * p_solved)])
    samples, truth = _bimodal(rng, p_solved, (REPS, n))
    assert _covers(lambda x: inference.bounded_interval(x, CARTPOLE), samples, truth) >= 0.92
    if n == 3 and p_solved == 0.9:  # three seeds that all solved say nothing of the plateau
        assert _covers(inference.mean_interval, samples, truth) < 0.5


def test_the_bounded_interval_is_the_values_range_moved_by_the_dkw_band():
    mean, low, high = inference.bounded_interval([497.0, 495.0, 499.0], CARTPOLE)
    eps = np.sqrt(np.log(2 / 0.05) / 6)  # n = 3
    assert mean == pytest.approx(497.0)
    assert low == pytest.approx(-2.0 + (1 - eps) * (495.0 + 2.0))  # all of the band's mass moved down to -2
    assert high == 499.0
    with pytest.raises(ValueError, match="outside the bounds"):
        inference.bounded_interval([500.0, 10.0], CARTPOLE)


def test_t_quantiles_and_intervals_agree_with_scipy():
    stats = pytest.importorskip("scipy.stats")
    for df in (1, 2, 2.7, 4, 9, 29, 200):
        for p in (0.6, 0.9, 0.95, 0.975, 0.995, 0.05):
            assert inference.t_quantile(p, df) == pytest.approx(stats.t.ppf(p, df), rel=1e-9, abs=1e-9)
    rng = np.random.default_rng(3)
    x, y = rng.normal(1.0, 1.0, 6), rng.normal(0.0, 2.0, 6)
    paired = inference.difference(x, y, paired=True)
    ref = stats.ttest_rel(x, y).confidence_interval(0.95)
    assert (paired.low, paired.high) == pytest.approx((ref.low, ref.high))
    assert paired.paired and paired.n == 6
    welch = inference.difference(x, y[:4], paired=False)
    ref = stats.ttest_ind(x, y[:4], equal_var=False).confidence_interval(0.95)
    assert (welch.low, welch.high) == pytest.approx((ref.low, ref.high))
    assert not welch.paired and welch.n == 4
    ref90 = stats.ttest_ind(x, y[:4], equal_var=False).confidence_interval(0.90)
    assert (welch.low90, welch.high90) == pytest.approx((ref90.low, ref90.high))


def test_pairing_by_seed_removes_what_the_seeds_share():
    rng = np.random.default_rng(0)
    seed_effect = rng.normal(0.0, 100.0, 5)  # what a seed gives every cell it runs in
    x, y = 300 + seed_effect + rng.normal(0, 5, 5), 280 + seed_effect + rng.normal(0, 5, 5)
    paired, unpaired = inference.difference(x, y, True), inference.difference(x, y, False)
    assert paired.low > 0  # the 20-point effect shows once each seed is compared with itself
    assert unpaired.low < 0 < unpaired.high
    with pytest.raises(ValueError, match="different lengths"):
        inference.difference([1.0, 2.0], [1.0], paired=True)


def test_fiellers_ratio_covers_and_is_unbounded_where_the_denominator_may_be_zero():
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(REPS):
        base = rng.normal(1000.0, 150.0, 3)
        e = inference.ratio(0.8 * base + rng.normal(0, 60.0, 3), base, paired=True)
        hits += e.low <= 0.8 <= e.high
    assert hits / REPS >= 0.92
    e = inference.ratio([5.0, -3.0, 4.0], [1.0, -2.0, 1.5], paired=False)
    assert np.isnan(e.low) and np.isnan(e.high) and e.null == 1.0
    assert inference.judge(e, (0.9, 1 / 0.9)) == inference.INCONCLUSIVE


def test_an_unbounded_interval_is_printed_as_one_never_as_a_bare_number():
    """Fieller's set where the denominator may be zero holds ratios of any size: the documents
    say so ("[unbounded]"), where a bare estimate would read as one without an interval (n = 1)."""
    from analysis.documents.document import fmt_ci, fmt_effect

    unbounded = inference.ratio([430.0, 800.0], [1628.0, 900.0], paired=True)  # two seeds that disagree
    assert unbounded.unbounded and fmt_effect(unbounded, 2) == f"{unbounded.estimate:.2f} [unbounded]"
    one_seed = inference.ratio([689.0], [1330.0], paired=True)  # no interval at all
    assert not one_seed.unbounded and fmt_effect(one_seed, 2) == "0.52"
    bounded = inference.ratio([200.0, 220.0, 190.0], [1000.0, 1100.0, 900.0], paired=True)
    assert not bounded.unbounded and fmt_effect(bounded, 2) == fmt_ci(*bounded.ci(), 2) != "0.20"
    difference = inference.difference([1.0, 2.0], [0.0, 1.5], paired=True)
    assert not difference.unbounded and fmt_effect(difference) == fmt_ci(*difference.ci())


def _effect(low, high, low90, high90, null=0.0):
    return inference.Effect((low + high) / 2, low, high, low90, high90, 5, True, "constructed", null)


@pytest.mark.parametrize(
    "interval, label",
    [
        ((-320.0, -280.0, -315.0, -285.0), inference.MATTERS),  # all beyond -50
        ((60.0, 90.0, 62.0, 88.0), inference.MATTERS),  # beyond +50
        ((-30.0, 20.0, -25.0, 15.0), inference.NONE),  # inside, holds 0
        ((-40.0, -10.0, -35.0, -15.0), inference.SMALL),  # inside, excludes 0
        ((-82.7, 4.8, -72.6, -5.4), inference.INCONCLUSIVE),  # NGOAC's delta effect, paired
        ((-70.0, -20.0, -60.0, -25.0), inference.INCONCLUSIVE),  # a fall, but of a size not shown against 50
        ((-55.0, 10.0, -48.0, 5.0), inference.NONE),  # the 95 % interval crosses, the 90 % one does not
    ],
)
def test_the_rule_on_constructed_cases(interval, label):
    assert inference.judge(_effect(*interval), 50.0) == label


def test_the_rule_on_ratios_and_bad_margins():
    assert inference.judge(_effect(0.81, 0.94, 0.83, 0.93, null=1.0), (0.9, 1 / 0.9)) == inference.INCONCLUSIVE
    assert inference.judge(_effect(0.95, 1.04, 0.96, 1.03, null=1.0), (0.9, 1 / 0.9)) == inference.NONE
    assert inference.judge(_effect(-0.45, -0.18, -0.4, -0.2, null=1.0), (0.9, 1 / 0.9)) == inference.MATTERS
    assert inference.judge(_effect(np.nan, np.nan, np.nan, np.nan), 50.0) == inference.INCONCLUSIVE
    with pytest.raises(ValueError, match="must hold the null"):
        inference.judge(_effect(0.9, 1.0, 0.9, 1.0, null=1.0), (1.1, 1.2))
    assert inference.direction(_effect(-3.0, -1.0, -3.0, -1.0)) == "falls"


def _grid(seeds, beta_ubs=(0.0, 16.0), deltas=(0.1, 1.0, 100.0, 1000.0), offset=None):
    rows = []
    for b in beta_ubs:
        for d in deltas:
            for s in seeds:
                score = 400.0 + 10 * s - (100.0 if d >= 100 else 0.0) * (1 + s) + (b == 16) * 5
                rows.append(dict(run=f"r-{b}-{d}-{s}", beta_ub=b, delta=d, seed=s, score=score))
    return pd.DataFrame(rows)


def test_a_grid_effect_is_computed_seed_by_seed_where_the_cells_share_seeds():
    runs = _grid(range(4))
    g = inference.grid_effect(runs, ["beta_ub", "delta"])
    per_seed = np.array([-100.0 * (1 + s) for s in range(4)])  # large minus small, seed by seed
    ref = inference.difference(per_seed, np.zeros(4), paired=True)
    assert g.difference.paired and g.seeds == 4 and g.runs == len(runs)
    assert g.difference.estimate == pytest.approx(per_seed.mean())
    assert (g.difference.low, g.difference.high) == pytest.approx((ref.low, ref.high))
    assert g.ratio.estimate == pytest.approx(g.large / g.small)


def test_a_grid_effect_is_unpaired_where_cells_have_other_seeds():
    runs = _grid(range(4))
    runs.loc[runs["delta"] >= 100, "seed"] += 10  # the large-delta cells ran other seeds
    g = inference.grid_effect(runs, ["beta_ub", "delta"])
    assert not g.difference.paired and g.difference.method == inference.WELCH_METHOD
    assert g.difference.estimate == pytest.approx(g.large - g.small)
    assert g.difference.low < g.difference.estimate < g.difference.high


def test_identical_runs_are_found_and_counted_once():
    base = pd.DataFrame({"epoch": [1, 2, 3], "eval_return": [10.0, np.nan, 30.0], "kl": [0.1, 0.2, 0.3]})
    metrics = pd.concat(
        [
            base.assign(run="b", wall_seconds=[1.0, 2.0, 3.0]),
            base.assign(run="a", wall_seconds=[5.0, 6.0, 7.0]),  # the same run, timed otherwise
            base.assign(run="c", wall_seconds=[1.0, 2.0, 3.0], kl=[0.1, 0.2, 0.31]),
        ],
        ignore_index=True,
    )
    twins = inference.identical_runs(metrics)
    assert twins.to_dict() == {"a": "a", "b": "a", "c": "c"}
    # a per-dimension column (the normalizer's running mean) holds arrays: compared by value
    arrays = metrics.assign(obs_mean=[np.array([0.1, float(e)], dtype=np.float32) for e in metrics["epoch"]])
    arrays.loc[arrays["run"] == "b", "obs_mean"] = pd.Series(
        [np.array([0.1, 9.0], dtype=np.float32)] * 3, index=arrays.index[arrays["run"] == "b"]
    )
    assert inference.identical_runs(arrays).to_dict() == {"a": "a", "b": "b", "c": "c"}
    assert inference.distinct_runs(pd.DataFrame({"run": ["a", "b", "c"]}), twins) == 2
    assert inference.identical_runs(metrics.iloc[0:0]).empty


def test_a_sweeps_effect_table_pairs_by_seed_counts_twins_and_reads_by_the_margin():
    runs = _grid(range(4))
    metrics = pd.DataFrame({"run": runs["run"], "epoch": 1, "eval_return": runs["score"], "kl": np.arange(len(runs))})
    # two cells of seed 0 whose runs are the same run under two names
    twin = runs.index[(runs["seed"] == 0) & (runs["beta_ub"] == 0.0) & (runs["delta"] == 1.0)][0]
    first = runs.index[(runs["seed"] == 0) & (runs["beta_ub"] == 0.0) & (runs["delta"] == 0.1)][0]
    metrics.loc[twin, ["eval_return", "kl"]] = metrics.loc[first, ["eval_return", "kl"]]
    table = inference.effect_table(runs, "delta", twins=inference.identical_runs(metrics), margin=30.0)
    assert list(table["beta_ub"]) == [0.0, 16.0, "all"]
    pooled = table.set_index("beta_ub").loc["all"]
    per_seed = np.array([-100.0 * (1 + s) for s in range(4)])  # delta 1000 minus delta 0.1, seed by seed
    assert pooled["effect"] == pytest.approx(per_seed.mean())
    assert pooled["method"] == inference.PAIRED_METHOD and pooled["seeds"] == 4
    assert (pooled["distinct runs"], pooled["runs"]) == (len(runs) - 1, len(runs))
    assert pooled["reading"] == inference.MATTERS
    assert inference.effect_table(runs[runs["delta"] == 0.1], "delta").empty
