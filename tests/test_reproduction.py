"""REPRODUCTION.md is rebuilt from the committed study and must equal the committed file;
its statistics on data with known answers; `sweep reproduction --check`."""

import argparse
import re
import subprocess
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

import analysis
from analysis import inference, intervals, tables
from analysis.documents import reproduction
from analysis.documents.reproduction import changes
from analysis.documents.document import markdown_table, sign
from launcher.commands import reproduction as reproduction_command


def test_the_committed_document_is_what_the_committed_data_gives():
    study = reproduction.Study.load(reproduction.RESULTS_DIR)
    text = reproduction.render(
        study, reproduction.RESULTS_DIR / reproduction.FIGURES, reproduction.DOCUMENT, write_figures=False
    )
    committed = reproduction.DOCUMENT.read_text()
    assert text == committed, "REPRODUCTION.md differs from the committed data: rebuild it with `sweep reproduction`"
    for link in re.findall(r"!\[[^]]*\]\(([^)]+)\)", committed):  # every figure it shows is committed
        assert (reproduction.DOCUMENT.parent / link).is_file(), link
    for link in re.findall(r"\]\(([^)]+\.mp4)\)", committed):  # and every video it links, an MP4
        assert (reproduction.DOCUMENT.parent / link).read_bytes()[4:8] == b"ftyp", link
    # and the converse: no figure left behind that the document no longer shows (a renamed one)
    linked = {(reproduction.DOCUMENT.parent / link).resolve() for link in re.findall(r"\]\(([^)]+)\)", committed)}
    figures = reproduction.RESULTS_DIR / reproduction.FIGURES
    unlinked = sorted(f.name for f in figures.iterdir() if f.resolve() not in linked)
    assert not unlinked, f"{figures} holds files REPRODUCTION.md does not link (remove them): {unlinked}"
    for claim in ("C1", "C2", "C3", "C4", "C5"):
        assert re.search(
            rf"^\| {claim} \| (reproduced|partly reproduced|not reproduced|inconclusive|not measured)( \(preliminary\))? \|",
            committed,
            re.M,
        ), claim


def test_check_fails_on_a_document_that_drifted(tmp_path, capsys):
    """A copy of the checkout's layout (the study linked in), so that the figure links match."""
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "reproduction").symlink_to(reproduction.RESULTS_DIR)
    drifted = tmp_path / "REPRODUCTION.md"
    drifted.write_text(reproduction.DOCUMENT.read_text().replace("| C1 |", "| C1 (edited) |"))
    p = argparse.ArgumentParser()
    reproduction_command.add_arguments(p)
    argv = ["--results", str(tmp_path / "results" / "reproduction"), "--out", str(drifted), "--check"]
    assert reproduction_command.main(p.parse_args(argv)) == 1
    assert "differs" in capsys.readouterr().err
    drifted.write_text(reproduction.DOCUMENT.read_text())
    assert reproduction_command.main(p.parse_args(argv)) == 0
    assert drifted.read_text() == reproduction.DOCUMENT.read_text()  # --check writes nothing


def test_a_missing_study_or_thesis_folder_is_bad_input(tmp_path, capsys):
    from launcher.cli import main as sweep

    assert sweep(["reproduction", "--results", str(tmp_path / "nowhere"), "--check"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"sweep reproduction: error: {tmp_path / 'nowhere'}: no such results folder (run the sweeps of "
        "sweeps/reproduction/ first)"
    ]
    assert sweep(["reproduction", "--thesis", str(tmp_path / "nothesis"), "--check"]) == 2
    assert f"{tmp_path / 'nothesis'}: no such results folder" in capsys.readouterr().err


def _grid(effect: float, sd: float, seeds: int = 4) -> pd.DataFrame:
    rng = np.random.default_rng(1)
    rows = [
        dict(
            beta_ub=b,
            delta=d,
            seed=s,
            score=300.0 + (effect if d in reproduction.LARGE_DELTA else 0.0) + 10 * b + sd * rng.normal(),
        )
        for b in (0.0, 4.0)
        for d in (0.1, 1.0, 10.0, 100.0, 1000.0)
        for s in range(seeds)
    ]
    return pd.DataFrame(rows)


def test_delta_effect_finds_a_fall_and_brackets_it():
    eff = intervals.delta_effect(_grid(-150.0, 20.0), ["beta_ub", "delta"])
    assert eff["low"] < eff["effect"] < eff["high"] < 0 and sign(eff) == "falls"
    assert eff["effect"] == pytest.approx(-150.0, abs=25.0)
    flat = intervals.delta_effect(_grid(0.0, 20.0), ["beta_ub", "delta"])
    assert flat["low"] < 0 < flat["high"] and sign(flat) == "no clear change"
    exact = intervals.delta_effect(_grid(40.0, 0.0), ["beta_ub", "delta"])  # no seed noise: no width, a clear rise
    assert exact["low"] == pytest.approx(40.0) and exact["high"] == pytest.approx(40.0) and sign(exact) == "rises"


def test_the_delta_effect_gives_the_ratio_of_large_over_small_delta_from_the_same_replicates():
    runs = _grid(-150.0, 20.0)
    eff = intervals.delta_effect(runs, ["beta_ub", "delta"])
    assert eff["ratio"] == pytest.approx(eff["large"] / eff["small"])
    cells, boot = intervals.cell_bootstrap(runs, ["beta_ub", "delta"])  # a plain bootstrap of the same cells
    small, large = cells["delta"].isin(intervals.SMALL_DELTA), cells["delta"].isin(intervals.LARGE_DELTA)
    expected = np.percentile(boot[large].mean(0) / boot[small].mean(0), [2.5, 97.5])
    assert [eff["ratio_low"], eff["ratio_high"]] == pytest.approx(expected)
    assert eff["ratio_low"] < eff["ratio"] < eff["ratio_high"] < 1  # a fall: well below 1
    exact = intervals.delta_effect(_grid(-100.0, 0.0), ["beta_ub", "delta"])
    assert exact["ratio_low"] == pytest.approx(exact["ratio"]) == pytest.approx(exact["ratio_high"])
    below_zero = intervals.delta_effect(
        _grid(-100.0, 0.0).assign(score=lambda r: r["score"] - 1000), ["beta_ub", "delta"]
    )
    assert np.isnan([below_zero["ratio"], below_zero["ratio_low"]]).all() and below_zero["effect"] == pytest.approx(
        -100
    )


def test_a_ratio_of_means_resamples_each_side_and_is_undefined_over_a_mean_near_zero():
    x, y = np.array([900.0, 1000.0, 1100.0]), np.array([1800.0, 2000.0, 2200.0, np.nan])
    ratio, low, high = intervals.mean_ratio(x, y, reps=4000)
    assert ratio == pytest.approx(0.5) and 0.4 < low < 0.5 < high < 0.6
    rng = np.random.default_rng(intervals.SEED)  # the plain bootstrap, drawn in the same order
    bx = x[rng.integers(0, 3, size=(4000, 3))].mean(1)
    by = y[:3][rng.integers(0, 3, size=(4000, 3))].mean(1)
    assert [low, high] == pytest.approx(np.percentile(bx / by, [2.5, 97.5]))
    assert intervals.mean_ratio([3.0, 3.0], [2.0, 2.0]) == (1.5, 1.5, 1.5)
    one = intervals.mean_ratio([3.0], [2.0, 4.0])
    assert one[0] == 1.0 and np.isnan(one[1:]).all()
    assert np.isnan(intervals.mean_ratio([3.0, 4.0], [-5.0, 6.0])).all()  # a replicate's mean of y is <= 0
    assert np.isnan(intervals.mean_ratio([], [1.0])).all()


def test_cell_bootstrap_resamples_within_cells():
    runs = pd.DataFrame(dict(a=["x", "x", "y", "y", "y"], score=[1.0, 3.0, 10.0, 10.0, 10.0]))
    cells, boot = intervals.cell_bootstrap(runs, ["a"], reps=500)
    assert cells["mean"].tolist() == [2.0, 10.0] and cells["n"].tolist() == [2, 3]
    assert set(np.unique(boot[0])) <= {1.0, 2.0, 3.0} and (boot[1] == 10.0).all()


def test_mean_interval_stays_in_the_range_of_the_values():
    m, lo, hi = intervals.mean_interval([1.0, 2.0, 3.0, 499.0, 499.0])
    assert m == pytest.approx(200.8) and 1.0 <= lo < m < hi <= 499.0
    assert intervals.mean_interval([4.0, 4.0]) == (4.0, 4.0, 4.0)
    assert np.isnan(intervals.mean_interval([5.0])[1]) and np.isnan(intervals.mean_interval([])[0])


def test_a_claim_of_no_fall_holds_only_where_its_interval_rules_out_the_margin():
    margin = reproduction.study.NO_FALL_SCORE
    small = intervals.delta_effect(_grid(-10.0, 5.0, seeds=5), ["beta_ub", "delta"])  # a small fall, tight
    assert sign(small) == "falls" and intervals.rules_out(small["low"], small["high"], below=-margin)
    noisy = intervals.delta_effect(_grid(0.0, 150.0, seeds=3), ["beta_ub", "delta"])  # no fall, few noisy seeds
    assert noisy["low"] < -margin and not intervals.rules_out(noisy["low"], noisy["high"], below=-margin)
    big = intervals.delta_effect(_grid(-150.0, 20.0), ["beta_ub", "delta"])
    assert not intervals.rules_out(big["low"], big["high"], below=-margin)
    assert intervals.rules_out(0.40, 0.60, below=0.35, above=0.65)
    assert not intervals.rules_out(0.40, 0.70, above=0.65) and not intervals.rules_out(0.30, 0.60, below=0.35)
    assert not intervals.rules_out(np.nan, 0.5, above=0.65)  # no interval rules out nothing


@pytest.mark.parametrize(
    "kept_file, commit, claims",
    [
        (changes.PREVIOUS, changes.PREVIOUS_COMMIT, ["C1", "C2", "C3", "C4", "C5"]),
        (
            changes.RULES_PREVIOUS,
            changes.RULES_COMMIT,
            ["C1", "C2", "C3", "C4", "C5", "C2 (Ant)", "C3 (Ant)", "C3 (Humanoid)"],
        ),
        (
            changes.FRESH_PREVIOUS,
            changes.FRESH_COMMIT,
            ["C1", "C2", "C3", "C4", "C5", "C2 (Ant)", "C3 (Ant)", "C3 (Humanoid)"],
        ),
    ],
)
def test_the_verdicts_before_the_rerun_are_those_of_the_document_at_their_commit(kept_file, commit, claims):
    kept = pd.read_csv(reproduction.RESULTS_DIR / kept_file)
    shown = subprocess.run(
        ["git", "show", f"{commit}:REPRODUCTION.md"],
        cwd=reproduction.ROOT,
        capture_output=True,
        text=True,
    )
    if shown.returncode != 0:
        pytest.skip(f"git cannot show commit {commit} here (a shallow clone?): {shown.stderr.strip()}")
    pd.testing.assert_frame_equal(kept, changes.verdict_table(shown.stdout))
    assert list(kept["claim"]) == claims
    with pytest.raises(ValueError, match="no verdicts' table"):
        changes.verdict_table("# a document without verdicts\n")


def test_a_claims_change_since_the_fresh_seeds_says_rerun_still_to_rerun_or_never_needed():
    fresh = pd.DataFrame(dict(claim=["C4", "C2", "C3 (Humanoid)"], verdict="partly reproduced")).set_index("claim")
    rerun = changes.since_fresh_seeds(
        "C4", "inconclusive", ("benchmark",), {"benchmark": {"study2"}}, fresh, "changed", "old", set()
    )
    assert rerun == ("changed", "rerun at `study2` on seeds that chose nothing (`c4-benchmark-study2`)")
    waiting = changes.since_fresh_seeds(
        "C2", "partly reproduced", ("grid",), {"grid": {"study"}}, fresh, "unchanged", "old", {"grid"}
    )
    assert waiting == ("unchanged", "its sweeps not yet rerun on fresh seeds; the change before: old")
    never = changes.since_fresh_seeds(
        "C3 (Humanoid)", "partly reproduced", ("humanoid",), {"humanoid": {"study"}}, fresh, "changed", "old", {"grid"}
    )
    assert never[0] == "unchanged" and never[1].startswith("the same runs (no seed of theirs chose a setting)")
    # Ant's corners, rerun where SAC walks: at study3, on fresh seeds; before any has finished, said so
    ant = pd.DataFrame(dict(claim=["C2 (Ant)"], verdict="partly reproduced")).set_index("claim")
    walked = changes.since_fresh_seeds(
        "C2 (Ant)", "reproduced", ("ant",), {"ant": {"study3"}}, ant, "changed", "x", set()
    )
    assert walked == ("changed", f"rerun at `study3` on seeds that chose nothing (`{reproduction.SWEEPS['ant']}`)")
    unrun = changes.since_fresh_seeds("C2 (Ant)", "not measured", ("ant",), {"ant": set()}, ant, "changed", "x", set())
    assert unrun == ("changed", f"`{reproduction.SWEEPS['ant']}` has no finished runs yet")


def test_a_verdict_comes_from_its_parts_shown_refuted_or_open():
    verdict_of = reproduction.study.verdict_of
    assert verdict_of(["yes", "yes"]) == "reproduced"
    assert verdict_of(["yes", "open"]) == verdict_of(["yes", "no"]) == "partly reproduced"
    assert verdict_of(["no", "open"]) == verdict_of(["no"]) == "not reproduced"
    assert verdict_of(["open", "open"]) == verdict_of([]) == "inconclusive"


@pytest.mark.parametrize(
    "interval, falls, does_not_fall",
    [
        ((-320.0, -280.0, -315.0, -285.0), "yes", "no"),  # a fall beyond the margin of 50
        ((-40.0, -10.0, -35.0, -15.0), "no", "yes"),  # a fall smaller than the margin holds "does not fall"
        ((-82.7, 4.8, -72.6, -5.4), "open", "open"),  # NGOAC's delta effect on Cartpole, paired
        ((60.0, 90.0, 62.0, 88.0), "no", "yes"),  # a rise that matters is not a fall
        ((np.nan, np.nan, np.nan, np.nan), "open", "open"),
    ],
)
def test_a_claims_half_is_read_by_the_rule_on_its_side_of_the_margin(interval, falls, does_not_fall):
    claim_half = reproduction.study.claim_half
    effect = inference.Effect((interval[0] + interval[1]) / 2, *interval, 5, True, "constructed")
    assert claim_half(effect, 50.0, "falls") == falls
    assert claim_half(effect, 50.0, "does not fall") == does_not_fall
    p = inference.Effect(0.28, 0.0, 0.64, 0.04, 0.6, 5, False, "constructed", 0.5)  # C5's NGOAC: P
    assert claim_half(p, (0.35, 0.65), "does not rise") == "yes"  # its 90 % interval stays below 0.65
    assert claim_half(p, (0.35, 0.65), "rises") == "no"
    with pytest.raises(ValueError, match="unknown claim"):
        claim_half(effect, 50.0, "holds")


def test_the_grid_rows_beside_the_lifted_cap_come_only_at_the_lifted_sweeps_preset():
    """A rerun moves one sweep at a time to the new preset: NGOAC with beta_max = 1 (the grid)
    is set beside the lifted caps only where both sweeps ran at the same preset."""

    def rows(sweep, preset, beta_max):
        return pd.DataFrame(
            dict(sweep=sweep, preset=preset, algorithm="ngoac", beta_ub=16.0, beta_max=beta_max, delta=[0.1, 1000.0])
        )

    grid, lifted = reproduction.study.SWEEPS["grid"], reproduction.study.SWEEPS["beta_max"]

    def study(grid_preset):
        per_run = pd.concat([rows(grid, grid_preset, 1.0), rows(lifted, "grid", np.inf)])
        sweeps = {"grid": "loaded", "beta_max": "loaded"}  # Study.runs asks only whether a sweep has a folder
        return reproduction.Study(None, sweeps, None, None, per_run.reset_index(drop=True))

    same, moved = study("grid"), study("study")
    assert sorted(reproduction.study.beta_max_runs(same)["beta_max"]) == [1.0, 1.0, np.inf, np.inf]
    assert reproduction.study.preset_gap(same, "beta_max", "grid") == ""
    assert sorted(reproduction.study.beta_max_runs(moved)["beta_max"]) == [np.inf, np.inf]
    gap = reproduction.study.preset_gap(moved, "beta_max", "grid")
    assert gap == f"{lifted}'s runs were made at the `grid` preset, {grid}'s at `study`"


def test_lifted_cap_cells_short_of_their_planned_seeds_are_marked_as_in_the_grid_tables():
    """A cell of the lifted-cap tables with fewer finished seeds than its sweep planned says
    so, † (seeds / planned), as the grid tables do; whole cells carry no mark."""
    from types import SimpleNamespace

    from analysis.documents.document import Doc
    from analysis.documents.reproduction import ngoac_bound

    def rows(sweep, beta_max, seeds):
        return pd.DataFrame(
            [
                dict(sweep=sweep, preset="study", algorithm="ngoac", beta_ub=16.0, beta_max=beta_max, delta=d, seed=s)
                for d in (1.0, 1000.0)
                for s in range(seeds)
            ]
        )

    names = reproduction.study.SWEEPS
    plan = {"grid": rows(names["grid"], 1.0, 3), "beta_max": rows(names["beta_max"], np.inf, 3)}
    finished = pd.concat([plan["grid"], plan["beta_max"].iloc[:-1]], ignore_index=True)  # one lifted run unfinished
    finished = finished.assign(score=400.0 + finished["seed"], binding_fraction=0.5, kl=0.1, bound_fraction=0.2)
    study = reproduction.Study(None, {k: SimpleNamespace(runs=v) for k, v in plan.items()}, None, None, finished)
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    ngoac_bound.section(study, doc)
    text = "\n".join(doc.parts)
    score = text[text.index("Score:") :].split("\n\n")[1].splitlines()
    assert score[2] == "| β_UB 16, β_max 1 | 401.0 ± 1.0 | 401.0 ± 1.0 |"
    assert score[3] == "| β_UB 16, β_max ∞ | 401.0 ± 1.0 | 400.5 ± 0.7† (2/3) |"
    assert text.count("† (2/3)") == 2 and tables.SHORT_NOTE in text  # score and solved share
    assert f"only 5 of 6 runs of {names['beta_max']} have finished" in text


def _ant_study(
    sac: float,
    ngoac_large: float,
    ngoac_sd: float,
    seeds: int = 3,
    sac_in_calibration: bool = False,
    sweep: str | None = None,
) -> "reproduction.Study":
    """An Ant corners sweep with known answers: OAC at beta_UB 16 falls from ~3000 at delta 1
    to ~300 at delta 1000 and turns bang-bang; NGOAC's delta-1000 cell is `ngoac_large` (seed
    noise `ngoac_sd`); SAC scores ~`sac`. Only beta_UB 16 is planned. With `sac_in_calibration`
    SAC's runs are the calibration's base candidate instead (two other candidates beside it,
    scoring ~100 at 20 minutes a run), and the corners run no SAC."""
    from types import SimpleNamespace

    from analysis.load import THESIS_DIR, load

    rng = np.random.default_rng(3)
    rows = [
        dict(algorithm="sac", beta_ub=0.0, delta=1.0, seed=s, score=sac + 20 * rng.normal(), bound_fraction=0.01)
        for s in range(seeds)
    ]
    for s in range(seeds):
        rows += [
            dict(algorithm="oac", beta_ub=16.0, delta=1.0, seed=s, score=3000 + 50 * rng.normal(), bound_fraction=0.03),
            dict(
                algorithm="oac", beta_ub=16.0, delta=1000.0, seed=s, score=300 + 50 * rng.normal(), bound_fraction=0.92
            ),
            dict(
                algorithm="ngoac",
                beta_ub=16.0,
                delta=1.0,
                seed=s,
                score=3000.0 + 20 * rng.normal(),
                bound_fraction=0.02,
            ),
            dict(
                algorithm="ngoac",
                beta_ub=16.0,
                delta=1000.0,
                seed=s,
                score=ngoac_large + ngoac_sd * rng.normal(),
                bound_fraction=0.04,
            ),
        ]
    sweep = sweep or reproduction.SWEEPS["ant"]  # the corners the verdicts rest on, unless named
    per_run = pd.DataFrame(rows).assign(sweep=sweep, preset="ant", env="ant")
    per_run["path"] = [
        str(reproduction.RESULTS_DIR / sweep / f"{r.algorithm}-d{r.delta:g}-s{r.seed}") for r in per_run.itertuples()
    ]
    sweeps = {}
    if sac_in_calibration:
        knobs = dict(num_envs=4, n_steps=250, epochs=250, updates_per_step=4, batch_size=256)
        base = per_run[per_run["algorithm"] == "sac"].assign(sweep="ant-calibration", wall=1800.0, **knobs)
        base["hidden"] = [[128, 128]] * len(base)
        others = [
            base.assign(score=100.0 + base["seed"], wall=1200.0, **{k: v})
            for k, v in (("batch_size", 128), ("updates_per_step", 2))
        ]
        calibration = pd.concat([base, *others], ignore_index=True)
        sweeps["ant_calibration"] = SimpleNamespace(runs=calibration.drop(columns=["score"]))
        per_run = pd.concat([per_run[per_run["algorithm"] != "sac"], calibration], ignore_index=True)
    sweeps["ant"] = SimpleNamespace(runs=per_run[per_run["sweep"] == sweep].drop(columns=["score"]))
    return reproduction.Study(None, sweeps, load(THESIS_DIR), None, per_run)


def _ant_doc(study, figures=reproduction.RESULTS_DIR / "figures"):
    """The Ant section written into a Doc of its own (its parts and its verdicts with their reasons)."""
    from analysis.documents.document import Doc
    from analysis.documents.reproduction import ant

    doc = Doc(figures, reproduction.DOCUMENT, write_figures=False)
    ant.section(study, doc)
    return doc


def _ant_section(study, figures=reproduction.RESULTS_DIR / "figures") -> tuple[str, dict]:
    doc = _ant_doc(study, figures)
    return "\n".join(doc.parts), {c: v for c, v, _ in doc.verdicts}


def test_the_ant_corners_are_read_in_relative_terms_with_the_margin_fixed_before_the_runs():
    text, verdicts = _ant_section(_ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0))
    assert verdicts == {"C2 (Ant)": "reproduced", "C3 (Ant)": "reproduced"}
    assert "| OAC, β_UB 16 | 3482.4 | 194.7 | 0.06 |" in text  # the thesis's cells beside ours
    oac_row = next(line for line in text.splitlines() if line.startswith("| OAC, β_UB 16 |"))
    ratio = re.search(r"\| (0\.\d\d) \[(0\.\d\d), (0\.\d\d)\] \|", oac_row)
    assert ratio and float(ratio[2]) <= float(ratio[1]) <= float(ratio[3]) < 0.2  # ~300 / ~3000
    assert "Left out: OAC, β_UB 4, NGOAC, β_UB 4: not in the sweep" in text
    assert "**Verdict on C2 (Ant): reproduced.**" in text and "early learning" not in text.lower()
    # curves and action histograms per beta_UB row run: the rows left out get none
    pictures = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert [Path(p).name for p in pictures] == [
        "ant-curves-beta16.png",
        "ant-histograms-oac-beta16.png",
        "ant-histograms-ngoac-beta16.png",
    ]
    # NGOAC down by a fifth: refuted, not "no effect"; noisy seeds: inconclusive
    _, fell = _ant_section(_ant_study(sac=3200.0, ngoac_large=2400.0, ngoac_sd=20.0))
    assert fell["C2 (Ant)"] == "partly reproduced"
    text, noisy = _ant_section(_ant_study(sac=3200.0, ngoac_large=2900.0, ngoac_sd=900.0))
    assert noisy["C2 (Ant)"] == "partly reproduced" and "NGOAC's: inconclusive (ratio" in text


def test_ants_corner_curves_draw_a_panel_per_strategy_and_a_line_per_delta_of_one_beta_ub_row():
    from analysis.documents.reproduction import ant

    cells = [(alg, b, d, s) for alg in ("oac", "ngoac") for b in (4.0, 16.0) for d in (1.0, 1000.0) for s in (0, 1)]
    runs = pd.DataFrame(
        [
            dict(algorithm=a, beta_ub=b, delta=d, seed=s, run=f"{a}-b{b:g}-d{d:g}-s{s}", status="finished", env="ant")
            for a, b, d, s in cells
        ]
    )
    # a run's return: its delta's sign at beta_UB 16 (OAC falls below zero), 10 times more at beta_UB 4
    metrics = pd.DataFrame(
        [
            dict(
                run=f"{a}-b{b:g}-d{d:g}-s{s}",
                epoch=e,
                env_steps=1000 * e,
                eval_return=e * (10 if b == 4 else 1) * (-100.0 if (a, d) == ("oac", 1000.0) else 100.0) + s,
            )
            for a, b, d, s in cells
            for e in (1, 2)
        ]
    ).astype({"run": "category"})
    fig = ant.corner_curves(runs, metrics, 16.0)
    assert [axis.get_title() for axis in fig.axes] == ["OAC", "NGOAC"]
    oac, ngoac = ({line.get_label(): list(line.get_ydata()) for line in axis.lines} for axis in fig.axes)
    assert oac["1 (n=2)"] == [100.5, 200.5] and oac["1000 (n=2)"] == [-99.5, -199.5]  # beta_UB 16's runs only
    assert ngoac["1000 (n=2)"] == [100.5, 200.5]
    bars = {line.get_ydata()[0] for line in fig.axes[0].lines if line.get_linestyle() == "--"}
    assert bars == {ant.ANT_STANDING, ant.ANT_WALKING}


def test_ant_sac_is_the_calibrations_chosen_candidate_where_the_corners_run_none():
    text, verdicts = _ant_section(_ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0, sac_in_calibration=True))
    assert (
        "**Plain SAC** at the same preset (the calibration's runs of its chosen candidate (the base settings))" in text
    )
    sac_line = next(line for line in text.splitlines() if line.startswith("**Plain SAC**"))
    scores = [float(v) for v in re.search(r"seeds \(([^)]*)\)", sac_line)[1].split(", ")]
    assert len(scores) == 3 and all(abs(v - 3200) < 100 for v in scores)  # the base's seeds, not the others' ~100
    assert verdicts == {"C2 (Ant)": "reproduced", "C3 (Ant)": "reproduced"}
    assert "| SAC (its own policy) | 0.010 [0.010, 0.010] |" in text


def test_ants_lines_count_one_seed_in_the_singular_and_call_one_seed_unpaired():
    text, _ = _ant_section(_ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0, seeds=1))
    sac_line = next(line for line in text.splitlines() if line.startswith("**Plain SAC**"))
    assert re.search(r" over 1 seed \(\d+\);", sac_line), sac_line
    c2 = next(line for line in text.splitlines() if line.startswith("**Verdict on C2 (Ant)"))
    assert "1 seeds" not in c2 and "paired by seed" not in c2, c2  # one seed cannot pair: the table says unpaired
    assert "unpaired, over 1 seed (Fieller's interval)" in c2, c2
    text, _ = _ant_section(_ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0))
    assert "paired by seed over 3 seeds (Fieller's interval)" in text


def test_a_beta_ub_row_still_running_is_shown_but_not_pooled_into_c2_until_its_runs_have_finished():
    """A block added after the corners ran (ant-walk-corners' beta_UB 4) shows in the table as its
    runs finish, but C2's pooled ratios rest on the rows whose runs have all finished: pooled with
    a row at one seed a cell, they would lose their interval and their pairing. Once the row has
    finished, it is pooled."""
    from types import SimpleNamespace

    one_row = _ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0)
    row16 = one_row.per_run[one_row.per_run["algorithm"] != "sac"]
    row4 = row16.assign(beta_ub=4.0, path=row16["path"] + "-b4")
    oac4 = row4["algorithm"] == "oac"
    row4.loc[oac4, "score"] = 2900.0 + 10 * row4.loc[oac4, "seed"]  # OAC's cells at beta_UB 4: no fall

    def study_with(finished_row4: pd.DataFrame) -> "reproduction.Study":
        per_run = pd.concat([one_row.per_run, finished_row4], ignore_index=True)
        planned = pd.concat([one_row.per_run, row4], ignore_index=True).drop(columns=["score"])
        return reproduction.Study(None, dict(ant=SimpleNamespace(runs=planned)), one_row.thesis, None, per_run)

    text, verdicts = _ant_section(study_with(row4[row4["seed"] == 0]))
    assert verdicts == {"C2 (Ant)": "reproduced (preliminary)", "C3 (Ant)": "reproduced (preliminary)"}
    oac16 = next(line for line in text.splitlines() if line.startswith("| OAC, β_UB 16 |"))
    oac4_row = next(line for line in text.splitlines() if line.startswith("| OAC, β_UB 4 |"))
    assert "| 2900 (1) | 2900 (1) | 1.00 | 0 | unpaired |" in oac4_row  # the row's seed 0, shown as it is
    ratio16 = re.search(r"\| (\d\.\d\d \[\d\.\d\d, \d\.\d\d\]) \|", oac16)[1]
    c2 = next(line for line in text.splitlines() if line.startswith("**Verdict on C2 (Ant)"))
    assert f"falls by more than the margin (ratio {ratio16})" in c2, (ratio16, c2)
    assert (
        "Both pooled over the β_UB rows whose runs have all finished (16; the β_UB 4 row (4 of 12 runs finished) joins "
        "once all have), paired by seed over 3 seeds (Fieller's interval)" in c2
    ), c2
    assert f"Preliminary: only 19 of 27 runs of {reproduction.SWEEPS['ant']} have finished." in c2
    text, verdicts = _ant_section(study_with(row4))  # the row finished: pooled, OAC's fall about halved
    c2 = next(line for line in text.splitlines() if line.startswith("**Verdict on C2 (Ant)"))
    assert "Both pooled over the β_UB rows run, paired by seed over 3 seeds" in c2 and "Preliminary" not in c2
    pooled = float(re.search(r"falls by more than the margin \(ratio (\d\.\d\d) ", c2)[1])
    assert 0.4 < pooled < 0.7 and verdicts["C2 (Ant)"] == "reproduced", c2  # (~300 + ~2910) / (~3000 + ~2910)


def test_ant_verdicts_say_early_learning_where_sac_has_not_learned_to_stand():
    text, verdicts = _ant_section(_ant_study(sac=600.0, ngoac_large=3000.0, ngoac_sd=20.0))
    assert verdicts == {"C2 (Ant)": "reproduced (early learning)", "C3 (Ant)": "reproduced (early learning)"}
    assert "**Early learning:** SAC has not learned to stand" in text
    assert re.search(r"At early learning only \(SAC's mean score \d+ is below standing", text)


def _two_regimes(early_oac_large: float) -> "reproduction.Study":
    """The corners at a preset where SAC walks (~3200, its own SAC runs: ant-walk-corners) and the
    first corners (ant-corners) at the first calibration's preset, where SAC stands (~1100), OAC's
    delta-1000 cell there at `early_oac_large`."""
    from types import SimpleNamespace

    walk = _ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0, sweep="ant-walk-corners")
    early = _ant_study(sac=1100.0, ngoac_large=1000.0, ngoac_sd=20.0, sac_in_calibration=True, sweep="ant-corners")
    walking = walk.per_run
    first = early.per_run.copy()
    corner = (first["sweep"] == "ant-corners") & (first["algorithm"] == "oac") & (first["delta"] == 1000.0)
    first.loc[corner, "score"] = early_oac_large + first.loc[corner, "seed"]
    first.loc[(first["sweep"] == "ant-corners") & (first["delta"] == 1.0), "score"] = 1100.0
    sweeps = dict(
        ant=SimpleNamespace(runs=walking.drop(columns=["score"])),
        ant_early=early.sweeps["ant"],
        ant_calibration=early.sweeps["ant_calibration"],
    )
    return reproduction.Study(None, sweeps, walk.thesis, None, pd.concat([walking, first], ignore_index=True))


def test_the_early_corners_stay_as_their_own_table_beside_the_walking_ones(monkeypatch, tmp_path):
    """Issue 33: once the verdicts rest on the corners where SAC walks, the first corners follow as
    the early-learning regime (their SAC from the first calibration), with no verdict, and a sentence
    compares each strategy's effect of delta in the two regimes."""
    from analysis.documents.document import Doc
    from analysis.documents.reproduction import seeds, study as study_module

    monkeypatch.setitem(study_module.SWEEPS, "ant", "ant-walk-corners")
    monkeypatch.setitem(study_module.SWEEPS, "ant_early", "ant-corners")
    figures = tmp_path / "results" / "reproduction" / "figures"
    figures.mkdir(parents=True)
    (figures / "ant-corners-oac-ngoac-explore.mp4").write_bytes(b"\0\0\0\x18ftypisom")  # the first corners' video
    text, verdicts = _ant_section(_two_regimes(early_oac_large=1000.0), figures)
    assert verdicts == {"C2 (Ant)": "reproduced", "C3 (Ant)": "reproduced"}  # the walking corners' alone
    main, early = text.split("### The early-learning regime: the corners where SAC does not walk\n")
    assert "the ant-walk-corners sweep" in main and "early learning" not in main.lower()
    assert "`sweeps/reproduction/ant-corners.toml`" in early and "standing, not walking" in early
    assert "(the calibration's runs of its chosen candidate (the base settings))" in early
    oac_rows = [line for line in text.splitlines() if line.startswith("| OAC, β_UB 16 | 3482.4 |")]  # with the thesis's
    assert len(oac_rows) == 2 and oac_rows[0] != oac_rows[1]  # a table per regime, each from its own runs
    sentence = next(line for line in early.splitlines() if line.startswith("**The two regimes compared**"))
    oac, ngoac = sentence.split("; NGOAC's")
    assert re.search(
        r"where SAC scores 3\d{3} \(walking\), against .* where it scores 1\d{3} \(standing, not walking;", oac
    )
    assert "do not overlap" in oac  # OAC falls to ~0.1 of its delta-1 score where SAC walks, not at all here
    assert "is not made yet: `sweep video results/reproduction/ant-walk-corners/oac-d1000-s0 " in main
    assert re.search(r"\[the video\]\([^)]*/ant-corners-oac-ngoac-explore\.mp4\)", early)  # the first corners'
    assert "[the video](" not in main
    close, _ = _ant_section(_two_regimes(early_oac_large=110.0))  # ~0.1 in both regimes
    assert "the intervals overlap" in close.split("**The two regimes compared**")[1].split("; NGOAC's")[0]
    # the seeds' table shows the first corners as what they are, and no evidence sharing a seed
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    seeds.section(_two_regimes(early_oac_large=1000.0), doc)
    rows = "\n".join(doc.parts)
    assert "| `ant-corners` | Ant | early-learning table, no verdict | 0-2 | `ant-calibration` (0-2) |" in rows
    assert "| `ant-walk-corners` | Ant | evidence | 0-2 |" in rows


def test_the_two_regimes_are_compared_over_the_beta_ub_rows_both_ran(monkeypatch):
    """The sentence comparing the regimes sets like beside like: where the walking corners ran
    beta_UB 16 alone and the first corners both rows, the first corners' effect is their beta_UB 16
    row's (the table's), not one pooled with a beta_UB 4 row the walking corners never ran."""
    from types import SimpleNamespace

    from analysis.documents.reproduction import study as study_module

    monkeypatch.setitem(study_module.SWEEPS, "ant", "ant-walk-corners")
    monkeypatch.setitem(study_module.SWEEPS, "ant_early", "ant-corners")
    one_row = _two_regimes(early_oac_large=1000.0)
    first = one_row.per_run[(one_row.per_run["sweep"] == "ant-corners") & (one_row.per_run["algorithm"] != "sac")]
    row4 = first.assign(beta_ub=4.0, path=first["path"] + "-b4")
    row4.loc[row4["algorithm"] == "oac", "score"] = 1100.0 + row4["seed"]  # OAC does not fall at beta_UB 4
    per_run = pd.concat([one_row.per_run, row4], ignore_index=True)
    sweeps = dict(one_row.sweeps, ant_early=SimpleNamespace(runs=per_run[per_run["sweep"] == "ant-corners"]))
    both_rows = reproduction.Study(None, sweeps, one_row.thesis, None, per_run)
    text, _ = _ant_section(both_rows)
    early = text.split("### The early-learning regime: the corners where SAC does not walk\n")[1]
    row16 = next(line for line in early.splitlines() if line.startswith("| OAC, β_UB 16 |"))
    row16_ratio = re.search(r"\| (-?\d\.\d\d \[-?\d\.\d\d, -?\d\.\d\d\]) \|", row16)[1]
    sentence = next(line for line in early.splitlines() if line.startswith("**The two regimes compared**"))
    assert "over the β_UB row both ran, 16" in sentence, sentence
    oac = sentence.split("; NGOAC's")[0]
    assert f"against {row16_ratio} where it scores" in oac, (row16_ratio, oac)
    assert "do not overlap" in oac  # ~0.1 where SAC walks, the row's ~0.9 here (pooled with beta_UB 4: ~0.96)
    # where both regimes ran both rows, the comparison pools them, as the verdicts do
    walk4 = per_run[(per_run["sweep"] == "ant-walk-corners") & (per_run["algorithm"] != "sac")]
    per_run = pd.concat([per_run, walk4.assign(beta_ub=4.0, path=walk4["path"] + "-b4")], ignore_index=True)
    sweeps["ant"] = SimpleNamespace(runs=per_run[per_run["sweep"] == "ant-walk-corners"])
    text, _ = _ant_section(reproduction.Study(None, sweeps, one_row.thesis, None, per_run))
    assert "(pooled over the β_UB rows both ran, 4 and 16)" in text


def test_before_the_walking_corners_finish_a_run_the_early_table_shows_and_no_sac_is_borrowed(monkeypatch):
    """Issue 33: while the corners where SAC walks are planned but none has finished, the verdicts
    are not measured, the first corners still show as the early-learning regime, and the two regimes
    are not compared; the walking sweep plans its own SAC runs, so the first calibration's SAC (the
    first corners' preset) is never read as the walking preset's."""
    from analysis.documents.reproduction import ant, study as study_module

    monkeypatch.setitem(study_module.SWEEPS, "ant", "ant-walk-corners")
    monkeypatch.setitem(study_module.SWEEPS, "ant_early", "ant-corners")
    both = _two_regimes(early_oac_large=1000.0)
    planned = reproduction.Study(
        None, both.sweeps, both.thesis, None, both.per_run[both.per_run["sweep"] != "ant-walk-corners"]
    )
    sac, source = ant.sac_runs(planned)
    assert sac.empty and source == "the ant-walk-corners sweep"
    doc = _ant_doc(planned)
    text = "\n".join(doc.parts)
    assert [(c, v) for c, v, _ in doc.verdicts] == [("C2 (Ant)", "not measured"), ("C3 (Ant)", "not measured")]
    for _, _, why in doc.verdicts:  # the verdicts' line points at what is pending, and says the early table is not it
        assert (
            why
            == "The ant-walk-corners sweep has no finished runs yet; the early-learning corners (ant-corners) carry no verdict."
        )
    main, early = text.split("### The early-learning regime: the corners where SAC does not walk\n")
    assert "No run of the ant-walk-corners sweep has finished yet" in main
    assert "| OAC, β_UB 16 | 3482.4 |" in early and "standing, not walking" in early
    assert "**The two regimes** are compared once runs of the ant-walk-corners sweep have finished." in early
    assert "**The two regimes compared**" not in early


def test_the_ant_video_is_linked_once_made_and_its_command_given_until_then(tmp_path):
    study = _ant_study(sac=3200.0, ngoac_large=3000.0, ngoac_sd=20.0)
    corners = reproduction.SWEEPS["ant"]
    figures = tmp_path / "results" / "reproduction" / "figures"
    text, _ = _ant_section(study, figures)
    command = re.search(r"is not made yet: `(sweep video [^`]*)`", text)
    assert command, "no video yet: the section gives the command that makes it"
    argv = command[1].split()
    assert argv[2:4] == [
        f"results/reproduction/{corners}/oac-d1000-s0",
        f"results/reproduction/{corners}/ngoac-d1000-s0",
    ]
    assert argv[argv.index("--policy") + 1] == "explore"
    assert "[the video](" not in text
    figures.mkdir(parents=True)
    (figures / f"{corners}-oac-ngoac-explore.mp4").write_bytes(b"\0\0\0\x18ftypisom")
    text, _ = _ant_section(study, figures)
    link = re.search(r"\[the video\]\(([^)]+)\)", text)
    assert (
        link
        and (reproduction.DOCUMENT.parent / link[1]).resolve()
        == (figures / f"{corners}-oac-ngoac-explore.mp4").resolve()
    )
    # until OAC's and NGOAC's seed-0 runs at delta 1000 have finished, no command either
    study.per_run = study.per_run[~((study.per_run["delta"] == 1000.0) & (study.per_run["seed"] == 0))]
    text, _ = _ant_section(study, figures)
    assert "is made once OAC's and NGOAC's runs at seed 0 there have finished" in text and "sweep video" not in text


def test_humanoids_geometry_is_read_by_the_cartpole_rule_over_training_and_at_its_end():
    from types import SimpleNamespace

    from analysis.documents.document import Doc
    from analysis.documents.reproduction import humanoid

    cells = [("oac", 1.0), ("oac", 1000.0), ("ngoac", 1.0), ("ngoac", 1000.0)]

    def study(oac_large_share, oac_large_end, seeds=3):
        per_run = pd.DataFrame(
            [
                dict(
                    run=f"{a}-{d:g}-s{s}",
                    algorithm=a,
                    beta_ub=16.0,
                    delta=d,
                    seed=s,
                    epoch=40.0,  # as the run files load it: a float column
                    score=50.0,
                    bound_fraction=oac_large_share if (a, d) == ("oac", 1000.0) else 0.02,
                    kl=1.0,
                    binding_fraction=1.0,
                    sweep="humanoid-geometry",
                )
                for a, d in cells
                for s in range(seeds)
            ]
        )
        # every epoch explores at the run's share, but the last END_EPOCHS of OAC at delta 1000
        metrics = pd.DataFrame(
            [
                dict(
                    run=r.run,
                    epoch=e,
                    kl=1.0,
                    bound_fraction=oac_large_end
                    if (r.algorithm, r.delta) == ("oac", 1000.0) and e > 40 - humanoid.END_EPOCHS
                    else r.bound_fraction,
                )
                for r in per_run.itertuples()
                for e in range(1, 41)
            ]
        )
        return reproduction.Study(
            None, {"humanoid": SimpleNamespace(runs=per_run, metrics=metrics)}, None, None, per_run
        )

    for share, end, verdict in (
        (0.8, 0.8, "reproduced"),
        (0.06, 0.06, "partly reproduced"),
        (0.8, 0.06, "partly reproduced"),
    ):
        doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
        humanoid.section(study(share, end), doc)
        text = "\n".join(doc.parts)
        assert doc.verdicts[0][:2] == ("C3 (Humanoid)", verdict)
        assert "| OAC | 16 | 1000 | 0, 1, 2 | 40 | " in text and "They say nothing about learning" in text
        assert "Preliminary" not in text
    # by rule, a claim that rests on one seed a cell is preliminary
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    humanoid.section(study(0.8, 0.8, seeds=1), doc)
    assert doc.verdicts[0][1] == "reproduced (preliminary)" and "a cell rests on 1 seed" in doc.parts[-1]


def _ant_calibration_section(candidates: dict[str, tuple[dict, list[float], float]]):
    """Ant's calibration section on a synthetic sweep: per candidate its knobs' changes from
    the base settings, its seeds' scores and its training minutes a run."""
    from types import SimpleNamespace

    from analysis.documents.document import Doc
    from analysis.documents.reproduction import ant_calibration

    base = dict(num_envs=8, n_steps=8, epochs=2000, updates_per_step=1.0, batch_size=256, hidden=[256, 256])
    rows = [
        dict(base, **changes, algorithm="sac", seed=s, score=score, wall=minutes * 60, sweep="ant-calibration")
        for changes, scores, minutes in candidates.values()
        for s, score in enumerate(scores)
    ]
    per_run = pd.DataFrame(rows)
    study = reproduction.Study(None, {"ant_calibration": SimpleNamespace(runs=per_run)}, None, None, per_run)
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    ant_calibration.section(study, doc)
    return "\n".join(doc.parts), ant_calibration.ant_frontier(per_run)


def test_ants_preset_is_the_cheapest_that_walks_else_stands_within_the_budget():
    text, frontier = _ant_calibration_section(
        {
            "base": ({}, [2500.0, 2200.0, 1900.0], 60.0),  # walks, but over the 45 minutes
            "fewer updates": (dict(updates_per_step=0.5), [1200.0, 300.0, 1100.0], 30.0),  # stands in 2 of 3
            "smaller nets": (dict(hidden=[64, 64]), [900.0, 1500.0, 400.0], 20.0),  # stands in 1 of 3
            "more envs": (dict(num_envs=16, epochs=1000), [1000.0, 1000.0, 999.0], 40.0),  # stands in 2 of 3, dearer
        }
    )
    assert list(frontier["candidate"]) == [
        "hidden 64-64",
        "updates_per_step 0.5",
        "num_envs 16, epochs 1000",
        "the base settings",
    ]
    assert list(frontier["reaches"]) == ["early learning", "standing", "standing", "walking"]
    assert list(frontier["steps"]) == [128_000, 128_000, 128_000, 128_000]
    assert "| updates_per_step 0.5 | 1200, 300, 1100 | 2 of 3 | 0 of 3 | 30.0 | 128,000 | standing |" in text
    assert "The preset of the Ant study: **updates_per_step 0.5** (30.0 minutes a run" in text
    assert "it stands but does not walk" in text
    # within the budget, walking beats standing however cheap; with neither, the furthest is taken
    # (the base: each knob's most common value, so every candidate changes one knob of it)
    _, frontier = _ant_calibration_section(
        {
            "base": ({}, [2500.0, 2200.0, 900.0], 44.0),
            "cheap": (dict(updates_per_step=0.5), [1200.0] * 3, 10.0),
            "dear": (dict(batch_size=512), [3000.0] * 3, 50.0),
        }
    )
    from analysis.documents.reproduction.ant_calibration import ant_choice

    assert ant_choice(frontier)[0]["candidate"] == "the base settings" and ant_choice(frontier)[1] == "walking"
    text, frontier = _ant_calibration_section(
        {
            "base": ({}, [500.0, 600.0, 700.0], 30.0),
            "cheap": (dict(updates_per_step=0.5), [300.0] * 3, 10.0),
            "dear": (dict(batch_size=512), [3000.0] * 3, 50.0),  # walks, over the budget
        }
    )
    assert ant_choice(frontier)[0]["candidate"] == "the base settings" and ant_choice(frontier)[1] == "early learning"
    assert "so the Ant verdicts are about early learning only" in text


def test_the_study2_preset_is_the_confirmed_baseline_field_by_field():
    """Issue 32, item 2: study2 is the settings the confirmation's runs ran at (study, tau 0.02)."""
    import json

    from agents.config import preset

    study = reproduction.Study.load(reproduction.RESULTS_DIR)
    runs = study.runs("confirmation")
    assert len(runs) == 20
    own = ("seed", "preset", "compile")
    for run in runs["run"]:
        confirmed = json.loads((reproduction.RESULTS_DIR / run / "config.json").read_text())["config"]
        assert confirmed["preset"] == "study" and confirmed["tau"] == 0.02
        ours = json.loads(json.dumps(preset("study2", "cartpole", seed=confirmed["seed"]).to_dict()))
        differs = {k: (v, ours[k]) for k, v in confirmed.items() if k not in own and ours[k] != v}
        assert differs == {}, f"study2 differs from {run}'s settings (confirmed, ours): {differs}"
    # on MuJoCo it is study's entries, tau included
    for env in ("ant", "humanoid"):
        mine, theirs = preset("study2", env).to_dict(), preset("study", env).to_dict()
        assert {k: v for k, v in mine.items() if theirs[k] != v} == {"preset": "study2"}


def test_ants_study_preset_is_the_candidate_ants_calibration_chose_field_by_field():
    """ENV_PRESETS' Ant and Humanoid entries of `study` are the settings of the committed runs of
    the candidate Ant's calibration chose, in every field but the ones a run of the study sets
    itself (its algorithm, seed and env) and the preset's name; compile is not a run's identity."""
    import json

    from agents.config import preset
    from analysis.documents.reproduction.ant_calibration import KEY, ant_choice, ant_frontier

    study = reproduction.Study.load(reproduction.RESULTS_DIR)
    choice = ant_choice(ant_frontier(study.runs(KEY), study.plan(KEY)))
    assert choice is not None, "Ant's calibration has not chosen a candidate: its seeds have not all finished"
    members = study.per_run.loc[choice[0]["members"], "run"]
    assert len(members) == 3
    own = ("algorithm", "seed", "env", "preset", "compile")
    for run in members:
        chosen = json.loads((reproduction.RESULTS_DIR / run / "config.json").read_text())["config"]
        for env in ("ant", "humanoid"):
            ours = json.loads(json.dumps(preset("study", env, seed=chosen["seed"]).to_dict()))
            assert ours["algorithm"] == "sac" and ours["env"] == env
            differs = {k: (v, ours[k]) for k, v in chosen.items() if k not in own and ours[k] != v}
            assert differs == {}, f"{env}: the study preset differs from {run}'s settings (chosen, ours): {differs}"


def test_study3s_mujoco_entry_is_the_preset_ants_walking_calibration_chose_field_by_field():
    """Issue 33, item 1: ENV_PRESETS' Ant and Humanoid entries of `study3` are the settings of the
    committed runs of the candidate Ant's second calibration chose, at the step count it chose, in
    every field but the ones a run of the study sets itself (its algorithm, seed and env), the
    preset's name and the epochs the frontier reads off the runs' curves; compile is not a run's
    identity. On Cartpole, study3 is study2."""
    import json

    from agents.config import preset
    from analysis.documents.reproduction.ant_walk import KEY, candidates, walk_choice, walk_frontier

    study = reproduction.Study.load(reproduction.RESULTS_DIR)
    runs = study.runs(KEY)
    choice = walk_choice(walk_frontier(runs, study.sweeps[KEY].metrics, study.plan(KEY)))
    assert choice is not None, "Ant's second calibration has not chosen: its seeds have not all finished"
    row, _ = choice
    members = runs.loc[candidates(runs) == row["candidate"], "run"]
    assert len(members) == 3
    own = ("algorithm", "seed", "env", "preset", "compile", "epochs")
    for run in members:
        chosen = json.loads((reproduction.RESULTS_DIR / run / "config.json").read_text())["config"]
        for env in ("ant", "humanoid"):
            ours = json.loads(json.dumps(preset("study3", env, seed=chosen["seed"]).to_dict()))
            assert ours["algorithm"] == "sac" and ours["env"] == env and ours["epochs"] == row["epoch"]
            differs = {k: (v, ours[k]) for k, v in chosen.items() if k not in own and ours[k] != v}
            assert differs == {}, f"{env}: study3 differs from {run}'s settings (chosen, ours): {differs}"
    mine, theirs = preset("study3").to_dict(), preset("study2").to_dict()
    assert {k: v for k, v in mine.items() if theirs[k] != v} == {"preset": "study3"}


def test_ants_calibration_curves_draw_one_line_per_candidate_over_its_seeds_with_the_bars():
    from analysis.documents.reproduction import ant_calibration

    base = dict(num_envs=4, n_steps=250, epochs=3, updates_per_step=4, batch_size=256, hidden=[128, 128])
    changes = [{}, dict(batch_size=128), dict(updates_per_step=2), {}]
    runs = pd.DataFrame(
        [dict(base, **c, algorithm="sac", seed=i % 3, run=f"r{i}", status="finished") for i, c in enumerate(changes)]
    )
    frontier = ant_calibration.ant_frontier(runs.assign(score=500.0, wall=60.0))
    named = ant_calibration.candidate_runs(runs, frontier)
    assert list(named["candidate"]) == [
        "the base settings",
        "batch_size 128",
        "updates_per_step 2",
        "the base settings",
    ]
    metrics = pd.DataFrame(
        [
            dict(run=f"r{i}", epoch=e, env_steps=1000 * e, eval_return=100.0 * e + i)
            for i in range(len(changes))
            for e in (1, 2, 3)
        ]
    ).astype({"run": "category"})  # as analysis.load gives it
    fig = ant_calibration.calibration_curves(runs, metrics, frontier)
    axis = fig.axes[0]
    labels = [t.get_text() for t in axis.get_legend().get_texts()]
    assert sorted(labels) == ["batch_size 128 (n=1)", "the base settings (n=2)", "updates_per_step 2 (n=1)"]
    base_line = next(line for line in axis.lines if line.get_label() == "the base settings (n=2)")
    assert list(base_line.get_ydata()) == [101.5, 201.5, 301.5]  # the mean of its two seeds (runs 0 and 3)
    bars = {line.get_ydata()[0] for line in axis.lines if line.get_linestyle() == "--"}
    assert bars == {ant_calibration.ANT_STANDING, ant_calibration.ANT_WALKING}


def test_a_sweep_with_no_finished_runs_is_said_to_have_none_not_to_be_at_the_earlier_preset():
    from types import SimpleNamespace

    from analysis.documents.reproduction import changes

    grid, lifted = reproduction.study.SWEEPS["grid"], reproduction.study.SWEEPS["beta_max"]  # the prose's names

    per_run = pd.DataFrame(dict(sweep=grid, preset="study", seed=[0, 1], score=[400.0, 450.0]))
    planned = SimpleNamespace(runs=pd.DataFrame(dict(seed=[0, 1, 2])))
    study = reproduction.Study(None, {"grid": planned, "beta_max": None}, None, None, per_run)
    assert study.partial("grid", "beta_max") == (
        f" Preliminary: only 2 of 3 runs of {grid} have finished; {lifted} has no finished runs yet."
    )
    assert study.partial("beta_max") == f" Preliminary: {lifted} has no finished runs yet."
    assert changes.why_changed(("grid", "beta_max"), {"grid": {"study"}, "beta_max": set()}) == (
        f"`{grid}` rerun at `study`; `{lifted}` has no finished runs yet"
    )
    assert changes.why_changed(("grid", "beta_max"), {"grid": {"study"}, "beta_max": {"grid"}}) == (
        f"`{grid}` rerun at `study`; `{lifted}` still at `grid`"
    )
    assert changes.why_changed(("grid", "beta_max"), {"grid": {"study"}, "beta_max": {"study"}}) == (
        "rerun at `study`"  # once, not once per sweep
    )


def test_the_falls_diagnosis_compares_the_window_before_a_fall_with_the_window_before_a_hold():
    from analysis.documents.reproduction import falls

    epochs = np.arange(1, 101)
    # evaluations every 20 epochs: 460 (held), 470 (fell), 200, 455 (sagged: neither), 400
    returns = {20: 460.0, 40: 470.0, 60: 200.0, 80: 455.0, 100: 400.0}
    metrics = pd.DataFrame(
        dict(run="r", epoch=epochs, eval_return=[returns.get(e, np.nan) for e in epochs], q_mean=epochs * 1.0)
    ).assign(**{c: 0.0 for c in falls.COMPARED if c != "q_mean"})
    ahead = falls.before(metrics)
    assert list(ahead["next"]) == ["hold", "fall"] and list(ahead["epoch"]) == [20, 40]
    assert ahead.set_index("next").loc["hold", "q_mean"] == pytest.approx(np.mean(np.arange(1, 21)))
    assert ahead.set_index("next").loc["fall", "q_mean"] == pytest.approx(np.mean(np.arange(21, 41)))


def test_the_baseline_is_chosen_by_its_rule_only_once_every_candidate_has_finished():
    from analysis.documents.reproduction import baseline

    frontier = pd.DataFrame(
        dict(
            candidate=["study", "tau 0.02", "buffer_size 50000", "eval_episodes 10"],
            solved=[7, 9, 9, 8],
            stability=[0.6, 0.8, 0.9, 0.95],
            seconds=[180.0, 185.0, 190.0, 160.0],
            seeds=10,
            planned=10,
        )
    )
    assert baseline.choice(frontier)["candidate"] == "buffer_size 50000"  # a tie on solved: the more stable
    tied = frontier.assign(stability=[0.6, 0.9, 0.9, 0.95])
    assert baseline.choice(tied)["candidate"] == "tau 0.02"  # and then the cheaper
    unfinished = frontier.assign(seeds=[10, 10, 10, 9])
    assert baseline.choice(unfinished) is None


def test_no_evidence_sweep_rerun_at_the_confirmed_preset_shares_a_seed_with_one_that_chose():
    """Issue 32, item 4: seeds that chose never serve as the evidence made with what they chose. The
    evidence sweeps still sharing seeds are exactly those not yet rerun at study2; each rerun, once
    the document reads it, must share none (and the check can fail: the old c2-grid shares 0-4)."""
    from analysis.documents.reproduction import seeds
    from analysis.documents.reproduction.changes import FRESH_PRESET

    study = reproduction.Study.load(reproduction.RESULTS_DIR)
    shared = seeds.shared_with_choosing(study)
    rerun = {key for key in seeds.EVIDENCE if set(study.plan(key)["preset"]) == {FRESH_PRESET}}
    assert not rerun & set(shared), {key: shared[key] for key in rerun & set(shared)}
    cartpole = {key for key in seeds.EVIDENCE if "cartpole" in set(study.plan(key)["env"])}
    assert set(shared) >= cartpole - rerun  # the ones at `study` ran seeds 0-9, the calibration's
    old = reproduction.Study(
        None, dict(study.sweeps, grid=analysis.load(reproduction.RESULTS_DIR / "c2-grid")), None, None, study.per_run
    )
    assert seeds.shared_with_choosing(old)["grid"] == {"cartpole": set(range(5))}


def test_the_baseline_on_the_evidence_seeds_counts_plain_sac_at_study2_and_says_who_fell():
    """C4's plain SAC runs at study2 are a second confirmation (seeds that chose nothing): counted,
    pooled with the confirmation's, and each run below the bar told apart (reached it, or never)."""
    from types import SimpleNamespace

    from analysis.documents.document import Doc
    from analysis.documents.reproduction import baseline

    curves = {"a": [100, 480, 490, 495], "b": [100, 480, 60, 80], "c": [100, 150, 200, 210], "d": [480] * 4}
    metrics = pd.DataFrame(
        [dict(run=r, epoch=20 * (i + 1), eval_return=v) for r, vs in curves.items() for i, v in enumerate(vs)]
    )
    per_run = pd.DataFrame(
        dict(
            sweep=reproduction.SWEEPS["benchmark"],
            run=list(curves),
            seed=[400, 401, 402, 403],
            algorithm=["sac", "sac", "sac", "oac"],
            preset="study2",
            score=[np.mean(v[-2:]) for v in curves.values()],
        )
    )
    study = reproduction.Study(None, dict(benchmark=SimpleNamespace(metrics=metrics)), None, None, per_run)
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    baseline.on_the_evidence_seeds(study, doc, pd.DataFrame(dict(score=[495.0] * 19 + [300.0])))
    text = "\n".join(doc.parts)
    assert "seeds 400-402), which chose nothing either: 1 of 3 solved" in text  # OAC is not plain SAC
    assert "seed 401 70.0 (first at 450 at epoch 40); seed 402 205.0 (never at 450)" in text
    assert "With the confirmation's: 20 of 23" in text and "a run that reached 450 can end below it" in text


def test_the_seeds_that_chose_are_told_apart_from_the_evidence_that_shares_them():
    from types import SimpleNamespace

    from analysis.documents.document import Doc
    from analysis.documents.reproduction import seeds
    from analysis.documents.reproduction.study import seed_ranges

    assert seed_ranges([4, 0, 1, 2, 100, 101, 7]) == "0-2, 4, 7, 100-101" and seed_ranges([]) == "–"

    def sweep(env, numbers):
        return SimpleNamespace(runs=pd.DataFrame(dict(env=env, seed=list(numbers))))

    def section(grid_seeds):
        sweeps = dict(
            calibration=sweep("cartpole", range(10)),
            confirmation=sweep("cartpole", range(300, 320)),
            grid=sweep("cartpole", grid_seeds),
            ant=sweep("ant", range(3)),  # no choosing sweep of Ant here
        )
        doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
        seeds.section(reproduction.Study(None, sweeps, None, None, pd.DataFrame()), doc)
        return "\n".join(doc.parts)

    grid = reproduction.study.SWEEPS["grid"]
    text = section(range(5))
    assert f"| `{grid}` | Cartpole | evidence | 0-4 | `calibration` (0-4) |" in text
    assert "| `baseline-confirmation` | Cartpole | confirmed | 300-319 | none |" in text
    assert f"share seeds with a sweep that chose: `{grid}`." in text
    assert "No evidence sweep shares a seed" in section(range(1000, 1005))


def _ant_walk_study(curves: dict[tuple[float, float], list[list[float]]], seconds_per_epoch: float = 6.0):
    """The second Ant calibration on a synthetic sweep: per temperature (lr_alpha, init_alpha), per
    seed, its evaluation returns every 10 epochs of 1000 environment steps; a run's wall time grows by
    `seconds_per_epoch`; a missing seed (a shorter list) has not finished."""
    from types import SimpleNamespace

    base = dict(algorithm="sac", env="ant", num_envs=4, n_steps=250, epochs=500, status="finished")
    planned, runs, metrics = [], [], []
    for (lr_alpha, init_alpha), seeds in curves.items():
        for seed in range(3):
            run = f"ant-walk-calibration/sac-{lr_alpha}-{seed}"
            config = dict(base, lr_alpha=lr_alpha, init_alpha=init_alpha, seed=seed, run=run)
            planned.append(config)
            if seed < len(seeds):
                ev = seeds[seed]
                runs.append(dict(config, sweep="ant-walk-calibration", score=float(np.mean(ev[-5:]))))
                metrics += [
                    dict(
                        run=run,
                        epoch=(e := 10 * (i + 1)),
                        env_steps=1000 * e,
                        eval_return=v,
                        wall_seconds=seconds_per_epoch * e,
                    )
                    for i, v in enumerate(ev)
                ]
    per_run = pd.DataFrame(runs)
    res = SimpleNamespace(runs=pd.DataFrame(planned), metrics=pd.DataFrame(metrics))
    return reproduction.Study(None, {"ant_walk": res}, None, None, per_run)


def test_the_ant_walk_calibration_reads_its_frontier_over_steps_from_the_curves_and_takes_the_cheapest_that_walks():
    from analysis.documents.document import Doc
    from analysis.documents.reproduction import ant_walk

    rising = [[100.0 * k for k in range(1, 51)]] * 3  # 100 at epoch 10 ... 5000 at epoch 500: walks from ~2200 on
    slow = [[42.0 * k for k in range(1, 51)]] * 2 + [[10.0] * 50]  # stands from 300k; walks at 500k, in 2 of 3
    study = _ant_walk_study({(3e-4, 1.0): slow, (0.0, 0.2): rising})
    frontier = ant_walk.walk_frontier(study.runs("ant_walk"), study.sweeps["ant_walk"].metrics, study.plan("ant_walk"))
    assert list(frontier["steps"]) == [250_000, 300_000, 400_000, 500_000] * 2
    fixed = frontier[frontier["candidate"] == "fixed temperature 0.2"].set_index("steps")
    assert fixed.loc[250_000, "scores"] == [2300.0] * 3  # the last five evaluations up to epoch 250: 2100 ... 2500
    assert list(fixed["reaches"]) == ["walking"] * 4 and list(fixed["minutes"]) == [25.0, 30.0, 40.0, 50.0]
    learned = frontier[frontier["candidate"].str.startswith("learned")].set_index("steps")
    assert list(learned["walking"]) == [0, 0, 0, 2] and learned.loc[500_000, "scores"] == [2016.0, 2016.0, 10.0]
    assert list(learned["reaches"]) == ["early learning", "standing", "standing", "walking"]
    row, level = ant_walk.walk_choice(frontier)
    assert (row["candidate"], row["steps"], level) == ("fixed temperature 0.2", 250_000, "walking")
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    ant_walk.section(study, doc)
    text = "\n".join(doc.parts)
    assert "| fixed temperature 0.2 | 250,000 | 2300, 2300, 2300 | 3 of 3 | 0 of 3 | 25.0 | walking |" in text
    assert (
        "**fixed temperature 0.2, 250,000 environment steps** (25.0 minutes a run, mean score 2300; it walks)" in text
    )
    axis = ant_walk.walk_curves(
        study.runs("ant_walk"), study.sweeps["ant_walk"].metrics.astype({"run": "category"})
    ).axes[0]
    labels = sorted(t.get_text() for t in axis.get_legend().get_texts())
    assert labels == ["fixed temperature 0.2 (n=3)", "learned temperature (init 1, lr 0.0003) (n=3)"]
    # over the budget nothing counts; a seed still running leaves its candidate "not yet"
    dear = _ant_walk_study({(3e-4, 1.0): slow[:2], (0.0, 0.2): rising}, seconds_per_epoch=12.0)
    frontier = ant_walk.walk_frontier(dear.runs("ant_walk"), dear.sweeps["ant_walk"].metrics, dear.plan("ant_walk"))
    assert set(frontier.loc[frontier["candidate"].str.startswith("learned"), "reaches"]) == {"not yet"}
    row, level = ant_walk.walk_choice(frontier)  # 12 s an epoch: 60 minutes at 300k steps, 80 at 400k
    assert (row["steps"], level, row["minutes"]) == (250_000, "walking", 50.0)
    none = _ant_walk_study({(3e-4, 1.0): slow, (0.0, 0.2): rising}, seconds_per_epoch=20.0)
    frontier = ant_walk.walk_frontier(none.runs("ant_walk"), none.sweeps["ant_walk"].metrics, none.plan("ant_walk"))
    assert ant_walk.walk_choice(frontier) is None  # 83 minutes at 250k steps already


def test_the_ant_walk_calibration_breaks_a_tie_of_steps_by_the_score_not_by_the_clocks_noise():
    """The temperatures cost the same computation a step: where both walk at the fewest steps that
    walk, the higher mean score is chosen, not the run whose clock was a few seconds faster."""
    from analysis.documents.reproduction import ant_walk

    def row(candidate, steps, minutes, mean_score, reaches="walking"):
        return dict(
            candidate=candidate,
            steps=steps,
            seeds=3,
            planned=3,
            minutes=minutes,
            mean_score=mean_score,
            reaches=reaches,
        )

    frontier = pd.DataFrame(
        [
            row("learned", 300_000, 20.1, 1900.0, reaches="standing"),
            row("learned", 400_000, 28.8, 2600.0),
            row("fixed", 300_000, 19.8, 1500.0, reaches="standing"),
            row("fixed", 400_000, 28.5, 2100.0),
            row("fixed", 500_000, 37.4, 3100.0),
        ]
    )
    chosen, level = ant_walk.walk_choice(frontier)
    assert (chosen["candidate"], chosen["steps"], level) == ("learned", 400_000, "walking")
    # fewer steps still win over a higher score at more steps
    chosen, _ = ant_walk.walk_choice(frontier[frontier["candidate"] == "fixed"])
    assert chosen["steps"] == 400_000


def test_the_ant_walk_calibration_says_so_before_any_run_has_finished():
    from analysis.documents.document import Doc
    from analysis.documents.reproduction import ant_walk

    study = reproduction.Study(None, {"ant_walk": None}, None, None, pd.DataFrame(dict(sweep=["c2-grid"])))
    doc = Doc(reproduction.RESULTS_DIR / "figures", reproduction.DOCUMENT, write_figures=False)
    ant_walk.section(study, doc)
    assert "No run of the second Ant calibration has finished yet" in doc.parts[-1]


def test_a_documents_table_keeps_its_columns_when_a_cell_holds_a_bar():
    """A header such as "share of actions with |a| > 0.95" once split its column in two: every row
    of a document's table has as many cells as its header, its bars escaped."""
    text = markdown_table(["strategy", "share with |a| > 0.95"], [["OAC", "0.42"], ["x | y", "1"]])
    rows = [re.split(r"(?<!\\)\|", line)[1:-1] for line in text.splitlines()]
    assert [len(r) for r in rows] == [2, 2, 2, 2] and rows[3][0].strip() == "x \\| y", text
