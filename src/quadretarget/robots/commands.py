"""``quadretarget robots [--json] [NAME ...]``: the registry's key numbers."""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("names", nargs="*", metavar="NAME", help="robots to show (default all)")
    parser.add_argument("--json", action="store_true", help="print JSON (a list of robots)")


def run(args: argparse.Namespace) -> int:
    from quadretarget.robots import get_robot, robot_names

    robots = [get_robot(n) for n in (args.names or robot_names())]
    rows = [r.summary() for r in robots]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'robot':14s} {'mass kg':>8s} {'height m':>9s} {'thigh m':>8s} {'calf m':>7s}"
          f" {'abad m':>7s} {'torque N m (abad hip knee)':>28s}")
    for r in rows:
        ll = r["link_lengths"]
        tl = " / ".join(f"{t:g}" for t in r["torque_limits"])
        print(f"{r['name']:14s} {r['total_mass']:8.3f} {r['nominal_height']:9.3f}"
              f" {ll['thigh']:8.3f} {ll['calf']:7.3f} {ll['abad']:7.3f} {tl:>28s}")
    return 0
