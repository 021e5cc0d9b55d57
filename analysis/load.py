"""Loading a results folder (one run, one sweep, a root of many sweeps, or a reference folder
such as `results/thesis/`) into pandas DataFrames.

Parquet files are read through `pyarrow.dataset`, one dataset per sweep folder (all of its
runs' files in one scan), so thousands of runs load in seconds; config.json and status.json
are small JSON reads per run.

A run file that cannot be read (corrupt, truncated, of another schema) raises RunFileError
naming it and what to do; with strict=False (what `sweep report` does unless --strict) the
run goes without it, the file is listed in `Results.broken` (BrokenFile: the file, what is
wrong, what to do) and in `Results.problems`, and a finished run that lost its config.json
or metrics.parquet this way is "damaged": left out of tables and figures, like a failed run.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds

from agents import schema
from agents.schema import RunFileError

from .thesis import THESIS_DIR  # the thesis's own numbers, a reference folder (kept importable here)

# A run that is planned (sweep.json) but has written no status yet is "pending"; a run
# directory with metrics but no readable status.json is "unknown"; a finished run whose
# config.json or metrics.parquet is missing or unreadable is "damaged". The others are
# schema.STATUSES. A pruned run (stopped early by its search's pruner) has its curve up to
# where it stopped, but no score: its last evaluations are not those of a whole run.
STATUSES = ("pending", "running", "interrupted", "finished", "pruned", "damaged", "failed", "unknown")

# The columns every `Results.runs` has, before the config fields (env, algorithm, seed, ...).
# Which code and machine made a run (config.json's git_commit and machine; None in run files
# written before the machine was recorded): runs repeat bit for bit only on the same kind of CPU.
PROVENANCE_COLUMNS = ["git_commit", "cpu_model", "logical_cores", "torch_threads", "host"]
RUN_COLUMNS = [
    "run",
    "sweep",
    "run_id",
    "status",
    "score",
    "evals",
    "epoch",
    "env_steps",
    "seeds",
    "reason",
    "path",
] + PROVENANCE_COLUMNS

# A reference folder (published numbers, e.g. the thesis's) holds this file instead of runs.
REFERENCE = schema.REFERENCE
# A committed study (results/reproduction/: sweeps whose run files are reference data) holds
# this file beside its sweep folders. It loads as runs by its own path, but like a reference
# folder it is never mixed into the runs of a root above it.
STUDY = schema.STUDY

# What load reads of metrics.parquet for the scores and the progress of each run.
_PROGRESS_SCHEMA = pa.schema([schema.METRICS_SCHEMA.field(n) for n in ("epoch", "env_steps", "eval_return")])


class NotAResultsFolder(RunFileError):
    """The path names no results folder: it does not exist, is not a folder or holds no runs
    (a wrong path, where any other RunFileError is a results file that cannot be read)."""


@dataclass(frozen=True)
class BrokenFile:
    """A file that load could not read: `run` is the run's key (None for a sweep's
    sweep.json), `error` what is wrong with `file`, `remedy` what to do about it."""

    run: str | None
    file: Path
    error: str
    remedy: str

    @property
    def line(self) -> str:
        """One line, as Results.problems lists it."""
        return f"{self.file}: {self.error}; left out; {self.remedy}"


def remedy(file: Path) -> str:
    """What to do about an unreadable run file (or sweep.json), as a command where the sweep
    is known: its sweep.json records the sweep file, and the results root is the sweep
    folder's parent (`--results` where that is not `results`)."""
    file = Path(file)
    if file.name == schema.SWEEP_MANIFEST:
        return (
            f"`sweep adopt SWEEP_FILE{_results_flag(file.parent)}` (SWEEP_FILE: the sweep file named "
            f"{file.parent.name!r}) checks the runs and rewrites it, keeping them"
        )
    sweep_dir = file.parent.parent
    manifest_file = sweep_dir / schema.SWEEP_MANIFEST
    if not manifest_file.is_file():
        return "move the run directory away and train the run again (`sweep train ... --out DIR`)"
    try:
        manifest = schema.read_json(manifest_file)
        sweep_file = manifest.get("file") if isinstance(manifest, dict) else None
    except RunFileError:
        sweep_file = None
    if not isinstance(sweep_file, str):
        flag = _results_flag(sweep_dir)
        return (
            f"`sweep adopt SWEEP_FILE{flag}` restores its unreadable {schema.SWEEP_MANIFEST}, then "
            f"`sweep run SWEEP_FILE{flag} --retry-failed` retrains it (SWEEP_FILE: the sweep file named "
            f"{sweep_dir.name!r})"
        )
    retry = f"`sweep run {sweep_file}{_results_flag(sweep_dir)} --retry-failed`"
    if file.name == schema.STATUS:
        return (
            f"{retry} trains it again (from its checkpoint where it has one), keeping the unreadable "
            f"{schema.STATUS} aside"
        )
    return f"{retry} retrains it, keeping the damaged files aside"


def _results_flag(sweep_dir: Path) -> str:
    root = Path(sweep_dir).parent
    return "" if root == Path("results") else f" --results {root}"


class _Found:
    """What load finds wrong as it reads: problem lines and broken files (strict: raise)."""

    def __init__(self, strict: bool, problems: list[str], broken: list[BrokenFile]):
        self.strict, self.problems, self.broken = strict, problems, broken

    def bad(self, file: Path, msg: str, run: str | None, fatal: bool = True) -> None:
        """`msg` (a RunFileError's text, naming `file`) about `file` of `run`; strict and
        fatal: raise it, with the remedy."""
        file = Path(file)
        error = msg[len(f"{file}: ") :] if msg.startswith(f"{file}: ") else msg
        b = BrokenFile(run, file, error, remedy(file))
        if self.strict and fatal:
            raise RunFileError(f"{file}: {error}; {b.remedy}")
        if b.line not in self.problems:
            self.problems.append(b.line)
            self.broken.append(b)

    def note(self, msg: str) -> None:
        if msg not in self.problems:
            self.problems.append(msg)


@dataclass(eq=False)
class Results:
    """What `load` returns.

    runs        one row per run: RUN_COLUMNS (PROVENANCE_COLUMNS last: the commit and the machine
                that made it), then one column per config field. `run` is the
                run's unique key ("sweep/run_id"), `score` the mean of its last five
                evaluations (schema.SCORE_LAST_EVALS), `status` one of STATUSES, `seeds` how
                many seeds the row stands for (1 for a run; 5 for a cell of the thesis).
    metrics     one row per (run, epoch): `run` (categorical), then schema.METRICS_SCHEMA;
                read on first access (load itself reads only the columns the scores need).
    histograms  one row per (run, epoch, source, dim, bin): `run`, then
                schema.HISTOGRAM_SCHEMA; read on first access.
    problems    one line per run that is not finished (pending, running, interrupted,
                pruned, failed: with its reason) or whose files are incomplete or unreadable.
    broken      the unreadable files (BrokenFile: run, file, error, remedy), with strict=False;
                histograms.parquet files are found as `histograms` reads them.
    """

    path: Path
    runs: pd.DataFrame = field(repr=False)
    problems: list[str] = field(default_factory=list, repr=False)
    reference: bool = False  # a folder of published numbers (the thesis), not of runs
    _groups: dict = field(default_factory=dict, repr=False)  # file name -> [(sweep dir, [(run, dirname)])]
    _strict: bool = field(default=True, repr=False)
    broken: list[BrokenFile] = field(default_factory=list, repr=False)
    _parent: "Results | None" = field(default=None, repr=False)  # what select() was called on

    def _read(self, filename: str, sch: pa.Schema) -> pd.DataFrame:
        wanted = set(self.runs["run"])
        groups = [(base, [(k, d) for k, d in pairs if k in wanted]) for base, pairs in self._groups.get(filename, [])]
        found = _Found(self._strict, [], [])
        df = _read_parquet(groups, filename, sch, list(self.runs["run"]), found)
        res = self  # what this read found, also where select() came from (the report lists the whole)
        while res is not None:
            res.problems += [p for p in found.problems if p not in res.problems]
            res.broken += [b for b in found.broken if b not in res.broken]
            res = res._parent
        return df

    @cached_property
    def metrics(self) -> pd.DataFrame:
        return self._read(schema.METRICS, schema.METRICS_SCHEMA)

    @cached_property
    def histograms(self) -> pd.DataFrame:
        return self._read(schema.HISTOGRAMS, schema.HISTOGRAM_SCHEMA)

    def select(self, **where: Any) -> "Results":
        """The runs whose columns equal the given values (a list, tuple or set: any of them),
        with their metrics and histograms: `res.select(algorithm="oac", env="cartpole")`."""
        mask = pd.Series(True, index=self.runs.index)
        for col, value in where.items():
            if col not in self.runs.columns:
                raise KeyError(f"select: no column {col!r} in runs (columns: {', '.join(map(str, self.runs.columns))})")
            if isinstance(value, (list, tuple, set, frozenset)):
                mask &= self.runs[col].isin(list(value))
            else:
                mask &= self.runs[col] == value
        runs = self.runs[mask].reset_index(drop=True)
        keys = set(runs["run"])
        paths = set(runs["path"])
        problems = [
            p for p in self.problems if (head := p.split(": ", 1)[0]) in paths or os.path.dirname(head) in paths
        ]
        broken = [b for b in self.broken if b.run in keys]
        sub = Results(self.path, runs, problems, self.reference, self._groups, self._strict, broken, self)
        for name in ("metrics", "histograms"):  # already read: subset; else read on demand
            if name in self.__dict__:
                sub.__dict__[name] = _subset(self.__dict__[name], keys)
        return sub

    def summary(self, max_problems: int = 20) -> str:
        """Counts of runs by status and the first `max_problems` problems, as text."""
        runs = self.runs
        n_sweeps = runs["sweep"].nunique()
        counts = runs["status"].value_counts()
        by_status = ", ".join(f"{int(counts[s])} {s}" for s in STATUSES if s in counts)
        kind = "reference cells" if self.reference else "runs"
        lines = [f"{self.path}: {len(runs)} {kind} in {n_sweeps} sweep(s): {by_status or 'none'}"]
        if self.problems:
            lines.append(f"problems ({len(self.problems)}):")
            lines += [f"  {p}" for p in self.problems[:max_problems]]
            if len(self.problems) > max_problems:
                lines.append(f"  ... and {len(self.problems) - max_problems} more (see Results.problems)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<Results {self.summary(max_problems=0)}>"


def _subset(df: pd.DataFrame, keys: set) -> pd.DataFrame:
    if df.empty:
        return df
    return df[df["run"].isin(list(keys))].reset_index(drop=True)


# ----------------------------------------------------------------------------- load
def load(path: str | os.PathLike, *, strict: bool = True) -> Results:
    """Load a run directory, a sweep folder, a root of sweep folders, or a reference folder.

    A root's reference folders (results/thesis/) and committed studies (results/reproduction/)
    are not mixed into its runs; load them by their own path. A corrupt or foreign run file
    raises RunFileError naming the file and what to do (remedy); with strict=False it is
    listed in `broken` and `problems` instead and the run goes without it (a finished run
    without its config.json or metrics.parquet is then "damaged").
    """
    path = Path(path)
    if not path.exists():
        raise NotAResultsFolder(f"{path}: no such results folder")
    if not path.is_dir():
        raise NotAResultsFolder(f"{path}: not a folder (give a run directory, a sweep folder or a results root)")
    if (path / REFERENCE).is_file():
        return _load_reference(path)
    problems: list[str] = []
    found = _Found(strict, problems, [])
    sweeps = _discover(path)
    if not sweeps:
        raise NotAResultsFolder(
            f"{path}: no runs found (expected {schema.SWEEP_MANIFEST}, run directories holding "
            f"{schema.CONFIG}, or a reference folder holding {REFERENCE})"
        )

    rows: list[dict] = []
    groups: list[tuple[Path, list[tuple[str, str]]]] = []  # per sweep: (dir, [(run key, dirname)])
    metric_groups: list[tuple[Path, list[tuple[str, str]]]] = []
    for sweep_dir, sweep_key, run_dirs, manifest_file in sweeps:
        planned = _read_manifest(manifest_file, found) if manifest_file else {}
        hist_pairs, metric_pairs = [], []
        seen = set()
        for name in run_dirs:
            run_dir = sweep_dir / name
            files = set(os.listdir(run_dir))
            key = f"{sweep_key}/{name}"
            row = _read_run(run_dir, files, planned.get(name), found, key)
            if row is None:
                continue
            seen.add(name)
            row.update(run=key, sweep=sweep_key)
            rows.append(row)
            if schema.METRICS in files:
                metric_pairs.append((key, name))
            if schema.HISTOGRAMS in files:
                hist_pairs.append((key, name))
        for run_id, cfg in planned.items():
            if run_id not in seen:
                rows.append(
                    dict(
                        run=f"{sweep_key}/{run_id}",
                        sweep=sweep_key,
                        run_id=run_id,
                        status="pending",
                        path=str(sweep_dir / run_id),
                        _config=cfg,
                    )
                )
        metric_groups.append((sweep_dir, metric_pairs))
        groups.append((sweep_dir, hist_pairs))

    if not rows:
        raise NotAResultsFolder(
            f"{path}: no runs found ({schema.SWEEP_MANIFEST} plans none and no run directory holds {schema.CONFIG})"
        )
    runs = _runs_frame(rows)
    progress = _read_parquet(metric_groups, schema.METRICS, _PROGRESS_SCHEMA, list(runs["run"]), found)
    runs = _add_scores(runs, progress)
    runs = _mark_damaged(runs, metric_groups, found)
    problems[:0] = _status_problems(runs)
    return Results(
        path, runs, problems, False, {schema.METRICS: metric_groups, schema.HISTOGRAMS: groups}, strict, found.broken
    )


def _discover(path: Path) -> list[tuple[Path, str, list[str], Path | None]]:
    """(sweep dir, sweep key, run dir names, manifest or None) for every sweep under path."""
    if schema.is_run_dir(path):  # a single run directory
        return [(path.parent, path.parent.name or ".", [path.name], None)]
    found = []

    def visit(d: Path, key: str) -> None:
        try:
            entries = [e for e in os.scandir(d) if e.is_dir() and not e.name.startswith((".", "_"))]
        except PermissionError:
            return
        entries = sorted(entries, key=lambda e: e.name)
        manifest = d / schema.SWEEP_MANIFEST
        run_dirs = [e.name for e in entries if schema.is_run_dir(Path(e.path))]
        if manifest.is_file() or run_dirs:
            found.append((d, key, run_dirs, manifest if manifest.is_file() else None))
        if manifest.is_file():
            return
        for e in entries:
            sub = Path(e.path)
            if e.name in run_dirs or (sub / REFERENCE).is_file() or (sub / STUDY).is_file():
                continue
            visit(sub, f"{key}/{e.name}" if d != path else e.name)

    visit(path, path.name)
    return found


def _read_manifest(path: Path, found: _Found) -> dict[str, dict]:
    try:
        m = schema.read_json(path)
        runs = m["runs"]
        return {r["run_id"]: dict(r.get("config") or {}) for r in runs}
    except (RunFileError, KeyError, TypeError) as e:
        msg = (
            str(e)
            if isinstance(e, RunFileError)
            else f"{path}: not a sweep manifest (needs runs: [{{run_id, config}}])"
        )
        found.bad(path, msg, None)
        return {}


def _read_run(run_dir: Path, files: set, planned_cfg: dict | None, found: _Found, key: str) -> dict | None:
    def bad(name: str, msg: str) -> None:
        found.bad(run_dir / name, msg, key)
        if name == schema.CONFIG:
            row["_config_unreadable"] = True

    row: dict[str, Any] = {"run_id": run_dir.name, "path": str(run_dir)}
    cfg = None
    if schema.CONFIG in files:
        try:
            meta = schema.read_json(run_dir / schema.CONFIG)
            cfg = meta["config"]
            if not isinstance(cfg, dict):
                raise TypeError
            row["run_id"] = meta.get("run_id") or run_dir.name
            row["git_commit"] = meta.get("git_commit")
            machine = meta.get("machine")
            if isinstance(machine, dict):
                row.update({k: machine.get(k) for k in PROVENANCE_COLUMNS[1:]})
        except RunFileError as e:
            bad(schema.CONFIG, str(e))
        except (KeyError, TypeError):
            bad(schema.CONFIG, f"{run_dir / schema.CONFIG}: no 'config' dict (not a run's config.json)")
    if cfg is None:
        cfg = planned_cfg
    if cfg is None:
        found.problems.append(
            f"{run_dir}: {schema.CONFIG} missing and the run is not in {schema.SWEEP_MANIFEST}; skipped"
        )
        return None
    row["_config"] = _strategy_of(cfg)
    if schema.STATUS in files:
        try:
            st = schema.read_json(run_dir / schema.STATUS)
            status = st.get("status")
            if status not in schema.STATUSES:
                raise RunFileError(f"{run_dir / schema.STATUS}: status {status!r} is not one of {schema.STATUSES}")
            row.update(
                status=status, reason=st.get("reason"), _status_epoch=st.get("epoch"), _status_score=st.get("score")
            )
        except (RunFileError, AttributeError) as e:
            bad(
                schema.STATUS,
                str(e) if isinstance(e, RunFileError) else f"{run_dir / schema.STATUS}: not a status object",
            )
            row["status"] = "unknown"
    else:
        row["status"] = "unknown" if schema.METRICS in files else "pending"
    return row


def _strategy_of(cfg: dict) -> dict:
    """A plug-in strategy's run records its declaration in its config (schema.PLUGIN_KEY): register
    what it says (its title, grid parameter and parameters' descriptions) where the registry does not
    know the strategy yet, so the tables label it and grid it as they do the built-ins, with no
    import of its code; the record itself is no column of `runs`."""
    record, name = cfg.get(schema.PLUGIN_KEY), cfg.get("algorithm")
    if not isinstance(record, dict):
        return cfg
    if isinstance(name, str) and name not in schema.REGISTRY:
        try:
            schema.register(schema.Strategy.described(name, record))
        except (KeyError, TypeError, AttributeError, schema.StrategyError):
            pass  # a record that is not one: the run keeps its plain name
    return {k: v for k, v in cfg.items() if k != schema.PLUGIN_KEY}


def _runs_frame(rows: list[dict]) -> pd.DataFrame:
    cfg_keys: dict[str, None] = {}
    for r in rows:
        for k in r["_config"]:
            cfg_keys.setdefault(k, None)
    records = []
    for r in rows:
        rec = {c: r.get(c) for c in RUN_COLUMNS}
        rec["_status_epoch"] = r.get("_status_epoch")
        rec["_status_score"] = r.get("_status_score")
        rec["_config_unreadable"] = bool(r.get("_config_unreadable"))
        cfg = r["_config"]
        for k in cfg_keys:
            v = cfg.get(k)
            rec[k] = tuple(v) if isinstance(v, list) else v
        records.append(rec)
    df = pd.DataFrame.from_records(
        records, columns=RUN_COLUMNS + ["_status_epoch", "_status_score", "_config_unreadable"] + list(cfg_keys)
    )
    df["seeds"] = 1
    for c in ("beta_ub", "delta", "lambda_", "online_fraction"):
        if c in df.columns:
            df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    return df


def _add_scores(runs: pd.DataFrame, metrics: pd.DataFrame) -> pd.DataFrame:
    """score = mean of the last SCORE_LAST_EVALS evaluations; evals, epoch, env_steps = progress."""
    runs = runs.copy()
    if not metrics.empty:
        ev = metrics.loc[metrics["eval_return"].notna(), ["run", "eval_return"]]
        g_ev = ev.groupby("run", observed=True, sort=False)
        score = (
            ev[g_ev.cumcount(ascending=False) < schema.SCORE_LAST_EVALS]
            .groupby("run", observed=True, sort=False)["eval_return"]
            .mean()
        )
        last = metrics.groupby("run", observed=True, sort=False)[["epoch", "env_steps"]].max()
        key = runs["run"]
        runs["score"] = key.map(score).astype(float)
        runs["evals"] = key.map(g_ev.size()).fillna(0).astype(int)
        runs["epoch"] = key.map(last["epoch"]).astype(float)
        runs["env_steps"] = key.map(last["env_steps"]).astype(float)
    else:
        runs["score"] = np.nan
        runs["evals"] = 0
        runs["epoch"] = np.nan
        runs["env_steps"] = np.nan
    # A run without metrics: fall back on what its status.json says.
    no_m = runs["epoch"].isna()
    runs.loc[no_m, "epoch"] = pd.to_numeric(runs.loc[no_m, "_status_epoch"], errors="coerce")
    no_s = runs["score"].isna() & runs["evals"].eq(0)
    runs.loc[no_s, "score"] = pd.to_numeric(runs.loc[no_s, "_status_score"], errors="coerce")
    runs["score"] = runs["score"].astype(float)
    runs.loc[runs["status"] == "pruned", "score"] = np.nan  # not a score (see STATUSES)
    return runs.drop(columns=["_status_epoch", "_status_score"])


def _mark_damaged(runs: pd.DataFrame, metric_groups, found: _Found) -> pd.DataFrame:
    """A finished run whose config.json or metrics.parquet is unreadable (found.broken), or
    whose metrics.parquet is missing (listed, never raised), is damaged."""
    has_metrics = {k for _, pairs in metric_groups for k, _ in pairs}
    for r in runs.itertuples(index=False):
        if (r.status == "finished" or (r.status == "pruned" and r.epoch > 0)) and r.run not in has_metrics:
            found.bad(Path(r.path) / schema.METRICS, "missing", r.run, fatal=False)
    lost = {b.run for b in found.broken if b.file.name in (schema.METRICS, schema.CONFIG)}
    runs = runs.copy()
    runs.loc[runs["status"].isin(schema.FINAL) & (runs["run"].isin(lost) | runs["_config_unreadable"]), "status"] = (
        "damaged"
    )
    return runs.drop(columns="_config_unreadable")


def _status_problems(runs: pd.DataFrame) -> list[str]:
    out = []
    for r in runs.itertuples(index=False):
        st = r.status
        epochs = getattr(r, "epochs", None)
        at = (
            ""
            if pd.isna(r.epoch)
            else f" at epoch {int(r.epoch)}"
            + (f" of {int(epochs)}" if isinstance(epochs, (int, float)) and not pd.isna(epochs) else "")
        )
        if st == "failed":
            out.append(f"{r.path}: failed{at}: {r.reason or 'no reason given'}")
        elif st in ("running", "interrupted"):
            out.append(f"{r.path}: {st}{at} (unfinished)")
        elif st == "pending":
            out.append(f"{r.path}: pending (not started)")
        elif st == "pruned":
            out.append(f"{r.path}: pruned{at} by its search (no score)")
        elif st == "unknown":
            out.append(f"{r.path}: no readable {schema.STATUS}{at} (status unknown)")
        elif st == "finished" and pd.isna(r.score):
            out.append(f"{r.path}: finished but has no evaluation (no score)")
    return out


# ----------------------------------------------------------------------------- Parquet
class _BadFile(RunFileError):
    def __init__(self, msg: str, dirname: str):
        super().__init__(msg)
        self.dirname = dirname


def _read_parquet(groups, filename: str, sch: pa.Schema, all_keys: list[str], found: _Found) -> pd.DataFrame:
    """Read `filename` of every (run key, dirname) in every (sweep dir, pairs) group, one
    pyarrow dataset per group; return one DataFrame with a categorical `run` column. An
    unreadable file goes to found (strict: raises), and its run goes without it."""
    index = {k: i for i, k in enumerate(all_keys)}
    tables, codes = [], []
    for base, pairs in groups:
        pairs = list(pairs)
        while pairs:
            try:
                table = _scan(base, [d for _, d in pairs], filename, sch)
                table = _check_required(base, table, filename, sch)
                break
            except RunFileError as e:
                bad = getattr(e, "dirname", None)
                if bad:
                    found.bad(base / bad / filename, str(e), next(k for k, d in pairs if d == bad))
                elif found.strict:
                    raise RunFileError(str(e)) from None
                else:
                    found.note(f"{e}; all of this sweep's {filename} left out")
                pairs = [(k, d) for k, d in pairs if d != bad] if bad else []
        if not pairs:
            continue
        dirs = table.column("_dir").combine_chunks().dictionary_encode()
        by_dir = {d: index[k] for k, d in pairs}
        mapping = np.array([by_dir[d] for d in dirs.dictionary.to_pylist()], dtype=np.int64)
        codes.append(mapping[dirs.indices.to_numpy(zero_copy_only=False)] if len(dirs) else np.empty(0, np.int64))
        tables.append(table.drop_columns(["_dir"]))
    if tables:
        df = pa.concat_tables(tables).to_pandas()
        run = pd.Categorical.from_codes(np.concatenate(codes), categories=pd.Index(all_keys, dtype=object))
    else:
        df = sch.empty_table().to_pandas()
        run = pd.Categorical.from_codes(np.empty(0, np.int64), categories=pd.Index(all_keys, dtype=object))
    df.insert(0, "run", run)
    sort = ["run", "epoch"] + (["source", "dim", "bin"] if "bin" in df.columns else [])
    return df.sort_values(sort, kind="stable").reset_index(drop=True)


def _scan(base: Path, dirnames: list[str], filename: str, sch: pa.Schema) -> pa.Table:
    files = [str(base / d / filename) for d in dirnames]
    full = pa.schema(list(sch) + [pa.field("_dir", pa.string())])
    part = ds.DirectoryPartitioning(pa.schema([("_dir", pa.string())]), segment_encoding="none")
    try:
        return ds.dataset(
            files, format="parquet", schema=full, partitioning=part, partition_base_dir=str(base)
        ).to_table()
    except (pa.ArrowException, OSError) as e:
        for d, f in zip(dirnames, files):  # find the file to name
            try:
                schema.read_table(Path(f), sch)
            except RunFileError as bad:
                raise _BadFile(str(bad), d) from None
        raise RunFileError(f"{base}: reading the runs' {filename} failed ({e})") from None


def _check_required(base: Path, table: pa.Table, filename: str, sch: pa.Schema) -> pa.Table:
    """A file lacking a column reads as nulls through the dataset: find it and name it."""
    for f in sch:
        if f.nullable or table.column(f.name).null_count == 0:
            continue
        col = table.column(f.name)
        dirs = pc.filter(table.column("_dir"), pc.is_null(col))
        for d in pc.unique(dirs).to_pylist():
            path = base / d / filename
            try:
                schema.read_table(path, sch)  # raises on missing columns
            except RunFileError as bad:
                raise _BadFile(str(bad), d) from None
            raise _BadFile(f"{path}: null values in column {f.name!r}", d)
    return table


# ----------------------------------------------------------------------------- reference
def _load_reference(path: Path) -> Results:
    """A folder of published numbers: reference.json + grid_tables.csv; each grid cell becomes
    one row of `runs` (status finished, score = the printed mean, seeds = seeds per cell)."""
    meta = schema.read_json(path / REFERENCE)
    name = meta.get("name", path.name)
    grid_file = path / meta.get("grid_tables", "grid_tables.csv")
    try:
        grid = pd.read_csv(grid_file)
    except FileNotFoundError:
        raise RunFileError(f"{grid_file}: missing") from None
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as e:
        raise RunFileError(f"{grid_file}: not a CSV table ({e})") from None
    need = {"table", "algorithm", "env", "beta_ub", "param", "value", "mean_reward"}
    if not need <= set(grid.columns):
        raise RunFileError(f"{grid_file}: columns {sorted(need - set(grid.columns))} missing")
    seeds = int(meta.get("seeds_per_cell", 1))
    param = grid["param"].replace({"lambda": "lambda_"})
    runs = pd.DataFrame(
        {
            "run": [
                f"{name}/{t}/beta_ub={b:g}/{p}={v:g}"
                for t, b, p, v in zip(grid["table"], grid["beta_ub"], param, grid["value"])
            ],
            "sweep": name,
            "run_id": [
                f"{t}:beta_ub={b:g},{p}={v:g}"
                for t, b, p, v in zip(grid["table"], grid["beta_ub"], param, grid["value"])
            ],
            "status": "finished",
            "score": grid["mean_reward"].astype(float),
            "evals": 0,
            "epoch": np.nan,
            "env_steps": np.nan,
            "seeds": seeds,
            "reason": None,
            "path": str(grid_file),
            "table": grid["table"].astype(str),
            "env": grid["env"],
            "algorithm": grid["algorithm"],
            "seed": np.nan,
            "beta_ub": grid["beta_ub"].astype(float),
            "delta": np.where(param == "delta", grid["value"], np.nan).astype(float),
            "lambda_": np.where(param == "lambda_", grid["value"], np.nan).astype(float),
        }
    )
    if "printed_value" in grid.columns:
        runs["printed_value"] = grid["printed_value"].astype(float)
    return Results(path, runs, [], True, {}, True)


def reference_meta(path: str | os.PathLike = THESIS_DIR) -> dict:
    """reference.json of a reference folder (name, seeds_per_cell, notes, file names)."""
    return schema.read_json(Path(path) / REFERENCE)
