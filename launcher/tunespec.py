"""The [tune] section of a sweep file: a search space, a sampler, the trials and their seeds.

    [tune]
    sampler = "tpe"            # tpe (default) | grid | cmaes
    trials = 30                # trials the study runs (grid: default and at most the grid's size)
    seeds = 2                  # each trial's value: the mean score over these seeds (a count or a list)
    direction = "maximize"     # or "minimize"
    storage = "journal"        # results/<name>/study.journal (default), or an RDB URL
    sampler_seed = 0
    startup_trials = 10        # tpe, cmaes: random trials before the model (Optuna's defaults)
    enqueue = [{ delta = 10, beta_ub = 64 }]   # tpe, cmaes: the first trials' params (a known good point)
    pruner = "median"          # none (default) | median | successive_halving | hyperband | wilcoxon
    # or with Optuna's own arguments: pruner = { name = "median", n_startup_trials = 5, n_warmup_steps = 20 }

    [tune.space]
    delta = { low = 0.1, high = 1000, log = true }     # a float field: FloatDistribution
    beta_ub = { low = 0, high = 64 }
    n_mc = { choices = [32, 100] }                     # categorical (a bare list means the same)
    reptrick_steps = { low = 1, high = 4 }             # an int field: IntDistribution (step = 1)

A plug-in strategy's parameters (docs/strategies.md) are fields of its runs: where [base]'s
`algorithm` is the plug-in, [base], [tune.space] and `enqueue` write them as any field
(`cap = { low = 0.05, high = 0.5 }`, typed by the parameter's default), and a typo in one
gets the did-you-mean error a field gets. The plug-ins a search runs are recorded in its spec
(TuneSpec.plugins) as config.json records them, and a trial's config carries its record: a
worker process finds the plug-in again as a stored run's config does (agents.config.make_config).

With `sampler = "grid"` the space is a grid: lists of values, in [tune.space] or in the
sweep file's [grid] table (whose `seeds` are then the trials' seeds), and the study runs
every point of it (in a seeded random order), each point one trial.

The runs known before any trial (Sweep.runs): those of the enqueued points, and for a
grid searched in full (trials = its size) every run of the grid, the same runs (run ids) as
the grid sweep with the same [base] and [grid]. The others are planned by the trials.

A pruner stops a trial whose evaluations so far say it is not worth finishing (Optuna's
pruners: launcher.tune.worker). It is fed every evaluation return as it is written, at the
step that counts the trial's epochs over its seeds (trained one after the other): seed i's
epoch e is step i * epochs + e, so trials compare at the same seed and epoch. `median`
prunes a trial below the median of the others at the same step; `successive_halving` and
`hyperband` keep the best part of the trials at each rung of steps; `wilcoxon` pairs the
trial's evaluations with the best trial's at the same steps and prunes once they are lower
with significance (a paired test, fit for a value that is a mean over seeds). The arguments
are Optuna's (PRUNER_OPTIONS); hyperband's max_resource defaults to a whole trial's steps.

Everything is checked here, before anything runs: unknown keys (with the closest match),
types, low < high, log with low > 0, every bound and choice through the RunConfig rules
(with the [base] it joins), every corner of the space as a whole run config, trials >= 1.
Errors name the file and the place (`tune.space.delta.low`). Imports no optuna and no torch.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

from agents import schema
from agents.config import FIELD_TYPES, PRESETS, RunConfig, config_type, field_types, run_id, suggest

from .fields import Run, SweepError, check_value, plugin_parameters, resolve, table_fields

SAMPLERS = ("tpe", "grid", "cmaes")
DIRECTIONS = ("maximize", "minimize")
TUNE_KEYS = (
    "sampler",
    "trials",
    "seeds",
    "direction",
    "storage",
    "sampler_seed",
    "startup_trials",
    "enqueue",
    "pruner",
    "space",
)
PARAM_KEYS = ("low", "high", "log", "step", "choices")
JOURNAL = "journal"
MAX_CORNERS = 4096  # combinations of the space's bounds checked as whole run configs
NO_PRUNER = "none"
# Optuna's pruners by their [tune] name, with the arguments a sweep file may give each:
# (kind, least value); kind "int", "float", or "int|auto" (an integer or the string "auto")
PRUNER_OPTIONS: dict[str, dict[str, tuple[str, float]]] = {
    NO_PRUNER: {},
    "median": {"n_startup_trials": ("int", 0), "n_warmup_steps": ("int", 0), "interval_steps": ("int", 1),
               "n_min_trials": ("int", 1)},
    "successive_halving": {"min_resource": ("int|auto", 1), "reduction_factor": ("int", 2),
                           "min_early_stopping_rate": ("int", 0), "bootstrap_count": ("int", 0)},
    "hyperband": {"min_resource": ("int", 1), "max_resource": ("int|auto", 1), "reduction_factor": ("int", 2),
                  "bootstrap_count": ("int", 0)},
    "wilcoxon": {"p_threshold": ("float", 0.0), "n_startup_steps": ("int", 0)},
}  # fmt: skip
PRUNERS = tuple(PRUNER_OPTIONS)


@dataclass(frozen=True)
class Param:
    """One dimension of the search space, named by its RunConfig field."""

    name: str  # the RunConfig field (lambda_ for `lambda`)
    key: str  # as the file writes it
    kind: str  # "float" | "int" | "categorical"
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple[Any, ...] | None = None

    def distribution(self):
        from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

        if self.kind == "categorical":
            return CategoricalDistribution(list(self.choices))
        if self.kind == "int":
            return IntDistribution(int(self.low), int(self.high), log=self.log, step=int(self.step or 1))
        return FloatDistribution(float(self.low), float(self.high), log=self.log, step=self.step)

    def describe(self) -> str:
        if self.kind == "categorical":
            return f"{self.name} in {{{', '.join(map(repr, self.choices))}}}"
        scale = "log-uniform" if self.log else "uniform"
        step = f", step {self.step}" if self.step else ""
        return f"{self.name} {self.kind} {scale} in [{self.low}, {self.high}]{step}"


@dataclass(frozen=True)
class TuneSpec:
    """A validated [tune] section, with the [base] its trials' configs start from."""

    file: str
    sampler: str
    trials: int
    seeds: tuple[int, ...]
    direction: str
    storage: str  # JOURNAL or an RDB URL
    sampler_seed: int
    startup_trials: int | None
    params: tuple[Param, ...]
    base: tuple[tuple[str, Any], ...]  # [base] as (field, value) pairs
    enqueue: tuple[tuple[tuple[str, Any], ...], ...] = ()  # the first trials' params
    pruner: str = NO_PRUNER  # one of PRUNERS
    pruner_options: tuple[tuple[str, Any], ...] = ()  # its arguments as the file gives them
    # the plug-in strategies its trials may run, (name, its record as JSON: Strategy.describe, what
    # config.json records under schema.PLUGIN_KEY); `config` hands a trial's run its plug-in's record
    plugins: tuple[tuple[str, str], ...] = ()

    @property
    def points(self) -> list[dict[str, Any]]:
        """The enqueued points, as params dicts."""
        return [dict(p) for p in self.enqueue]

    def known_runs(self) -> list[Run]:
        """The runs planned before any trial: the enqueued points', and a full grid's."""
        points = self.points
        if self.sampler == "grid" and self.trials == self.grid_size:
            points = [dict(zip(self.names, combo)) for combo in itertools.product(*(p.choices for p in self.params))]
        runs: dict[str, Run] = {}
        for point in points:
            for r in self.runs(point):
                runs.setdefault(r.run_id, r)
        return list(runs.values())

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def grid_size(self) -> int | None:
        if self.sampler != "grid":
            return None
        return math.prod(len(p.choices) for p in self.params)

    def distributions(self) -> dict:
        return {p.name: p.distribution() for p in self.params}

    def config(self, params: dict[str, Any], seed: int, where: str = "") -> RunConfig:
        """The run config of one seed of a trial: preset, [base], the trial's params, the seed."""
        point = {**params, "seed": seed}
        record = dict(self.plugins).get(point.get("algorithm", dict(self.base).get("algorithm")))
        if record is not None:  # found again where the plug-in is not registered (a worker process)
            point[schema.PLUGIN_KEY] = json.loads(record)
        return resolve(dict(self.base), point, where or f"{self.file}: the trial {_point(params)}")

    def runs(self, params: dict[str, Any]) -> list[Run]:
        out = []
        for seed in self.seeds:
            cfg = self.config(params, seed)
            out.append(Run(run_id(cfg), cfg))
        return out

    @property
    def trial_steps(self) -> int:
        """A whole trial's pruner steps: its runs' epochs over its seeds (module docstring;
        with a pruner, epochs is never in the space, so one corner's runs tell)."""
        corner = {p.name: p.choices[0] if p.kind == "categorical" else p.low for p in self.params}
        return len(self.seeds) * self.config(corner, self.seeds[0]).epochs

    def describe(self) -> str:
        seeds = f"seeds {list(self.seeds)}" if len(self.seeds) > 1 else f"seed {self.seeds[0]}"
        pruner = "" if self.pruner == NO_PRUNER else f", {self.pruner} pruner"
        return f"{self.sampler} sampler{pruner}, {self.trials} trials, {self.direction} the mean score over {seeds}"


def _point(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in params.items())


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# ----------------------------------------------------------------------------- parsing
def parse_tune(file: str, table: Any, base_table: dict, grid: Any) -> TuneSpec:
    """Validate a sweep file's [tune] table (and its [base], and a [grid] that is the grid
    sampler's space); raises SweepError naming the file and the place."""
    if not isinstance(table, dict):
        raise SweepError(f"{file}: tune: expected a table [tune], got {table!r}")
    for key in table:
        if key == "seed":
            raise SweepError(
                f"{file}: tune: unknown key 'seed': write sampler_seed for the sampler's seed, "
                "or seeds for the seeds each trial averages over"
            )
        if key not in TUNE_KEYS:
            raise SweepError(
                f"{file}: tune: unknown key {key!r}{suggest(key, TUNE_KEYS)}; [tune] has {', '.join(TUNE_KEYS)}"
            )
    sampler = table.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise SweepError(
            f"{file}: tune.sampler = {sampler!r}: unknown sampler"
            f"{suggest(str(sampler), SAMPLERS)}; choose one of {', '.join(SAMPLERS)}"
        )
    direction = table.get("direction", "maximize")
    if direction not in DIRECTIONS:
        raise SweepError(
            f'{file}: tune.direction = {direction!r}: expected "maximize" or "minimize"'
            f"{suggest(str(direction), DIRECTIONS)}"
        )
    storage = table.get("storage", JOURNAL)
    if not isinstance(storage, str) or not (storage == JOURNAL or "://" in storage):
        raise SweepError(
            f'{file}: tune.storage = {storage!r}: expected "journal" (the study in '
            "results/<name>/study.journal) or an RDB URL (postgresql://..., mysql://..., sqlite:///...)"
        )
    sampler_seed = table.get("sampler_seed", 0)
    if not _int(sampler_seed) or sampler_seed < 0:
        raise SweepError(f"{file}: tune.sampler_seed = {sampler_seed!r}: expected an integer >= 0")
    startup = table.get("startup_trials")
    if startup is not None:
        if sampler == "grid":
            raise SweepError(f"{file}: tune.startup_trials: only for the tpe and cmaes samplers, not the grid")
        if not _int(startup) or startup < 0:
            raise SweepError(f"{file}: tune.startup_trials = {startup!r}: expected an integer >= 0")

    plugin = plugin_parameters(file, base_table)  # {parameter: its plug-in}: keys [base] may write
    base = table_fields(base_table, "base", file, plugin)
    if "seed" in base:
        raise SweepError(
            f"{file}: base: {base['seed'][1]!r}: the seeds of a tune sweep are [tune] seeds "
            "(each trial's value is the mean over them); move it there"
        )
    base_values = {name: value for name, (_, _, value) in base.items()}
    preset_name = base_values.get("preset", "thesis")
    if not isinstance(preset_name, str) or preset_name not in PRESETS:
        raise SweepError(
            f"{file}: base.preset = {preset_name!r}: unknown preset"
            f"{suggest(str(preset_name), PRESETS)}; choose one of {', '.join(PRESETS)}"
        )

    space, space_place, grid_seeds = _space_table(file, sampler, table.get("space"), grid)
    plugin = {**plugin, **plugin_parameters(file, space)}  # and the space (its `algorithm` values')
    fields = table_fields(space, space_place, file, plugin)
    if "seed" in fields:
        raise SweepError(
            f"{file}: {space_place}: {fields['seed'][1]!r}: the seeds are not a parameter of the "
            "search; each trial runs every seed of [tune] seeds"
        )
    try:  # the base alone must be valid, but for what the space sets
        resolve(base_values, {}, f"{file}: base", check_env=True)
    except SweepError as e:
        if not any(f"field {name!r}" in str(e) for name in fields):
            raise
    kinds = {**FIELD_TYPES, **{name: field_types(config_type(owner))[name] for name, owner in plugin.items()}}
    params = tuple(
        _param(file, space_place, name, key, value, sampler, base_values, kinds[name])
        for name, (_, key, value) in fields.items()
    )
    if not params:
        raise SweepError(
            f"{file}: {space_place} is empty: give at least one parameter to search "
            "(e.g. delta = {{ low = 0.1, high = 1000, log = true }})"
        )

    if "seeds" in table and grid_seeds is not None:
        raise SweepError(f"{file}: tune.seeds and grid.seeds both set the trials' seeds; keep one")
    seeds = _seeds(
        file,
        "grid.seeds" if grid_seeds is not None else "tune.seeds",
        grid_seeds if grid_seeds is not None else table.get("seeds", 1),
        base_values,
    )

    grid_size = math.prod(len(p.choices) for p in params) if sampler == "grid" else None
    trials = table.get("trials", grid_size)
    if trials is None:
        raise SweepError(f"{file}: tune.trials: missing; how many trials the study runs (e.g. trials = 30)")
    if not _int(trials) or trials < 1:
        raise SweepError(f"{file}: tune.trials = {trials!r}: expected an integer >= 1")
    if grid_size is not None and trials > grid_size:
        raise SweepError(
            f"{file}: tune.trials = {trials}: the grid has only {grid_size} points (each point is one trial)"
        )
    enqueue = _enqueue(file, table.get("enqueue"), sampler, params, base_values, trials, plugin)
    pruner, pruner_options = _pruner(file, table.get("pruner", NO_PRUNER), params)
    spec = TuneSpec(
        file=file,
        sampler=sampler,
        trials=trials,
        seeds=seeds,
        direction=direction,
        storage=storage,
        sampler_seed=sampler_seed,
        startup_trials=startup,
        params=params,
        base=tuple(base_values.items()),
        enqueue=enqueue,
        pruner=pruner,
        pruner_options=pruner_options,
        plugins=_plugins(base_values, params),
    )
    _check_corners(spec, space_place)
    for i, point in enumerate(spec.points):
        spec.config(point, spec.seeds[0], where=f"{file}: tune.enqueue[{i}]: the trial {_point(point)}")
    return spec


def _plugins(base: dict, params: tuple[Param, ...]) -> tuple[tuple[str, str], ...]:
    """The plug-in strategies (name, record as JSON) that [base]'s algorithm and the space's choices
    name (validated by then: each is found)."""
    names = [base.get("algorithm", "sac")] + [c for p in params if p.name == "algorithm" for c in p.choices]
    out = []
    for name in dict.fromkeys(n for n in names if isinstance(n, str) and n not in schema.STRATEGIES):
        try:
            found = schema.find_strategy(name)
        except schema.StrategyError:  # named by the check of its runs
            continue
        if found is not None:
            out.append((found.name, json.dumps(found.describe(), sort_keys=True)))
    return tuple(out)


def _pruner(file: str, value: Any, params: tuple[Param, ...]) -> tuple[str, tuple[tuple[str, Any], ...]]:
    """tune.pruner: a name, or a table { name = ..., <Optuna's arguments> }."""
    where = f"{file}: tune.pruner"
    if isinstance(value, dict):
        options = dict(value)
        if "name" not in options:
            raise SweepError(f'{where}: no name: which pruner ({", ".join(PRUNERS)}), e.g. {{ name = "median" }}')
        name = options.pop("name")
        where_name = f"{where}.name"
    else:
        name, options, where_name = value, {}, where
    if name not in PRUNERS:
        raise SweepError(
            f"{where_name} = {name!r}: unknown pruner{suggest(str(name), PRUNERS)}; choose one of {', '.join(PRUNERS)}"
        )
    allowed = PRUNER_OPTIONS[name]
    for key, v in options.items():
        if key not in allowed:
            known = f"the {name} pruner takes {', '.join(allowed)}" if allowed else f"{name!r} takes no arguments"
            raise SweepError(f"{where}.{key}: unknown argument{suggest(key, tuple(allowed))}; {known}")
        kind, least = allowed[key]
        if kind == "int|auto" and v == "auto":
            continue
        ok = _int(v) if kind.startswith("int") else _number(v) and math.isfinite(v)
        if not ok or v < least or (key == "p_threshold" and v > 1):
            expected = {"int": "an integer", "int|auto": 'an integer or "auto"', "float": "a number"}[kind]
            bound = "between 0 and 1" if key == "p_threshold" else f">= {least:g}"
            raise SweepError(f"{where}.{key} = {v!r}: expected {expected} {bound}")
    if name != NO_PRUNER and any(p.name == "epochs" for p in params):
        raise SweepError(
            f"{where} = {name!r} with epochs in the space: a pruner compares trials at the same epochs; "
            "set epochs in [base]"
        )
    return name, tuple(options.items())


def _enqueue(
    file: str, value: Any, sampler: str, params: tuple[Param, ...], base: dict, trials: int, plugin: dict[str, str]
) -> tuple[tuple[tuple[str, Any], ...], ...]:
    if value is None:
        return ()
    if sampler == "grid":
        raise SweepError(
            f"{file}: tune.enqueue: the grid sampler runs every point of its grid; enqueue is for "
            "the tpe and cmaes samplers"
        )
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise SweepError(
            f"{file}: tune.enqueue = {value!r}: expected a list of tables, e.g. [{{ delta = 10, beta_ub = 64 }}]"
        )
    if len(value) > trials:
        raise SweepError(f"{file}: tune.enqueue: {len(value)} points but tune.trials = {trials}")
    by_name = {p.name: p for p in params}
    out: list[tuple[tuple[str, Any], ...]] = []
    for i, point in enumerate(value):
        place = f"tune.enqueue[{i}]"
        fields = table_fields(point, place, file, plugin)
        missing = [p.key for p in params if p.name not in fields]
        if missing:
            raise SweepError(
                f"{file}: {place}: no value for {', '.join(map(repr, missing))}: an enqueued point "
                "gives every parameter of the space"
            )
        values = {}
        for name, (_, key, v) in fields.items():
            where = f"{file}: {place}.{key}"
            if name not in by_name:
                raise SweepError(
                    f"{where}: {key!r} is not a parameter of the space ({', '.join(p.key for p in params)})"
                )
            values[name] = _in_space(where, by_name[name], v, base)
        item = tuple((p.name, values[p.name]) for p in params)
        if item in out:
            raise SweepError(f"{file}: {place}: the same point as tune.enqueue[{out.index(item)}]")
        out.append(item)
    return tuple(out)


def _in_space(where: str, p: Param, v: Any, base: dict) -> Any:
    if p.kind == "categorical":
        if not isinstance(v, (str, int, float, bool)):
            raise SweepError(f"{where} = {v!r}: expected one of {list(p.choices)}")
        v = check_value(base, p.name, v, where)
        if v not in p.choices:
            raise SweepError(f"{where} = {v!r}: not one of the choices {list(p.choices)}")
        return v
    if (p.kind == "int" and not _int(v)) or not _number(v):
        raise SweepError(f"{where} = {v!r}: expected {'an integer' if p.kind == 'int' else 'a number'}")
    v = check_value(base, p.name, v, where)
    if not p.low <= v <= p.high:
        raise SweepError(f"{where} = {v!r}: outside the range [{p.low}, {p.high}]")
    if p.step:
        n = (v - p.low) / p.step
        if abs(n - round(n)) > 1e-9 * max(1.0, abs(n)):
            raise SweepError(f"{where} = {v!r}: not on the step {p.step} from {p.low}")
    return v


def _space_table(file: str, sampler: str, space: Any, grid: Any) -> tuple[dict, str, Any]:
    """The space's table, its place in the file, and the seeds of a [grid] used as the space."""
    if space is not None and not isinstance(space, dict):
        raise SweepError(f"{file}: tune.space: expected a table [tune.space], got {space!r}")
    if grid is None:
        if space is None:
            raise SweepError(
                f"{file}: no [tune.space]: give the parameters to search, e.g. "
                "delta = { low = 0.1, high = 1000, log = true }" + (" (or a [grid] table)" if sampler == "grid" else "")
            )
        return space, "tune.space", None
    if sampler != "grid":
        raise SweepError(
            f"{file}: [grid] in a tune sweep is the space of the grid sampler; with sampler = "
            f'{sampler!r} give the space in [tune.space] (or set sampler = "grid")'
        )
    if space is not None:
        raise SweepError(f"{file}: [grid] and [tune.space] both give the grid; keep one")
    if not isinstance(grid, dict):
        raise SweepError(f"{file}: grid: the grid sampler searches one product: a single [grid] table, not [[grid]]")
    grid = dict(grid)
    seeds = None
    for key in ("seeds", "seed"):
        if key in grid:
            if seeds is not None:
                raise SweepError(f"{file}: grid: 'seeds' and 'seed' both set the field 'seed'; keep one")
            seeds = grid.pop(key)
    return grid, "grid", seeds


def _seeds(file: str, place: str, value: Any, base_values: dict) -> tuple[int, ...]:
    if _int(value):
        if value < 1:
            raise SweepError(f"{file}: {place} = {value}: each trial needs at least one seed")
        return tuple(range(value))
    if not isinstance(value, list) or not value:
        raise SweepError(f"{file}: {place} = {value!r}: expected a count (seeds 0..N-1) or a list of seeds")
    out: list[int] = []
    for i, v in enumerate(value):
        v = check_value(base_values, "seed", v, f"{file}: {place}[{i}]")
        if v in out:
            raise SweepError(f"{file}: {place}[{i}] = {v!r}: the seed appears twice")
        out.append(v)
    return tuple(out)


def _param(file: str, place: str, name: str, key: str, value: Any, sampler: str, base: dict, kind: str) -> Param:
    """One dimension of the space; `kind`: the field's type (a plug-in's parameter: its default's)."""
    where = f"{file}: {place}.{key}"
    if kind == "tuple[int, ...]":
        raise SweepError(f"{where}: the field {name!r} is a list and cannot be searched; set it in [base]")
    if sampler == "grid":
        values = value if isinstance(value, list) else [value]
        if isinstance(value, dict):
            raise SweepError(
                f"{where} = {value!r}: the grid sampler's space is lists of values (e.g. {key} = [0.1, 1, 10])"
            )
        return Param(
            name, key, "categorical", choices=_choices(where, name, values, base, bool(isinstance(value, list)))
        )
    if isinstance(value, list):
        return Param(name, key, "categorical", choices=_choices(where, name, value, base, True))
    if not isinstance(value, dict):
        raise SweepError(
            f"{where} = {value!r}: expected a range {{ low = ..., high = ... }} or choices "
            "[...]; a fixed value belongs in [base]"
        )
    for k in value:
        if k not in PARAM_KEYS:
            raise SweepError(
                f"{where}: unknown key {k!r}{suggest(k, PARAM_KEYS)}; a parameter has "
                f"low, high (and log, step) or choices"
            )
    if "choices" in value:
        extra = [k for k in value if k != "choices"]
        if extra:
            raise SweepError(f"{where}: choices and {', '.join(extra)}: give either choices or a range low, high")
        if not isinstance(value["choices"], list):
            raise SweepError(f"{where}.choices = {value['choices']!r}: expected a list of values")
        return Param(name, key, "categorical", choices=_choices(f"{where}.choices", name, value["choices"], base, True))
    if kind not in ("int", "float"):
        raise SweepError(f"{where}: the field {name!r} is a {kind}: search it by choices = [...], not a range")
    for k in ("low", "high"):
        if k not in value:
            raise SweepError(f"{where}: no {k}: a range needs low and high (or give choices = [...])")
    low, high = value["low"], value["high"]
    for k, v in (("low", low), ("high", high)):
        if kind == "int" and not _int(v):
            raise SweepError(f"{where}.{k} = {v!r}: the field {name!r} is an int: expected an integer")
        if not _number(v) or math.isnan(v) or math.isinf(v):
            raise SweepError(f"{where}.{k} = {v!r}: expected a finite number")
    log = value.get("log", False)
    if not isinstance(log, bool):
        raise SweepError(f"{where}.log = {log!r}: expected true or false")
    if not low < high:
        raise SweepError(f"{where}: low = {low!r} must be below high = {high!r} (a fixed value belongs in [base])")
    if log and low <= 0:
        raise SweepError(f"{where}.low = {low!r}: a log range needs low > 0")
    step = value.get("step")
    if step is not None:
        if log:
            raise SweepError(f"{where}: log and step together are not supported; keep one")
        if (kind == "int" and not _int(step)) or not _number(step) or not step > 0:
            raise SweepError(f"{where}.step = {step!r}: expected a positive {'integer' if kind == 'int' else 'number'}")
        n = (high - low) / step
        if abs(n - round(n)) > 1e-9 * max(1.0, abs(n)):
            raise SweepError(f"{where}: high - low = {high - low!r} is not a multiple of step = {step!r}")
    low = check_value(base, name, low, f"{where}.low")
    high = check_value(base, name, high, f"{where}.high")
    return Param(name, key, kind, low=low, high=high, log=log, step=step)


def _choices(where: str, name: str, values: list, base: dict, indexed: bool) -> tuple[Any, ...]:
    if not values:
        raise SweepError(f"{where} = []: give at least one value")
    out: list[Any] = []
    for i, v in enumerate(values):
        place = f"{where}[{i}]" if indexed else where
        if not isinstance(v, (str, int, float, bool)):
            raise SweepError(f"{place} = {v!r}: expected a number, string or boolean")
        v = check_value(base, name, v, place)
        if v in out:
            raise SweepError(f"{place} = {v!r}: the value appears twice")
        out.append(v)
    return tuple(out)


def _check_corners(spec: TuneSpec, place: str) -> None:
    """Every combination of the space's bounds (and choices), with the first seed, must be a
    valid run: a rule that joins fields (batch_size <= buffer_size) fails here, not in a trial."""
    ends = [list(p.choices) if p.kind == "categorical" else [p.low, p.high] for p in spec.params]
    if math.prod(len(e) for e in ends) > MAX_CORNERS:
        return
    for combo in itertools.product(*ends):
        point = dict(zip(spec.names, combo))
        spec.config(point, spec.seeds[0], where=f"{spec.file}: {place}: the trial {_point(point)}")
