"""Thin command-line front end: ``quadretarget <command> ...``.

Each command lives in the module of its pipeline stage, which provides
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when
their command runs, so ``quadretarget --help`` stays fast. Bad input raises
:class:`quadretarget.errors.QuadretargetError`, printed here as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Protocol, cast

from quadretarget.errors import QuadretargetError

# command name -> (module providing add_arguments/run, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "robots": ("quadretarget.robots.commands", "list the robot models and their key numbers"),
    "rollout": ("quadretarget.source.commands", "roll a trained policy out on its own robot"),
    "reference": (
        "quadretarget.reference.commands",
        "turn a roll-out into a reference for a target robot",
    ),
    "retarget": (
        "quadretarget.eval.commands",
        "run HKD-MPC on a target robot along a reference",
    ),
    "demo": ("quadretarget.eval.demo", "built-in trot on the Mini Cheetah in MuJoCo"),
    "reproduce": ("quadretarget.eval.reproduce", "reproduce the paper's simulation results"),
    "bench": ("quadretarget.mpc.bench", "benchmarks (bench solver)"),
}


class CommandModule(Protocol):
    """What a command's module provides."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def run(self, args: argparse.Namespace) -> int | None: ...


def _build_parser(
    argv: Sequence[str],
) -> tuple[argparse.ArgumentParser, CommandModule | None]:
    parser = argparse.ArgumentParser(prog="quadretarget", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    module: CommandModule | None = None
    wanted = next((a for a in argv if not a.startswith("-")), None)
    for name, (mod_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:
            module = cast(CommandModule, importlib.import_module(mod_name))
            module.add_arguments(p)
    return parser, module


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser, module = _build_parser(argv)
        args = parser.parse_args(argv)
        if module is None:
            parser.print_help()
            return 0 if not argv else 2
        return int(module.run(args) or 0)
    except QuadretargetError as exc:
        print(f"quadretarget: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("quadretarget: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
