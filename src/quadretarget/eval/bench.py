"""``quadretarget bench solver|loop``: the benchmarks, one subcommand each.

``bench solver`` times MPC replans (:mod:`quadretarget.mpc.bench`); ``bench loop`` the
closed loop part by part (:mod:`quadretarget.eval.loop_bench`).
"""

from __future__ import annotations

import argparse

from quadretarget.eval import loop_bench
from quadretarget.mpc import bench as solver_bench

BENCHES = {
    "solver": (solver_bench, "MPC replan timing (median / p90 / max ms per replan)"),
    "loop": (loop_bench, "closed-loop timing: real-time factor, ms per tick by part"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="what", metavar="WHAT", required=True)
    for name, (module, help_text) in BENCHES.items():
        module.add_arguments(sub.add_parser(name, help=help_text, description=help_text))


def run(args: argparse.Namespace) -> int:
    return int(BENCHES[args.what][0].run(args) or 0)
