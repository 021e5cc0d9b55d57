"""Sweep files: a name, a base run config and grid axes, expanded into runs.

A sweep file is TOML:

    name = "oac-cartpole-grid"                  # the results folder: results/<name>/
    description = "Table C.2: OAC on Cartpole"  # optional

    [base]                                      # every run: a preset plus RunConfig fields
    preset = "thesis"
    env = "cartpole"
    algorithm = "oac"

    [grid]                                      # axes: their cartesian product makes the runs
    delta = [0.1, 1, 10, 100, 200, 1000]        # any RunConfig field, a list of values
    beta_ub = [0, 1, 2, 4, 8, 16, 32, 64]       # (a single value fixes the field)
    seeds = 5                                   # a count (seeds 0..4) or a list [0, 3, 7]

    [slurm]                                     # one job's resources (SLURM backend)
    time_min = 1440
    cpus_per_task = 8

`strategies = ["my_package.module:STRATEGY"]` (top level) registers plug-in strategies by their
declarations' "module:attribute" without installing them (docs/strategies.md); an installed
plug-in (its entry point) needs no line. A plug-in's own parameters are keys of a table that
runs it, like RunConfig's fields.

A sweep file with a `[tune]` table is a hyperparameter search instead of a grid: its
trials (Optuna) choose the runs; see launcher.tunespec for the format (a `[grid]` there
is the grid sampler's space). Its `runs` are only those known before any trial (the
enqueued points', a full grid's): the trials plan the others as they start.

A sweep that is not one product (the performance benchmark: each strategy at its own best
pair) writes several `[[grid]]` tables instead of one `[grid]`; the sweep is the union of
their products. `lambda` may be written for the field `lambda_`. `seeds` may also sit in
`[base]` (then it applies to every grid that sets no seeds of its own). A sweep plans at most
MAX_RUNS = 100,000 runs (the sum of its tables' products), counted before anything is expanded.

The runs of a sweep are resolved configs: the preset's values (with its per-environment
entries for the run's env), then `[base]`, then the run's axis values, each overriding the
one before (so a sub-grid may change what [base] sets). Two keys for one field in one
table (`seed` and `seeds`, `lambda` and `lambda_`) are an error. Every value is
validated by agents.config.make_config, and every error names the file, the place in it
(`grid.delta[2]`), the field and the value. Nothing here imports torch.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from agents import schema
from agents.config import FIELD_TYPES, PRESETS, run_id, suggest

from .fields import Run, SweepError, check_value, plugin_parameters, resolve, table_fields, varying
from .tunespec import TuneSpec, parse_tune

__all__ = ["MAX_RUNS", "Run", "SlurmResources", "Sweep", "SweepError", "load_sweep"]

TOP_LEVEL_KEYS = ("name", "description", "strategies", "base", "grid", "slurm", "tune")
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
# The most runs one sweep may plan (the sum over its grid tables, counted from the axis lengths
# before anything is expanded): more is a typo's product, or several sweeps' worth.
MAX_RUNS = 100_000


# ----------------------------------------------------------------------------- [slurm]
@dataclass(frozen=True)
class SlurmResources:
    """What one job (one run) asks SLURM for. Keys of the sweep file's [slurm] table."""

    partition: str | None = None  # None: the cluster's default partition
    time_min: int = 60  # time limit of one job; a run that needs longer is requeued
    cpus_per_task: int = 1  # also the run's torch threads
    mem_gb: float | None = None  # None: the cluster's default (DefMemPerCPU)
    gpus_per_node: int = 0
    array_parallelism: int = 256  # array tasks running at once (over all arrays of a sweep)
    signal_delay_s: int = 90  # SIGUSR2 this long before the time limit: save and requeue
    max_num_timeout: int = 3  # requeues after a time limit (preemptions do not count)
    qos: str | None = None
    account: str | None = None
    constraint: str | None = None
    exclude: str | None = None
    setup: tuple[str, ...] = ()  # shell lines run before the job (module load ...)
    additional_parameters: dict[str, Any] = field(default_factory=dict)  # any other sbatch option

    def executor_parameters(self) -> dict[str, Any]:
        """The parameters of submitit.AutoExecutor.update_parameters for one job."""
        p: dict[str, Any] = dict(
            timeout_min=self.time_min,
            cpus_per_task=self.cpus_per_task,
            slurm_array_parallelism=self.array_parallelism,
            slurm_signal_delay_s=self.signal_delay_s,
        )
        if self.gpus_per_node:
            p["gpus_per_node"] = self.gpus_per_node
        if self.mem_gb is not None:
            p["mem_gb"] = self.mem_gb
        for name in ("partition", "qos", "account", "constraint", "exclude"):
            if getattr(self, name) is not None:
                p[f"slurm_{name}"] = getattr(self, name)
        if self.setup:
            p["slurm_setup"] = list(self.setup)
        if self.additional_parameters:
            p["slurm_additional_parameters"] = dict(self.additional_parameters)
        return p


_SLURM_KINDS = {  # key: (check, what it must be)
    "partition": (lambda v: isinstance(v, str) and v != "", "a partition name"),
    "time_min": (lambda v: _int(v) and v > 0, "a positive integer (minutes)"),
    "cpus_per_task": (lambda v: _int(v) and v > 0, "a positive integer"),
    "mem_gb": (lambda v: _number(v) and v > 0, "a positive number (GB)"),
    "gpus_per_node": (lambda v: _int(v) and v >= 0, "an integer >= 0"),
    "array_parallelism": (lambda v: _int(v) and v > 0, "a positive integer"),
    "signal_delay_s": (lambda v: _int(v) and v > 0, "a positive integer (seconds)"),
    "max_num_timeout": (lambda v: _int(v) and v >= 0, "an integer >= 0"),
    "qos": (lambda v: isinstance(v, str), "a string"),
    "account": (lambda v: isinstance(v, str), "a string"),
    "constraint": (lambda v: isinstance(v, str), "a string"),
    "exclude": (lambda v: isinstance(v, str), "a string"),
    "setup": (lambda v: isinstance(v, list) and all(isinstance(s, str) for s in v), "a list of shell lines"),
    "additional_parameters": (
        lambda v: isinstance(v, dict) and all(isinstance(x, (str, int, float, bool)) for x in v.values()),
        "a table of sbatch options",
    ),
}


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _slurm(table: Any, file: str) -> SlurmResources:
    if not isinstance(table, dict):
        raise SweepError(f"{file}: slurm: expected a table [slurm], got {table!r}")
    for key, value in table.items():
        if key not in _SLURM_KINDS:
            raise SweepError(
                f"{file}: slurm: unknown key {key!r}{suggest(key, _SLURM_KINDS)}; known keys: {', '.join(_SLURM_KINDS)}"
            )
        check, what = _SLURM_KINDS[key]
        if not check(value):
            raise SweepError(f"{file}: slurm.{key} = {value!r}: expected {what}")
    values = dict(table)
    if "setup" in values:
        values["setup"] = tuple(values["setup"])
    return SlurmResources(**values)


# ----------------------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class Sweep:
    """A loaded sweep file: its planned runs (grid order, no duplicates) and resources."""

    name: str
    file: Path
    description: str
    runs: tuple[Run, ...]
    slurm: SlurmResources
    sha256: str  # of the file's bytes
    varying: tuple[str, ...]  # the config fields whose value differs between runs
    tune: TuneSpec | None = None  # a [tune] sweep: its search space and sampler
    overrides: tuple[str, ...] = ()  # the --set overrides applied to the file (apply_overrides)

    def __len__(self) -> int:
        return len(self.runs)


def load_sweep(path: str | Path, overrides: Iterable[str] = ()) -> Sweep:
    """Read, validate and expand a sweep file, with `overrides` (`--set base.epochs=50`:
    apply_overrides) applied to it first. Raises SweepError (naming the file, the place,
    the field and the value) for anything wrong; writes nothing."""
    path = Path(path)
    file = str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SweepError(f"{file}: no such sweep file") from None
    except OSError as e:
        raise SweepError(f"{file}: cannot read it ({e.strerror})") from None
    try:
        doc = tomllib.loads(data.decode("utf-8-sig"))  # a byte-order mark (some editors write one) is dropped
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise SweepError(f"{file}: not valid TOML: {e}") from None
    overrides = tuple(
        re.sub(r"\s*=\s*", "=", o.strip(), count=1) for o in overrides
    )  # base.epochs = 5 -> base.epochs=5
    apply_overrides(doc, overrides, file)

    for key in doc:
        if key not in TOP_LEVEL_KEYS:
            raise SweepError(
                f"{file}: unknown key {key!r}{suggest(key, TOP_LEVEL_KEYS)}; "
                f"a sweep file has {', '.join(TOP_LEVEL_KEYS)}"
            )
    name = doc.get("name")
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise SweepError(
            f"{file}: name = {name!r}: a sweep needs a name made of letters, digits, '.', '_' "
            "and '-' (it names the results folder)"
        )
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise SweepError(f"{file}: description = {description!r}: expected a string")
    base = doc.get("base", {})
    if not isinstance(base, dict):
        raise SweepError(f"{file}: base: expected a table [base], got {base!r}")
    _register_strategies(doc.get("strategies", []), file)
    tune = None
    if "tune" in doc:  # a search: the trials plan the runs
        tune = parse_tune(file, doc["tune"], base, doc.get("grid"))
        runs = tune.known_runs()  # the enqueued points', a full grid's; the trials plan the others
    else:
        runs = _expand(file, base, *_grids(doc, file))
    return Sweep(
        name=name,
        file=path,
        description=description,
        runs=tuple(runs),
        slurm=_slurm(doc.get("slurm", {}), file),
        sha256=hashlib.sha256(data).hexdigest(),
        varying=varying(runs),
        tune=tune,
        overrides=overrides,
    )


def _register_strategies(sources: Any, file: str) -> None:
    """The plug-ins the file names by "module:attribute", registered before its runs are resolved."""
    if not isinstance(sources, list) or not all(isinstance(s, str) for s in sources):
        raise SweepError(f'{file}: strategies = {sources!r}: expected a list of "module:attribute" strings')
    for i, source in enumerate(sources):
        try:
            schema.load_strategy(source)
        except schema.StrategyError as e:
            raise SweepError(f"{file}: strategies[{i}]: {e}") from None


def _grids(doc: dict, file: str) -> tuple[list[dict], list[str]]:
    """The grid tables ([grid], or several [[grid]]) and the names their errors give them."""
    if "grid" not in doc:
        raise SweepError(
            f"{file}: no [grid]: a sweep needs at least one axis (e.g. seeds = 5), "
            "or a [tune] section (a hyperparameter search)"
        )
    grids = doc["grid"]
    if isinstance(grids, dict):
        return [grids], ["grid"]
    if not isinstance(grids, list) or not all(isinstance(g, dict) for g in grids):
        raise SweepError(f"{file}: grid: expected a table [grid] or tables [[grid]], got {grids!r}")
    if not grids:
        raise SweepError(f"{file}: grid is empty: a sweep needs at least one axis (e.g. seeds = 5)")
    return grids, [f"grid[{i}]" for i in range(len(grids))]


# ----------------------------------------------------------------------------- overrides
OVERRIDE = re.compile(
    r"^(?P<path>[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?(?:\.[A-Za-z_][A-Za-z0-9_]*)*)=(?P<value>.*)$", re.S
)


def apply_overrides(doc: dict, overrides: Iterable[str], file: str) -> None:
    """Set `TABLE.KEY=VALUE` (Hydra's override grammar, on the sweep file's TOML) in `doc`:
    `base.epochs=50`, `grid.seeds=1`, `grid.delta=[0.1, 10]`, `slurm.partition=gpu`,
    `grid[1].seeds=2` for the second of several [[grid]] tables. The value is read as a TOML
    value (`gpu`, not valid TOML, is the string "gpu"); a table that is missing is made.
    The result is validated as the file is, with the same messages."""
    for text in overrides:
        m = OVERRIDE.match(text.strip())
        if m is None:
            raise SweepError(f"{file}: --set {text!r}: expected TABLE.KEY=VALUE, e.g. base.epochs=50")
        *tables, key = re.findall(r"[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?", m["path"])
        node = doc
        for part in tables:
            name, _, index = part.partition("[")
            node = node.setdefault(name, {})
            if index:
                i = int(index[:-1])
                if not isinstance(node, list) or i >= len(node):
                    raise SweepError(f"{file}: --set {text!r}: the file has no table {name}[{i}] ([[{name}]] #{i + 1})")
                node = node[i]
            elif isinstance(node, list):
                raise SweepError(
                    f"{file}: --set {text!r}: {name} is {len(node)} [[{name}]] tables: name one, {name}[0]."
                )
            if not isinstance(node, dict):
                raise SweepError(f"{file}: --set {text!r}: {part} is a value, not a table")
        if "[" in key:
            raise SweepError(f"{file}: --set {text!r}: an index goes on a table ([[grid]]), not on a key")
        node[key] = _toml_value(m["value"])


def _toml_value(text: str) -> Any:
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string, as in Hydra


# ----------------------------------------------------------------------------- expansion
def _axis_values(name: str, key: str, value: Any, where: str) -> list[Any]:
    """The values of one axis: a list, or a single value that fixes the field. `seeds = N`
    means seeds 0..N-1. For `hidden` (itself a list) an axis is a list of lists."""
    if key == "seeds" and _int(value):
        if value < 1:
            raise SweepError(f"{where} = {value}: a sweep needs at least one seed")
        return list(range(value))
    if not isinstance(value, list):
        return [value]
    if FIELD_TYPES.get(name) == "tuple[int, ...]" and not all(isinstance(v, list) for v in value):
        return [value]
    if not value:
        raise SweepError(f"{where} = []: an axis needs at least one value")
    return value


def _expand(file: str, base_table: dict, grids: list[dict], labels: list[str]) -> list[Run]:
    plugin = plugin_parameters(file, base_table, *grids)  # {parameter: its plug-in strategy}
    base = table_fields(base_table, "base", file, plugin)
    base_seeds = base.pop("seed", None)  # `seeds` in [base]: the seed axis of every grid
    base_values = {name: value for name, (_, _, value) in base.items()}
    preset_name = base_values.get("preset", "thesis")
    if not isinstance(preset_name, str) or preset_name not in PRESETS:
        raise SweepError(
            f"{file}: base.preset = {preset_name!r}: unknown preset"
            f"{suggest(str(preset_name), PRESETS)}; choose one of {', '.join(PRESETS)}"
        )
    for grid, label in zip(grids, labels):
        if not grid:
            raise SweepError(f"{file}: {label} is empty: give it at least one axis (e.g. seeds = 5)")
    all_axes = [table_fields(grid, label, file, plugin) for grid, label in zip(grids, labels)]
    try:  # the base alone must be valid, but for what the axes set
        resolve(base_values, {}, f"{file}: base", check_env=True)
    except SweepError as e:
        if not any(f"field {name!r}" in str(e) for axes in all_axes for name in axes):
            raise

    if base_seeds is not None:
        for axes in all_axes:
            axes.setdefault("seed", base_seeds)  # a grid's own seeds win
    _check_size(file, all_axes, labels)

    runs: dict[str, Run] = {}
    for axes, label in zip(all_axes, labels):
        names, value_lists = [], []
        for name, (place, key, value) in axes.items():
            checked: list[Any] = []
            for i, v in enumerate(_axis_values(name, key, value, f"{file}: {place}.{key}")):
                where = f"{file}: {place}.{key}" + (f"[{i}]" if isinstance(value, list) else "")
                # a plug-in's parameter is checked as a field of its strategy's runs
                owner = {"algorithm": plugin[name]} if name in plugin else {}
                v = check_value({**base_values, **owner}, name, v, where)
                if v in checked:
                    raise SweepError(f"{where} = {v!r}: the value appears twice in the axis")
                checked.append(v)
            names.append(name)
            value_lists.append(checked)
        for combo in itertools.product(*value_lists):
            point = dict(zip(names, combo))
            where = f"{file}: {label}, the run " + ", ".join(f"{k}={v!r}" for k, v in point.items())
            cfg = resolve(base_values, point, where)
            rid = run_id(cfg)
            runs.setdefault(rid, Run(rid, cfg))  # sub-grids may overlap: their union
    return list(runs.values())


def _check_size(file: str, all_axes: list[dict], labels: list[str]) -> None:
    """Refuse more than MAX_RUNS runs, counted from the axis lengths (a seed count is not listed)."""
    lengths = [
        [
            value if key == "seeds" and _int(value) else len(_axis_values(name, key, value, f"{file}: {place}.{key}"))
            for name, (place, key, value) in axes.items()
        ]
        for axes in all_axes
    ]
    sizes = [math.prod(ls) for ls in lengths]
    if sum(sizes) > MAX_RUNS:
        terms = (
            f"{labels[0]}: {' x '.join(map(str, lengths[0]))}"
            if len(sizes) == 1
            else " + ".join(f"{label}: {n:,}" for label, n in zip(labels, sizes))
        )
        raise SweepError(
            f"{file}: {terms} = {sum(sizes):,} runs, more than MAX_RUNS = {MAX_RUNS:,} in one sweep; "
            "split it into several sweeps"
        )
