"""The `sweep` command. Each subcommand is the module launcher.commands.<name>, which exposes
`add_arguments(parser)` and `main(args) -> int`, and may expose `add_arguments_for(parser, argv)`:
the flags that depend on its command line (`sweep train`: a plug-in strategy's parameters, where
--algorithm names one); only the chosen one is imported, so `sweep --help` and the light
commands start fast."""

from __future__ import annotations

import argparse
import importlib
import sys

PACKAGE = "launcher.commands"  # the module of command NAME is PACKAGE.NAME

# name: one-line help
COMMANDS: dict[str, str] = {
    "toy": "the 1-D toy example: OAC, NGOAC and OAC-RepTrick across delta (Figures 3.1, 4.1-4.4, 5.1)",
    "train": "train one agent (one job of a sweep) into a run directory",
    "report": "tables and figures of a sweep's results folder (or of results/thesis)",
    "reproduction": "rebuild REPRODUCTION.md (claims C1 to C5) from the committed study",
    "pruning": "rebuild PRUNING.md (what pruning saves on a real search) from the committed pruning study",
    "notebook": "rebuild the analysis notebook with its outputs, on the committed reproduction study",
    "plan": "show the runs a sweep file expands to; launches nothing",
    "run": "run a sweep file's runs that are not finished, locally or on SLURM",
    "status": "finished / running / pending / failed / damaged runs of a sweep, and its jobs",
    "cancel": "stop a sweep's local workers or SLURM jobs, keeping their checkpoints",
    "adopt": "restore a sweep folder's lost or unreadable sweep.json, keeping its runs",
    "tune": "search a sweep file's [tune] space with Optuna (TPE, grid, CMA-ES), locally or on SLURM",
    "video": "render a finished run's agent (its evaluation or exploration policy) to an MP4",
}

DESCRIPTION = """\
An experiment platform for optimistic exploration in RL: SAC whose exploration policy
maximizes an upper confidence bound of its critics, by OAC's mean shift, NGOAC's
natural-gradient step or OAC-RepTrick's SGD step.

Run `sweep COMMAND --help` for the options of a command. Every command exits 0 when done,
1 when runs failed or nothing could be read, 2 on bad input (nothing is started), 3 when
stopped (Ctrl-C, SIGTERM, a full disk: the same command continues), 130 when a Ctrl-C
interrupts a command where it is no clean stop (docs/commands.md, "Exit status")."""


def _top_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sweep", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, text in COMMANDS.items():
        sub.add_parser(name, help=text)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        parser = _top_parser()
        if not argv:
            parser.print_help()
            return 2
        parser.parse_args(argv)  # prints the usage error for an unknown command, or --help
        return 2
    name, rest = argv[0], argv[1:]
    module = importlib.import_module(f"{PACKAGE}.{name}")
    parser = argparse.ArgumentParser(
        prog=f"sweep {name}",
        description=module.__doc__ or COMMANDS[name],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    module.add_arguments(parser)
    if hasattr(module, "add_arguments_for"):
        module.add_arguments_for(parser, rest)
    args = parser.parse_args(rest)
    try:
        return int(module.main(args) or 0)
    except KeyboardInterrupt:  # what stopping saves, each command's own handling has saved
        print(f"sweep {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
