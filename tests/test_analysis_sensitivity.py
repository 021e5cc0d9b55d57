"""analysis.sensitivity: fANOVA importance on grids with known answers (a parameter without
effect gets ~0, a dominating one ~1, additive and pure-interaction grids decompose exactly),
robustness (cells within 10% of the best, negative and zero scores too), the table, the
words and the figures, and the numbers of the thesis's own grids."""

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

import analysis
from analysis import sensitivity

import analysis_data as ad

BETAS, DELTAS = (0, 1, 2, 4, 8), (0.1, 1, 10, 100)


def noise(b, v, s, sd=5.0):
    """Seed noise, fixed per (cell, seed)."""
    return sd * np.random.default_rng([int(b * 10), int(v * 10), s]).normal()


def test_a_parameter_without_effect_has_importance_near_zero():
    runs = ad.grid_runs(lambda b, v, s: 100 + 40 * math.log2(1 + b) + noise(b, v, s))  # delta does nothing
    imp = sensitivity.importance(runs, "oac", "cartpole")
    assert list(imp.index) == ["delta", "beta_ub", "interaction"]
    assert imp["delta"] < 0.02 and imp["beta_ub"] > 0.95
    assert imp.sum() == pytest.approx(1.0)
    runs = ad.grid_runs(lambda b, v, s: 100 - 30 * math.log10(v) + noise(b, v, s))  # beta_ub does nothing
    imp = sensitivity.importance(runs, "oac", "cartpole")
    assert imp["delta"] > 0.95 and imp["beta_ub"] < 0.02


def test_importance_interval_brackets_the_estimate_and_shrinks_with_less_noise():
    quiet = ad.grid_runs(lambda b, v, s: 100 - 30 * math.log10(v) + noise(b, v, s, sd=0.5))
    loud = ad.grid_runs(lambda b, v, s: 100 - 30 * math.log10(v) + noise(b, v, s, sd=40.0))
    for runs in (quiet, loud):
        ci = sensitivity.importance_interval(runs, "oac", "cartpole", reps=500)
        assert list(ci.index) == ["delta", "beta_ub", "interaction"]
        assert ci["estimate"].tolist() == pytest.approx(sensitivity.importance(runs, "oac", "cartpole").tolist())
        assert ((ci["low"] <= ci["estimate"] + 1e-12) & (ci["estimate"] <= ci["high"] + 1e-12)).all()
    q, wide = (
        sensitivity.importance_interval(quiet, "oac", "cartpole", reps=500),
        sensitivity.importance_interval(loud, "oac", "cartpole", reps=500),
    )
    assert q.loc["delta", "low"] > 0.95  # delta dominates, whatever the resample
    assert (wide["high"] - wide["low"]).loc["delta"] > 5 * (q["high"] - q["low"]).loc["delta"]
    exact = ad.grid_runs(lambda b, v, s: 100 - 30 * math.log10(v) + b)  # no seed noise: no width
    ci = sensitivity.importance_interval(exact, "oac", "cartpole", reps=200)
    assert np.allclose(ci["low"], ci["estimate"]) and np.allclose(ci["high"], ci["estimate"])


def test_importance_interval_needs_per_seed_scores():
    with pytest.raises(ValueError, match="per-seed"):
        sensitivity.importance_interval(analysis.load(analysis.THESIS_DIR).runs, "oac", "cartpole")


def test_additive_and_interaction_grids_decompose_exactly():
    a = {0.1: -1.0, 1: 1.0, 10: -1.0, 100: 1.0}  # Var a = 1
    b = {0: -(3**0.5), 1: 3**0.5}  # Var b = 3
    runs = ad.grid_runs(lambda bb, v, s: a[v] + b[bb], betas=(0, 1), seeds=(0,))
    imp = sensitivity.importance(runs, "oac", "cartpole")
    assert imp["delta"] == pytest.approx(0.25) and imp["beta_ub"] == pytest.approx(0.75)
    assert imp["interaction"] == pytest.approx(0.0, abs=1e-12)
    runs = ad.grid_runs(lambda bb, v, s: a[v] * b[bb], betas=(0, 1), seeds=(0,))  # zero-mean product
    imp = sensitivity.importance(runs, "oac", "cartpole")
    assert imp["delta"] == pytest.approx(0.0, abs=1e-12) and imp["interaction"] == pytest.approx(1.0)
    flat = ad.grid_runs(lambda bb, v, s: 7.0)
    assert sensitivity.importance(flat, "oac", "cartpole").tolist() == [0.0, 0.0, 0.0]


def test_cells_weigh_the_same_whatever_their_seeds():
    runs = ad.grid_runs(lambda b, v, s: b + math.log10(v) + s, seeds=(0, 1, 2))
    fewer = runs[~((runs["beta_ub"] == 8) & (runs["seed"] > 0))]  # one row with one seed
    fewer = fewer.assign(score=np.where(fewer["beta_ub"] == 8, fewer["score"] + 1, fewer["score"]))  # same cell mean
    assert np.allclose(
        sensitivity.importance(fewer, "oac", "cartpole"), sensitivity.importance(runs, "oac", "cartpole")
    )
    cells = sensitivity.grid_cells(fewer, "oac", "cartpole")
    assert len(cells) == 20 and set(cells.loc[cells["beta_ub"] == 8, "n"]) == {1}


def test_unfinished_runs_incomplete_grids_and_bad_input():
    runs = ad.grid_runs(lambda b, v, s: b + v)
    runs.loc[(runs["beta_ub"] == 8) & (runs["delta"] == 100), "status"] = "failed"
    with pytest.raises(ValueError, match="incomplete: 1 of 20 cells"):
        sensitivity.importance(runs, "oac", "cartpole")
    assert sensitivity.importance(runs, "oac", "cartpole", statuses=("finished", "failed"))["delta"] > 0
    with pytest.raises(ValueError, match="method"):
        sensitivity.importance(runs, "oac", "cartpole", method="sobol")
    with pytest.raises(ValueError, match="no runs of SAC"):
        sensitivity.importance(runs, "sac", "cartpole", params=["beta_ub"])
    with pytest.raises(ValueError, match="differ in online_fraction"):
        two = pd.concat([runs.assign(online_fraction=0.0), runs.assign(online_fraction=0.5)])
        sensitivity.importance(two, "oac", "cartpole")
    t = sensitivity.sensitivity_table(runs)
    assert "incomplete" in t.loc[0, "note"] and np.isnan(t.loc[0, "importance_param"])


def test_fanova_through_optuna():
    runs = ad.grid_runs(lambda b, v, s: 100 + 40 * math.log2(1 + b) + noise(b, v, s), seeds=(0, 1))
    try:
        import sklearn  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="needs scikit-learn"):
            sensitivity.importance(runs, "oac", "cartpole", method="fanova")
        pytest.skip("scikit-learn not installed: Optuna's fANOVA unavailable (method='exact' tested above)")
    imp = sensitivity.importance(runs, "oac", "cartpole", method="fanova", n_trees=16, seed=0)
    exact = sensitivity.importance(runs, "oac", "cartpole")
    assert imp["delta"] < 0.05 and imp["beta_ub"] > 0.85
    assert np.allclose(imp[["delta", "beta_ub"]], exact[["delta", "beta_ub"]], atol=0.1)
    again = sensitivity.importance(runs, "oac", "cartpole", method="fanova", n_trees=16, seed=0)
    assert imp.equals(again)  # seeded


def test_robustness_counts_cells_within_ten_percent_of_the_best():
    def grid(values):
        cells = dict(zip([(b, d) for b in (0, 1) for d in (0.1, 1)], values))
        return ad.grid_runs(lambda b, v, s: cells[(b, v)], betas=(0, 1), values=(0.1, 1), seeds=(0,))

    assert sensitivity.robustness(grid([100, 95, 89, 50]), "oac", "cartpole") == 0.5  # >= 90
    assert sensitivity.robustness(grid([100, 95, 90, 50]), "oac", "cartpole") == 0.75  # 90 is within
    assert sensitivity.robustness(grid([100, 95, 89, 50]), "oac", "cartpole", threshold=0.5) == 1.0
    assert sensitivity.robustness(grid([-100, -105, -111, -300]), "oac", "cartpole") == 0.5  # >= -110
    assert sensitivity.robustness(grid([0, -1, 0, -0.5]), "oac", "cartpole") == 0.5  # best 0: only 0


def test_sensitivity_table_words_and_figures():
    oac = ad.grid_runs(lambda b, v, s: 400 - 60 * math.log10(v) + noise(b, v, s), algorithm="oac")
    ngoac = ad.grid_runs(lambda b, v, s: 440 + 2 * b + noise(b, v, s), algorithm="ngoac")
    runs = pd.concat([oac, ngoac], ignore_index=True)
    t = sensitivity.sensitivity_table(runs)
    assert list(t.columns) == sensitivity.TABLE_COLUMNS and list(t["algorithm"]) == ["oac", "ngoac"]
    o, n = t.iloc[0], t.iloc[1]
    assert o["importance_param"] > 0.95 and n["importance_param"] < 0.05
    assert o["best_value"] == 0.1 and n["best_beta_ub"] == 8 and o["cells"] == 20
    assert n["robustness"] == 1.0 and o["within"] == 5  # NGOAC's cells: 440..456; OAC's: delta 0.1
    assert 0 < o["noise"] < 0.05  # seed noise sd 5 against a spread of 67
    wide = sensitivity.importance_frame(t)
    assert list(wide.columns) == [
        "OAC: δ",
        "OAC: β_UB",
        "OAC: interaction",
        "NGOAC: δ",
        "NGOAC: β_UB",
        "NGOAC: interaction",
    ]
    assert list(wide.index) == ["Cartpole"]
    assert sensitivity.robustness_frame(t).loc["Cartpole", "NGOAC: within 10% of best"] == "20/20 (100%)"
    text = sensitivity.describe_sensitivity(t)
    assert "OAC's score depends mostly on δ (δ 1.00" in text and "NGOAC's mostly on β_UB" in text
    assert "these numbers support the claim that NGOAC is less sensitive" in text
    assert "seed noise alone would give" in text
    fig = sensitivity.plot_importance(t)
    assert len(fig.axes[0].patches) == 6  # 2 strategies x 3 parts
    fig = sensitivity.plot_robustness(runs)
    assert len(fig.axes[0].patches) == 2 and len(fig.axes[1].lines) == 3  # + the threshold line
    assert analysis.importance is sensitivity.importance and analysis.sensitivity_table is sensitivity.sensitivity_table


def test_the_thesis_grids():
    thesis = analysis.load(analysis.THESIS_DIR)
    t = sensitivity.sensitivity_table(thesis.runs).set_index(["algorithm", "env"])
    assert len(t) == 9 and (t["note"] == "").all() and t["noise"].isna().all()
    assert t.loc[("oac", "ant"), "importance_param"] == pytest.approx(0.831, abs=1e-3)
    assert t.loc[("ngoac", "cartpole"), "importance_param"] == pytest.approx(0.090, abs=1e-3)
    assert t.loc[("oac", "cartpole"), ["within", "cells"]].tolist() == [18, 48]
    assert t.loc[("ngoac", "cartpole"), ["within", "cells"]].tolist() == [33, 48]
    assert t.loc[("oac_reptrick", "cartpole"), "cells"] == 32
    for env in ("cartpole", "ant", "humanoid"):  # NGOAC's score depends less on delta than OAC's
        assert t.loc[("ngoac", env), "importance_param"] < t.loc[("oac", env), "importance_param"]
    text = sensitivity.describe_sensitivity(t.reset_index(), source="the thesis's tables")
    assert "the thesis's tables support the claim" in text and "(by one cell on Ant and Humanoid)" in text
