"""Thin command-line front end: ``quadretarget <command> ...``.

Each command lives in the module of its pipeline stage, which provides
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when
their command runs, so ``quadretarget --help`` stays fast. Options are checked by the
parser (:mod:`quadretarget.checks` builds their types) before ``run`` is called.

Exit codes (:data:`EXIT_CODES`): 0 done; 2 bad input (one line ``quadretarget: error:
...`` on stderr, raised as :class:`~quadretarget.errors.QuadretargetError` or by the
parser); 130 interrupted (Ctrl-C, SIGINT); 143 terminated (SIGTERM, handled like
Ctrl-C: temporary outputs are removed, nothing half-written is left); 1 an internal
error (a bug: one line, the traceback with ``QUADRETARGET_DEBUG=1``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import NoReturn, Protocol, cast

from quadretarget import __version__
from quadretarget.errors import Interrupted, QuadretargetError

DESCRIPTION = ("Retarget RL locomotion policies from one quadruped onto another with"
               " HKD-MPC (kinodynamic model predictive control) and simulate the result.")
EXIT_CODES = {0: "done", 1: "internal error (a bug; QUADRETARGET_DEBUG=1 shows the traceback)",
              2: "bad input", 130: "interrupted (Ctrl-C)", 143: "terminated (SIGTERM)"}
DEBUG_ENV = "QUADRETARGET_DEBUG"

# command name -> (module providing add_arguments/run, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "robots": ("quadretarget.eval.robots",
               "list the robots and their key numbers; `robots check ROBOT` tests one"),
    "rollout": ("quadretarget.source.commands", "roll a trained policy out on its own robot"),
    "reference": (
        "quadretarget.reference.commands",
        "turn a roll-out into a reference for a target robot",
    ),
    "retarget": (
        "quadretarget.eval.commands",
        "run HKD-MPC on a target robot along a reference",
    ),
    "demo": (
        "quadretarget.eval.demo",
        "the packaged A1 trot policy retargeted onto the Mini Cheetah (MuJoCo), baseline beside",
    ),
    "reproduce": ("quadretarget.eval.reproduce", "reproduce the paper's simulation results"),
    "matrix": ("quadretarget.eval.matrix", "every source policy onto every target robot"),
    "sweep": ("quadretarget.eval.sweep", "many closed-loop runs (axes x perturbations) on Ray"),
    "bench": ("quadretarget.eval.bench", "benchmarks (bench solver, bench loop)"),
}


class CommandModule(Protocol):
    """What a command's module provides."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def run(self, args: argparse.Namespace) -> int | None: ...


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one-line :class:`QuadretargetError`s (exit 2)
    instead of argparse's usage block: ``--latency must be ... (see `quadretarget retarget
    --help`)``."""

    def error(self, message: str) -> NoReturn:
        # "argument --x: must be ..." -> "--x must be ..." (the library's wording)
        message = re.sub(r"^argument ([^:]+): ", r"\1 ", message)
        raise QuadretargetError(f"{message} (see `{self.prog} --help`)")


def _build_parser(
    argv: Sequence[str],
) -> tuple[argparse.ArgumentParser, CommandModule | None]:
    epilog = "exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items())
    parser = Parser(prog="quadretarget", description=DESCRIPTION, epilog=epilog)
    parser.add_argument("--version", action="version", version=f"quadretarget {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    module: CommandModule | None = None
    wanted = next((a for a in argv if not a.startswith("-")), None)
    for name, (mod_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=epilog)
        if name == wanted:
            module = cast(CommandModule, importlib.import_module(mod_name))
            module.add_arguments(p)
    return parser, module


def _on_signal(signum: int, frame: object) -> None:
    # a second signal must not cut the clean-up short: ignore both from now on
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


@contextmanager
def _signals_unwind() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` while the command runs (restored
    after; outside the main thread nothing is installed)."""
    previous = {}
    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            previous[s] = signal.signal(s, _on_signal)
    except ValueError:  # not the main thread
        pass
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _fail(message: str) -> None:
    print(f"quadretarget: error: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        with _signals_unwind():
            parser, module = _build_parser(argv)
            args = parser.parse_args(argv)
            if module is None:
                parser.print_help()
                return 0 if not argv else 2
            return int(module.run(args) or 0)
    except QuadretargetError as exc:
        _fail(" ".join(str(exc).split("\n")))
        return 2
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else int(signal.SIGINT)
        name = signal.Signals(signum).name
        print(f"quadretarget: interrupted ({name}); no output written", file=sys.stderr)
        return 128 + signum
    except Exception as exc:
        if os.environ.get(DEBUG_ENV):
            raise
        text = " ".join(str(exc).split()) or "no message"
        print(f"quadretarget: internal error: {type(exc).__name__}: {text[:300]}"
              f" (a bug; rerun with {DEBUG_ENV}=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
