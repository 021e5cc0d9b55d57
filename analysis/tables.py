"""The thesis's tables from a `runs` DataFrame: grid tables (Tables C.2 to C.10) and
best-pair tables (Tables 5.2, 5.3, C.1), written as Markdown, LaTeX and CSV.

Cells are means over seeds of the run scores (mean of the last five evaluations). Only
runs whose status is in `statuses` (default: finished) and that have a score count; a
cell with fewer such seeds than planned (sweep.json, or the run directories present) is
flagged with †. Ties in the best-pair tables share their rank ("5=") and are all listed,
so a tie at the cut-off gives more than n rows for that environment.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from agents.schema import SCORE_LAST_EVALS
from .load import RUN_COLUMNS
from .intervals import wilson_interval
from .names import (
    algorithm_name,
    default_param,
    env_name,
    fmt_value,
    param_label,
    sort_key_env,
)
from .thesis import THESIS_BEST_PAIR_TABLES, THESIS_DIR, THESIS_GRID_TABLES, printed_best_pairs

FINISHED = ("finished",)
# Config fields that may differ between the runs of one cell without changing the result.
_NOT_RESULT_FIELDS = {
    "seed",
    "device",
    "checkpoint_interval",
    "histograms",
    "keep_checkpoint",
    "tensorboard",
    "wandb_project",
    "table",
    "printed_value",
}
SHORT_MARK = "†"
TIE_NOTE = "A rank written k= is shared by tied pairs (equal means); all tied pairs are listed."
SHORT_NOTE = (
    f"{SHORT_MARK} fewer seeds than planned (seeds with a score / planned); unfinished and failed runs are left out."
)


# ----------------------------------------------------------------------------- grid tables
@dataclass(frozen=True)
class GridTable:
    """One grid: rows beta_ub, columns `param` (delta or lambda_). `cells` is long and
    numeric: beta_ub, value, mean, std, n (seeds with a score), planned (seeds planned)."""

    algorithm: str
    env: str
    param: str
    cells: pd.DataFrame
    title: str
    decimals: int = 1

    def _wide(self, col: str) -> pd.DataFrame:
        w = self.cells.pivot(index="beta_ub", columns="value", values=col)
        w.index.name, w.columns.name = "beta_ub", self.param
        return w

    @property
    def mean(self) -> pd.DataFrame:
        return self._wide("mean")

    @property
    def std(self) -> pd.DataFrame:
        return self._wide("std")

    @property
    def n(self) -> pd.DataFrame:
        return self._wide("n")

    @property
    def planned(self) -> pd.DataFrame:
        return self._wide("planned")

    @property
    def short(self) -> pd.DataFrame:
        """True where a cell has fewer seeds than planned."""
        return self.n < self.planned

    def frame(self, std: bool = False, seeds: bool = False, decimals: int | None = None) -> pd.DataFrame:
        """The table as the thesis prints it (strings): rows β_UB, columns δ or λ."""
        d = self.decimals if decimals is None else decimals
        intervals = "low" in self.cells.columns  # a success table: each share with its Wilson interval
        text = self.cells.assign(
            text=[
                _cell_text(r.mean, r.std, r.n, r.planned, d, std, seeds)
                + (f" [{r.low:.{d}f}, {r.high:.{d}f}]" if intervals and not pd.isna(r.mean) else "")
                for r in self.cells.itertuples(index=False)
            ]
        )
        w = text.pivot(index="beta_ub", columns="value", values="text")
        w.index = [fmt_value(v) for v in w.index]
        w.columns = [fmt_value(v) for v in w.columns]
        w.index.name, w.columns.name = param_label("beta_ub"), param_label(self.param)
        return w

    @property
    def any_short(self) -> bool:
        return bool((self.cells["n"] < self.cells["planned"]).any())

    def __repr__(self) -> str:
        note = f"\n{SHORT_NOTE}" if self.any_short else ""
        return f"{self.title}\n{self.frame().to_string()}{note}"

    def _repr_html_(self) -> str:
        note = f"<p><small>{SHORT_NOTE}</small></p>" if self.any_short else ""
        return f"<p><b>{self.title}</b></p>{self.frame().to_html()}{note}"


def short_mark(n, planned) -> str:
    """What a cell with `n` seeds of `planned` carries: "† (n/planned)" if it is short, else ""."""
    return f"{SHORT_MARK} ({int(n)}/{int(planned)})" if n < planned else ""


def _cell_text(mean, sd, n, planned, d: int, std: bool, seeds: bool) -> str:
    s = "–" if pd.isna(mean) else f"{mean:.{d}f}"
    if std and not pd.isna(mean) and not pd.isna(sd):
        s += f" ± {sd:.{d}f}"
    if n < planned:
        s += short_mark(n, planned)
    elif seeds:
        s += f" ({int(n)})"
    return s


def grid_table(
    runs: pd.DataFrame, algorithm: str, env: str, param: str | None = None, *, statuses: Iterable[str] = FINISHED
) -> GridTable:
    """The grid table of `algorithm` on `env`: rows beta_ub, columns param (delta for OAC and
    NGOAC, lambda_ for OAC-RepTrick), cells the mean over seeds of the run scores."""
    param = param or default_param(algorithm)
    sel = runs[(runs["algorithm"] == algorithm) & (runs["env"] == env)]
    if sel.empty:
        raise ValueError(f"grid_table: no runs of {algorithm} on {env}")
    for col in ("beta_ub", param):
        if col not in sel.columns or sel[col].isna().all():
            raise ValueError(f"grid_table: the runs of {algorithm} on {env} have no {col} values")
    check_uniform(sel, {"beta_ub", param} | ({"delta", "lambda_"} - {param}), f"{algorithm} on {env}")
    sel = sel.dropna(subset=["beta_ub", param])
    keys = ["beta_ub", param]
    ok = sel["status"].isin(list(statuses)) & sel["score"].notna()
    inc = sel[ok]
    planned = sel.groupby(keys)["seeds"].sum()
    g = inc.assign(w=inc["score"] * inc["seeds"]).groupby(keys)
    n = g["seeds"].sum()
    mean = g["w"].sum() / n
    std = g["score"].std(ddof=1).where(g["seeds"].max() == 1)  # per-run scores only
    full = pd.MultiIndex.from_product([sorted(sel["beta_ub"].unique()), sorted(sel[param].unique())], names=keys)
    cells = pd.DataFrame({"mean": mean, "std": std, "n": n, "planned": planned}).reindex(full)
    cells[["n", "planned"]] = cells[["n", "planned"]].fillna(0).astype(int)
    cells = cells.reset_index().rename(columns={param: "value"})
    ref = THESIS_GRID_TABLES.get((algorithm, env))
    title = f"Mean rewards of {algorithm_name(algorithm)} in the {env_name(env)} environment"
    return GridTable(algorithm, env, param, cells, title + (f" (cf. Table {ref})" if ref else ""))


# Cartpole's bar for a solved run (REPRODUCTION.md, issue 18): returns are bimodal, a seed either
# balances the pole for the whole episode (~497) or is still on the ~200 plateau.
CARTPOLE_SOLVED = 450.0


def solved_runs(runs: pd.DataFrame, threshold: float = CARTPOLE_SOLVED) -> pd.DataFrame:
    """The runs with their score replaced by 1 where it solved (score >= threshold), else 0 (NaN
    where there is no score): a mean over these is a share of seeds that solved, and an effect on
    them (intervals.delta_effect) an effect on that share."""
    return runs.assign(score=(runs["score"] >= threshold).astype(float).where(runs["score"].notna()))


FALLEN = 300.0  # an evaluation below this, after one at or above the solved bar, is a fall


def stability(
    metrics: pd.DataFrame, solved: float = CARTPOLE_SOLVED, fallen: float = FALLEN, value: str = "eval_return"
) -> pd.DataFrame:
    """How well each run of `metrics` holds what it solved: the epoch of its first evaluation at
    or above `solved` (NaN if none), the share of its evaluations from then on that are at or above
    it (the stability a score, the mean of the last five, does not show), and its falls: an
    evaluation at or above `solved` followed by one below `fallen` (`falls`, and `fall_epochs`,
    the epochs of the evaluations fallen to). Returns one row per run, indexed by run."""
    ev = metrics.dropna(subset=[value]).sort_values(["run", "epoch"], kind="stable")
    run, epoch, ret = ev["run"].astype(str).to_numpy(), ev["epoch"].to_numpy(), ev[value].to_numpy(float)
    same = np.r_[False, run[1:] == run[:-1]]  # the row before is the same run's previous evaluation
    fell = same & (ret < fallen) & np.r_[False, ret[:-1] >= solved]
    up = ret >= solved
    first = pd.Series(np.where(up, epoch, np.nan), index=run).groupby(level=0).min()
    after = epoch >= pd.Series(run).map(first).to_numpy()  # NaN compares False: never solved
    frame = pd.DataFrame({"run": run, "up": up & after, "after": after, "fell": fell, "epoch": epoch})
    g = frame.groupby("run")
    out = pd.DataFrame(
        {
            "first_solved": first,
            "share_after": g["up"].sum() / g["after"].sum().replace(0, np.nan),
            "falls": g["fell"].sum().astype(int),
            "fall_epochs": g.apply(lambda f: [int(e) for e in f.loc[f["fell"], "epoch"]], include_groups=False),
        }
    )
    out.index.name = "run"
    return out


def scores_at(metrics: pd.DataFrame, epochs: Iterable[int], value: str = "eval_return") -> pd.DataFrame:
    """The score each run of `metrics` would have had had it ended at each of `epochs`: the mean of
    its last SCORE_LAST_EVALS evaluations at or before that epoch, as a run's own score (agents.schema).
    NaN where the run has not reached that epoch. A calibration reads the frontier of shorter runs
    from longer runs' curves this way: a run's first N epochs are the N-epoch run's, bit for bit
    (tests/test_train.py). Returns one row per run (indexed by run), one column per epoch."""
    ev = metrics.dropna(subset=[value]).sort_values(["run", "epoch"], kind="stable")
    reached = metrics.groupby("run")["epoch"].max()
    columns = {}
    for end in epochs:
        upto = ev[ev["epoch"] <= end].groupby("run").tail(SCORE_LAST_EVALS)
        columns[int(end)] = upto.groupby("run")[value].mean().reindex(reached.index).where(reached >= end)
    out = pd.DataFrame(columns, index=reached.index)
    out.columns.name = "epoch"
    return out


def success_table(
    runs: pd.DataFrame,
    algorithm: str,
    env: str,
    param: str | None = None,
    *,
    threshold: float = CARTPOLE_SOLVED,
    statuses: Iterable[str] = FINISHED,
    confidence: float = 0.95,
) -> GridTable:
    """The grid of `algorithm` on `env` (as grid_table) whose cells are the share of seeds that
    solved (score >= threshold), with its Wilson interval (cells' `low`, `high`; stats.wilson_interval).
    Only runs count, not published cell means (rows with seeds > 1, e.g. the thesis's)."""
    sel = runs[(runs["algorithm"] == algorithm) & (runs["env"] == env)]
    if (sel["seeds"] > 1).any():
        raise ValueError(
            f"success_table: the rows of {algorithm} on {env} are cell means of several seeds (e.g. the "
            "thesis's tables), not runs: a share of seeds that solved needs each seed's score"
        )
    table = grid_table(solved_runs(sel, threshold), algorithm, env, param, statuses=statuses)
    cells = table.cells.copy()
    _, cells["low"], cells["high"] = wilson_interval(np.rint(cells["mean"] * cells["n"]), cells["n"], confidence)
    cells["std"] = np.nan
    title = table.title.replace("Mean rewards of", f"Share of seeds with a score of at least {fmt_value(threshold)} of")
    return GridTable(table.algorithm, table.env, table.param, cells, title + " [95% Wilson interval]", decimals=2)


def check_uniform(sel: pd.DataFrame, axes: set, what: str) -> None:
    """The runs of one table may differ only in seed, beta_ub and the table's parameter."""
    skip = set(RUN_COLUMNS) | _NOT_RESULT_FIELDS | axes | {"algorithm", "env"}
    varying = []
    for c in sel.columns:
        if c in skip:
            continue
        vals = sel[c].dropna().unique() if sel[c].notna().any() else []
        if len(vals) > 1:
            varying.append((c, sorted(vals, key=str)))
    if varying:
        c, vals = varying[0]
        others = f" (and in {', '.join(v[0] for v in varying[1:])})" if len(varying) > 1 else ""
        raise ValueError(
            f"the runs of {what} differ in {c} ({', '.join(map(fmt_value, vals))}){others}: "
            f"select one first, e.g. runs[runs[{c!r}] == {vals[0]!r}]"
        )


def varying_fields(runs: pd.DataFrame) -> list[str]:
    """Config fields (beside seed and bookkeeping) that take more than one value in `runs`."""
    skip = set(RUN_COLUMNS) | _NOT_RESULT_FIELDS
    return [c for c in runs.columns if c not in skip and runs[c].dropna().nunique() > 1]


def difference(a: GridTable, b: GridTable, title: str | None = None) -> GridTable:
    """a − b cell by cell (e.g. reproduced − thesis), on the cells of a (– where b has none)."""
    m = a.cells.merge(b.cells[["beta_ub", "value", "mean"]], on=["beta_ub", "value"], how="left", suffixes=("", "_b"))
    m["mean"] = m["mean"] - m.pop("mean_b")
    m["std"] = np.nan
    m[["n", "planned"]] = m[["n", "planned"]].fillna(0).astype(int)
    return GridTable(
        a.algorithm,
        a.env,
        a.param,
        m.sort_values(["beta_ub", "value"]).reset_index(drop=True),
        title or f"Difference (reproduced − reference): {a.title}",
        a.decimals,
    )


# ----------------------------------------------------------------------------- best pairs
@dataclass(frozen=True)
class BestPairs:
    """The best (beta_ub, param) pairs per environment. `pairs` is long: env, rank, tied,
    beta_ub, value, mean, std, n, planned; tied pairs share a rank and are all kept."""

    algorithm: str
    param: str
    pairs: pd.DataFrame
    title: str
    decimals: int = 2

    @property
    def envs(self) -> list[str]:
        return sorted(self.pairs["env"].unique(), key=sort_key_env)

    def frame(self, decimals: int | None = None) -> pd.DataFrame:
        """Environments side by side, as in Tables 5.2, 5.3 and C.1 (strings)."""
        d = self.decimals if decimals is None else decimals
        blocks = []
        for env in self.envs:
            p = self.pairs[self.pairs["env"] == env].reset_index(drop=True)
            blocks.append(
                pd.DataFrame(
                    {
                        (env_name(env), "#"): [f"{r}=" if t else str(r) for r, t in zip(p["rank"], p["tied"])],
                        (env_name(env), param_label("beta_ub")): [fmt_value(v) for v in p["beta_ub"]],
                        (env_name(env), param_label(self.param)): [fmt_value(v) for v in p["value"]],
                        (env_name(env), "reward"): [f"{v:.{d}f}" for v in p["mean"]],
                    }
                )
            )
        out = pd.concat(blocks, axis=1).fillna("") if blocks else pd.DataFrame()
        out.index = range(1, len(out) + 1)
        return out

    def __repr__(self) -> str:
        return f"{self.title}\n{self.frame().to_string()}"

    def _repr_html_(self) -> str:
        return f"<p><b>{self.title}</b></p>{self.frame().to_html()}"


def best_pairs(
    runs: pd.DataFrame,
    algorithm: str,
    *,
    param: str | None = None,
    n: int = 5,
    envs: Iterable[str] | None = None,
    statuses: Iterable[str] = FINISHED,
    decimals: int = 2,
) -> BestPairs:
    """The n best (beta_ub, param) cells of each environment's grid table, ranked by mean.
    Equal means share a rank (pandas rank method="min"); all pairs of rank <= n are kept."""
    param = param or default_param(algorithm)
    if envs is None:
        envs = sorted(runs.loc[runs["algorithm"] == algorithm, "env"].dropna().unique(), key=sort_key_env)
    parts = []
    for env in envs:
        c = grid_table(runs, algorithm, env, param, statuses=statuses).cells.dropna(subset=["mean"])
        c = c.assign(rank=c["mean"].rank(method="min", ascending=False).astype(int))
        c = c[c["rank"] <= n].sort_values(["rank", "beta_ub", "value"])
        c["tied"] = c["rank"].duplicated(keep=False)
        parts.append(c.assign(env=env))
    cols = ["env", "rank", "tied", "beta_ub", "value", "mean", "std", "n", "planned"]
    pairs = pd.concat(parts)[cols].reset_index(drop=True) if parts else pd.DataFrame(columns=cols)
    ref = THESIS_BEST_PAIR_TABLES.get(algorithm)
    title = f"Best hyperparameter pairs of {algorithm_name(algorithm)}" + (f" (cf. Table {ref})" if ref else "")
    return BestPairs(algorithm, param, pairs, title, decimals)


def thesis_best_pairs(algorithm: str, path: str | os.PathLike = THESIS_DIR) -> BestPairs:
    """Tables 5.2, 5.3 or C.1 as printed in the thesis (two decimals), from best_pairs.csv
    (thesis.printed_best_pairs), as a BestPairs beside best_pairs' of a sweep."""
    param, table, pairs = printed_best_pairs(algorithm, path)
    pairs = pairs.assign(std=np.nan, n=5, planned=5)
    pairs.insert(2, "tied", pairs.duplicated(["env", "rank"], keep=False))
    pairs = pairs.sort_values(["env", "rank"], key=lambda s: s.map(sort_key_env) if s.name == "env" else s)
    return BestPairs(
        algorithm,
        param,
        pairs.reset_index(drop=True),
        f"Best hyperparameter pairs of {algorithm_name(algorithm)} (Table {table}, as printed)",
    )


# ----------------------------------------------------------------------------- writers
Table = GridTable | BestPairs


def to_markdown(table: Table, *, std: bool = False, seeds: bool = False, decimals: int | None = None) -> str:
    """The table in the thesis's layout as a Markdown table (plus a footnote for † cells)."""
    if isinstance(table, GridTable):
        f = table.frame(std=std, seeds=seeds, decimals=decimals)
        head = [f"{f.index.name} \\ {f.columns.name}"] + list(f.columns)
        rows = [[idx] + list(r) for idx, r in zip(f.index, f.values)]
        lines = [md_row(head), md_row(["---"] + ["---:"] * len(f.columns))] + [md_row(r) for r in rows]
        if table.any_short:
            lines += ["", SHORT_NOTE]
        return "\n".join(lines) + "\n"
    f = table.frame(decimals=decimals)
    envs = list(dict.fromkeys(e for e, _ in f.columns))
    top = []
    for e in envs:
        k = sum(1 for x, _ in f.columns if x == e)
        top += [f"**{e}**"] + [""] * (k - 1)
    sub = [f"*{c}*" for _, c in f.columns]
    lines = [md_row(top), md_row(["---:"] * len(f.columns)), md_row(sub)] + [md_row(list(r)) for r in f.values]
    if table.pairs["tied"].any():
        lines += ["", TIE_NOTE]
    return "\n".join(lines) + "\n"


def md_row(cells) -> str:
    """One row of a Markdown table, its cells' `|` escaped."""
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def tex(s: str) -> str:
    """`s` in LaTeX: its special characters escaped, its symbols (±, †, −, β_UB, δ, λ, α) in math mode."""
    s = str(s).replace("\\", r"\textbackslash{}").replace("&", r"\&").replace("%", r"\%").replace("_", r"\_")
    s = s.replace("#", r"\#")
    return (
        s.replace("±", r"$\pm$")
        .replace(SHORT_MARK, r"$^\dagger$")
        .replace("–", "--")
        .replace("−", "$-$")
        .replace("β\\_UB", r"$\beta_{UB}$")
        .replace("δ", r"$\delta$")
        .replace("λ", r"$\lambda$")
        .replace("α", r"$\alpha$")
    )


def to_latex(
    table: Table, *, std: bool = False, seeds: bool = False, decimals: int | None = None, label: str | None = None
) -> str:
    """The table as a LaTeX table environment (booktabs), captioned with its title."""
    out = [r"\begin{table}[htbp]", r"\centering"]
    if isinstance(table, GridTable):
        f = table.frame(std=std, seeds=seeds, decimals=decimals)
        k = len(f.columns)
        out += [
            r"\begin{tabular}{l" + "r" * k + "}",
            r"\toprule",
            rf" & \multicolumn{{{k}}}{{c}}{{{param_label(table.param, latex=True)}}} \\",
            rf"\cmidrule(lr){{2-{k + 1}}}",
            param_label("beta_ub", latex=True) + " & " + " & ".join(tex(c) for c in f.columns) + r" \\",
            r"\midrule",
        ]
        out += [tex(i) + " & " + " & ".join(tex(v) for v in r) + r" \\" for i, r in zip(f.index, f.values)]
        note = SHORT_NOTE if table.any_short else ""
    else:
        f = table.frame(decimals=decimals)
        envs = list(dict.fromkeys(e for e, _ in f.columns))
        widths = [sum(1 for x, _ in f.columns if x == e) for e in envs]
        spec = "".join("r" * w for w in widths)
        out += [
            r"\begin{tabular}{" + spec + "}",
            r"\toprule",
            " & ".join(rf"\multicolumn{{{w}}}{{c}}{{{tex(e)}}}" for e, w in zip(envs, widths)) + r" \\",
        ]
        start, rules = 1, []
        for w in widths:
            rules.append(rf"\cmidrule(lr){{{start}-{start + w - 1}}}")
            start += w
        out += ["".join(rules), " & ".join(tex(c) for _, c in f.columns) + r" \\", r"\midrule"]
        out += [" & ".join(tex(v) for v in r) + r" \\" for r in f.values]
        note = TIE_NOTE if table.pairs["tied"].any() else ""
    out += [r"\bottomrule", r"\end{tabular}"]
    caption = tex(table.title) + (f". {tex(note)}" if note else "")
    out.append(rf"\caption{{{caption}}}")
    if label:
        out.append(rf"\label{{{label}}}")
    out.append(r"\end{table}")
    return "\n".join(out) + "\n"


def to_csv(table: Table, path: str | os.PathLike | None = None) -> str:
    """The numeric cells in long form (one row per cell or pair); written to `path` if given."""
    if isinstance(table, GridTable):
        df = table.cells.assign(algorithm=table.algorithm, env=table.env, param=table.param)[
            ["algorithm", "env", "beta_ub", "param", "value", "mean", "std", "n", "planned"]
        ]
    else:
        df = table.pairs.assign(algorithm=table.algorithm, param=table.param)[
            ["algorithm", "env", "rank", "tied", "beta_ub", "param", "value", "mean", "std", "n", "planned"]
        ]
    text = df.to_csv(index=False, float_format="%.10g")
    if path is not None:
        Path(path).write_text(text)
    return text
