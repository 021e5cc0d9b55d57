"""Hyperparameter sensitivity as numbers: how much of a grid's variation each hyperparameter
explains (functional ANOVA, fANOVA), and how much of the grid scores near its best cell.

    importance(runs, "oac", "cartpole")        # delta 0.40, beta_ub 0.33, interaction 0.27
    robustness(runs, "oac", "cartpole")        # 0.375: 18 of 48 cells within 10% of the best
    t = sensitivity_table(runs)                # every grid: importances, robustness, best cell
    importance_frame(t), robustness_frame(t)   # OAC beside NGOAC, as the report prints them
    describe_sensitivity(t)                    # a paragraph in plain words
    plot_importance(t), plot_robustness(runs)

Importance (Hutter, Hoos and Leyton-Brown 2014, "An Efficient Approach for Assessing
Hyperparameter Importance", ICML): the score f(x) over the configuration space, with a
uniform measure, decomposes into main effects and interactions; the importance of
hyperparameter i is V_i / V, where V = Var f and V_i = Var_{x_i} f_i(x_i), the variance of its
marginal f_i(x_i) = E_{x_-i} f(x) (the mean over all the other hyperparameters). For two
hyperparameters, importance(delta) + importance(beta_ub) + interaction = 1.

- f is the grid table: the cell means over seeds (one value per cell), so each (beta_ub,
  delta) cell weighs the same whatever its number of seeds. For results/thesis/ these are
  the printed cells (five seeds each).
- The measure is uniform over the grid's cells (each grid value of delta counts once, as
  when one reads the table), not over delta's numeric range: that range (0.1 to 1000)
  would give the one cell at 1000 most of the weight, and a log scale still could not place
  beta_ub = 0.
- method="exact" (the default) computes the decomposition from the complete grid itself:
  with every cell observed there is nothing to predict, so no random forest is needed, and
  the result is exact and deterministic. It needs every cell to have a scored run.
- method="fanova" runs Optuna's FanovaImportanceEvaluator (a seeded random forest; needs
  scikit-learn) on one trial per cell: params = the grid index of each hyperparameter as a
  FloatDistribution(-0.5, k - 0.5), so that the forest's splits between grid values give
  every cell the same width (the same uniform measure as above); value = the cell mean.
  It also works on incomplete grids (the forest fills the gaps). On complete grids it
  approximates the exact numbers: on the thesis's grids within 0.07 for OAC and NGOAC and
  within 0.17 for OAC-RepTrick, its main effects a little larger (each tree of the forest
  sees a bootstrap sample of the cells and smooths over the others).
- The interaction share also holds the seed noise of the cell means. Where per-run scores
  exist, `noise` in sensitivity_table estimates it: (1 - 1/K) mean_c(s_c^2 / n_c) / V over the
  K cells (s_c: the cell's standard deviation over its n_c seeds), the share of V that seed
  noise alone would produce. The thesis prints only the means, so there it is unknown.

Robustness: the fraction of the grid's cells whose mean is within `threshold` (10%) of the
best cell's: mean >= best - threshold * |best| (so also for negative or zero scores).
Importances are shares of each grid's own variance; robustness and the spread (the standard
deviation of the cell means) say how much the score varies in absolute terms.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .names import suptitle
from .names import (
    ALGORITHM_COLORS,
    GRID_PARAM,
    algorithm_name,
    env_name,
    fmt_value,
    param_label,
    sort_key_algorithm,
    sort_key_env,
)

FINISHED = ("finished",)
THRESHOLD = 0.1
TABLE_COLUMNS = [
    "algorithm",
    "env",
    "param",
    "importance_param",
    "importance_beta_ub",
    "interaction",
    "noise",
    "cells",
    "within",
    "robustness",
    "best",
    "best_beta_ub",
    "best_value",
    "spread",
    "method",
    "note",
]


# ----------------------------------------------------------------------------- cells
def _params_of(algorithm: str, params: Iterable[str] | None) -> tuple[str, ...]:
    if params is not None:
        return tuple(params)
    if algorithm not in GRID_PARAM:
        raise ValueError(f"{algorithm_name(algorithm)} has no δ or λ grid; give params=")
    return (GRID_PARAM[algorithm], "beta_ub")


def grid_cells(
    runs: pd.DataFrame,
    algorithm: str,
    env: str,
    params: Iterable[str] | None = None,
    *,
    statuses: Iterable[str] = FINISHED,
) -> pd.DataFrame:
    """One row per cell of the grid of `params` (default: delta or lambda_, and beta_ub) with
    a scored run: the params, mean (over seeds, weighted by `seeds`), n (seeds), var (the
    variance of the run scores over the seeds; NaN for fewer than two, or for reference cells)."""
    from .tables import check_uniform

    params = _params_of(algorithm, params)
    sel = runs[(runs["algorithm"] == algorithm) & (runs["env"] == env)]
    if sel.empty:
        raise ValueError(f"no runs of {algorithm_name(algorithm)} on {env_name(env)}")
    for p in params:
        if p not in sel.columns or sel[p].isna().all():
            raise ValueError(f"the runs of {algorithm_name(algorithm)} on {env_name(env)} have no {p} values")
    check_uniform(sel, set(params) | {"beta_ub", "delta", "lambda_"}, f"{algorithm} on {env}")
    ok = sel[sel["status"].isin(list(statuses)) & sel["score"].notna()].dropna(subset=list(params))
    if ok.empty:
        raise ValueError(f"no finished run of {algorithm_name(algorithm)} on {env_name(env)} with a score")
    g = ok.assign(w=ok["score"] * ok["seeds"]).groupby(list(params))
    n = g["seeds"].sum()
    cells = pd.DataFrame(
        {"mean": g["w"].sum() / n, "n": n, "var": g["score"].var(ddof=1).where(g["seeds"].max() == 1)}
    ).reset_index()
    cells.attrs["levels"] = {p: sorted(sel[p].dropna().unique()) for p in params}
    return cells


# ----------------------------------------------------------------------------- importance
def _exact(cells: pd.DataFrame, params: tuple[str, ...]) -> tuple[pd.Series, float]:
    f = _grid_array(cells, params, cells["mean"].to_numpy(float))
    shares, total = _shares(f, len(params))
    return pd.Series(dict(zip([*params, "interaction"], shares.tolist())), dtype=float), float(total)


def _cell_index(cells: pd.DataFrame, params: tuple[str, ...]) -> tuple[tuple[int, ...], tuple[np.ndarray, ...]]:
    """The grid's shape and each cell's position in it; an error if a cell has no scored run."""
    levels = cells.attrs["levels"]
    shape = tuple(len(levels[p]) for p in params)
    if len(cells) < int(np.prod(shape)):
        have = set(map(tuple, cells[list(params)].to_numpy()))
        missing = [c for c in pd.MultiIndex.from_product([levels[p] for p in params]) if tuple(c) not in have]
        cell = ", ".join(f"{param_label(p)} = {fmt_value(v)}" for p, v in zip(params, missing[0]))
        raise ValueError(
            f"the grid is incomplete: {len(missing)} of {int(np.prod(shape))} cells have no scored run "
            f"(e.g. {cell}); method='fanova' (scikit-learn) fits a forest over the gaps"
        )
    return shape, tuple(cells[p].map({v: i for i, v in enumerate(levels[p])}).to_numpy() for p in params)


def _grid_array(cells: pd.DataFrame, params: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    """`values` (cells, ...) placed on the grid: shape (..., *grid)."""
    shape, idx = _cell_index(cells, params)
    values = np.moveaxis(np.asarray(values, float), 0, -1)  # (..., cells)
    f = np.empty(values.shape[:-1] + shape)
    f[(Ellipsis, *idx)] = values
    return f


def _shares(f: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The variance shares of the last `k` axes of `f` (batched over the leading ones): the k
    main effects V_i / V and the interaction 1 - sum, stacked last; and V. A constant grid
    gives 0 everywhere."""
    axes = tuple(range(f.ndim - k, f.ndim))
    total = f.var(axis=axes)
    main = np.stack([f.mean(axis=tuple(a for a in axes if a != i)).var(axis=-1) for i in axes], -1)
    positive = (total > 0)[..., None]
    main = np.where(positive, main / np.where(positive, total[..., None], 1.0), 0.0)
    interaction = np.where(positive[..., 0], np.maximum(0.0, 1.0 - main.sum(-1)), 0.0)
    return np.concatenate([main, interaction[..., None]], -1), total


def _fanova(cells: pd.DataFrame, params: tuple[str, ...], seed: int, n_trees: int, max_depth: int) -> pd.Series:
    try:
        import sklearn  # noqa: F401  (Optuna's fANOVA fits sklearn's RandomForestRegressor)
    except ImportError:
        raise ImportError(
            "method='fanova' needs scikit-learn (Optuna's FanovaImportanceEvaluator fits "
            "sklearn's RandomForestRegressor); method='exact' needs nothing beyond numpy"
        ) from None
    import optuna
    from optuna.distributions import FloatDistribution

    levels = cells.attrs["levels"]
    dists = {p: FloatDistribution(-0.5, len(levels[p]) - 0.5) for p in params}
    index = {p: {v: float(i) for i, v in enumerate(levels[p])} for p in params}
    trials = [
        optuna.trial.create_trial(
            params={p: index[p][getattr(r, p)] for p in params}, distributions=dists, value=float(r.mean)
        )
        for r in cells.itertuples(index=False)
    ]
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = optuna.create_study(direction="maximize")
        study.add_trials(trials)
        ev = optuna.importance.FanovaImportanceEvaluator(n_trees=n_trees, max_depth=max_depth, seed=seed)
        if cells["mean"].nunique() < 2:
            imp = {p: 0.0 for p in params}
        else:
            imp = ev.evaluate(study, params=list(params))
    finally:
        optuna.logging.set_verbosity(verbosity)
    out = pd.Series({p: float(imp.get(p, 0.0)) for p in params}, dtype=float)
    out["interaction"] = max(0.0, 1.0 - out.sum()) if cells["mean"].nunique() > 1 else 0.0
    return out


def importance(
    runs: pd.DataFrame,
    algorithm: str,
    env: str,
    params: Iterable[str] | None = None,
    *,
    method: str = "exact",
    statuses: Iterable[str] = FINISHED,
    seed: int = 0,
    n_trees: int = 64,
    max_depth: int = 64,
) -> pd.Series:
    """fANOVA importance of each hyperparameter of the grid of `algorithm` on `env` (default
    params: delta or lambda_, then beta_ub): the share V_i / V of the variance of the cell
    means explained by its main effect, and `interaction`, the rest (1 minus their sum).

    method: "exact" (the decomposition of the complete grid; default) or "fanova" (Optuna's
    FanovaImportanceEvaluator with a forest seeded by `seed`; needs scikit-learn). A grid
    whose cells all score the same gives 0 everywhere."""
    params = _params_of(algorithm, params)
    cells = grid_cells(runs, algorithm, env, params, statuses=statuses)
    if method == "exact":
        return _exact(cells, params)[0]
    if method == "fanova":
        return _fanova(cells, params, seed, n_trees, max_depth)
    raise ValueError(f"importance: method must be 'exact' or 'fanova', not {method!r}")


def importance_interval(
    runs: pd.DataFrame,
    algorithm: str,
    env: str,
    params: Iterable[str] | None = None,
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
    statuses: Iterable[str] = FINISHED,
) -> pd.DataFrame:
    """The exact importances (method="exact") with percentile bootstrap confidence intervals
    over seeds: each replicate resamples every cell's run scores with replacement (as many as
    it has) and decomposes the grid of the resampled cell means. A cell of one seed does not
    vary, so the intervals need several seeds per cell to mean anything.

    Returns a DataFrame indexed by the params and "interaction": estimate, low, high."""
    if not 0 < confidence < 1:
        raise ValueError(f"importance_interval: confidence must lie in (0, 1), not {confidence}")
    params = _params_of(algorithm, params)
    cells = grid_cells(runs, algorithm, env, params, statuses=statuses)
    sel = runs[
        (runs["algorithm"] == algorithm)
        & (runs["env"] == env)
        & runs["status"].isin(list(statuses))
        & runs["score"].notna()
    ].dropna(subset=list(params))
    if (sel["seeds"] > 1).any():
        raise ValueError(
            "importance_interval: the runs stand for several seeds each (a reference such as the "
            "thesis's tables): there are no per-seed scores to resample"
        )
    scores = sel.groupby(list(params))["score"].apply(lambda x: x.to_numpy(float))
    rng = np.random.default_rng(seed)
    boot = np.empty((len(cells), reps))
    for i, key in enumerate(cells[list(params)].itertuples(index=False, name=None)):
        s = scores.loc[key if len(params) > 1 else key[0]]
        boot[i] = s[rng.integers(0, len(s), size=(reps, len(s)))].mean(1)
    estimate, _ = _shares(_grid_array(cells, params, cells["mean"].to_numpy(float)), len(params))
    shares, _ = _shares(_grid_array(cells, params, boot), len(params))  # (reps, k + 1)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(shares, [tail, 100 - tail], axis=0)
    return pd.DataFrame({"estimate": estimate, "low": low, "high": high}, index=pd.Index([*params, "interaction"]))


# ----------------------------------------------------------------------------- robustness
def _near_best(means: np.ndarray, threshold: float) -> np.ndarray:
    best = np.max(means)
    return means >= best - threshold * abs(best)


def robustness(
    runs: pd.DataFrame,
    algorithm: str,
    env: str,
    params: Iterable[str] | None = None,
    *,
    threshold: float = THRESHOLD,
    statuses: Iterable[str] = FINISHED,
) -> float:
    """The fraction of the grid's cells (those with a scored run) whose mean is within
    `threshold` of the best cell's: mean >= best - threshold * |best|."""
    cells = grid_cells(runs, algorithm, env, params, statuses=statuses)
    return float(_near_best(cells["mean"].to_numpy(float), threshold).mean())


# ----------------------------------------------------------------------------- all grids
def _grid_units(runs: pd.DataFrame, algorithms, envs) -> list[tuple[str, str]]:
    algs = (
        list(algorithms)
        if algorithms is not None
        else sorted((a for a in runs["algorithm"].dropna().unique() if a in GRID_PARAM), key=sort_key_algorithm)
    )
    es = list(envs) if envs is not None else sorted(runs["env"].dropna().unique(), key=sort_key_env)
    return [(a, e) for e in es for a in algs if ((runs["algorithm"] == a) & (runs["env"] == e)).any()]


def sensitivity_table(
    runs: pd.DataFrame,
    algorithms: Iterable[str] | None = None,
    envs: Iterable[str] | None = None,
    *,
    threshold: float = THRESHOLD,
    method: str = "exact",
    statuses: Iterable[str] = FINISHED,
    seed: int = 0,
) -> pd.DataFrame:
    """One row per (algorithm, env) grid (default: every strategy with a δ or λ grid):
    importance_param (of delta or lambda_, named in `param`), importance_beta_ub,
    interaction, noise (the share of V that seed noise alone would give, from the cells
    with two or more seeds; NaN without per-run scores), cells, within (cells within
    `threshold` of the best), robustness (within / cells), best (the best cell's mean) at
    best_beta_ub and best_value, spread (the standard deviation of the cell means), method,
    and note (why a row has no numbers)."""
    rows = []
    for a, e in _grid_units(runs, algorithms, envs):
        param = GRID_PARAM.get(a, "delta")
        row = dict(algorithm=a, env=e, param=param, method=method, note="")
        try:
            params = (param, "beta_ub")
            cells = grid_cells(runs, a, e, params, statuses=statuses)
            if method == "exact":
                imp, total = _exact(cells, params)
            else:
                imp = importance(runs, a, e, params, method=method, statuses=statuses, seed=seed)
                total = float(cells["mean"].var(ddof=0))
            means = cells["mean"].to_numpy(float)
            near = _near_best(means, threshold)
            best = cells.iloc[int(np.argmax(means))]
            k = len(cells)
            per_cell = (cells["var"] / cells["n"]).dropna()  # cells with two or more seeds
            noise = (1 - 1 / k) * per_cell.mean() / total if total > 0 and len(per_cell) else np.nan
            row.update(
                importance_param=imp[param],
                importance_beta_ub=imp["beta_ub"],
                interaction=imp["interaction"],
                noise=noise,
                cells=k,
                within=int(near.sum()),
                robustness=float(near.mean()),
                best=float(best["mean"]),
                best_beta_ub=float(best["beta_ub"]),
                best_value=float(best[param]),
                spread=float(np.std(means)),
            )
        except (ValueError, ImportError) as err:
            row["note"] = str(err)
        rows.append(row)
    return pd.DataFrame(rows, columns=TABLE_COLUMNS)


def _fmt(v, d=2) -> str:
    return "–" if pd.isna(v) else f"{v:.{d}f}"


def importance_frame(table: pd.DataFrame) -> pd.DataFrame:
    """The importances as the report prints them: one row per environment, strategies side by
    side (OAC, NGOAC, then OAC-RepTrick), each with δ or λ, β_UB and their interaction."""
    return _wide(
        table,
        lambda r: {
            param_label(r.param): _fmt(r.importance_param),
            param_label("beta_ub"): _fmt(r.importance_beta_ub),
            "interaction": _fmt(r.interaction),
        },
    )


def robustness_frame(table: pd.DataFrame, threshold: float = THRESHOLD) -> pd.DataFrame:
    """Cells within `threshold` of the best cell, per environment, strategies side by side."""
    pct = f"{threshold:.0%}"
    return _wide(
        table,
        lambda r: {
            f"within {pct} of best": "–"
            if pd.isna(r.robustness)
            else f"{int(r.within)}/{int(r.cells)} ({r.robustness:.0%})",
            "best cell": "–"
            if pd.isna(r.best)
            else f"{_num(r.best)} ({param_label('beta_ub')} {fmt_value(r.best_beta_ub)}, "
            f"{param_label(r.param)} {fmt_value(r.best_value)})",
            "spread (sd)": "–" if pd.isna(r.spread) else _num(r.spread),
        },
    )


def _num(v: float) -> str:
    return f"{v:.1f}"


def _wide(table: pd.DataFrame, cells) -> pd.DataFrame:
    envs = sorted(table["env"].unique(), key=sort_key_env)
    algs = sorted(table["algorithm"].unique(), key=sort_key_algorithm)
    out = pd.DataFrame(index=[env_name(e) for e in envs])
    out.index.name = "environment"
    for a in algs:
        for e in envs:
            r = table[(table["algorithm"] == a) & (table["env"] == e)]
            if r.empty:
                continue
            for col, v in cells(r.iloc[0]).items():
                out.loc[env_name(e), f"{algorithm_name(a)}: {col}"] = v
    return out.fillna("")


# ----------------------------------------------------------------------------- words
def describe_sensitivity(
    table: pd.DataFrame, threshold: float = THRESHOLD, compare: tuple[str, str] = ("oac", "ngoac"), source: str = ""
) -> str:
    """A paragraph in plain words, from sensitivity_table's numbers: per environment which
    hyperparameter each strategy's score depends on and how many cells are near the best;
    then whether the second of `compare` (NGOAC) is less sensitive than the first (OAC): δ
    explains less of its variation, as large a share of cells is near its best, and its cell
    means vary less, in every environment ("support"), in none of the three counts in more
    than half of them ("do not support"), or in between ("partly support"). `source` names
    the results in the verdict ("the thesis's tables")."""
    t = table[table["note"] == ""]
    if t.empty:
        return "No grid allowed an importance estimate" + (f": {table['note'].iloc[0]}" if len(table) else ".")
    pct = f"{threshold:.0%}"
    parts = []
    for e in sorted(t["env"].unique(), key=sort_key_env):
        said = []
        rows = t[t["env"] == e].sort_values("algorithm", key=lambda s: s.map(sort_key_algorithm))
        for i, r in enumerate(rows.itertuples()):
            p, b = param_label(r.param), param_label("beta_ub")
            top, other = (p, b) if r.importance_param >= r.importance_beta_ub else (b, p)
            if max(r.importance_param, r.importance_beta_ub) >= 0.5:
                lead = f"mostly on {top}"
            elif abs(r.importance_param - r.importance_beta_ub) < 0.05:
                lead = f"on {p} and {b} alike"
            else:
                lead = f"more on {top} than on {other}"
            nums = f"{p} {r.importance_param:.2f}, {b} {r.importance_beta_ub:.2f}"
            cells = f"{r.within} of {r.cells} cells ({r.robustness:.0%})"
            if i == 0:
                said.append(
                    f"{algorithm_name(r.algorithm)}'s score depends {lead} ({nums}) and {cells} score "
                    f"within {pct} of its best cell"
                )
            else:
                said.append(f"{algorithm_name(r.algorithm)}'s {lead} ({nums}), {cells}")
        parts.append(f"On {env_name(e)}, " + "; ".join(said) + ".")
    a, b = compare
    both = [e for e in t["env"].unique() if {a, b} <= set(t.loc[t["env"] == e, "algorithm"])]
    if both and GRID_PARAM.get(a) == GRID_PARAM.get(b):
        p = param_label(GRID_PARAM[a])
        n = len(both)

        def row(alg, e):
            return t[(t["algorithm"] == alg) & (t["env"] == e)].iloc[0]

        less_imp = sum(row(b, e).importance_param < row(a, e).importance_param for e in both)
        more_rob = sum(row(b, e).robustness >= row(a, e).robustness for e in both)
        less_spread = sum(row(b, e).spread < row(a, e).spread for e in both)
        A, B = algorithm_name(a), algorithm_name(b)
        order = sorted(both, key=sort_key_env)
        equal = [env_name(e) for e in order if row(b, e).within == row(a, e).within]
        one = [env_name(e) for e in order if row(b, e).within - row(a, e).within == 1]
        notes = ([f"equal on {' and '.join(equal)}"] if equal else []) + (
            [f"by one cell on {' and '.join(one)}"] if one else []
        )
        by_one = f" ({'; '.join(notes)})" if notes else ""
        counts = (less_imp, more_rob, less_spread)
        verdict = "support" if min(counts) == n else "do not support" if max(counts) <= n / 2 else "partly support"
        spreads = ", ".join(f"{_num(row(b, e).spread)} vs {_num(row(a, e).spread)} on {env_name(e)}" for e in order)
        parts.append(
            f"Across {'the ' + str(n) + ' environments' if n > 1 else 'this environment'}, {p} explains "
            f"less of {B}'s variation than of {A}'s in {less_imp} of {n}, {B} has at least as large a share "
            f"of cells near its best in {more_rob} of {n}{by_one}, and {B}'s cell means vary less in "
            f"{less_spread} of {n} (standard deviation {spreads}): {source or 'these numbers'} {verdict} "
            f"the claim that {B} is less sensitive to its hyperparameters than {A}."
        )
    rest = _span(t["interaction"])
    if t["noise"].isna().all():
        parts.append(
            f"The rest of each grid's variance ({rest}) is the interaction of the two hyperparameters "
            "together with the seed noise of the cell means, which cell means alone cannot separate."
        )
    else:
        parts.append(
            f"The rest of each grid's variance ({rest}) is the interaction of the two hyperparameters "
            f"and seed noise; seed noise alone would give {_span(t['noise'].dropna())} of it."
        )
    return " ".join(parts)


def _span(v: pd.Series) -> str:
    lo, hi = float(v.min()), float(v.max())
    return f"{lo:.2f}" if f"{lo:.2f}" == f"{hi:.2f}" else f"{lo:.2f} to {hi:.2f}"


# ----------------------------------------------------------------------------- figures
def plot_importance(table: pd.DataFrame, *, title: str | None = None) -> Figure:
    """Stacked bars per strategy, one panel per environment: the importance of δ or λ, of
    β_UB, and the interaction (with seed noise), summing to 1."""
    t = table[table["note"] == ""]
    if t.empty:
        raise ValueError("plot_importance: no grid with importances")
    envs = sorted(t["env"].unique(), key=sort_key_env)
    fig = Figure(figsize=(1.1 * t["algorithm"].nunique() * len(envs) + 2.2, 3.8), layout="constrained")
    axes = fig.subplots(1, len(envs), sharey=True, squeeze=False)[0]
    parts = [
        ("importance_param", "δ or λ", "tab:blue"),
        ("importance_beta_ub", "β_UB", "tab:orange"),
        ("interaction", "interaction (and seed noise)", "0.75"),
    ]
    for ax, e in zip(axes, envs):
        r = t[t["env"] == e].sort_values("algorithm", key=lambda s: s.map(sort_key_algorithm))
        x = np.arange(len(r))
        bottom = np.zeros(len(r))
        for col, label, color in parts:
            v = r[col].to_numpy(float)
            ax.bar(x, v, bottom=bottom, color=color, width=0.6, label=label)
            bottom += v
        ax.set_xticks(
            x,
            [f"{algorithm_name(a)}\n({param_label(p)})" for a, p in zip(r["algorithm"], r["param"])],
            fontsize="small",
        )
        ax.set_title(env_name(e))
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("share of the variance of the cell means")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize="small")
    suptitle(fig, title or "Hyperparameter importance (fANOVA of the grid's cell means)")
    return fig


def plot_robustness(
    runs: pd.DataFrame,
    *,
    algorithms: Iterable[str] | None = None,
    envs: Iterable[str] | None = None,
    threshold: float = THRESHOLD,
    statuses: Iterable[str] = FINISHED,
    title: str | None = None,
) -> Figure:
    """Left: the fraction of grid cells within `threshold` of the best cell, bars per
    environment with the strategies side by side. Right: that fraction as the threshold
    grows from 0 to 50% (one line per strategy and environment)."""
    units = []
    for a, e in _grid_units(runs, algorithms, envs):
        try:
            units.append((a, e, grid_cells(runs, a, e, statuses=statuses)["mean"].to_numpy(float)))
        except ValueError:
            continue
    if not units:
        raise ValueError("plot_robustness: no grid with a scored run")
    es = sorted({e for _, e, _ in units}, key=sort_key_env)
    algs = sorted({a for a, _, _ in units}, key=sort_key_algorithm)
    fig = Figure(figsize=(11.5, 3.9), layout="constrained")
    left, right = fig.subplots(1, 2)
    width = 0.8 / len(algs)
    styles = ["-", "--", ":", "-."]
    thresholds = np.linspace(0, 0.5, 51)
    for i, a in enumerate(algs):
        color = ALGORITHM_COLORS.get(a, f"C{i}")
        xs, hs = [], []
        for j, e in enumerate(es):
            m = [u for u in units if u[0] == a and u[1] == e]
            if not m:
                continue
            means = m[0][2]
            xs.append(j - 0.4 + width * (i + 0.5))
            hs.append(_near_best(means, threshold).mean())
            right.plot(
                100 * thresholds,
                [_near_best(means, th).mean() for th in thresholds],
                color=color,
                ls=styles[j % len(styles)],
                lw=1.5,
                label=f"{algorithm_name(a)}, {env_name(e)}",
            )
        left.bar(xs, hs, width=width * 0.95, color=color, label=algorithm_name(a))
    left.set_xticks(range(len(es)), [env_name(e) for e in es])
    left.set_ylim(0, 1)
    left.set_ylabel(f"fraction of cells within {threshold:.0%} of the best")
    left.grid(alpha=0.3, axis="y")
    left.legend(fontsize="small")
    right.axvline(100 * threshold, color="0.5", lw=1, ls=":")
    right.set_xlabel("distance from the best cell (% of |best|)")
    right.set_ylabel("fraction of cells")
    right.set_ylim(0, 1.02)
    right.grid(alpha=0.3)
    right.legend(fontsize="x-small", loc="center left", bbox_to_anchor=(1.01, 0.5))
    suptitle(
        fig,
        title
        or f"Robustness: the share of each grid's (β_UB, δ or λ) cells that score within "
        f"{threshold:.0%} of its best cell",
    )
    return fig
