"""Figures and `sweep report`: every figure written and non-empty, the index page, what was
skipped and why, the thesis beside reproduced numbers, TOML targets (with --results) and bad
input (exit 2) apart from unreadable runs (exit 1)."""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

import analysis
from analysis import figures
from analysis import report
from launcher.commands import report as report_command

import analysis_data as ad


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return ad.small_results(tmp_path_factory.mktemp("results"))


@pytest.fixture(scope="module")
def res(root):
    return analysis.load(root)


def run_report(argv, capsys):
    p = argparse.ArgumentParser(prog="sweep report")
    report_command.add_arguments(p)
    rc = report_command.main(p.parse_args(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_curve_stats_mean_and_band(res):
    sel = res.select(sweep="benchmark", algorithm="sac_bangbang")
    st = figures.curve_stats(sel.runs, sel.metrics, "algorithm")
    last = st[st["epoch"] == 30].iloc[0]
    assert last["n"] == 3 and last["mean"] == pytest.approx(103.0)  # scores 100, 101, 102 -> last eval +2
    assert 102.0 <= last["low"] < 103.0 < last["high"] <= 104.0  # inside the runs' range
    assert last["env_steps"] == 30 * 32 * 8
    one = figures.curve_stats(sel.runs.iloc[:1], sel.metrics, "algorithm")
    assert one["n"].eq(1).all() and one["low"].isna().all() and one["high"].isna().all()  # no band for one run


def plain_bootstrap(x, reps, rng):
    """The textbook percentile bootstrap of the mean, one resample at a time."""
    means = [np.mean(rng.choice(x, size=len(x), replace=True)) for _ in range(reps)]
    return np.percentile(means, [2.5, 97.5])


def test_mean_band_agrees_with_a_plain_bootstrap_and_stays_in_the_range():
    from analysis import intervals

    rng = np.random.default_rng(3)
    # bimodal returns, as Cartpole's are (a seed solves or stays on the plateau), of unequal counts
    a = np.where(rng.random((7, 4)) < 0.6, 497.0, 200.0) + rng.normal(0, 5, (7, 4))
    a[5:, 1] = np.nan  # 5 runs in column 1
    a[1:, 3] = np.nan  # 1 run in column 3: no band
    mean, low, high = intervals.mean_band(a, reps=20000, seed=1)
    for j in range(3):
        x = a[~np.isnan(a[:, j]), j]
        assert mean[j] == pytest.approx(x.mean())
        ref = plain_bootstrap(x, 20000, np.random.default_rng(2))
        spread = x.max() - x.min()
        assert low[j] == pytest.approx(ref[0], abs=0.02 * spread) and high[j] == pytest.approx(
            ref[1], abs=0.02 * spread
        )
        assert x.min() <= low[j] <= mean[j] <= high[j] <= x.max()
    assert mean[3] == pytest.approx(a[0, 3]) and np.isnan(low[3]) and np.isnan(high[3])
    again = intervals.mean_band(a, reps=20000, seed=1)
    assert np.array_equal(again[1], low, equal_nan=True)  # seeded: a document rebuilds the same


def test_the_quick_start_curves_have_bands_inside_their_returns(quickstart_cells):
    """The quick start's runs are cells of the committed study (2 seeds a curve): a t-band with
    2 seeds spans +-12.7 standard errors (-2000 to 3000 for returns in [0, 499]); the bootstrap
    band stays inside the returns of its epoch."""
    quick = quickstart_cells
    st = pd.concat(  # the figure's panels: one per algorithm
        figures.curve_stats(part, quick.metrics, "delta").assign(algorithm=a)
        for a, part in quick.runs.groupby("algorithm")
    )
    m = quick.metrics.dropna(subset=["eval_return"]).merge(quick.runs[["run", "algorithm", "delta"]], on="run")
    span = m.groupby(["algorithm", "delta", "epoch"])["eval_return"].agg(["min", "max"]).reset_index()
    st = st.merge(span, on=["algorithm", "delta", "epoch"])
    assert len(st) == 2 * 2 * 50 and (st["n"] == 2).all() and st["low"].notna().all()  # 2 algorithms x 2 delta
    assert (st["low"] >= st["min"]).all() and (st["high"] <= st["max"]).all()
    fig = figures.plot_curves(quick.runs, quick.metrics, "delta", panels="algorithm")
    assert figures.BAND in fig.get_suptitle()


def _drawn(fig):
    return sum(len(ax.lines) + len(ax.patches) + len(ax.collections) for ax in fig.axes)


def test_figures_draw_what_they_are_asked(res, tmp_path):
    g = res.select(sweep="grid", env="cartpole", algorithm=["oac", "ngoac"])
    fig = figures.plot_curves(g.runs, g.metrics, "delta", panels="algorithm")
    assert [ax.get_title() for ax in fig.axes] == ["OAC", "NGOAC"]
    assert [len(ax.lines) for ax in fig.axes] == [2, 2]
    assert fig.axes[0].get_legend().get_title().get_text() == "δ"
    fig = figures.plot_sensitivity(g.runs, "delta", algorithms=["oac", "ngoac"], env="cartpole")
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["0.1", "10"]
    fig = figures.plot_histograms(g.runs, g.histograms, "delta", algorithm="oac", beta_ub=8)
    assert len(fig.axes) == 4 and _drawn(fig) > 0
    # OAC with delta = 10 explores at the bounds: the outer bins of its exploration panel are high
    bars = [p.get_height() for p in fig.axes[1].patches if hasattr(p, "get_height")][:40]
    assert bars[0] > 0.3 and bars[-1] > 0.3
    files = figures.save_figure(fig, tmp_path / "h")
    assert [f.name for f in files] == ["h.png", "h.pdf"] and all(f.stat().st_size > 1000 for f in files)
    with pytest.raises(ValueError, match="no histograms"):
        figures.plot_histograms(g.runs.iloc[0:0], g.histograms, "delta")


def test_report_writes_every_table_and_figure(root, capsys):
    out = root / "rep"
    rc, stdout, err = run_report([str(root), "--out", str(out), "--no-progress"], capsys)
    assert rc == 0, err
    figs = sorted(p.name for p in (out / "figures").iterdir())
    expect = []
    for env in ("cartpole", "ant"):
        for fam, ps in (("oac-ngoac", ("delta", "beta-ub")), ("oac_reptrick", ("lambda", "beta-ub"))):
            for p in ps:
                expect += [f"grid-curves-{fam}-{env}-{p}", f"grid-sensitivity-{fam}-{env}-{p}"]
        expect += [f"grid-histograms-{a}-{env}" for a in ("oac", "ngoac", "oac_reptrick")]
    expect += [
        "benchmark-benchmark-cartpole",
        "replay-replay-oac",
        "grid-importance",
        "grid-robustness",
        "benchmark-stats-iqm",
        "benchmark-stats-improvement",
        "benchmark-stats-profiles",
    ]
    assert figs == sorted(f"{s}.{x}" for s in expect for x in ("png", "pdf"))
    for f in (out / "figures").iterdir():
        assert f.stat().st_size > 1000, f
    tables = sorted(p.name for p in (out / "tables").iterdir())
    stems = (
        [f"grid-grid-{a}-{e}" for a in ("oac", "ngoac", "oac_reptrick") for e in ("cartpole", "ant")]
        + [f"grid-grid-{a}-cartpole-solved" for a in ("oac", "ngoac", "oac_reptrick")]  # Cartpole: success shares
        + [f"grid-best-{a}" for a in ("oac", "ngoac", "oac_reptrick")]
        + [f"grid-effect-{a}-{e}" for a in ("oac", "ngoac", "oac_reptrick") for e in ("cartpole", "ant")]
        + ["grid-importance", "grid-robustness", "benchmark-stats-iqm", "benchmark-stats-improvement"]
    )
    assert tables == sorted(f"{s}.{x}" for s in stems for x in ("md", "tex", "csv"))
    index = (out / "index.md").read_text()
    for s in expect:
        assert "![" in index and f"(figures/{s}.png)" in index and f"(figures/{s}.pdf)" in index
    assert "| β_UB \\ δ | 0.1 | 10 |" in index and "† fewer seeds than planned" in index
    assert "failed at epoch 12 of 30: CUDA out of memory" in index
    assert "## Skipped" in index
    # what was skipped, and why, is printed
    assert "## Sensitivity: Sweep `grid`" in index and "## Statistics: Sweep `benchmark`" in index
    assert "| SAC-Bang-Bang | 1.000 | [1.000, 1.000] |" in index  # P(NGOAC > SAC-Bang-Bang): 450+ vs 100+
    assert "wrote 22 tables and 29 figures" in stdout  # 3 of them the Cartpole grids' success shares
    # each grid's effect of its delta or lambda, seed by seed where its cells ran the same seeds
    assert "#### Effect of δ: OAC / Cartpole" in index and "#### Effect of λ: OAC-RepTrick / Ant" in index
    assert "paired by seed, Student-t over seeds" in index
    assert "grid: statistics over seeds and environments: OAC, NGOAC, OAC-RepTrick ran several" in stdout
    assert "grid: performance benchmark / Cartpole: OAC, NGOAC, OAC-RepTrick ran several" in stdout
    assert "replay: grid tables, best pairs and their figures, α = 0: no strategy ran a grid" in stdout
    # the report folder is not mistaken for runs afterwards
    assert set(analysis.load(root).runs["sweep"]) == {"grid", "benchmark", "replay"}


def test_report_without_histograms_or_metrics_says_why(tmp_path, capsys):
    sweep = ad.make_sweep(tmp_path, "nohist", ad.grid("oac", ["cartpole"], [0, 1], [0.1, 1.0], [0]), histograms=False)
    rc, stdout, _ = run_report([str(sweep), "--no-progress"], capsys)
    assert rc == 0
    assert "nohist: action histograms of OAC / Cartpole: no action histograms (histograms.parquet) yet" in stdout
    assert (sweep / "report" / "index.md").exists()
    cfgs = ad.grid("oac", ["cartpole"], [0, 1], [0.1, 1.0], [0])
    started = ad.make_sweep(
        tmp_path, "started", cfgs, overrides={ad.run_id(c): dict(status="running", epochs_done=0) for c in cfgs}
    )
    rc, stdout, _ = run_report([str(started), "--no-progress", "--include-unfinished"], capsys)
    assert rc == 0 and "no per-epoch metrics (metrics.parquet) yet" in stdout
    for d in sweep.iterdir():  # finished runs that lost their metrics: damaged, and nothing is left to report
        if d.is_dir() and d.name != "report":
            (d / "metrics.parquet").unlink()
    rc, _, err = run_report([str(sweep), "--no-progress"], capsys)
    assert rc == 1 and "no run of it could be read: 4 run files are unreadable" in err
    assert "metrics.parquet: missing; left out; `sweep run sweeps/nohist.toml --results" in err


def test_report_beside_the_thesis(root, capsys):
    out = root / "rep-thesis"
    rc, stdout, _ = run_report(
        [str(root / "grid"), "--out", str(out), "--thesis", "--tables-only", "--no-progress"], capsys
    )
    assert rc == 0 and "grid: figures: --tables-only" in stdout and not (out / "figures").exists()
    assert "differ in reward scale (erratum 7)" in stdout
    index = (out / "index.md").read_text()
    assert "**The environments differ in reward scale (erratum 7).**" in index
    assert "Thesis: Mean rewards of OAC in the Cartpole environment (cf. Table C.2)" in index
    assert "Difference (reproduced − thesis): Mean rewards of OAC in the Cartpole environment" in index
    assert "Best hyperparameter pairs of OAC (Table 5.2, as printed)" in index
    diff = (out / "tables" / "grid-grid-oac-cartpole-diff.csv").read_text().splitlines()
    rebuilt = analysis.grid_table(analysis.load(root / "grid").runs, "oac", "cartpole")
    thesis = analysis.grid_table(analysis.load(analysis.THESIS_DIR).runs, "oac", "cartpole")
    first = diff[1].split(",")  # beta_ub 0, delta 0.1
    assert float(first[5]) == pytest.approx(rebuilt.mean.loc[0, 0.1] - thesis.mean.loc[0, 0.1])


def test_report_of_the_thesis_itself(tmp_path, capsys):
    out = tmp_path / "thesis-report"
    rc, stdout, _ = run_report([str(analysis.THESIS_DIR), "--out", str(out), "--no-progress"], capsys)
    assert rc == 0
    # 9 grids, 3 best pairs, importance and robustness; sensitivity plots of the cell means, importance, robustness
    assert "wrote 14 tables and 14 figures" in stdout
    assert (
        "thesis: reward curves, action histograms, benchmark and replay figures: the thesis reference "
        "holds only its tables (no per-epoch metrics, no histograms)" in stdout
    )
    assert "skipped 1:" in stdout
    index = (out / "index.md").read_text()
    assert "## Sensitivity: Thesis reference" in index
    assert "| Ant | 0.83 | 0.02 | 0.15 | 0.26 | 0.25 | 0.49 |" in index  # OAC's delta dominates, NGOAC's does not
    assert "| Cartpole | 18/48 (38%) | 472.5 (β_UB 8, δ 1) | 173.6 | 33/48 (69%) |" in index
    assert "the thesis's tables support the claim that NGOAC is less sensitive" in index
    assert "(figures/thesis-importance.png)" in index and "(figures/thesis-robustness.png)" in index
    csv = (out / "tables" / "thesis-importance.csv").read_text().splitlines()
    assert csv[0].startswith("algorithm,env,param,importance_param,importance_beta_ub,interaction")
    text = (out / "tables" / "thesis-best-oac_reptrick.md").read_text()
    assert "| 5= | 32 | 0.01 | 467.7 |" in text and "| 5= | 64 | 10 | 467.7 |" in text


def test_report_of_a_sweep_file(root, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").symlink_to(root, target_is_directory=True)
    toml = tmp_path / "replay.toml"
    toml.write_text('name = "replay"\n')
    assert report.resolve_target(toml) == Path("results/replay")
    rc, stdout, _ = run_report([str(toml), "--no-progress"], capsys)
    assert rc == 0 and "wrote 0 tables and 1 figures" in stdout
    (tmp_path / "bad.toml").write_text("title = 'x'\n")
    rc, _, err = run_report([str(tmp_path / "bad.toml")], capsys)
    assert rc == 2 and "no `name` key" in err


def test_report_of_a_sweep_file_and_its_results_root(root, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no results/ here: --results names the root
    toml = tmp_path / "replay.toml"
    toml.write_text('name = "replay"\n')
    assert report.resolve_target(toml, root) == root / "replay"
    out = tmp_path / "rep"
    rc, stdout, _ = run_report([str(toml), "--results", str(root), "--out", str(out), "--no-progress"], capsys)
    assert rc == 0 and "wrote 0 tables and 1 figures" in stdout and (out / "index.md").is_file()
    rc, _, err = run_report([str(toml), "--results", str(tmp_path / "elsewhere")], capsys)
    assert rc == 2 and f"{tmp_path / 'elsewhere' / 'replay'}: no such results folder" in err
    (tmp_path / "afile").write_text("")
    rc, _, err = run_report([str(toml), "--results", str(tmp_path / "afile")], capsys)
    assert (
        rc == 2
        and err.strip()
        == f"sweep report: error: --results {tmp_path / 'afile'}: not a folder (the "
        "results root holds one folder per sweep)"
    )
    rc, _, err = run_report([str(root / "replay"), "--results", str(root)], capsys)  # a folder is its own place
    assert rc == 2 and "--results" in err and "sweep file" in err and len(err.strip().splitlines()) == 1


def test_report_errors_name_the_file(tmp_path, capsys):
    rc, _, err = run_report([str(tmp_path)], capsys)
    assert rc == 2 and f"sweep report: error: {tmp_path}: no runs found" in err
    rc, _, err = run_report([str(tmp_path / "nowhere")], capsys)
    assert rc == 2 and f"sweep report: error: {tmp_path / 'nowhere'}: no such results folder" in err
    rc, _, err = run_report([str(tmp_path / "nowhere.toml")], capsys)
    assert rc == 2 and f"{tmp_path / 'nowhere.toml'}: no such sweep file" in err
    sweep = ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0, 1], [1.0], [0]))
    bad = sorted(d for d in sweep.iterdir() if d.is_dir())[0] / "metrics.parquet"
    bad.write_bytes(b"garbage")
    rc, _, err = run_report([str(sweep), "--thesis", str(tmp_path)], capsys)  # not a reference folder: bad input
    assert rc == 2 and f"{tmp_path}: not a reference folder" in err
    rc, _, err = run_report([str(sweep), "--strict"], capsys)  # an unreadable run file is no bad input: 1
    assert rc == 1 and f"{bad}: corrupt Parquet file" in err
    assert f"`sweep run sweeps/s.toml --results {tmp_path} --retry-failed` retrains it" in err
    assert len(err.strip().splitlines()) == 1
    for flags in ([], ["--lenient"]):  # --lenient: the default now
        rc, stdout, err = run_report([str(sweep), "--no-progress", *flags], capsys)
        assert rc == 0 and str(bad) in stdout and str(bad) in err


def test_a_corrupt_run_file_is_listed_and_every_readable_run_reported(tmp_path, capsys):
    sweep = ad.make_sweep(tmp_path, "s", ad.grid("oac", ["cartpole"], [0, 8], [0.1, 10.0], [0]))
    dirs = sorted(d for d in sweep.iterdir() if d.is_dir())
    bad = dirs[0] / "metrics.parquet"
    bad.write_bytes(b"PAR1 not parquet")
    hist = dirs[1] / "histograms.parquet"
    hist.write_bytes(b"")
    rc, stdout, err = run_report([str(sweep), "--no-progress"], capsys)
    assert rc == 0
    todo = f"`sweep run sweeps/s.toml --results {tmp_path} --retry-failed` retrains it, keeping the damaged files aside"
    for f in (bad, hist):
        assert f"{f}: " in err and f"{f}: " in stdout
    assert err.startswith("sweep report: warning: 2 run files are unreadable and left out") and todo in err
    index = (sweep / "report" / "index.md").read_text()
    assert "## Unreadable run files" in index and f"| `{bad}` | corrupt Parquet file" in index and todo in index
    assert "| `s` | 4 | 3 | 1 |" in index  # 3 finished, 1 damaged: the tables count the 3
    grid = (sweep / "report" / "tables" / "s-grid-oac-cartpole.md").read_text()
    assert "†" in grid
    res = analysis.load(sweep, strict=False)
    assert res.runs.set_index("run_id").loc[dirs[0].name, "status"] == "damaged"
    # nothing readable at all: an error
    for d in dirs[1:]:
        (d / "metrics.parquet").write_bytes(b"")
    rc, _, err = run_report([str(sweep), "--no-progress"], capsys)
    assert rc == 1 and "no run of" in err and "could be read" in err


def test_a_figure_with_nothing_to_plot_says_so_in_plain_words(tmp_path, capsys):
    cfgs = ad.grid("oac", ["cartpole"], [0, 8], [0.1, 10], [0])
    busy = {ad.run_id(c): dict(status="running", epochs_done=12) for c in cfgs}
    sweep = ad.make_sweep(tmp_path, "busy", cfgs, overrides=busy)
    bench = [ad.make_config(a, "cartpole", s, 1.0, 1.0) for a in ("sac", "oac") for s in (0, 1)]
    bsweep = ad.make_sweep(
        tmp_path, "bench", bench, overrides={ad.run_id(c): dict(status="interrupted", epochs_done=3) for c in bench}
    )
    for target, what in (
        (sweep, "busy: reward curves of OAC / Cartpole for each δ"),
        (bsweep, "bench: performance benchmark / Cartpole"),
    ):
        rc, stdout, _ = run_report([str(target), "--no-progress"], capsys)
        assert rc == 0 and "Number of columns" not in stdout and "plot_" not in stdout, stdout
        assert f"{what}: nothing to plot: no finished run yet (4 unfinished)" in stdout, stdout
    rc, stdout, _ = run_report([str(bsweep), "--no-progress", "--include-unfinished"], capsys)
    assert rc == 0 and "bench: performance benchmark / Cartpole: nothing to plot: no evaluation yet" in stdout


def test_sweep_cli_runs_report(root, capsys):
    from launcher import cli

    if "report" not in cli.COMMANDS:
        pytest.skip("`report` is not registered in launcher/cli.py COMMANDS")
    rc = cli.main(["report", str(root / "replay"), "--no-progress"])
    assert rc == 0 and "wrote" in capsys.readouterr().out


def test_report_statistics_of_a_benchmark(tmp_path, capsys):
    sweep = ad.benchmark_results(tmp_path, "bench")  # SAC < OAC < NGOAC by 10 on Cartpole and Ant, 4 seeds
    rc, stdout, _ = run_report([str(sweep), "--no-progress"], capsys)
    assert rc == 0 and "wrote 2 tables and 5 figures" in stdout  # 2 benchmark curves, 3 statistics figures
    index = (sweep / "report" / "index.md").read_text()
    assert "## Statistics: Sweep `bench`" in index and "Tasks: Cartpole, Ant (2 environments)" in index
    assert "min-max over all runs of this comparison" in index and "raw bounds Cartpole 400.0 to 423.0" in index
    # normalized NGOAC scores are (20..23)/23 on both tasks: the IQM keeps 21, 21, 22, 22
    iqm = pd.read_csv(sweep / "report" / "tables" / "bench-stats-iqm.csv", index_col=0)
    assert iqm.loc["ngoac", "estimate"] == pytest.approx(21.5 / 23)
    assert iqm.loc["sac", "estimate"] == pytest.approx(1.5 / 23)
    assert iqm.loc["ngoac", "low"] <= iqm.loc["ngoac", "estimate"] <= iqm.loc["ngoac", "high"]
    assert list(iqm["runs"]) == [8, 8, 8]
    assert "| SAC | 1.000 | [1.000, 1.000] |" in index and "| OAC | 1.000 | [1.000, 1.000] |" in index
    for stem in ("bench-stats-iqm", "bench-stats-improvement", "bench-stats-profiles"):
        assert (sweep / "report" / "figures" / f"{stem}.png").stat().st_size > 1000


def test_report_statistics_need_enough_runs_and_ngoac(tmp_path, capsys):
    few = ad.benchmark_results(tmp_path, "few", seeds=(0, 1))
    rc, stdout, _ = run_report([str(few), "--no-progress", "--tables-only"], capsys)
    assert (
        rc == 0
        and "few: statistics over seeds and environments: interquartile mean: too few scored runs "
        "(SAC has 2 on Cartpole; SAC has 2 on Ant;"
        in stdout
    )
    assert "need at least 3 runs of every strategy in every environment" in stdout
    no_ng = ad.benchmark_results(tmp_path, "nong", algorithms=("sac", "oac"), envs=("cartpole",))
    rc, stdout, _ = run_report([str(no_ng), "--no-progress", "--tables-only"], capsys)
    assert "probability of improvement: no NGOAC runs to compare the other strategies with" in stdout
    assert "wrote 1 tables and 0 figures" in stdout


def test_the_diagnostics_figure_draws_a_column_per_run_and_marks_its_falls():
    epochs = np.arange(1, 201)
    metrics = pd.concat(
        [
            pd.DataFrame(
                dict(
                    run=run,
                    epoch=epochs,
                    eval_return=np.where(epochs % 20 == 0, 450.0, np.nan),
                    q_mean=epochs * 0.1,
                    q_gap=0.1,
                    td_abs=0.2,
                    critic_loss=0.3,
                    temperature=0.02,
                    sigma=0.15,
                    entropy=-1.0,
                    obs_std=[np.array([1.0, 2.0]) * (1 + e / 100) for e in epochs],
                )
            )
            for run in ("a", "b")
        ],
        ignore_index=True,
    )
    runs = pd.DataFrame(dict(run=["b", "a"], seed=[2, 1]))
    fig = figures.plot_diagnostics(runs, metrics, solved=450.0, marks={"a": [120]})
    axes = np.array(fig.axes).reshape(len(figures.DIAGNOSTIC_ROWS), 2)
    assert [ax.get_title() for ax in axes[0]] == ["seed 1", "seed 2"]  # ordered by the label
    std_lines = axes[-1, 0].lines
    assert len(std_lines) == 2  # one per observation dimension
    at = int(np.searchsorted(epochs, figures.OBS_STD_EPOCH))
    assert std_lines[1].get_ydata()[at] == pytest.approx(1.0)  # relative to its value at OBS_STD_EPOCH
    temperature = next(line for line in axes[3, 0].lines if "temperature" in line.get_label())
    assert temperature.get_ydata()[0] == pytest.approx(0.02 * figures.DIAGNOSTIC_SCALE["temperature"])
    assert len(axes[0, 0].patches) == 1 and len(axes[0, 1].patches) == 0  # run a's fall marked, b's none
