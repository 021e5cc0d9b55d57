"""analysis.stats against the definitions of Agarwal et al. (2021) and data with known answers:
IQM, stratified bootstrap CIs (coverage on normal data), probability of improvement
(0.5, 1, Phi(d / sqrt 2)), performance profiles, and runs -> normalized score matrices."""

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

import analysis
from analysis import stats


def phi(x: float) -> float:
    return 0.5 * (1 + math.erf(x / math.sqrt(2)))


def trim_mean_25(values) -> float:
    """The paper's IQM written out: sort, drop floor(N/4) at each end, average the rest."""
    v = np.sort(np.asarray(values, float).ravel())
    g = int(0.25 * len(v))
    return float(v[g : len(v) - g].mean())


# ----------------------------------------------------------------------------- IQM
def test_iqm_is_the_mean_of_the_middle_half():
    assert stats.iqm(np.arange(1, 9)) == 4.5  # drops 1, 2 and 7, 8
    assert stats.iqm(np.arange(10)) == 4.5  # floor(2.5) = 2 dropped at each end
    assert stats.iqm(np.arange(8.0).reshape(4, 2)) == 3.5  # pooled over runs and tasks
    outliers = np.array([[1, 2], [3, 4], [-1e9, 1e9], [2.5, 3.5]])
    assert stats.iqm(outliers) == pytest.approx(trim_mean_25(outliers)) == pytest.approx(2.75)
    assert stats.iqm(np.array([7.0, 7.0, 7.0])) == 7.0  # three runs: nothing to cut
    rng = np.random.default_rng(0)
    for shape in [(5, 3), (7, 2), (13, 4), (3, 1)]:
        a = rng.normal(size=shape)
        assert stats.iqm(a) == pytest.approx(trim_mean_25(a))


def test_iqm_leaves_out_missing_runs_and_takes_stacks():
    a = np.array([[1.0, 10.0], [2.0, 20.0], [np.nan, 30.0], [4.0, np.nan]])
    assert stats.iqm(a) == pytest.approx(trim_mean_25([1, 2, 4, 10, 20, 30]))
    stack = np.stack([a, a + 1, a * 2])
    assert np.allclose(stats.iqm(stack), [stats.iqm(a), stats.iqm(a + 1), stats.iqm(a * 2)])


# ----------------------------------------------------------------------------- probability of improvement
def test_probability_of_improvement_known_values():
    x = np.random.default_rng(1).normal(size=(6, 3))
    assert stats.probability_of_improvement(x, x) == 0.5  # identical: every tie counts 1/2
    assert stats.probability_of_improvement(x + 100, x) == 1.0  # separated
    assert stats.probability_of_improvement(x, x + 100) == 0.0
    # one task by hand: pairs (1,2) < (1,3) < (2,2) = (2,3) <  ->  0.5 / 4
    assert stats.probability_of_improvement(np.array([1.0, 2.0]), np.array([2.0, 3.0])) == 0.125
    # averaged over tasks, each task weighted equally: 1 and 0.5
    xs = np.c_[np.ones(4) * 5, np.arange(4.0)]
    ys = np.c_[np.zeros(3), np.arange(4.0)[:3]]
    ys = np.vstack([ys, [np.nan, 3.0]])  # a missing run of y on task 0
    assert stats.probability_of_improvement(xs, ys) == pytest.approx((1.0 + 0.5) / 2)
    with pytest.raises(ValueError, match="tasks"):
        stats.probability_of_improvement(np.ones((3, 2)), np.ones((3, 3)))


def test_probability_of_improvement_of_shifted_normals_is_phi_d_over_sqrt2():
    rng = np.random.default_rng(2)
    for d in (0.0, 0.5, 1.0, 2.0):  # 40 tasks of 300 runs each: standard error about 0.004
        x = rng.normal(d, 1, size=(300, 40))
        y = rng.normal(0, 1, size=(300, 40))
        assert stats.probability_of_improvement(x, y) == pytest.approx(phi(d / math.sqrt(2)), abs=0.015)


def test_probability_of_improvement_is_the_mann_whitney_u_over_nm():
    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 4, 7).astype(float), rng.integers(0, 4, 5).astype(float)
    u = sum((xi > yj) + 0.5 * (xi == yj) for xi in x for yj in y)  # U statistic of x
    assert stats.probability_of_improvement(x, y) == pytest.approx(u / (len(x) * len(y)))


# ----------------------------------------------------------------------------- bootstrap and intervals
def test_stratified_bootstrap_resamples_within_tasks():
    a = np.c_[np.zeros(5), np.ones(5), np.r_[np.arange(3.0) + 10, np.nan, np.nan]]
    b = stats.stratified_bootstrap(a, 400, np.random.default_rng(0))
    assert b.shape == (400, 5, 3)
    assert (b[:, :, 0] == 0).all() and (b[:, :, 1] == 1).all()  # tasks never mix
    assert np.isnan(b[:, 3:, 2]).all() and np.isin(b[:, :3, 2], [10, 11, 12]).all()
    assert len(np.unique(b[:, :3, 2].sum(axis=1))) > 3  # runs are drawn with replacement


def test_interval_estimates_cover_the_known_mean():
    """95% percentile intervals of the IQM of normal data contain the true centre (the IQM of a
    symmetric distribution is its mean) in about 95% of repeated experiments."""
    rng = np.random.default_rng(4)
    mu, experiments, hits = 3.0, 200, 0
    widths = {}
    for i in range(experiments):
        scores = {"a": rng.normal(mu, 1.0, size=(20, 2))}
        est = stats.interval_estimates(scores, stats.iqm, reps=500, seed=i)
        lo, hi = est.loc["a", ["low", "high"]]
        hits += lo <= mu <= hi
        widths.setdefault(20, []).append(hi - lo)
    assert 0.88 <= hits / experiments <= 0.99
    # four times the runs: about half the width
    for i in range(30):
        est = stats.interval_estimates({"a": rng.normal(mu, 1.0, size=(80, 2))}, stats.iqm, reps=500, seed=i)
        widths.setdefault(80, []).append(est.loc["a", "high"] - est.loc["a", "low"])
    assert np.mean(widths[80]) / np.mean(widths[20]) == pytest.approx(0.5, abs=0.1)


def test_interval_estimates_frame_pairs_and_reproducibility():
    rng = np.random.default_rng(5)
    scores = {"ngoac": rng.normal(1, 1, (10, 3)), "oac": rng.normal(0, 1, (10, 3)), "same": np.full((4, 2), 2.0)}
    est = stats.interval_estimates(scores, stats.iqm, reps=300)
    assert list(est.columns) == ["estimate", "low", "high", "runs", "tasks"]
    assert (est["low"] <= est["estimate"]).all() and (est["estimate"] <= est["high"]).all()
    assert est.loc["same"].tolist() == [2.0, 2.0, 2.0, 8, 2]  # no spread, no interval
    assert est.loc["ngoac", "estimate"] == stats.iqm(scores["ngoac"])
    again = stats.interval_estimates({"ngoac": scores["ngoac"]}, stats.iqm, reps=300)
    assert again.loc["ngoac"].equals(est.loc["ngoac"])  # one stream per key and seed
    # any function of a (runs, tasks) array, called per replicate
    med = stats.interval_estimates({"oac": scores["oac"]}, lambda s: float(np.median(s[:, 0])), reps=200)
    assert med.loc["oac", "estimate"] == np.median(scores["oac"][:, 0])
    # pairs: probability of improvement
    poi = stats.interval_estimates(
        {"oac": (scores["ngoac"], scores["oac"]), "sep": (scores["ngoac"] + 50, scores["oac"])},
        stats.probability_of_improvement,
        reps=500,
    )
    assert poi.loc["sep"][["estimate", "low", "high"]].tolist() == [1.0, 1.0, 1.0]
    assert 0.5 < poi.loc["oac", "low"] < poi.loc["oac", "estimate"] < poi.loc["oac", "high"] <= 1.0
    with pytest.raises(ValueError, match="confidence"):
        stats.interval_estimates(scores, stats.iqm, confidence=95)


# ----------------------------------------------------------------------------- performance profiles
def test_performance_profile_is_the_fraction_of_runs_above_tau():
    one = np.linspace(0.1, 1.0, 10)[:, None]
    prof = stats.performance_profile({"a": one}, [0.0, 0.55, 1.0], reps=200)
    assert prof["fraction"].tolist() == [1.0, 0.5, 0.0]
    # tasks weighted equally: task 0 has 2 runs above tau, task 1 one run of 4
    a = np.array([[5.0, 0.0], [6.0, 0.0], [np.nan, 0.0], [np.nan, 9.0]])
    assert stats.score_distribution(a, [1.0])[0] == pytest.approx((1.0 + 0.25) / 2)
    rng = np.random.default_rng(6)
    x, y = rng.normal(size=(8, 3)), rng.normal(1, 1, (8, 3))
    prof = stats.performance_profile({"x": x, "y": y}, reps=300)
    for _, p in prof.groupby("key"):
        assert (np.diff(p["fraction"].to_numpy()) <= 1e-12).all()  # non-increasing in tau
        assert ((p["low"] <= p["fraction"] + 1e-12) & (p["fraction"] <= p["high"] + 1e-12)).all()
        assert p["low"].min() >= 0 and p["high"].max() <= 1
    both = np.r_[x.ravel(), y.ravel()]
    assert len(prof) == 2 * 101 and prof["tau"].min() == both.min() and prof["tau"].max() == both.max()


# ----------------------------------------------------------------------------- runs -> scores
def bench_runs(envs=("cartpole", "ant"), algs=("sac", "oac", "ngoac"), seeds=(0, 1, 2)):
    base = {"cartpole": 400.0, "ant": 3000.0}
    rows = [
        dict(
            run=f"b/{a}_{e}_{s}",
            status="finished",
            seeds=1,
            algorithm=a,
            env=e,
            seed=s,
            beta_ub=1.0,
            score=base[e] + (10.0 if e == "cartpole" else 100.0) * i + s,
        )
        for e in envs
        for i, a in enumerate(algs)
        for s in seeds
    ]
    return pd.DataFrame(rows)


def test_score_matrix_normalizes_each_environment_by_min_max():
    runs = bench_runs()
    m = stats.score_matrix(runs)
    assert m.tasks == ["cartpole", "ant"] and list(m.scores) == ["sac", "oac", "ngoac"]
    assert m.bounds == {"cartpole": (400.0, 422.0), "ant": (3000.0, 3202.0)}
    assert m.scores["sac"][0, 0] == 0.0 and m.scores["ngoac"][2, 0] == 1.0 and m.scores["ngoac"][2, 1] == 1.0
    assert m.raw["oac"][:, 1].tolist() == [3100.0, 3101.0, 3102.0] and m.runs["oac"] == [3, 3]
    # the probability of improvement does not depend on the normalization
    raw = stats.score_matrix(runs, normalize="none")
    assert (
        stats.probability_of_improvement(m.scores["ngoac"], m.scores["oac"])
        == stats.probability_of_improvement(raw.scores["ngoac"], raw.scores["oac"])
        == 1.0
    )
    ref = stats.score_matrix(runs, normalize={"cartpole": (0, 500), "ant": (0, 5000)})
    assert ref.scores["sac"][0].tolist() == [0.8, 0.6]


def test_score_matrix_missing_runs_and_bad_input():
    runs = bench_runs()
    runs.loc[(runs["algorithm"] == "oac") & (runs["env"] == "ant") & (runs["seed"] == 1), "status"] = "failed"
    m = stats.score_matrix(runs)
    assert m.runs["oac"] == [3, 2] and np.isnan(m.scores["oac"][2, 1])
    assert stats.score_matrix(runs[runs["env"] == "cartpole"]).tasks == ["cartpole"]
    with pytest.raises(ValueError, match="no scored runs of SAC on Ant"):
        stats.score_matrix(runs[~((runs["algorithm"] == "sac") & (runs["env"] == "ant"))], envs=["cartpole", "ant"])
    two = pd.concat([runs, runs.assign(beta_ub=4.0, run=runs["run"] + "x")])
    with pytest.raises(ValueError, match="differ in beta_ub"):
        stats.score_matrix(two)
    with pytest.raises(ValueError, match="normalize"):
        stats.score_matrix(runs, normalize="zscore")


def test_figures_of_the_estimates():
    m = stats.score_matrix(bench_runs())
    est = stats.interval_estimates(m.scores, stats.iqm, reps=200)
    fig = stats.plot_interval_estimates(est)
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["SAC", "OAC", "NGOAC"]
    assert len(fig.axes[0].patches) == 3
    fig = stats.plot_performance_profiles(stats.performance_profile(m.scores, reps=200))
    assert len(fig.axes[0].lines) == 3
    assert analysis.iqm is stats.iqm and analysis.interval_estimates is stats.interval_estimates


REFERENCE = Path(__file__).with_name("fixtures") / "rliable_reference.json"


def test_the_estimates_agree_with_rliables_frozen_outputs():
    """rliable's own outputs for fixed inputs, computed once where it imports (rliable does not
    import beside pandas 3; how: the header of tests/fixtures/make_rliable_reference.py), so this
    runs everywhere. Point estimates are exact; the bootstrap intervals are random in both
    libraries (other draws), so with 50,000 replicates each they agree to the Monte-Carlo error
    of a percentile, well under 0.01 on scores in [0, 1]."""
    ref = json.loads(REFERENCE.read_text())
    x, y = np.array(ref["x"]), np.array(ref["y"])
    assert stats.iqm(x) == pytest.approx(ref["iqm"], abs=1e-12)
    assert ref["iqm_point_of_get_interval_estimates"] == pytest.approx(ref["iqm"], abs=1e-12)
    assert stats.probability_of_improvement(x, y) == pytest.approx(ref["probability_of_improvement"], abs=1e-12)
    est = stats.interval_estimates({"x": x}, stats.iqm, reps=ref["reps"], seed=0).loc["x"]
    assert est["estimate"] == pytest.approx(ref["iqm"], abs=1e-12)
    assert [est["low"], est["high"]] == pytest.approx(ref["iqm_interval"], abs=0.01)
    poi = stats.interval_estimates({"p": (x, y)}, stats.probability_of_improvement, reps=ref["reps"], seed=0).loc["p"]
    assert poi["estimate"] == pytest.approx(ref["probability_of_improvement"], abs=1e-12)
    assert [poi["low"], poi["high"]] == pytest.approx(ref["probability_of_improvement_interval"], abs=0.01)
