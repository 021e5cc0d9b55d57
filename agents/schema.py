"""The run files: the one contract between the agents (who write them) and the analysis
(who reads them). Nothing here imports torch, so `analysis` can import this module
without importing any training code.

A run directory holds:

    config.json          {"config": {...RunConfig fields...}, "run_id", "git_commit",
                          "versions": {package: version}, "device", "created",
                          "machine": {"cpu_model", "logical_cores", "torch_threads", "host"}}
                         (rewritten by every (re)start; "machine" is absent from older runs)
    metrics.parquet      one row per epoch, columns METRICS_SCHEMA
    histograms.parquet   action counts per evaluation, columns HISTOGRAM_SCHEMA
    status.json          {"status": one of STATUSES, "reason", "traceback", "epoch",
                          "score", "updated", "pid", "host"}; written last
    checkpoint.pt        what a run needs to continue (training code only): networks, optimizers,
                         replay buffer, environment and RNG states; removed once the run is
                         finished (RunConfig.keep_checkpoint keeps it)
    policy.pt            a finished (or pruned) run's agent, to use or inspect it (agents.policy.load_policy):
                         torch.save of {"config": {...RunConfig fields...}, "obs_dim", "act_dim",
                         "action_low", "action_high" (the env's action bounds, lists),
                         "epoch", "env_steps", "model": the state dict of the observation
                         normalizer, the actor, the twin critics and log_alpha (keys as in
                         agents.sac.SAC; no target critics, optimizers or replay)}; plain
                         tensors and numbers (torch.load(..., weights_only=True) reads it).
                         Written before status.json says finished
    traceback.txt        the full traceback of a failed run
    train.log            what the process that trained it printed (stdout and stderr; local
                         workers: every attempt appended; on SLURM the job's logs hold it)
    .train.lock          held (flock) by the one process training the run, which it names;
                         removed when the run is finished

A sweep directory holds one run directory per run (named by its run id) and
`sweep.json` (SWEEP_MANIFEST): {"name", "file", "runs": [{"run_id", "config"}]}, the
planned runs, so the analysis knows how many seeds each cell should have.

Every file is written atomically (atomic_write: a unique temporary file in the same
directory, synced to disk, then os.replace and the directory synced), so a killed run or a
crashed machine never leaves a half-written file. A disk that fails, a copy cut short or a
hand that edits can still damage one: check_run_files finds what is unreadable in a run
directory cheaply (the JSON files and the Parquet footers), naming each file.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

CONFIG = "config.json"
METRICS = "metrics.parquet"
HISTOGRAMS = "histograms.parquet"
STATUS = "status.json"
CHECKPOINT = "checkpoint.pt"
POLICY = "policy.pt"
TRACEBACK = "traceback.txt"
RUN_LOCK = ".train.lock"
RUN_LOG = "train.log"
SWEEP_MANIFEST = "sweep.json"
REFERENCE = "reference.json"  # a reference folder (published numbers: results/thesis/) holds it instead of runs
STUDY = "study.json"  # a committed study (results/reproduction/) holds it beside its sweep folders

# ----------------------------------------------------------------------------- strategies
# config.json "algorithm": the run's exploration strategy. One registry holds them all: the five
# built-in strategies, in the thesis's order and with the names the thesis writes them by, and the
# plug-ins a researcher registers from outside the package (docs/strategies.md, "Your own
# strategy"). agents.config validates a run's algorithm and a plug-in's parameters against it,
# agents.exploration dispatches on it, analysis orders and labels by it. It lives here, beside the
# run files' contract, because analysis may read only this module of agents; nothing here imports
# torch, so a strategy's function is named by "module:function" and imported only where it runs.

# The Python entry point group a plug-in package registers its strategies in: the entry point's
# name is the strategy's name, its value the "module:attribute" of its Strategy declaration.
PLUGIN_GROUP = "ngoac.strategies"
# config.json's config of a plug-in's run holds its declaration (Strategy.describe) under this key,
# so that the analysis can label the run where the plug-in is not installed, and a worker or a
# resumed run can find the plug-in again (its "source"). Not part of the run's identity.
PLUGIN_KEY = "plugin"
STRATEGY_NAME = re.compile(r"^[a-z][a-z0-9_]*$")  # it names run folders (run ids) and sweep values


class StrategyError(ValueError):
    """A plug-in strategy that cannot be found, loaded or run: the message names it."""


@dataclass(frozen=True)
class Parameter:
    """A plug-in strategy's own hyperparameter: a config field of that strategy's runs (its type is
    its default's: bool, int, float or str), set in a sweep file like any field."""

    name: str
    default: bool | int | float | str
    description: str  # one line: what the analysis calls it

    @property
    def kind(self) -> str:
        return type(self.default).__name__


@dataclass(frozen=True)
class Strategy:
    """An exploration strategy: its name (config.json's "algorithm", the run ids' first word), the
    name the tables print (`title`), the function that computes pi_E (`explore`, the contract of
    agents.exploration: (mu_t, sigma_t, q_fn, cfg, noise) -> Exploration), as "module:function" or
    the function itself, the hyperparameter its grid sweeps beside beta_ub (`grid_param`: a
    RunConfig field such as "delta", or one of its own `parameters`; None: it has no grid), and
    `parameters`, its own hyperparameters (the built-ins have none: theirs are RunConfig fields)."""

    name: str
    title: str
    explore: str | Callable[..., Any] | None
    grid_param: str | None = None
    parameters: tuple[Parameter, ...] = ()
    source: str = ""  # a plug-in's "module:attribute", where any process finds its declaration again

    def describe(self) -> dict[str, Any]:
        """What config.json records of a plug-in (under PLUGIN_KEY): all but the function."""
        return {
            "title": self.title,
            "grid_param": self.grid_param,
            "parameters": {p.name: {"default": p.default, "description": p.description} for p in self.parameters},
            "source": self.source,
        }

    @classmethod
    def described(cls, name: str, record: dict[str, Any]) -> Strategy:
        """The Strategy that `describe` recorded, without its function (found again from its source)."""
        params = tuple(Parameter(k, v["default"], v["description"]) for k, v in record.get("parameters", {}).items())
        return cls(name, record["title"], None, record.get("grid_param"), params, record.get("source", ""))


BUILT_IN = (
    Strategy("sac", "SAC", "agents.exploration:sac"),
    Strategy("oac", "OAC", "agents.exploration:oac", grid_param="delta"),
    Strategy("ngoac", "NGOAC", "agents.exploration:ngoac", grid_param="delta"),
    # (Table 5.1, Tables C.2-C.10: the grid parameter names one of a strategy's runs, with beta_ub,
    # in a table or a video's caption)
    Strategy("oac_reptrick", "OAC-RepTrick", "agents.exploration:oac_reptrick", grid_param="lambda_"),
    Strategy("sac_bangbang", "SAC-Bang-Bang", "agents.exploration:sac_bangbang"),
)
REGISTRY: dict[str, Strategy] = {s.name: s for s in BUILT_IN}
STRATEGIES = tuple(s.name for s in BUILT_IN)  # the built-ins, in the thesis's order
# Views of REGISTRY that the analysis reads, kept in step by `register`: name -> title, and
# name -> grid parameter (only the strategies that have a grid).
STRATEGY_NAMES = {s.name: s.title for s in BUILT_IN}
GRID_PARAM = {s.name: s.grid_param for s in BUILT_IN if s.grid_param}


def register(strategy: Strategy) -> Strategy:
    """Add a plug-in to the registry (again with an equal declaration: nothing changes). A name of
    another strategy, or a declaration not well formed, is a StrategyError."""
    if not isinstance(strategy, Strategy):
        raise StrategyError(f"{strategy!r} is not an agents.schema.Strategy")
    who = f"strategy {strategy.name!r}" + (f" ({strategy.source})" if strategy.source else "")
    if not isinstance(strategy.name, str) or not STRATEGY_NAME.match(strategy.name):
        raise StrategyError(f"{who}: a name is lower-case letters, digits and '_', starting with a letter")
    known = REGISTRY.get(strategy.name)
    if known is not None and known != strategy:
        if strategy.name in STRATEGIES or known.explore is not None:
            raise StrategyError(f"{who}: the name is taken by {known.source or 'a built-in strategy'}")
    names = [p.name for p in strategy.parameters]
    if len(set(names)) < len(names):
        raise StrategyError(f"{who}: parameters {names} name one twice")
    for p in strategy.parameters:
        if not isinstance(p, Parameter) or type(p.default) not in (bool, int, float, str):
            raise StrategyError(
                f"{who}: parameter {p!r}: expected Parameter(name, default, description), a bool, "
                "int, float or str default"
            )
    if strategy.grid_param is not None and not isinstance(strategy.grid_param, str):
        raise StrategyError(f"{who}: grid_param {strategy.grid_param!r}: expected a field's name")
    REGISTRY[strategy.name] = strategy
    STRATEGY_NAMES[strategy.name] = strategy.title
    if strategy.grid_param:
        GRID_PARAM[strategy.name] = strategy.grid_param
    return strategy


def import_ref(ref: str, who: str) -> Any:
    """The object at "module:attribute" (a plug-in's declaration, a strategy's function); a missing
    module or attribute is a StrategyError that starts with `who`."""
    module, _, attribute = ref.partition(":")
    if not module or not attribute:
        raise StrategyError(f'{who}: expected "module:attribute", got {ref!r}')
    import importlib

    try:
        return getattr(importlib.import_module(module), attribute)
    except ImportError as e:
        raise StrategyError(f"{who}: cannot import {module!r} ({e})") from None
    except AttributeError:
        raise StrategyError(f"{who}: module {module!r} has no {attribute!r}") from None


def load_strategy(source: str) -> Strategy:
    """Import the Strategy declared at "module:attribute" and register it (a sweep file's
    `strategies`, a recorded run's source). A missing module or attribute is a StrategyError."""
    found = import_ref(source, f"plug-in {source!r}")
    if not isinstance(found, Strategy):
        raise StrategyError(f"plug-in {source!r}: {type(found).__name__} {found!r} is not an agents.schema.Strategy")
    if not found.source:
        found = dataclasses.replace(found, source=source)
    return register(found)


def _entry_points() -> dict[str, Any]:
    """The installed plug-ins' entry points, by name (read from the packages' metadata, nothing imported)."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=PLUGIN_GROUP)}


def find_strategy(name: str) -> Strategy | None:
    """The strategy called `name`: a built-in or one registered, else an installed plug-in's entry
    point of that name (imported then, and only then: a sweep of built-ins imports no plug-in); None
    where there is none. A plug-in that fails to load is a StrategyError naming it."""
    known = REGISTRY.get(name)
    if known is not None:
        return known
    ep = _entry_points().get(name) if isinstance(name, str) else None
    if ep is None:
        return None
    strategy = load_strategy(ep.value)
    if strategy.name != name:
        raise StrategyError(
            f"entry point {name!r} ({PLUGIN_GROUP}) = {ep.value!r} declares the strategy "
            f"{strategy.name!r}; the two names must be one"
        )
    return strategy


def strategy_names() -> list[str]:
    """Every strategy's name that `find_strategy` knows: registered, then installed (for did-you-mean)."""
    return list(REGISTRY) + [n for n in _entry_points() if n not in REGISTRY]


def parameter_description(name: str) -> str | None:
    """What a plug-in's parameter of this name is, as it declares it (None: no plug-in has one)."""
    for s in REGISTRY.values():
        for p in s.parameters:
            if p.name == name:
                return p.description
    return None


# status.json "status": running while training; interrupted after a clean stop with a
# checkpoint (SIGTERM, SIGUSR2, Ctrl-C); finished or failed at the end; pruned: stopped
# early for good by a search's pruner (its evaluations so far said the trial is not worth
# finishing): neither a failure nor a score (its score is null).
STATUSES = ("running", "interrupted", "finished", "failed", "pruned")
# the statuses nothing trains again: a run in one keeps its files as they are
FINAL = ("finished", "pruned")

# A run's score: the mean evaluation return of its last SCORE_LAST_EVALS evaluations
# (the thesis's "mean reward of the last five evaluation episodes").
SCORE_LAST_EVALS = 5

# |a| above this (in the tanh-squashed action space [-1, 1]) counts as "at the bound".
BOUND_THRESHOLD = 0.95

# Action histograms: HIST_BINS equal bins over [-1, 1] per action dimension.
HIST_BINS = 40
HIST_EDGES = np.linspace(-1.0, 1.0, HIST_BINS + 1)
HIST_SOURCES = ("exploration", "evaluation")

METRICS_SCHEMA = pa.schema(
    [
        pa.field("epoch", pa.int64(), nullable=False),  # 1-based epoch index
        pa.field("env_steps", pa.int64(), nullable=False),  # transitions collected so far (all envs)
        pa.field("wall_seconds", pa.float64(), nullable=False),  # training wall time so far (over restarts)
        pa.field("train_return", pa.float64()),  # mean return of episodes finished this epoch
        pa.field("eval_return", pa.float64()),  # mean deterministic return; null if not evaluated
        pa.field("critic_loss", pa.float64()),
        pa.field("actor_loss", pa.float64()),
        pa.field("temperature", pa.float64()),  # alpha
        pa.field("kl", pa.float64()),  # mean KL(pi_E || pi_T) over exploration steps
        pa.field("mean_shift", pa.float64()),  # mean |mu_E - mu_T| (pre-tanh)
        pa.field("ls_step", pa.float64()),  # mean step length (NGOAC: line-search beta)
        pa.field("bound_fraction", pa.float64()),  # fraction of exploration actions with |a| > 0.95
        pa.field("binding_fraction", pa.float64()),  # share of exploration states whose step the KL bound limited
        # The learner's diagnostics: means over the epoch's updates of their batches (null before learning
        # starts), measured from what the update computes anyway (agents.sac.UPDATE_STATS)
        pa.field("q_mean", pa.float64()),  # mean of Q1 and Q2 at the batch's (s, a)
        pa.field("q_gap", pa.float64()),  # mean |Q1 - Q2| at the batch's (s, a)
        pa.field("td_abs", pa.float64()),  # mean |Q_i(s, a) - y| over both critics, y the target of eq. 3.10
        pa.field("entropy", pa.float64()),  # -mean log pi_T(a|s), a ~ pi_T at the batch's states (target: -act_dim)
        pa.field("sigma", pa.float64()),  # mean pre-tanh std of pi_T over the batch's states and action dimensions
        pa.field("obs_clip_fraction", pa.float64()),  # share of normalized batch observations (s, s') at the +-5 clip
        pa.field("terminal_fraction", pa.float64()),  # share of the batch's transitions that end in a termination
        # The observation normalizer's running statistics at the end of the epoch, one entry per observation
        # dimension (null without normalize_obs)
        pa.field("obs_mean", pa.list_(pa.float32())),  # running mean
        pa.field("obs_std", pa.list_(pa.float32())),  # running std, sqrt(var)
    ]
)

# Nullable columns added to the schema after run files were first written: a file without
# them is still of this schema, and reads them as nulls.
ADDED_COLUMNS = frozenset(
    {
        "binding_fraction",
        "q_mean",
        "q_gap",
        "td_abs",
        "entropy",
        "sigma",
        "obs_clip_fraction",
        "terminal_fraction",
        "obs_mean",
        "obs_std",
    }
)

HISTOGRAM_SCHEMA = pa.schema(
    [
        pa.field("epoch", pa.int64(), nullable=False),  # the evaluation epoch
        pa.field("source", pa.string(), nullable=False),  # "exploration" (since the last evaluation) or "evaluation"
        pa.field("dim", pa.int32(), nullable=False),  # action dimension
        pa.field("bin", pa.int32(), nullable=False),  # 0 .. HIST_BINS-1 over HIST_EDGES
        pa.field("count", pa.int64(), nullable=False),
    ]
)


class RunFileError(ValueError):
    """A run file that is missing, corrupt or does not follow this schema."""


# ----------------------------------------------------------------------------- writing
_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write(path: Path, write: Callable[[BinaryIO], Any]) -> None:
    """Write `path` atomically: `write(f)` into a unique temporary file in the same folder,
    flushed to disk, renamed over `path`, and the folder synced (so the rename survives a
    crash). On any exception the temporary file is removed and `path` stays as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)  # mkstemp makes 0600; run files are for colleagues too
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as e:  # a file system that cannot sync a folder: the rename is all it offers
        if e.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


NO_SPACE = (errno.ENOSPC, errno.EDQUOT)  # a full file system, or a quota reached


def no_space(e: BaseException) -> bool:
    """The error a write gets on a full disk (or over its quota)."""
    return isinstance(e, OSError) and e.errno in NO_SPACE


def mount_point(path: Path) -> Path:
    """The folder the file system holding `path` is mounted on (what a full disk is named by)."""
    path = Path(path).resolve()
    while not path.exists():
        path = path.parent
    dev = path.stat().st_dev
    while path.parent != path and path.parent.stat().st_dev == dev:
        path = path.parent
    return path


def move(src: Path, dst: Path) -> None:
    """Rename a file or folder to `dst` (which must not exist yet; its folder is made), on
    one file system, and sync both folders, so the move survives a crash."""
    src, dst = Path(src), Path(dst)
    if dst.exists():
        raise FileExistsError(f"{dst}: exists already")
    dst.parent.mkdir(parents=True, exist_ok=True)
    os.rename(src, dst)
    _fsync_dir(dst.parent)
    _fsync_dir(src.parent)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda f: f.write(data))


def write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n").encode())


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {o!r}")


def write_table(path: Path, rows: Iterable[dict] | dict[str, list], schema: pa.Schema) -> None:
    """Write rows (a list of dicts or a dict of columns) as Parquet with `schema`, atomically."""
    if isinstance(rows, dict):
        table = pa.Table.from_pydict(rows, schema=schema)
    else:
        table = pa.Table.from_pylist(list(rows), schema=schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


# ----------------------------------------------------------------------------- reading
def is_run_dir(d: Path) -> bool:
    return any((Path(d) / f).is_file() for f in (CONFIG, STATUS, METRICS))


def read_json(path: Path) -> dict:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RunFileError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RunFileError(f"{path}: corrupt JSON ({e})") from None


def read_table(path: Path, schema: pa.Schema) -> pa.Table:
    """Read a run's Parquet file and check it against `schema` (column names and types)."""
    path = Path(path)
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise RunFileError(f"{path}: missing") from None
    except (pa.ArrowInvalid, OSError) as e:
        raise RunFileError(f"{path}: corrupt Parquet file ({e})") from None
    missing = [f.name for f in schema if f.name not in table.column_names and f.name not in ADDED_COLUMNS]
    if missing:
        raise RunFileError(f"{path}: columns {missing} missing (not a run file of this schema)")
    for f in schema:
        if f.name not in table.column_names:
            table = table.append_column(f, pa.nulls(len(table), f.type))
    return table.select(schema.names).cast(schema)


def check_run_files(run_dir: Path, epochs: int | None = None) -> list[str]:
    """What is unreadable in a run directory: one line per damaged file, naming it (empty:
    nothing found). Cheap: config.json is parsed, of the Parquet files only the footer is
    read (pq.read_metadata: their columns and row count, not their data), so damage inside
    a file's data is found only when it is read in full (train, analysis.load).

    epochs: the run finished that many epochs, so config.json and metrics.parquet must be
    there and the metrics must hold one row per epoch; None (a run not finished): only the
    files present are checked. histograms.parquet is checked where present. status.json is
    not checked here: read_json reads it, and a status that says finished is what makes a
    run's files required."""
    run_dir = Path(run_dir)
    out = []
    path = run_dir / CONFIG
    if path.exists() or epochs is not None:
        try:
            meta = read_json(path)
            if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
                out.append(f"{path}: no 'config' object (not a run's config.json)")
        except RunFileError as e:
            out.append(str(e))
    for name, sch in ((METRICS, METRICS_SCHEMA), (HISTOGRAMS, HISTOGRAM_SCHEMA)):
        path = run_dir / name
        if not path.exists():
            if name == METRICS and epochs is not None:
                out.append(f"{path}: missing")
            continue
        try:
            meta = pq.read_metadata(path)
        except (pa.ArrowInvalid, OSError) as e:
            out.append(f"{path}: corrupt Parquet file ({e})")
            continue
        names = set(meta.schema.names)
        missing = [f.name for f in sch if f.name not in names and f.name not in ADDED_COLUMNS]
        if missing:
            out.append(f"{path}: columns {missing} missing (not a run file of this schema)")
        elif name == METRICS and epochs is not None and meta.num_rows != epochs:
            out.append(f"{path}: {meta.num_rows} rows, but the run finished {epochs} epochs (one row each)")
    return out


def score(eval_returns: Iterable[float | None]) -> float | None:
    """The run score: mean of the last SCORE_LAST_EVALS evaluation returns (nulls skipped)."""
    vals = [float(v) for v in eval_returns if v is not None and not math.isnan(float(v))]
    if not vals:
        return None
    last = vals[-SCORE_LAST_EVALS:]
    return float(sum(last) / len(last))
