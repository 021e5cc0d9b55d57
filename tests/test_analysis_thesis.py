"""The thesis's own numbers (results/thesis/) load like a results folder, and the same table
code rebuilds its best-pair Tables 5.2, 5.3 and C.1 from its grid Tables C.2 to C.10."""

import pandas as pd
import pytest

import analysis
from analysis import best_pairs, grid_table, thesis_best_pairs

SHARED = analysis.THESIS_DIR.parents[2] / "shared" / "thesis"


@pytest.fixture(scope="module")
def thesis():
    return analysis.load(analysis.THESIS_DIR)


def test_reference_folder_holds_the_shared_data():
    for name in ("grid_tables.csv", "best_pairs.csv"):
        if (SHARED / name).exists():
            assert (analysis.THESIS_DIR / name).read_text() == (SHARED / name).read_text()


def test_thesis_loads_like_a_results_folder(thesis):
    assert thesis.reference and not thesis.problems
    runs = thesis.runs
    assert len(runs) == 384 and set(runs["status"]) == {"finished"} and set(runs["seeds"]) == {5}
    assert thesis.metrics.empty and thesis.histograms.empty
    t = grid_table(runs, "oac", "cartpole")  # Table C.2
    assert t.mean.loc[8, 1.0] == 472.5 and t.mean.loc[64, 1000.0] == 82.6
    assert list(t.mean.columns) == [0.1, 1, 10, 100, 200, 1000] and list(t.mean.index) == [0, 1, 2, 4, 8, 16, 32, 64]
    assert not t.any_short and (t.n == 5).all().all() and t.std.isna().all().all()
    # every cell equals grid_tables.csv
    csv = pd.read_csv(analysis.THESIS_DIR / "grid_tables.csv")
    for (alg, env), g in csv.groupby(["algorithm", "env"]):
        t = grid_table(runs, alg, env)
        for r in g.itertuples():
            assert t.mean.loc[r.beta_ub, r.value] == r.mean_reward


def test_lambda_grid_follows_erratum_2(thesis):
    t = grid_table(thesis.runs, "oac_reptrick", "cartpole")  # Table C.4
    assert t.param == "lambda_" and list(t.mean.columns) == [0.01, 0.1, 1.0, 10.0]
    assert t.frame().columns.name == "λ"
    rt = thesis.runs[thesis.runs["algorithm"] == "oac_reptrick"]
    assert sorted(rt["printed_value"].unique()) == [0.01, 0.1, 10, 100]


@pytest.mark.parametrize("algorithm,table", [("oac", "5.2"), ("ngoac", "5.3"), ("oac_reptrick", "C.1")])
def test_best_pair_tables_are_rebuilt_from_the_grid_tables(thesis, algorithm, table):
    rebuilt = best_pairs(thesis.runs, algorithm)
    printed = thesis_best_pairs(algorithm)
    assert f"Table {table}" in printed.title and f"Table {table}" in rebuilt.title
    assert rebuilt.envs == printed.envs == ["cartpole", "ant", "humanoid"]
    for env in printed.envs:
        rb = rebuilt.pairs[rebuilt.pairs["env"] == env]
        pr = printed.pairs[printed.pairs["env"] == env]
        assert list(pr["rank"]) == [1, 2, 3, 4, 5]
        by_pair = {(r.beta_ub, r.value): r for r in rb.itertuples()}
        for p in pr.itertuples():
            r = by_pair[(p.beta_ub, p.value)]  # the printed pair is in the rebuilt table
            # erratum 3: the grid cells print the best-pair numbers to one decimal (mostly cut,
            # 3567.46 -> 3567.4; in places rounded, 472.46 -> 472.5): equal within 0.1
            assert abs(r.mean - p.mean) <= 0.1 + 1e-9
            size = int((rb["rank"] == r.rank).sum())  # a tie spans ranks rank .. rank + size - 1
            assert r.rank <= p.rank <= r.rank + size - 1
        extra = set(by_pair) - {(p.beta_ub, p.value) for p in pr.itertuples()}
        for pair in extra:  # only a tie at the cut-off adds a pair
            r = by_pair[pair]
            assert r.tied and r.rank + int((rb["rank"] == r.rank).sum()) - 1 > 5


def test_table_c1_tie_at_rank_5(thesis):
    bp = best_pairs(thesis.runs, "oac_reptrick")
    cp = bp.pairs[bp.pairs["env"] == "cartpole"]
    assert len(cp) == 6
    last = cp[cp["rank"] == 5]
    assert list(zip(last["beta_ub"], last["value"], last["mean"])) == [(32, 0.01, 467.7), (64, 10.0, 467.7)]
    assert list(bp.frame()[("Cartpole", "#")])[-2:] == ["5=", "5="]
    for env in ("ant", "humanoid"):
        assert list(bp.pairs.loc[bp.pairs["env"] == env, "rank"]) == [1, 2, 3, 4, 5]
