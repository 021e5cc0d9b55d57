"""`import analysis`: a small face (load, Results, RunFileError and the namespaces tables,
figures, statistics, thesis), and every name of the flat face before it still resolving to
the same object, for the notebooks that use them; the thesis's facts defined once."""

import importlib
import subprocess
import sys

import pytest

import analysis

# The flat face before issue 34 (analysis/__init__.py's __all__ then, but for the module
# analysis.inference), each name with the module it was imported from: both must still give the same object.
OLD_FACE = {
    "load": "analysis.load",
    "Results": "analysis.load",
    "BrokenFile": "analysis.load",
    "STATUSES": "analysis.load",
    "THESIS_DIR": "analysis.load",
    "NotAResultsFolder": "analysis.load",
    "RunFileError": "agents.schema",
    "grid_table": "analysis.tables",
    "success_table": "analysis.tables",
    "solved_runs": "analysis.tables",
    "solved_share": "analysis.intervals",
    "rules_out": "analysis.intervals",
    "delta_effect": "analysis.intervals",
    "mean_ratio": "analysis.intervals",
    "wilson_interval": "analysis.intervals",
    "mean_band": "analysis.intervals",
    "best_pairs": "analysis.tables",
    "thesis_best_pairs": "analysis.tables",
    "difference": "analysis.tables",
    "GridTable": "analysis.tables",
    "BestPairs": "analysis.tables",
    "to_markdown": "analysis.tables",
    "to_latex": "analysis.tables",
    "to_csv": "analysis.tables",
    "plot_curves": "analysis.figures",
    "plot_sensitivity": "analysis.figures",
    "plot_histograms": "analysis.figures",
    "curve_stats": "analysis.figures",
    "save_figure": "analysis.figures",
    "importance": "analysis.sensitivity",
    "importance_interval": "analysis.sensitivity",
    "robustness": "analysis.sensitivity",
    "sensitivity_table": "analysis.sensitivity",
    "importance_frame": "analysis.sensitivity",
    "robustness_frame": "analysis.sensitivity",
    "describe_sensitivity": "analysis.sensitivity",
    "plot_importance": "analysis.sensitivity",
    "plot_robustness": "analysis.sensitivity",
    "iqm": "analysis.stats",
    "probability_of_improvement": "analysis.stats",
    "interval_estimates": "analysis.stats",
    "performance_profile": "analysis.stats",
    "score_matrix": "analysis.stats",
    "ScoreMatrix": "analysis.stats",
    "plot_interval_estimates": "analysis.stats",
    "plot_performance_profiles": "analysis.stats",
    "Effect": "analysis.inference",
    "grid_effect": "analysis.inference",
    "judge": "analysis.inference",
    "bounded_interval": "analysis.inference",
    "identical_runs": "analysis.inference",
}


@pytest.mark.parametrize("name", sorted(OLD_FACE))
def test_every_old_flat_name_resolves_to_the_same_object(name):
    old_home = importlib.import_module(OLD_FACE[name])
    if name == "load":  # analysis.load is the function, as before; its module is analysis.load in sys.modules
        assert analysis.load is old_home.load
        return
    assert getattr(analysis, name) is getattr(old_home, name)
    namespace = {}
    exec(f"from analysis import {name}", namespace)
    assert namespace[name] is getattr(old_home, name)


def test_the_old_face_s_modules_are_still_there():
    for module in ("inference", "tables", "figures", "intervals", "sensitivity", "stats", "names"):
        assert getattr(analysis, module) is sys.modules[f"analysis.{module}"]


def test_the_face_is_small_and_resolves():
    assert analysis.__all__ == ["load", "Results", "RunFileError", "tables", "figures", "statistics", "thesis"]
    for name in analysis.__all__:
        assert getattr(analysis, name) is not None
    assert set(OLD_FACE) <= set(analysis.OLD_NAMES) | set(analysis.__all__)
    with pytest.raises(AttributeError, match="no_such_name"):
        analysis.no_such_name


def test_statistics_gathers_the_four_modules_by_role():
    from analysis import inference, intervals, sensitivity, stats, statistics

    homes = (inference, intervals, sensitivity, stats)
    for name in statistics.__all__:
        obj = getattr(statistics, name)
        assert any(getattr(m, name, None) is obj for m in homes), name
    assert statistics.difference is inference.difference and statistics.mean_interval is inference.mean_interval


def test_the_thesis_s_facts_are_defined_once_and_kept_where_they_were():
    from analysis import inference, intervals, names, report, thesis
    from analysis.report import plan

    load = sys.modules["analysis.load"]  # the module (analysis.load is the function)

    assert names.THESIS_GRID_TABLES is thesis.THESIS_GRID_TABLES
    assert names.THESIS_BEST_PAIR_TABLES is thesis.THESIS_BEST_PAIR_TABLES
    assert load.THESIS_DIR is thesis.THESIS_DIR is analysis.THESIS_DIR
    assert intervals.SMALL_DELTA is thesis.SMALL_DELTA is inference.SMALL_DELTA
    assert intervals.LARGE_DELTA is thesis.LARGE_DELTA is inference.LARGE_DELTA
    assert report.ERRATUM_7 is plan.ERRATUM_7 is thesis.ERRATUM_7
    assert intervals.delta_effect.__defaults__[-2:] == (thesis.SMALL_DELTA, thesis.LARGE_DELTA)


def test_the_thesis_module_loads_alone_without_the_library_or_torch():
    """analysis/thesis.py run as a lone file: no other analysis module, no pandas, no torch
    (names, tables and the rest import it; it imports none of them)."""
    code = (
        "import importlib.util, sys; "
        "spec = importlib.util.spec_from_file_location('thesis_alone', 'analysis/thesis.py'); "
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
        "loaded = [n for n in ('torch', 'pandas', 'analysis') if n in sys.modules]; "
        "assert not loaded, loaded; print(m.THESIS_GRID_TABLES[('oac', 'cartpole')])"
    )
    root = analysis.thesis.THESIS_DIR.parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root)
    assert out.returncode == 0 and out.stdout.strip() == "C.2", out.stderr
