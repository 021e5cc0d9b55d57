"""The grid sections of a report (GridSections, a base of Report): per sweep and online
fraction, the grid tables of β_UB × δ or λ (with the thesis's table and the difference beside
them), the best pairs, the sensitivity of the grids (fANOVA importance, robustness) and the
effect of δ or λ (analysis.sensitivity, analysis.inference), and the grid figures: reward
curves, sensitivity plots and action histograms.
"""

from __future__ import annotations

import pandas as pd

from agents.schema import RunFileError

from .. import figures, inference, sensitivity, tables
from ..names import GRID_PARAM, algorithm_name, env_name, fmt_value, param_label, sort_key_algorithm, sort_key_env
from .pages import Skip, Writers, slugify

# Grid families drawn together: OAC beside NGOAC over delta (Figures 5.11, 5.13), RepTrick alone over lambda.
FAMILIES = {"delta": ("oac", "ngoac"), "lambda_": ("oac_reptrick",)}


class GridSections(Writers):
    """Methods of Report (analysis.report.plan) that plan the grid sections: each adds its
    items (Report.add) or says what it skips (Report.skip)."""

    # -- tables
    def _plan_grid_tables(self, sweep, sec, fr, envs, algs, fslug, suffix):
        """A grid table per strategy and environment of `fr` whose runs form a grid of β_UB × δ or
        λ; returns those runs by (strategy, environment), for the sections that follow."""
        units = {}  # (alg, env) -> runs of a grid
        no_grid = []
        for env in envs:
            for alg in algs:
                unit = fr[(fr["algorithm"] == alg) & (fr["env"] == env)]
                if unit.empty:
                    continue
                what = f"{sweep}: grid table {algorithm_name(alg)} / {env_name(env)}{suffix}"
                if alg not in GRID_PARAM:
                    no_grid.append((what, f"{algorithm_name(alg)} has no δ or λ to grid"))
                    continue
                param = GRID_PARAM[alg]
                extra = set(tables.varying_fields(unit)) - {"beta_ub", param, "online_fraction"}
                if extra:
                    self.skip(
                        what,
                        f"the runs differ in {', '.join(sorted(extra))} beyond β_UB and "
                        f"{param_label(param)}; select them in the notebook",
                    )
                    continue
                if unit["beta_ub"].nunique() < 2 and unit[param].nunique() < 2:
                    no_grid.append((what, f"one (β_UB, {param_label(param)}) pair only: not a grid"))
                    continue
                units[(alg, env)] = unit
                self.add(what, sec, self._grid_item(unit, alg, env, f"{fslug}-grid-{alg}-{env}", suffix))
        if units:
            self.skipped += no_grid
        elif no_grid:
            self.skip(
                f"{sweep}: grid tables, best pairs and their figures{suffix}",
                "no strategy ran a grid of β_UB × δ or λ here",
            )
        return units

    def _grid_item(self, unit, alg, env, stem, suffix):
        def make():
            t = tables.grid_table(unit, alg, env, statuses=self.statuses)
            if t.cells["n"].sum() == 0:
                raise Skip("no finished run with a score yet")
            md = self._write_table(t, stem, heading=t.title + suffix)
            if env == "cartpole" and not self.res.reference:  # bimodal returns: the share that solved too
                shares = tables.success_table(unit, alg, env, statuses=self.statuses)
                md += self._write_table(shares, f"{stem}-solved", level=5)
            if self.thesis is not None:
                md += self._compare_grid(t, stem)
            return md

        return make

    def _compare_grid(self, t: tables.GridTable, stem: str) -> str:
        try:
            ref = tables.grid_table(self.thesis.runs, t.algorithm, t.env, t.param)
        except ValueError:
            self.skip(f"thesis comparison of {t.title}", "the thesis has no such table")
            return ""
        ref = tables.GridTable(ref.algorithm, ref.env, ref.param, ref.cells, "Thesis: " + ref.title, ref.decimals)
        diff = tables.difference(t, ref, title=f"Difference (reproduced − thesis): {t.title}")
        md = self._write_table(ref, f"{stem}-thesis", level=5)
        md += self._write_table(diff, f"{stem}-diff", level=5)
        return md

    def _plan_best_pairs(self, sweep, sec, units, fslug, suffix):
        for alg in sorted({a for a, _ in units}, key=sort_key_algorithm):
            envs = sorted((e for a, e in units if a == alg), key=sort_key_env)
            runs = pd.concat([units[(alg, e)] for e in envs])

            def make(alg=alg, envs=envs, runs=runs):
                dec = 1 if self.res.reference else 2  # the thesis grids print one decimal
                bp = tables.best_pairs(runs, alg, envs=envs, statuses=self.statuses, decimals=dec)
                if bp.pairs.empty:
                    raise Skip("no finished run with a score yet")
                stem = f"{fslug}-best-{alg}"
                md = self._write_table(bp, stem, heading=bp.title + suffix)
                if self.thesis is not None:
                    try:
                        ref = tables.thesis_best_pairs(alg, self.thesis.path)
                        md += self._write_table(ref, f"{stem}-thesis", level=5)
                    except (ValueError, RunFileError) as e:
                        self.skip(f"thesis comparison of {bp.title}", str(e))
                return md

            self.add(f"{sweep}: best pairs {algorithm_name(alg)}{suffix}", sec, make)

    # -- sensitivity of grids
    def _plan_sensitivity(self, sweep, sec, sres, units, fslug, suffix):
        grids = {k: u for k, u in units.items() if k[0] in GRID_PARAM}
        if not grids:
            return
        runs = pd.concat(list(grids.values()))
        what = f"{sweep}: sensitivity (fANOVA importance and robustness){suffix}"

        def make():
            table = sensitivity.sensitivity_table(runs, statuses=self.statuses)
            for r in table[table["note"] != ""].itertuples():
                self.skip(f"{sweep}: sensitivity of {algorithm_name(r.algorithm)} / {env_name(r.env)}{suffix}", r.note)
            if (table["note"] != "").all():
                raise Skip("no grid allows an importance estimate")
            ok = table[table["note"] == ""]
            source = "the thesis's tables" if sres.reference else "these grids"
            pct = f"{sensitivity.THRESHOLD:.0%}"
            md = [
                sensitivity.describe_sensitivity(ok, source=source),
                "",
                "*Importance* is the share of the variance of a grid's cell means (over seeds) that one "
                "hyperparameter explains on its own: functional ANOVA (fANOVA, Hutter et al. 2014) with every "
                "cell of the grid weighted equally, computed exactly from the complete grid; the *interaction* "
                f"is the rest (with the seed noise of the cell means). A cell is *within {pct} of the best* "
                f"when its mean ≥ best − {sensitivity.THRESHOLD:g} × |best|; the *spread* is the standard deviation of "
                "the cell means, in reward units.",
                "",
            ]
            md.append(
                self._write_frame(
                    sensitivity.importance_frame(ok),
                    f"{fslug}-importance",
                    f"Hyperparameter importance (fANOVA){suffix}",
                    csv=table,
                )
            )
            md.append(
                self._write_frame(
                    sensitivity.robustness_frame(ok),
                    f"{fslug}-robustness",
                    f"Cells within {pct} of the best cell{suffix}",
                    csv=table,
                )
            )
            if self.figures:
                md.append(
                    self._write_figure(
                        sensitivity.plot_importance(ok), f"{fslug}-importance", f"Hyperparameter importance{suffix}"
                    )
                )
                md.append(
                    self._write_figure(
                        sensitivity.plot_robustness(runs, statuses=self.statuses),
                        f"{fslug}-robustness",
                        f"Robustness{suffix}",
                    )
                )
            return "\n".join(md) + "\n"

        self.add(what, f"Sensitivity: {sec}", make)

    def _plan_effects(self, sweep, sec, sres, units, fslug, suffix):
        """Per grid, the effect of its delta or lambda from the smallest to the largest value, paired
        by seed where the cells share seeds, with identical runs counted once (analysis.inference)."""
        if not units:
            return
        twins = inference.identical_runs(sres.metrics) if len(sres.metrics) else None
        for (alg, env), unit in units.items():
            param = GRID_PARAM[alg]
            done = unit[unit["status"].isin(self.statuses)]

            def make(done=done, param=param, alg=alg, env=env):
                table = inference.effect_table(done, param, twins=twins)
                if table.empty:
                    raise Skip(f"fewer than two {param_label(param)} values with finished runs")
                small, large = table.columns[1:3]
                shown = pd.DataFrame(
                    {
                        "β_UB": [v if v == "all" else fmt_value(v) for v in table["beta_ub"]],
                        f"{param_label(param)} {small.split()[-1]}": table[small].map(lambda v: f"{v:.1f}"),
                        f"{param_label(param)} {large.split()[-1]}": table[large].map(lambda v: f"{v:.1f}"),
                        "effect [95% CI]": [
                            f"{e:.1f} [{lo:.1f}, {hi:.1f}]" if pd.notna(lo) else f"{e:.1f}"
                            for e, lo, hi in zip(table["effect"], table["low"], table["high"])
                        ],
                        "ratio": table["ratio"].map(lambda v: f"{v:.2f}"),
                        "seeds": table["seeds"].astype(str),
                        "distinct runs": [f"{d} of {n}" for d, n in zip(table["distinct runs"], table["runs"])],
                        "method": table["method"],
                    }
                ).set_index("β_UB")
                return (
                    f"The effect of {param_label(param)} on the score, from its smallest to its largest value, per "
                    "β_UB column and pooled: seed by seed (Student-t over seeds) where the cells ran the same "
                    "seeds, else Welch; 'distinct runs' counts runs whose metrics are identical once.\n\n"
                    + self._write_frame(
                        shown,
                        f"{fslug}-effect-{alg}-{env}",
                        f"Effect of {param_label(param)}: {algorithm_name(alg)} / {env_name(env)}{suffix}",
                        csv=table,
                    )
                )

            self.add(
                f"{sweep}: effect of {param_label(param)}, {algorithm_name(alg)} / {env_name(env)}{suffix}",
                f"Sensitivity: {sec}",
                make,
            )

    # -- figures of grids
    def _plan_grid_figures(self, sweep, sec, sres, units, fslug, suffix):
        envs = sorted({e for _, e in units}, key=sort_key_env)
        for env in envs:
            for param, family in FAMILIES.items():
                algs = [a for a in family if (a, env) in units]
                if not algs:
                    continue
                runs = pd.concat([units[(a, env)] for a in algs])
                names = " and ".join(algorithm_name(a) for a in algs)
                fam = "-".join(algs)
                for by in (param, "beta_ub"):
                    what = f"{sweep}: reward curves of {names} / {env_name(env)} for each {param_label(by)}{suffix}"
                    if not sres.reference:
                        self.add(
                            what,
                            sec,
                            self._curves_item(
                                sres, runs, by, f"{fslug}-curves-{fam}-{env}-{slugify(by)}", what.split(": ", 1)[1]
                            ),
                        )
                    what = f"{sweep}: sensitivity of {names} / {env_name(env)} to {param_label(by)}{suffix}"
                    self.add(
                        what,
                        sec,
                        self._sensitivity_item(
                            runs,
                            by,
                            algs,
                            env,
                            f"{fslug}-sensitivity-{fam}-{env}-{slugify(by)}",
                            what.split(": ", 1)[1],
                        ),
                    )
                for a in algs if not sres.reference else []:
                    what = f"{sweep}: action histograms of {algorithm_name(a)} / {env_name(env)}{suffix}"
                    self.add(
                        what,
                        sec,
                        self._histogram_item(
                            sres,
                            units[(a, env)],
                            a,
                            env,
                            param,
                            f"{fslug}-histograms-{a}-{env}",
                            what.split(": ", 1)[1],
                        ),
                    )

    def _curves_item(self, sres, runs, by, stem, heading):
        def make():
            self._to_plot(runs)
            m = self._metrics_of(sres, runs)
            self._to_plot(runs, m)
            try:
                fig = figures.plot_curves(runs, m, by, panels="algorithm", statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            return self._write_figure(fig, stem, heading[0].upper() + heading[1:])

        return make

    def _sensitivity_item(self, runs, by, algs, env, stem, heading):
        def make():
            self._to_plot(runs[runs[by].notna()], scored=True)
            try:
                fig = figures.plot_sensitivity(runs, by, algorithms=algs, env=env, statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            return self._write_figure(fig, stem, heading[0].upper() + heading[1:])

        return make

    def _histogram_item(self, sres, unit, alg, env, param, stem, heading):
        def make():
            if sres.reference:
                raise Skip("the thesis reference holds no action histograms")
            h = sres.select(run=list(unit["run"])).histograms
            if h.empty:
                raise Skip("no action histograms (histograms.parquet) yet")
            cells = tables.grid_table(unit, alg, env, param, statuses=self.statuses).cells.dropna(subset=["mean"])
            if cells.empty:
                raise Skip("no finished run with a score yet")
            beta = cells.sort_values("mean", ascending=False)["beta_ub"].iloc[0]
            at = self._to_plot(unit[unit["beta_ub"] == beta])
            if not h["run"].isin(list(at["run"])).any():
                raise Skip(
                    f"nothing to plot: the runs at the best {param_label('beta_ub')} = {fmt_value(beta)} "
                    "have no action histograms"
                )
            try:
                fig = figures.plot_histograms(unit, h, param, beta_ub=beta, statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            return self._write_figure(
                fig,
                stem,
                f"{heading[0].upper() + heading[1:]} at the best {param_label('beta_ub')} = {fmt_value(beta)}",
            )

        return make
