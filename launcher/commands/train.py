"""Train one agent, one job of a sweep, into a run directory (agents.train): the preset's
config (--preset, default laptop) with the fields given as flags over it. Each flag's help
shows its value in the default preset and in the others. Started again on the same --out, a
run continues from its checkpoint; a finished run is never overwritten. Ctrl-C, SIGTERM or
SIGUSR2 stop it at the end of the epoch with a checkpoint (exit 3); a second Ctrl-C at once,
keeping the last one. Exit 0 finished, 1 failed (recorded in the run directory, with the
traceback), 2 bad input (nothing written), 3 stopped or out of disk space.

A plug-in strategy (docs/strategies.md) trains the same way: where --algorithm names one, its
parameters are flags too (--algorithm capped_oac --cap 0.1; `sweep train --algorithm capped_oac
--help` lists them). An installed plug-in is found by its name; one that is not installed is
named by its declaration, --strategy MODULE:ATTR, as a sweep file's `strategies = [...]` names it."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from agents import schema
from agents.config import (
    ENV_PRESETS,
    FIELD_TYPES,
    PRESETS,
    ConfigError,
    RunConfig,
    config_type,
    field_types,
    preset,
    run_id,
    suggest,
)

from . import error

DEFAULT_PRESET = "laptop"  # a sweep file's [base] without `preset` starts from thesis instead


def flag(name: str) -> str:
    """The flag of a RunConfig field: lambda_ -> --lambda, beta_ub -> --beta-ub."""
    return "--" + name.rstrip("_").replace("_", "-")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        choices=sorted(PRESETS),
        help=f"the preset the unset fields come from (default: {DEFAULT_PRESET}; a sweep file's [base] "
        "without `preset` starts from thesis)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="the run directory (default: results/train/RUN_ID); started again, it continues; "
        "not a folder of runs (a sweep folder, a results root)",
    )
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--strategy",
        metavar="MODULE:ATTR",
        action="append",
        default=[],
        dest="strategies",
        help="register a plug-in strategy by its declaration (an agents.schema.Strategy), as a sweep file's "
        "`strategies = [...]` does, with MODULE importable (PYTHONPATH); repeatable. An installed plug-in "
        "needs none. Where --algorithm names the plug-in, its parameters are flags too (docs/strategies.md)",
    )
    fields = p.add_argument_group(
        f"config fields (any RunConfig field; unset ones come from the preset, --preset {DEFAULT_PRESET} unless given)"
    )
    for f in dataclasses.fields(RunConfig):
        if f.name == "preset":
            continue
        fields.add_argument(flag(f.name), dest=f.name, help=default_help(f.name), **typed_flag(FIELD_TYPES[f.name]))


def typed_flag(kind: str) -> dict:
    """argparse's keywords for a field's flag of type `kind` (a RunConfig field's or a plug-in
    parameter's): parsed as typed on the command line, checked by config_from_args."""
    if kind == "bool":
        return dict(type=parse_bool, metavar="true|false", default=None)
    if kind == "tuple[int, ...]":
        return dict(type=int, nargs="+", metavar="N", default=None)
    return dict(type=str, metavar=kind.upper(), default=None)


# the dests of sweep train's own options: a plug-in's parameter may not take one
OWN_DESTS = ("preset", "out", "threads", "no_progress", "strategies")


def add_arguments_for(p: argparse.ArgumentParser, argv: list[str]) -> None:
    """The flags that depend on the command line (launcher.cli calls this after add_arguments):
    the plug-ins that --strategy names are registered, and where --algorithm names a plug-in
    (registered, or installed: agents.schema.find_strategy), its parameters become flags, typed by
    their defaults, with their descriptions and defaults in the help. A plug-in that cannot be
    loaded is argparse's usage error, naming it. An unknown --algorithm is left to the config's
    check (its did-you-mean), but where flags are unknown too (its parameters, maybe) argparse's
    error says that the algorithm is unknown, and how a plug-in not installed is named."""
    pre = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    pre.add_argument("--algorithm")
    pre.add_argument("--strategy", action="append", default=[])
    try:
        known, _ = pre.parse_known_args(argv)
    except argparse.ArgumentError:
        return  # (a flag without its value: the command's own parser says so)
    for source in known.strategy:
        try:
            schema.load_strategy(source)
        except schema.StrategyError as e:
            p.error(f"--strategy {source}: {e}")
    name = known.algorithm
    if name is None or name in schema.STRATEGIES:
        return
    try:
        found = schema.find_strategy(name)
    except schema.StrategyError as e:
        p.error(f"--algorithm {name}: {e}")
    if found is None:  # unknown: where flags are unknown too, they may be its parameters; say so
        extra = p.parse_known_args(argv)[1]
        if any(a.startswith("-") for a in extra):
            p.error(f"unrecognized arguments: {' '.join(extra)} (--algorithm {name}: {unknown_strategy(name)})")
        return
    if not found.parameters:
        return
    where = f", {found.source}" if found.source else ""
    group = p.add_argument_group(f"{found.name}'s parameters (the plug-in strategy {found.title}{where})")
    for param in found.parameters:
        kwargs = dict(
            dest=param.name, help=f"{param.description} (default: {_typed(param.default)})", **typed_flag(param.kind)
        )
        taken = param.name in OWN_DESTS
        if not taken:
            try:
                group.add_argument(flag(param.name), **kwargs)
            except argparse.ArgumentError:  # its flag is one of sweep train's own
                taken = True
        if taken:
            p.error(f"--algorithm {name}: its parameter {param.name!r} takes a flag of sweep train's own")


NOT_INSTALLED = "a plug-in strategy that is not installed is named by its declaration, --strategy MODULE:ATTR"


def unknown_strategy(name: str) -> str:
    """Why --algorithm `name` names no strategy: the choices, the closest one, and --strategy."""
    names = schema.strategy_names()
    return f"unknown algorithm; choose one of {', '.join(names)}{suggest(name, names)}; {NOT_INSTALLED}"


def default_help(name: str) -> str:
    """ "default: 1500 (--preset laptop; grid: 1000; thesis: 1000)": the field's value in the
    default preset, then in the others; one value where every preset has the same."""
    values = {p: _preset_value(p, name) for p in sorted(PRESETS)}
    if len(set(values.values())) == 1:
        return f"default: {values[DEFAULT_PRESET]}"
    others = "; ".join(f"{p}: {v}" for p, v in values.items() if p != DEFAULT_PRESET)
    return f"default: {values[DEFAULT_PRESET]} (--preset {DEFAULT_PRESET}; {others})"


def _preset_value(preset_name: str, name: str) -> str:
    """The field's value in the preset as typed on the command line, with the preset's
    per-environment values: "512, for ant and humanoid 4096"."""
    value = _typed(getattr(preset(preset_name), name))
    by_value: dict[str, list[str]] = {}
    for (p, env), values in sorted(ENV_PRESETS.items()):
        if p == preset_name and name in values and _typed(values[name]) != value:
            by_value.setdefault(_typed(values[name]), []).append(env)
    return value + "".join(f", for {' and '.join(envs)} {v}" for v, envs in by_value.items())


def _typed(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (tuple, list)):
        return " ".join(map(str, value))
    return str(value)


def parse_bool(s: str) -> bool:
    if s.lower() in ("true", "1", "yes"):
        return True
    if s.lower() in ("false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {s!r}")


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The preset's config with the fields given as flags over it, a plug-in's parameters among them
    (add_arguments_for), validated: ConfigError."""
    algorithm = getattr(args, "algorithm", None)
    types = field_types(config_type(algorithm)) if isinstance(algorithm, str) else FIELD_TYPES
    overrides = {}
    for name, kind in types.items():
        value = getattr(args, name, None)
        if value is None or name == "preset":
            continue
        if kind in ("int", "float"):
            try:
                value = int(value) if kind == "int" else float(value)
            except ValueError:
                raise ConfigError(f"{flag(name)}: expected {kind}, got {value!r}") from None
        overrides[name] = value
    env = overrides.pop("env", RunConfig.env)
    return preset(args.preset, env, **overrides)


def main(args: argparse.Namespace) -> int:
    from agents.rundir import NoSpaceLeft, RunDirError, out_dir
    from agents.train import train

    if args.threads is not None and args.threads < 1:
        return error("train", f"--threads {args.threads}: need at least one thread")
    try:
        cfg = config_from_args(args)
        run_dir = Path("results/train") / run_id(cfg) if args.out is None else out_dir(args.out)
    except (ConfigError, RunDirError) as e:
        return error("train", f"{e}; {NOT_INSTALLED}" if "unknown algorithm" in str(e) else e)
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    try:
        status = train(cfg, run_dir, progress=not args.no_progress)
    except (ConfigError, RunDirError, schema.RunFileError) as e:
        return error("train", e)
    except NoSpaceLeft as e:
        print(f"sweep train: {e}", file=sys.stderr)
        return 3
    except Exception as e:  # recorded in the run directory
        print(f"sweep train: run failed: {type(e).__name__}: {e} (see {run_dir / schema.TRACEBACK})", file=sys.stderr)
        return 1
    score = status.get("score")
    print(
        f"{run_dir}: {status['status']} at epoch {status['epoch']}"
        + (f", score {score:.2f} (mean of the last {schema.SCORE_LAST_EVALS} evaluations)" if score is not None else "")
    )
    return 0 if status["status"] == "finished" else 3
