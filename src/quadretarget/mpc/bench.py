"""``quadretarget bench solver``: time MPC replans as the closed loop makes them.

A sequence of replans along a trot horizon: the built-in gait (0.5 m/s) by default, or
``--reference FILE_OR_DIR``. Each replan is 22 ms after the previous one (2 nodes of
11 ms), warm-started by shifting, with the run-time budget of the preset (3 outer x 1
inner iterations); the next "measurement" is the plan's own predicted state 2 nodes
ahead, so the sequence is closed on itself and needs no simulator. The first (cold,
long) solve is reported apart. Times are wall-clock per replan, everything included
(cutting the horizon from the reference, warm start, solve, building the Plan).
``--leg-gap both`` times every node count with the legs' distance constraint and without
it, two MPCs whose replans alternate in the same process (what the constraint costs,
measured side by side under the same load).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from typing import Any

import numpy as np

from quadretarget.checks import check_number, input_path, number
from quadretarget.errors import QuadretargetError

START_TIME = 2.0  # s, inside the built-in gait's steady trot (after stand and ramp)
REPLAN_NODES = 2
MAX_REPLANS = 100_000
MAX_NODES = 1000  # horizon nodes (11 s at 11 ms)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default="mini_cheetah", help="target robot (registry name)")
    parser.add_argument("--reference", default=None, type=input_path(),
                        help="reference .npz or directory (default: built-in trot 0.5 m/s)")
    parser.add_argument("--nodes", nargs="+", default=None, metavar="N",
                        help="horizon nodes, one or several (e.g. 21 42 84 or 21,42,84), "
                             "measured one after the other in this process (preset: 42)")
    parser.add_argument("--replans", type=number(1, MAX_REPLANS, integer=True), default=200,
                        help=f"number of timed replans (1 to {MAX_REPLANS})")
    parser.add_argument("--preset", default="mpc_default", help="MPC preset name or YAML path")
    parser.add_argument("--start", type=number(0, 3600, unit="s"), default=None,
                        help="time of the first solve, s (default 2.0, or 0.5 with --reference)")
    parser.add_argument("--leg-gap", choices=("preset", "on", "off", "both"), default="preset",
                        help="the legs' distance constraint in the MPC: as the preset has it"
                        " (default), on, off, or both (each node count timed with and without"
                        " it, the two MPCs' replans alternating)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def with_leg_gap(settings, on: bool):
    """MPC ``settings`` with the legs' distance constraint on or off."""
    gap = dataclasses.replace(settings.constraints.leg_gap, enabled=bool(on))
    return dataclasses.replace(settings, constraints=dataclasses.replace(settings.constraints,
                                                                         leg_gap=gap))


def bench_solver(robot_name: str, reference=None, nodes: int | None = None, replans: int = 200,
                 preset: str = "mpc_default", start: float | None = None,
                 progress: bool = True, leg_gap: bool | None = None) -> dict:
    """Run the replan sequence; return the statistics (see :func:`run`). ``leg_gap``: the
    legs' distance constraint on or off (None: the preset's)."""
    return bench_solvers(robot_name, reference, nodes, replans, preset, start, progress,
                         (leg_gap,))[0]


def bench_solvers(robot_name: str, reference=None, nodes: int | None = None,
                  replans: int = 200, preset: str = "mpc_default", start: float | None = None,
                  progress: bool = True, leg_gaps: tuple[bool | None, ...] = (None,)
                  ) -> list[dict]:
    """The replan sequence of one MPC per entry of ``leg_gaps`` (the legs' distance
    constraint on, off, or None: the preset's), their replans interleaved (replan i of
    each, then replan i + 1 of each: the machine's load falls on all alike); the
    statistics of each (see :func:`run`)."""
    from tqdm import tqdm

    from quadretarget.mpc.controller import HKDMPC
    from quadretarget.mpc.settings import load_mpc_settings
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    robot = get_robot(robot_name)
    base = load_mpc_settings(preset)
    if nodes is not None:
        if nodes < 2:
            raise QuadretargetError("--nodes must be at least 2")
        base = dataclasses.replace(base, nodes=nodes)
    step = REPLAN_NODES * base.dt
    t0 = (START_TIME if reference is None else 0.5) if start is None else start
    if reference is None:
        reference = make_gait(robot, "trot", speed=0.5,
                              duration=t0 + (replans + 2) * step + base.horizon + 1.0)
    available = int((reference.duration - base.horizon - t0) / step)
    if available < 1:
        raise QuadretargetError("reference too short for one replan after the start time")
    replans = min(replans, available)
    runs: list[dict[str, Any]] = []
    for gap in leg_gaps:
        settings = base if gap is None else with_leg_gap(base, gap)
        mpc = HKDMPC(robot, reference, settings)
        x = mpc.reference_states(t0)[0]
        mpc.solve(t0, x)  # compiles/loads everything; cold 15 x 10 solve
        mpc.reset()
        plan = mpc.solve(t0, x)
        runs.append({"settings": settings, "mpc": mpc, "plan": plan, "first": plan.solve_ms,
                     "times": np.zeros(replans), "statuses": {}})
    t = t0
    for i in tqdm(range(replans), desc="replans", disable=not progress, file=sys.stderr):
        t += step
        for r in runs:
            x = r["plan"].states[REPLAN_NODES].copy()
            r["plan"] = plan = r["mpc"].solve(t, x)
            r["times"][i] = plan.solve_ms
            r["statuses"][str(plan.status)] = r["statuses"].get(str(plan.status), 0) + 1
    out = []
    for r in runs:
        settings, times = r["settings"], r["times"]
        s = settings.solver
        out.append({
            "robot": robot.name, "reference": getattr(reference, "source", "") or "built-in trot",
            "nodes": settings.nodes, "iterations": s.max_outer * s.max_inner,
            "leg_gap": bool(settings.constraints.leg_gap.enabled),
            "replans": int(replans), "median_ms": float(np.median(times)),
            "p90_ms": float(np.percentile(times, 90)), "max_ms": float(times.max()),
            "mean_ms": float(times.mean()), "first_ms": float(r["first"]),
            "statuses": r["statuses"],
        })
    return out


def _node_list(values) -> list[int | None]:
    if not values:
        return [None]
    out: list[int | None] = []
    for v in values:
        for part in str(v).split(","):
            part = part.strip()
            if not part:
                continue
            out.append(int(check_number(part, "--nodes", 2, MAX_NODES, integer=True)))
    return out or [None]


def run(args: argparse.Namespace) -> int:
    reference = None
    if args.reference:
        from quadretarget.reference import load_reference

        reference = load_reference(args.reference, args.robot, lead_in_out=False)
    nodes = _node_list(args.nodes)
    gaps = {"preset": (None,), "on": (True,), "off": (False,), "both": (True, False)}[args.leg_gap]
    runs = [r for n in nodes for r in bench_solvers(args.robot, reference, n, args.replans,
                                                    args.preset, args.start, leg_gaps=gaps)]
    load = [round(v, 2) for v in os.getloadavg()]
    if args.json:
        # top level: the first run (the keys median_ms, p90_ms, max_ms, nodes,
        # iterations); every run under "runs"
        out = dict(runs[0], load_average=load, runs=runs)
        print(json.dumps(out, indent=2))
        return 0
    for out in runs:
        gap = "with" if out["leg_gap"] else "without"
        print(f"{out['robot']}, {out['reference']}: {out['replans']} replans, {out['nodes']} "
              f"nodes, {out['iterations']} iterations, {gap} the legs' distance constraint")
        print(f"  median {out['median_ms']:.2f} ms  p90 {out['p90_ms']:.2f} ms  "
              f"max {out['max_ms']:.2f} ms  mean {out['mean_ms']:.2f} ms  "
              f"(first solve {out['first_ms']:.1f} ms)")
        print(f"  statuses: {out['statuses']}")
    if args.leg_gap == "both":
        for on, off in zip(runs[0::2], runs[1::2], strict=True):
            print(f"  {on['nodes']} nodes: median with / without the legs' distance constraint"
                  f" {on['median_ms'] / off['median_ms']:.2f}")
    print(f"load average (1, 5, 15 min): {load[0]} {load[1]} {load[2]}")
    return 0
