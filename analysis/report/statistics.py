"""The statistics sections of a report (StatisticsSections, a base of Report): per sweep, the
performance benchmark of all strategies in each environment, the prioritized-replay study
(reward for each online fraction α), and the statistics over seeds and environments: IQMs
with stratified bootstrap CIs, the probability of improvement of NGOAC over each strategy and
performance profiles (analysis.stats, after Agarwal et al. 2021).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import figures, stats, tables
from ..names import algorithm_name, env_name, sort_key_algorithm
from .pages import Skip, Writers

# The statistics need this many scored runs of every strategy in every environment.
MIN_RUNS = 3
BOOTSTRAP_REPS = 2000


class StatisticsSections(Writers):
    """Methods of Report (analysis.report.plan) that plan the benchmark, replay and statistics
    sections: each adds its items (Report.add) or says what it skips (Report.skip)."""

    # -- benchmark and replay
    def _plan_benchmark(self, sweep, sec, sres, envs, slug):
        runs = sres.runs
        for env in envs:
            er = runs[runs["env"] == env]
            algs = sorted(er["algorithm"].dropna().unique(), key=sort_key_algorithm)
            what = f"{sweep}: performance benchmark / {env_name(env)}"
            if len(algs) < 2:
                continue
            multi = [a for a in algs if tables.varying_fields(er[er["algorithm"] == a])]
            if multi:
                self.skip(
                    what,
                    f"{', '.join(algorithm_name(a) for a in multi)} ran several hyperparameter settings "
                    "here; a benchmark needs one setting per strategy",
                )
                continue

            def make(er=er, env=env):
                self._to_plot(er)
                m = self._metrics_of(sres, er)
                self._to_plot(er, m)
                try:
                    fig = figures.plot_curves(er, m, "algorithm", statuses=self.statuses)
                except ValueError as e:
                    raise Skip(str(e)) from None
                return self._write_figure(
                    fig, f"{slug}-benchmark-{env}", f"Performance benchmark in the {env_name(env)} environment"
                )

            self.add(what, sec, make)

    def _plan_replay(self, sweep, sec, sres, slug):
        runs = sres.runs
        if "online_fraction" not in runs or runs["online_fraction"].nunique() < 2:
            return
        for alg in sorted(runs["algorithm"].dropna().unique(), key=sort_key_algorithm):
            ar = runs[runs["algorithm"] == alg]
            if ar["online_fraction"].nunique() < 2:
                continue
            what = f"{sweep}: prioritized replay study of {algorithm_name(alg)}"

            def make(ar=ar, alg=alg):
                self._to_plot(ar)
                m = self._metrics_of(sres, ar)
                self._to_plot(ar, m)
                fig = figures.plot_curves(
                    ar,
                    m,
                    "online_fraction",
                    panels="env",
                    statuses=self.statuses,
                    title=f"Reward of {algorithm_name(alg)} for different prioritized replay buffers "
                    "(α: online fraction of each batch)",
                )
                return self._write_figure(
                    fig,
                    f"{slug}-replay-{alg}",
                    f"Reward of {algorithm_name(alg)} for different prioritized replay buffers",
                )

            self.add(what, sec, make)

    # -- statistics of benchmarks
    def _plan_statistics(self, sweep, sec, sres, slug):
        runs = sres.runs
        algs = sorted(runs["algorithm"].dropna().unique(), key=sort_key_algorithm)
        if len(algs) < 2:
            return
        what = f"{sweep}: statistics over seeds and environments"
        multi = [
            a for a in algs if any(tables.varying_fields(g) for _, g in runs[runs["algorithm"] == a].groupby("env"))
        ]
        if multi:
            self.skip(
                what,
                f"{', '.join(algorithm_name(a) for a in multi)} ran several hyperparameter settings here; "
                "the statistics compare one setting per strategy",
            )
            return
        section = f"Statistics: {sec}"

        def matrix() -> stats.ScoreMatrix:
            try:
                m = stats.score_matrix(runs, statuses=self.statuses)
            except ValueError as e:
                raise Skip(str(e)) from None
            few = [
                f"{algorithm_name(a)} has {n} on {env_name(e)}"
                for a, ns in m.runs.items()
                for e, n in zip(m.tasks, ns)
                if n < MIN_RUNS
            ]
            if few:
                raise Skip(
                    f"too few scored runs ({'; '.join(few)}); the interval estimates need at least "
                    f"{MIN_RUNS} runs of every strategy in every environment"
                )
            return m

        def iqm_item():
            m = matrix()
            est = stats.interval_estimates(m.scores, stats.iqm, reps=BOOTSTRAP_REPS)
            envs = ", ".join(env_name(e) for e in m.tasks)
            bounds = "; ".join(f"{env_name(e)} {lo:.1f} to {hi:.1f}" for e, (lo, hi) in m.bounds.items())
            frame = pd.DataFrame(
                {
                    "IQM": [f"{r.estimate:.3f}" for r in est.itertuples()],
                    "95% CI": [f"[{r.low:.3f}, {r.high:.3f}]" for r in est.itertuples()],
                    "runs": [str(r.runs) for r in est.itertuples()],
                },
                index=pd.Index([algorithm_name(k) for k in est.index], name="strategy"),
            )
            md = [
                f"Tasks: {envs} ({len(m.tasks)} environment{'s' if len(m.tasks) > 1 else ''}); the runs of a "
                "task are its seeds. Scores are normalized per environment by min-max over all runs of this "
                f"comparison (0: the worst run of any strategy, 1: the best; raw bounds {bounds}). The "
                "interquartile mean (IQM) is the mean of the middle 50% of all runs' normalized scores; its 95% "
                f"confidence interval is the percentile interval of {BOOTSTRAP_REPS} stratified bootstrap "
                "resamples (runs drawn with replacement within each environment), as Agarwal et al. (2021, "
                '"Deep RL at the Edge of the Statistical Precipice") and their rliable library recommend.',
                "",
            ]
            md.append(
                self._write_frame(
                    frame,
                    f"{slug}-stats-iqm",
                    "Interquartile mean with 95% stratified bootstrap confidence intervals",
                    csv=est.rename_axis("algorithm"),
                )
            )
            if self.figures:
                md.append(
                    self._write_figure(
                        stats.plot_interval_estimates(est), f"{slug}-stats-iqm", "IQM of the normalized score"
                    )
                )
            return "\n".join(md) + "\n"

        def poi_item():
            m = matrix()
            if "ngoac" not in m.scores:
                raise Skip("no NGOAC runs to compare the other strategies with")
            pairs = {a: (m.scores["ngoac"], m.scores[a]) for a in m.scores if a != "ngoac"}
            est = stats.interval_estimates(pairs, stats.probability_of_improvement, reps=BOOTSTRAP_REPS)
            frame = pd.DataFrame(
                {
                    "P(NGOAC > X)": [f"{r.estimate:.3f}" for r in est.itertuples()],
                    "95% CI": [f"[{r.low:.3f}, {r.high:.3f}]" for r in est.itertuples()],
                },
                index=pd.Index([algorithm_name(k) for k in est.index], name="X"),
            )
            md = [
                "P(NGOAC > X) is the probability that a run of NGOAC scores higher than a run of X in the same "
                "environment (ties count half: the Mann-Whitney U statistic over the number of pairs), averaged "
                "over the environments; 0.5 means neither is better. It compares runs within an environment "
                "only, so it does not depend on the normalization. The 95% intervals resample the runs of both "
                "strategies independently within each environment.",
                "",
            ]
            md.append(
                self._write_frame(
                    frame,
                    f"{slug}-stats-improvement",
                    "Probability of improvement of NGOAC",
                    csv=est.drop(columns="tasks").rename_axis("other"),
                )
            )
            if self.figures:
                md.append(
                    self._write_figure(
                        stats.plot_interval_estimates(
                            est,
                            xlabel="P(NGOAC > X)",
                            reference=0.5,
                            title="Probability of improvement of NGOAC over each strategy "
                            "(95% stratified bootstrap CIs)",
                        ),
                        f"{slug}-stats-improvement",
                        "Probability of improvement of NGOAC",
                    )
                )
            return "\n".join(md) + "\n"

        def profile_item():
            m = matrix()
            prof = stats.performance_profile(m.scores, np.linspace(0, 1, 101), reps=BOOTSTRAP_REPS)
            return (
                "For each normalized score τ, the fraction of runs (all environments, each weighted equally) "
                "that score above τ, with 95% pointwise stratified bootstrap bands: a curve above another "
                "is better everywhere.\n\n"
                + self._write_figure(
                    stats.plot_performance_profiles(prof), f"{slug}-stats-profiles", "Performance profiles"
                )
            )

        self.add(f"{what}: interquartile mean", section, iqm_item)
        self.add(f"{what}: probability of improvement", section, poi_item)
        if self.figures:
            self.add(f"{what}: performance profiles", section, profile_item)
