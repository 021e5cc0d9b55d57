"""A sweep file's fields, shared by the grid (launcher.sweepfile) and the search
(launcher.tunespec): the keys a table may write, one value checked where it is written, a
[base] plus a point resolved into a RunConfig, and the error that names the file, the
place, the field and the value. Nothing here imports torch."""

from __future__ import annotations

from typing import Any, NamedTuple

from agents import schema
from agents.config import (
    FIELD_TYPES,
    ConfigError,
    RunConfig,
    coerce,
    config_type,
    field_types,
    resolve_config,
    strategy,
    suggest,
)
from agents.envs import check_env

ALIASES = {"lambda": "lambda_", "seeds": "seed"}  # what a sweep file may write -> the RunConfig field


class SweepError(ValueError):
    """A sweep file that cannot be expanded, or a results folder it cannot use."""


class Run(NamedTuple):
    """One planned run: its stable identity (agents.config.run_id) and resolved config."""

    run_id: str
    config: RunConfig


def plugin_parameters(file: str, *tables: dict) -> dict[str, str]:
    """The parameters of the plug-in strategies the tables name (`algorithm`, a value or a list):
    {parameter: its strategy}, the keys the tables may write beside RunConfig's fields. A plug-in
    that fails to load is an error naming it, before anything is planned; an unknown name is left
    to the algorithm's own check (its did-you-mean)."""
    owners: dict[str, str] = {}
    for table in tables:
        names = table.get("algorithm", [])
        for name in names if isinstance(names, list) else [names]:
            if not isinstance(name, str) or name in schema.STRATEGIES:
                continue
            try:
                found = strategy(name)
            except ConfigError as e:
                if "unknown algorithm" in str(e):
                    continue
                raise SweepError(f"{file}: {e}") from None
            owners.update({p.name: found.name for p in found.parameters})
    return owners


def _unknown_strategies(table: dict) -> str:
    """Where a table names an unknown strategy, the unknown field may be its parameter: say so."""
    names = table.get("algorithm", [])
    unknown = [n for n in (names if isinstance(names, list) else [names]) if isinstance(n, str) and not _known(n)]
    return "".join(f"; and algorithm {n!r} is unknown{suggest(n, schema.strategy_names())}" for n in unknown)


def _known(name: str) -> bool:
    try:
        return schema.find_strategy(name) is not None
    except schema.StrategyError:
        return True  # found, but broken: plugin_parameters said so already


def table_fields(
    table: dict, place: str, file: str, plugin: dict[str, str] | None = None
) -> dict[str, tuple[str, str, Any]]:
    """{RunConfig field: (place, key as written, value)}; an unknown key, or two keys that set
    one field (seed/seeds, lambda/lambda_), is an error. `plugin`: the plug-in parameters the
    table may also write (plugin_parameters)."""
    out: dict[str, tuple[str, str, Any]] = {}
    known = set(FIELD_TYPES) | set(plugin or ())
    valid = sorted(known | set(ALIASES))
    for key, value in table.items():
        name = ALIASES.get(key, key)
        if name not in known:
            raise SweepError(f"{file}: {place}: unknown field {key!r}{suggest(key, valid)}{_unknown_strategies(table)}")
        if name in out:
            raise SweepError(f"{file}: {place}: {out[name][1]!r} and {key!r} both set the field {name!r}; keep one")
        out[name] = (place, key, value)
    return out


def check_value(base: dict[str, Any], name: str, value: Any, where: str) -> Any:
    """One axis value, checked on its own (type, range) so that its error names its place;
    returns it coerced. A value that is wrong only with other fields (batch_size >
    buffer_size) is left to the check of each run."""
    try:
        cfg = resolve(base, {name: value}, where, check_env=name == "env")
    except SweepError as e:
        if f"field {name!r}" in str(e) or "unknown environment" in str(e):
            raise
        algorithm = base.get("algorithm", "sac")
        return coerce(name, value, "", field_types(config_type(algorithm) if isinstance(algorithm, str) else RunConfig))
    return getattr(cfg, name)


def resolve(base: dict[str, Any], point: dict[str, Any], where: str, check_env: bool = False) -> RunConfig:
    """The preset's values (with its entries for this run's env), then [base], then the axis values
    (agents.config.resolve_config); with `check_env`, the env is checked too (agents.envs.check_env:
    a Gymnasium id is made once, without torch)."""
    try:
        cfg = resolve_config({**base, **point}, where=where)
    except ConfigError as e:
        raise SweepError(str(e)) from None
    if check_env:
        _check_env(cfg.env, where)
    return cfg


def _check_env(env: str, where: str) -> None:
    try:
        check_env(env)
    except ConfigError as e:
        raise SweepError(f"{where}: {e}") from None


def varying(runs: list[Run]) -> tuple[str, ...]:
    if len(runs) < 2:
        return ()
    dicts = [r.config.to_dict() for r in runs]
    names = dict.fromkeys(k for d in dicts for k in d if k != schema.PLUGIN_KEY)  # a plug-in's fields: its runs'
    return tuple(k for k in names if any(d.get(k) != dicts[0].get(k) for d in dicts))


def run_label(config: RunConfig, varying: tuple[str, ...]) -> str:
    """A run named by the fields its sweep varies, `algorithm=oac,delta=10,seed=0`: the name
    its live views give it (agents.live); the algorithm where nothing varies."""
    named = [name for name in varying if hasattr(config, name)]  # a plug-in's parameter: only on its runs
    return ",".join(f"{name}={_label_value(getattr(config, name))}" for name in named) or config.algorithm


def _label_value(value: Any) -> str:
    if isinstance(value, tuple):
        return "x".join(map(str, value))  # hidden = (64, 64) -> 64x64
    return f"{value:g}" if isinstance(value, float) else str(value)
