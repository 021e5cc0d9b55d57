"""A sweep file's fields, shared by the grid (launcher.sweepfile) and the search
(launcher.tune.spec): the keys a table may write, one value checked where it is written, a
[base] plus a point resolved into a RunConfig, and the error that names the file, the
place, the field and the value. Nothing here imports torch."""

from __future__ import annotations

from typing import Any, NamedTuple

from agents.config import FIELD_TYPES, ConfigError, RunConfig, coerce, resolve_config, suggest
from agents.envs import check_env

ALIASES = {"lambda": "lambda_", "seeds": "seed"}  # what a sweep file may write -> the RunConfig field


class SweepError(ValueError):
    """A sweep file that cannot be expanded, or a results folder it cannot use."""


class Run(NamedTuple):
    """One planned run: its stable identity (agents.config.run_id) and resolved config."""

    run_id: str
    config: RunConfig


def table_fields(table: dict, place: str, file: str) -> dict[str, tuple[str, str, Any]]:
    """{RunConfig field: (place, key as written, value)}; an unknown key, or two keys that set
    one field (seed/seeds, lambda/lambda_), is an error."""
    out: dict[str, tuple[str, str, Any]] = {}
    valid = sorted(set(FIELD_TYPES) | set(ALIASES))
    for key, value in table.items():
        name = ALIASES.get(key, key)
        if name not in FIELD_TYPES:
            raise SweepError(f"{file}: {place}: unknown field {key!r}{suggest(key, valid)}")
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
        return coerce(name, value)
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
    first = runs[0].config.to_dict()
    dicts = [r.config.to_dict() for r in runs]
    return tuple(k for k in first if any(d[k] != first[k] for d in dicts))


def run_label(config: RunConfig, varying: tuple[str, ...]) -> str:
    """A run named by the fields its sweep varies, `algorithm=oac,delta=10,seed=0`: the name
    its live views give it (agents.live); the algorithm where nothing varies."""
    return ",".join(f"{name}={_label_value(getattr(config, name))}" for name in varying) or config.algorithm


def _label_value(value: Any) -> str:
    if isinstance(value, tuple):
        return "x".join(map(str, value))  # hidden = (64, 64) -> 64x64
    return f"{value:g}" if isinstance(value, float) else str(value)
