"""Grid tables, best pairs and their writers, on generated sweeps whose scores are known."""

import io

import numpy as np
import pandas as pd
import pytest

import analysis
from analysis import best_pairs, difference, grid_table, tables, to_csv, to_latex, to_markdown

import analysis_data as ad

BETAS, DELTAS, SEEDS = [0, 1, 2], [0.1, 1.0, 10.0, 100.0], [0, 1, 2]


@pytest.fixture(scope="module")
def res(tmp_path_factory):
    root = tmp_path_factory.mktemp("t")
    cfgs = ad.grid("oac", ["cartpole", "ant"], BETAS, DELTAS, SEEDS, epochs=25)
    failed = ad.run_id(ad.make_config("oac", "cartpole", 2, 2, 10.0, epochs=25))
    running = ad.run_id(ad.make_config("oac", "cartpole", 1, 2, 10.0, epochs=25))
    absent = ad.run_id(ad.make_config("oac", "cartpole", 0, 1, 0.1, epochs=25))
    ad.make_sweep(
        root,
        "g",
        cfgs,
        histograms=False,
        overrides={
            failed: dict(status="failed", reason="NaN loss", epochs_done=10),
            running: dict(status="running", epochs_done=24),
            absent: dict(status="absent"),
        },
    )
    return analysis.load(root / "g")


def expected(env, b, d, seeds=SEEDS):
    return float(np.mean([ad.known_score("oac", env, b, d, s) for s in seeds]))


def test_grid_cells_are_means_over_seeds(res):
    t = grid_table(res.runs, "oac", "ant")
    assert t.param == "delta"
    assert list(t.mean.index) == BETAS and list(t.mean.columns) == DELTAS
    for b in BETAS:
        for d in DELTAS:
            assert t.mean.loc[b, d] == pytest.approx(expected("ant", b, d))
            assert t.std.loc[b, d] == pytest.approx(1.0)  # seeds 0, 1, 2 add 0, 1, 2
    assert (t.n == 3).all().all() and not t.any_short
    assert t.title == "Mean rewards of OAC in the Ant environment (cf. Table C.5)"


def test_failed_unfinished_and_missing_seeds_are_left_out_and_flagged(res):
    t = grid_table(res.runs, "oac", "cartpole")
    # (2, 10): seed 2 failed, seed 1 still running -> only seed 0 counts
    assert t.n.loc[2, 10.0] == 1 and t.planned.loc[2, 10.0] == 3
    assert t.mean.loc[2, 10.0] == pytest.approx(expected("cartpole", 2, 10.0, [0]))
    # (1, 0.1): seed 0 never started (absent) -> seeds 1 and 2
    assert t.n.loc[1, 0.1] == 2 and t.planned.loc[1, 0.1] == 3
    assert t.mean.loc[1, 0.1] == pytest.approx(expected("cartpole", 1, 0.1, [1, 2]))
    assert t.short.sum().sum() == 2 and t.any_short
    f = t.frame()
    assert f.loc["2", "10"] == f"{expected('cartpole', 2, 10.0, [0]):.1f}† (1/3)"
    assert f.loc["0", "0.1"] == f"{expected('cartpole', 0, 0.1):.1f}"
    md = to_markdown(t)
    assert "† fewer seeds than planned" in md
    # the running run counts when asked for
    t2 = grid_table(res.runs, "oac", "cartpole", statuses=("finished", "running"))
    assert t2.n.loc[2, 10.0] == 2


def test_std_and_seeds_in_the_printed_cells(res):
    t = grid_table(res.runs, "oac", "ant")
    f = t.frame(std=True, seeds=True)
    assert f.loc["1", "100"] == f"{expected('ant', 1, 100.0):.1f} ± 1.0 (3)"
    assert f.index.name == "β_UB" and f.columns.name == "δ"
    md = to_markdown(t, std=True, seeds=True)
    assert md.splitlines()[0] == "| β_UB \\ δ | 0.1 | 1 | 10 | 100 |"
    assert f"| 1 | {f.loc['1', '0.1']} |" in md


def test_grid_refuses_runs_that_differ_in_other_fields(tmp_path):
    cfgs = ad.grid("ngoac", ["cartpole"], [0], [1.0], [0]) + ad.grid("ngoac", ["cartpole"], [0], [1.0], [0], n_mc=10)
    r = analysis.load(ad.make_sweep(tmp_path, "x", cfgs))
    with pytest.raises(ValueError, match=r"differ in n_mc \(10, \d+\)"):
        grid_table(r.runs, "ngoac", "cartpole")
    with pytest.raises(ValueError, match="no runs of oac on ant"):
        grid_table(r.runs, "oac", "ant")


def test_best_pairs_order_and_ties(tmp_path):
    # cartpole cell means: a tie at rank 2 and a tie at the cut-off (rank 4 with n=4)
    means = {
        (0, 0.1): 10.0,
        (0, 1.0): 50.0,
        (1, 0.1): 40.0,
        (1, 1.0): 40.0,
        (2, 0.1): 30.0,
        (2, 1.0): 30.0,
        (3, 0.1): 5.0,
        (3, 1.0): 1.0,
    }
    cfgs = ad.grid("oac", ["cartpole", "ant"], [0, 1, 2, 3], [0.1, 1.0], [0, 1])
    r = analysis.load(
        ad.make_sweep(
            tmp_path,
            "x",
            cfgs,
            histograms=False,
            score=lambda c: (
                means[(c["beta_ub"], c["delta"])] + (2 * c["seed"] - 1) + (1000.0 if c["env"] == "ant" else 0.0)
            ),
        )
    )
    bp = best_pairs(r.runs, "oac", n=4)
    cp = bp.pairs[bp.pairs["env"] == "cartpole"]
    assert list(cp["rank"]) == [1, 2, 2, 4, 4]
    assert list(zip(cp["beta_ub"], cp["value"])) == [(0, 1.0), (1, 0.1), (1, 1.0), (2, 0.1), (2, 1.0)]
    assert list(cp["tied"]) == [False, True, True, True, True]
    assert list(cp["mean"]) == pytest.approx([50, 40, 40, 30, 30])
    assert bp.envs == ["cartpole", "ant"]  # the thesis's order
    f = bp.frame()
    assert list(f[("Cartpole", "#")]) == ["1", "2=", "2=", "4=", "4="]
    assert list(f[("Ant", "#")]) == ["1", "2=", "2=", "4=", "4="]
    md = to_markdown(bp)
    assert md.splitlines()[0].startswith("| **Cartpole** |") and "k= is shared by tied pairs" in md
    top1 = best_pairs(r.runs, "oac", n=1, envs=["ant"])
    assert len(top1.pairs) == 1 and top1.pairs["mean"].iloc[0] == pytest.approx(1050)


def test_writers(res):
    t = grid_table(res.runs, "oac", "cartpole")
    tex = to_latex(t, std=True, label="tab:x")
    assert r"\begin{tabular}{lrrrr}" in tex and r"\multicolumn{4}{c}{$\delta$}" in tex
    assert r"$\beta_{UB}$ & 0.1 & 1 & 10 & 100 \\" in tex and r"$^\dagger$" in tex and r"$\pm$" in tex
    assert r"\caption{Mean rewards of OAC in the Cartpole environment (cf. Table C.2). $^\dagger$" in tex
    assert r"\label{tab:x}" in tex
    csv = to_csv(t)
    back = pd.read_csv(io.StringIO(csv))
    assert list(back.columns) == ["algorithm", "env", "beta_ub", "param", "value", "mean", "std", "n", "planned"]
    assert len(back) == 12 and back["mean"].to_numpy() == pytest.approx(t.cells["mean"].to_numpy())
    bp = best_pairs(res.runs, "oac")
    btex = to_latex(bp)
    assert r"\multicolumn{4}{c}{Cartpole} & \multicolumn{4}{c}{Ant}" in btex and r"\# & $\beta_{UB}$" in btex
    assert "rank,tied,beta_ub" in to_csv(bp)


def test_difference(res):
    a = grid_table(res.runs, "oac", "ant")
    b = grid_table(res.runs, "oac", "cartpole")
    d = difference(a, b)
    assert d.mean.loc[0, 0.1] == pytest.approx(a.mean.loc[0, 0.1] - b.mean.loc[0, 0.1])
    assert d.std.isna().all().all()


# ----------------------------------------------------------------------------- success shares
def test_wilson_interval_matches_its_closed_form_and_stays_in_the_unit_interval():
    from analysis import intervals

    share, low, high = intervals.wilson_interval(np.array([0, 3, 9, 10]), np.array([10, 10, 10, 10]))
    assert share.tolist() == [0.0, 0.3, 0.9, 1.0]
    # Wilson's interval for 9 of 10 at 95%: [0.596, 0.982]; 10 of 10: [0.722, 1]; 0 of 10: [0, 0.278]
    assert low[2] == pytest.approx(0.5958, abs=1e-4) and high[2] == pytest.approx(0.9821, abs=1e-4)
    assert low[3] == pytest.approx(0.7225, abs=1e-4) and high[3] == 1.0
    assert low[0] == 0.0 and high[0] == pytest.approx(0.2775, abs=1e-4)
    assert np.isnan(intervals.wilson_interval(0, 0)[0])
    assert analysis.solved_share([497.0, 210.0, np.nan, 451.0], 450.0)[0] == pytest.approx(2 / 3)


def test_success_table_counts_the_seeds_that_solved_per_cell():
    runs = pd.DataFrame(
        {
            "run": [f"r{i}" for i in range(6)],
            "algorithm": "oac",
            "env": "cartpole",
            "beta_ub": 4.0,
            "delta": [0.1, 0.1, 0.1, 10.0, 10.0, 10.0],
            "lambda_": 1.0,
            "seed": [0, 1, 2, 0, 1, 2],
            "seeds": 1,
            "status": ["finished"] * 5 + ["failed"],
            "score": [497.0, 460.0, 205.0, 210.0, 450.0, np.nan],
        }
    )
    t = analysis.success_table(runs, "oac", "cartpole")
    cells = t.cells.set_index("value")
    assert cells.loc[0.1, "mean"] == pytest.approx(2 / 3) and cells.loc[0.1, "n"] == 3
    assert cells.loc[10.0, "mean"] == pytest.approx(1 / 2) and cells.loc[10.0, "n"] == 2  # 450 counts as solved
    assert cells.loc[10.0, "planned"] == 3 and t.any_short  # the failed seed is marked
    assert cells.loc[0.1, "low"] < 2 / 3 < cells.loc[0.1, "high"]
    assert t.frame().loc["4", "0.1"] == f"0.67 [{cells.loc[0.1, 'low']:.2f}, {cells.loc[0.1, 'high']:.2f}]"
    thesis = analysis.load(analysis.THESIS_DIR)
    with pytest.raises(ValueError, match="cell means of several seeds"):
        analysis.success_table(thesis.runs, "oac", "cartpole")


def test_stability_finds_the_first_solved_evaluation_the_share_held_after_it_and_the_falls():
    runs = {
        "holds": [100, 460, 470, 480, 490],
        "falls": [300, 455, 250, 470, 100, 460],  # two falls: to 250 and to 100
        "sags": [460, 350, 460],  # between the bars: not a fall
        "never": [100, 200, 449],
    }
    metrics = pd.DataFrame(
        [dict(run=r, epoch=20 * (i + 1), eval_return=v) for r, vs in runs.items() for i, v in enumerate(vs)]
        + [dict(run="holds", epoch=30, eval_return=np.nan)]  # an epoch without evaluation
    )
    s = tables.stability(metrics, solved=450, fallen=300)
    assert s.loc["holds", "first_solved"] == 40 and s.loc["holds", "share_after"] == 1.0
    assert s.loc["falls", "falls"] == 2 and s.loc["falls", "fall_epochs"] == [60, 100]
    assert s.loc["falls", "share_after"] == pytest.approx(3 / 5)
    assert s.loc["sags", "falls"] == 0 and s.loc["sags", "share_after"] == pytest.approx(2 / 3)
    assert np.isnan(s.loc["never", "first_solved"]) and np.isnan(s.loc["never", "share_after"])
    assert s.loc["never", "fall_epochs"] == []


def test_scores_at_an_earlier_epoch_are_the_score_a_run_ending_there_would_have():
    epochs = np.arange(10, 101, 10)
    metrics = pd.concat(
        [
            pd.DataFrame(dict(run="long", epoch=epochs, eval_return=epochs.astype(float))),
            pd.DataFrame(dict(run="short", epoch=epochs[:5], eval_return=[1.0, np.nan, 3.0, 4.0, 5.0])),
        ]
    )
    s = tables.scores_at(metrics, [30, 50, 100])
    assert list(s.columns) == [30, 50, 100] and set(s.index) == {"long", "short"}
    assert s.loc["long", 30] == 20.0 and s.loc["long", 50] == 30.0 and s.loc["long", 100] == 80.0  # the last five
    assert s.loc["short", 50] == pytest.approx(13 / 4)  # a missing evaluation is skipped, as in a run's score
    assert np.isnan(s.loc["short", 100])  # it never reached epoch 100


def test_scores_at_the_last_epoch_are_the_runs_own_scores():
    """On committed runs of different lengths (Ant's calibration: 250 and 320 epochs)."""
    res = analysis.load(analysis.thesis.THESIS_DIR.parent / "reproduction" / "ant-calibration")
    last = res.runs.set_index("run")["epoch"]
    s = tables.scores_at(res.metrics, sorted(set(last)))
    at_end = pd.Series({run: s.loc[run, end] for run, end in last.items()})
    pd.testing.assert_series_equal(at_end, res.runs.set_index("run")["score"], check_names=False)
    assert s[320].notna().sum() == (last == 320).sum() == 3
