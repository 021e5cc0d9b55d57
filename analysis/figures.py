"""The thesis's figures from `runs`, `metrics` and `histograms` DataFrames (matplotlib).

Every function returns a matplotlib Figure made without pyplot (so scripts leave no open
figures behind and Jupyter shows the returned Figure); `save_figure` writes PNG and PDF.

- plot_curves: reward over environment steps, one line per value of `by` (delta, lambda_,
  beta_ub, algorithm, online_fraction), mean over runs and a 95% percentile bootstrap band
  of that mean (none for one run; it stays inside the runs' range). Runs of equal `by` are pooled: seeds, and the other hyperparameter of a
  grid. Figures 5.5, 5.7, 5.11, 5.13, C.1 to C.10 (by a hyperparameter), 5.2 to 5.4
  (by="algorithm"), 5.17 to 5.19 and D.1 to D.3 (by="online_fraction").
- plot_sensitivity: the run scores for each value of one hyperparameter, pooled over the
  other, one panel per strategy (Figures 5.6, 5.10, 5.12, 5.14 to 5.16).
- plot_histograms: exploration (training) and evaluation actions for several values of a
  hyperparameter (Figures 5.8, 5.9, C.6).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from agents import schema

from .intervals import mean_band
from .names import (
    ALGORITHM_COLORS,
    suptitle,
    algorithm_name,
    default_param,
    env_name,
    fmt_value,
    param_description,
    param_label,
    sort_key_algorithm,
    sort_key_env,
)

FINISHED = ("finished",)


def _label(by: str, v) -> str:
    if by == "algorithm":
        return algorithm_name(v)
    if by == "env":
        return env_name(v)
    return f"{param_label(by)} = {fmt_value(v)}"


def _sorted_values(values: Iterable, by: str) -> list:
    vals = list(pd.unique(pd.Series(list(values)).dropna()))
    if by == "algorithm":
        return sorted(vals, key=sort_key_algorithm)
    if by == "env":
        return sorted(vals, key=sort_key_env)
    return sorted(vals)


def _colors(values: list, by: str) -> dict:
    if by == "algorithm":
        return {v: ALGORITHM_COLORS.get(v, f"C{i}") for i, v in enumerate(values)}
    cmap = matplotlib.colormaps["viridis"]
    k = len(values)
    return {v: cmap(0.9 * i / (k - 1)) if k > 1 else cmap(0.3) for i, v in enumerate(values)}


def _select(runs: pd.DataFrame, statuses, **where) -> pd.DataFrame:
    sel = runs[runs["status"].isin(list(statuses))]
    for col, value in where.items():
        if value is not None:
            sel = sel[sel[col].isin(list(value))] if isinstance(value, (list, tuple, set)) else sel[sel[col] == value]
    return sel


def _values_of(frame: pd.DataFrame, runs: pd.DataFrame, col: str) -> np.ndarray:
    """runs[col] for every row of a metrics/histograms frame (by its categorical `run`)."""
    per_cat = pd.Series(frame["run"].cat.categories).map(runs.set_index("run")[col]).to_numpy()
    codes = frame["run"].cat.codes.to_numpy()
    return per_cat[codes]


# ----------------------------------------------------------------------------- curves
def curve_stats(
    runs: pd.DataFrame, metrics: pd.DataFrame, by: str, *, y: str = "eval_return", statuses: Iterable[str] = FINISHED
) -> pd.DataFrame:
    """Per (value of `by`, epoch): env_steps (mean), mean, std, n, and `low`, `high`: the 95%
    percentile bootstrap interval of the mean over runs (stats.mean_band; NaN for one run),
    which stays inside the runs' range of y."""
    sel = runs[runs["status"].isin(list(statuses))]
    m = metrics[metrics["run"].isin(list(sel["run"])) & metrics[y].notna()]
    cols = [by, "epoch", "env_steps", "mean", "std", "n", "low", "high"]
    if m.empty:
        return pd.DataFrame(columns=cols)
    m = m.assign(_by=_values_of(m, sel, by))
    parts = []
    for value, part in m.groupby("_by", sort=True):
        wide = part.pivot_table(index="run", columns="epoch", values=y, aggfunc="first", observed=True)
        mean, low, high = mean_band(wide.to_numpy(), seed=BAND_SEED)
        g = part.groupby("epoch")
        parts.append(
            pd.DataFrame(
                {
                    by: value,
                    "epoch": wide.columns.to_numpy(),
                    "env_steps": g["env_steps"].mean().reindex(wide.columns).to_numpy(),
                    "mean": mean,
                    "std": wide.std(axis=0, ddof=1).to_numpy(),
                    "n": wide.notna().sum(axis=0).to_numpy(),
                    "low": low,
                    "high": high,
                }
            )
        )
    return pd.concat(parts, ignore_index=True)[cols]


# What a curve's band is, said in every curve figure.
BAND = "band: 95% bootstrap interval of the mean over runs"
BAND_SEED = 0


def plot_curves(
    runs: pd.DataFrame,
    metrics: pd.DataFrame,
    by: str,
    *,
    panels: str | None = None,
    y: str = "eval_return",
    statuses: Iterable[str] = FINISHED,
    title: str | None = None,
    ax=None,
) -> Figure:
    """Reward over environment steps, one line (mean) and band (95% bootstrap interval of the
    mean, none for a single run) per value of `by`; one panel per value of `panels` (e.g.
    "algorithm" for OAC beside NGOAC). The figure's title says what the band is."""
    sel = runs[runs["status"].isin(list(statuses))]
    if sel.empty:
        raise ValueError(f"plot_curves: no runs to plot (none has status {', '.join(statuses)})")
    panel_values = _sorted_values(sel[panels], panels) if panels else [None]
    if ax is not None and len(panel_values) > 1:
        raise ValueError("plot_curves: ax= draws one panel; leave panels=None")
    if ax is None:
        fig = Figure(figsize=(5.2 * len(panel_values), 3.8), layout="constrained")
        axes = fig.subplots(1, len(panel_values), sharey=True, squeeze=False)[0]
    else:
        fig, axes = ax.figure, [ax]
    values = _sorted_values(sel[by], by)
    colors = _colors(values, by)
    drawn = 0
    for axis, pv in zip(axes, panel_values):
        part = sel if pv is None else sel[sel[panels] == pv]
        stats = curve_stats(part, metrics, by, y=y, statuses=statuses)
        for v in values:
            s = stats[stats[by] == v].sort_values("epoch")
            if s.empty:
                continue
            n_runs = int(s["n"].max())
            name = _label(by, v) if by in ("algorithm", "env") else fmt_value(v)
            axis.plot(s["env_steps"], s["mean"], color=colors[v], lw=1.6, label=f"{name} (n={n_runs})")
            band = s["low"].notna()
            axis.fill_between(
                s.loc[band, "env_steps"],
                s.loc[band, "low"],
                s.loc[band, "high"],
                color=colors[v],
                alpha=0.2,
                lw=0,
            )
            drawn += 1
        axis.set_xlabel("environment steps")
        axis.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
        axis.grid(alpha=0.3)
        if pv is not None:
            axis.set_title(_label(panels, pv))
        if axis.lines:
            axis.legend(
                fontsize="small",
                title=param_label(by) if by not in ("algorithm", "env") else None,
                title_fontsize="small",
            )
    axes[0].set_ylabel("evaluation return" if y == "eval_return" else y)
    if drawn == 0:
        raise ValueError(f"plot_curves: no {y} values for the selected runs (statuses {tuple(statuses)})")
    what = f"for different values of the {param_description(by)}" if by not in ("algorithm",) else "of all strategies"
    suptitle(fig, (title or _default_title(sel, what)) + f"\n(lines: mean over runs; {BAND})")
    return fig


def _default_title(sel: pd.DataFrame, what: str) -> str:
    algs = _sorted_values(sel["algorithm"], "algorithm")
    envs = _sorted_values(sel["env"], "env")
    a = " and ".join(algorithm_name(x) for x in algs) if len(algs) <= 3 else "all strategies"
    e = " and ".join(env_name(x) for x in envs)
    if what == "of all strategies":
        return f"Performance benchmark in the {e} environment"
    return f"Reward of {a} in the {e} environment {what}"


# ----------------------------------------------------------------------------- sensitivity
def plot_sensitivity(
    runs: pd.DataFrame,
    param: str,
    *,
    algorithms: Iterable[str] | None = None,
    env: str | None = None,
    statuses: Iterable[str] = FINISHED,
    title: str | None = None,
) -> Figure:
    """Box plots of the run scores for each value of `param`, pooled over the other
    hyperparameter and the seeds; one panel per strategy, sharing the y axis."""
    sel = _select(runs, statuses, env=env)
    sel = sel[sel["score"].notna()]
    algs = list(algorithms) if algorithms is not None else _sorted_values(sel["algorithm"], "algorithm")
    algs = [a for a in algs if ((sel["algorithm"] == a) & sel[param].notna()).any()]
    if not algs:
        raise ValueError(f"plot_sensitivity: no scored runs with {param} (env {env})")
    fig = Figure(figsize=(max(4.0, 0.75 * sel[param].nunique() + 1.5) * len(algs), 3.8), layout="constrained")
    axes = fig.subplots(1, len(algs), sharey=True, squeeze=False)[0]
    rng = np.random.default_rng(0)
    cell_means = bool((sel["seeds"] > 1).any())
    for axis, a in zip(axes, algs):
        part = sel[(sel["algorithm"] == a) & sel[param].notna()]
        values = _sorted_values(part[param], param)
        data = [part.loc[part[param] == v, "score"].to_numpy() for v in values]
        pos = np.arange(len(values))
        axis.boxplot(
            data,
            positions=pos,
            widths=0.55,
            showfliers=False,
            medianprops=dict(color="black"),
            boxprops=dict(color="0.35"),
            whiskerprops=dict(color="0.35"),
            capprops=dict(color="0.35"),
        )
        for p, d in zip(pos, data):
            axis.scatter(
                p + rng.uniform(-0.16, 0.16, len(d)),
                d,
                s=10,
                alpha=0.6,
                color=ALGORITHM_COLORS.get(a, "C0"),
                zorder=3,
                lw=0,
            )
            if len(d):
                axis.scatter([p], [d.mean()], marker="D", s=22, color="black", zorder=4)
        axis.set_xticks(pos, [fmt_value(v) for v in values])
        axis.set_xlabel(param_description(param))
        axis.set_title(algorithm_name(a))
        axis.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel(
        "cell mean of the score (5 seeds each)" if cell_means else "score (mean of the last 5 evaluations)"
    )
    pooled = "β_UB" if param != "beta_ub" else " / ".join(sorted({param_label(default_param(a)) for a in algs}))
    e = env_name(env) if env else ", ".join(env_name(x) for x in _sorted_values(sel["env"], "env"))
    suptitle(
        fig,
        title or f"{e}: score for each {param_label(param)}, pooled over {pooled} and seeds (box: quartiles, ◆: mean)",
    )
    return fig


# ----------------------------------------------------------------------------- histograms
def plot_histograms(
    runs: pd.DataFrame,
    histograms: pd.DataFrame,
    param: str,
    *,
    values: Iterable | None = None,
    algorithm: str | None = None,
    env: str | None = None,
    beta_ub: float | None = None,
    epoch: int | str = "last",
    statuses: Iterable[str] = FINISHED,
    title: str | None = None,
) -> Figure:
    """Action histograms for several values of `param`: top row exploration (training)
    actions, bottom row evaluation actions, as fractions of all actions over the runs
    with that value (seeds pooled; all action dimensions pooled). epoch: "last" (each run's
    last evaluation: exploration actions since the one before), "all", or an epoch number."""
    sel = _select(runs, statuses, algorithm=algorithm, env=env, beta_ub=beta_ub)
    h = histograms[histograms["run"].isin(list(sel["run"]))]
    if h.empty:
        raise ValueError("plot_histograms: no histograms for the selected runs")
    h = h.assign(_v=_values_of(h, sel, param))
    if epoch == "last":
        last = h.groupby("run", observed=True)["epoch"].transform("max")
        h = h[h["epoch"] == last]
    elif epoch != "all":
        h = h[h["epoch"] == int(epoch)]
    vals = _sorted_values(h["_v"], param) if values is None else [v for v in values if (h["_v"] == v).any()]
    if not vals:
        raise ValueError(f"plot_histograms: none of the values {list(values or [])} of {param} has histograms")
    counts = h.groupby(["_v", "source", "bin"])["count"].sum()
    runs_per = h.groupby("_v")["run"].nunique()
    centers = (schema.HIST_EDGES[:-1] + schema.HIST_EDGES[1:]) / 2
    width = schema.HIST_EDGES[1] - schema.HIST_EDGES[0]
    fig = Figure(figsize=(2.3 * len(vals) + 1.0, 4.6), layout="constrained")
    axes = fig.subplots(2, len(vals), sharex=True, sharey="row", squeeze=False)
    for j, v in enumerate(vals):
        for i, source in enumerate(schema.HIST_SOURCES):
            axis = axes[i][j]
            try:
                c = counts.loc[(v, source)].reindex(range(schema.HIST_BINS), fill_value=0).to_numpy(float)
            except KeyError:
                c = np.zeros(schema.HIST_BINS)
            frac = c / c.sum() if c.sum() else c
            axis.bar(
                centers,
                frac,
                width=width,
                color="tab:orange" if source == "exploration" else "tab:blue",
                alpha=0.85,
                lw=0,
            )
            for side in (-1, 1):
                lo, hi = sorted((side * schema.BOUND_THRESHOLD, side * 1.0))
                axis.axvspan(lo, hi, color="0.85", zorder=0, lw=0)
            if i == 0:
                axis.set_title(
                    f"{param_label(param)} = {fmt_value(v)} (n={int(runs_per.get(v, 0))})", fontsize="medium"
                )
            if i == 1:
                axis.set_xlabel("action")
            if j == 0:
                axis.set_ylabel(f"{source}\nfraction of actions")
            axis.set_xlim(-1, 1)
    sub = _select(sel, statuses)
    a = ", ".join(algorithm_name(x) for x in _sorted_values(sub["algorithm"], "algorithm"))
    e = ", ".join(env_name(x) for x in _sorted_values(sub["env"], "env"))
    b = f", {param_label('beta_ub')} = {fmt_value(beta_ub)}" if beta_ub is not None else ""
    when = (
        {"last": "last evaluation", "all": "all evaluations"}.get(epoch, f"epoch {epoch}")
        if isinstance(epoch, str)
        else f"epoch {epoch}"
    )
    suptitle(
        fig,
        title or f"Action histogram of {a} in the {e} environment{b}\n({when}; grey: |a| > {schema.BOUND_THRESHOLD})",
    )
    return fig


# ----------------------------------------------------------------------------- saving
# plot_diagnostics' rows: a panel's title and the metrics columns it draws (agents.schema's
# METRICS_SCHEMA: the learner's diagnostics); obs_std is drawn per observation dimension
DIAGNOSTIC_ROWS = (
    ("evaluation return", ("eval_return",)),
    ("critics' values", ("q_mean", "q_gap")),
    ("TD error, critic loss", ("td_abs", "critic_loss")),
    ("temperature, σ, entropy", ("temperature", "sigma", "entropy")),
    ("normalizer's std", ("obs_std",)),
)
DIAGNOSTIC_SCALE = {"temperature": 10.0, "entropy": 0.2}  # drawn scaled, to share an axis with sigma
OBS_STD_EPOCH = 100  # the normalizer's std is drawn relative to its value at this epoch


def plot_diagnostics(
    runs: pd.DataFrame, metrics: pd.DataFrame, *, label: str = "seed", solved: float | None = None, marks=None
) -> Figure:
    """A column of panels per run (its `label` as the column's title): the learner's diagnostics
    over epochs (DIAGNOSTIC_ROWS; some scaled, DIAGNOSTIC_SCALE; the normalizer's running std per
    observation dimension relative to its value at OBS_STD_EPOCH), to see what changes before a
    run's evaluation falls. `solved`: a dashed line at that return; `marks`:
    run -> epochs to mark with a red band in every panel (a run's falls, tables.stability)."""
    runs = runs.sort_values(label, kind="stable")
    fig = Figure(figsize=(3.4 * len(runs), 2.1 * len(DIAGNOSTIC_ROWS)), layout="constrained")
    axes = fig.subplots(len(DIAGNOSTIC_ROWS), len(runs), sharex=True, squeeze=False)
    for j, r in enumerate(runs.itertuples()):
        m = metrics[metrics["run"].astype(str) == str(r.run)].sort_values("epoch")
        for i, (title, columns) in enumerate(DIAGNOSTIC_ROWS):
            ax = axes[i, j]
            for col in columns:
                if col not in m or m[col].isna().all():
                    continue
                part = m.dropna(subset=[col])
                if col == "obs_std":
                    std = np.stack(part[col].to_numpy())
                    ref = std[min(np.searchsorted(part["epoch"].to_numpy(), OBS_STD_EPOCH), len(std) - 1)]
                    for d in range(std.shape[1]):
                        ax.plot(part["epoch"], std[:, d] / ref[d], lw=1, label=f"dim {d} ÷ epoch {OBS_STD_EPOCH}")
                    continue
                scale = DIAGNOSTIC_SCALE.get(col, 1.0)
                name = col if scale == 1.0 else f"{scale:g} × {col}"
                ax.plot(
                    part["epoch"], part[col] * scale, lw=1, marker="." if col == "eval_return" else None, label=name
                )
            if i == 0:
                ax.set_title(f"{label} {getattr(r, label)}")
                if solved is not None:
                    ax.axhline(solved, color="black", ls=":", lw=1)
            for e in (marks or {}).get(str(r.run), []):
                ax.axvspan(e - 20, e, color="tab:red", alpha=0.2, lw=0)
            if j == 0:
                ax.set_ylabel(title, fontsize=7)
                ax.legend(fontsize=6, loc="best")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("epoch")
    return fig


def save_figure(
    fig: Figure, path: str | os.PathLike, formats: Iterable[str] = ("png", "pdf"), dpi: int = 150
) -> list[Path]:
    """Write `fig` as path.png and path.pdf (path without suffix); returns the files."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for fmt in formats:
        f = path.with_name(f"{path.name}.{fmt}")
        fig.savefig(f, dpi=dpi, format=fmt)
        out.append(f)
    return out
