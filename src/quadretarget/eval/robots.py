"""``quadretarget robots``: the robots and their key numbers; ``robots check``: can this
robot be controlled?

``quadretarget robots [--json] [ROBOT ...]`` lists the robots (registry names, or paths
of robot description files) with their key numbers.

``quadretarget robots check ROBOT|PATH.yaml [...] [--out DIR] [--json]`` checks each
robot as a target, in order, and stops at the first check that fails (one line, exit 2):

1. the description: the file and its URDF read, 4 legs x 3 revolute joints, the foot links
   there and ending their legs, physical masses and inertias (the robot builder,
   :mod:`quadretarget.robots.build`); what was defaulted is printed as a warning;
2. the standing pose: inside the joint limits, the four feet level (within
   :data:`LEVEL_TOL`) and under the body;
3. the standing torque: each joint's share of its torque limit holding the robot still at
   its standing pose (a quarter of its weight per foot), below :data:`MAX_STAND_SHARE`;
4. the HKD model: generated and compiled for the robot;
5. stand up and walk the built-in trot (0.5 m/s, :data:`TROT_S` s) in MuJoCo and in
   PyBullet without a fall.

It prints one table (mass, leg length, hip height, limits, standing torque %, trot RMS,
replan median) and, with ``--out DIR``, writes ``DIR/summary.json`` and per robot and
simulator the run's ``metrics.json`` and ``tracking.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.checks import number
from quadretarget.errors import QuadretargetError
from quadretarget.eval.checks import LATENCY_MAX_S

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.metrics import Metrics
    from quadretarget.robots import Robot

LEVEL_TOL = 0.005  # m, the feet's heights at the standing pose may differ by this much
MAX_STAND_SHARE = 0.9  # of a joint's torque limit, standing still
WARN_STAND_SHARE = 0.5
TROT_S = 10.0  # s of the built-in trot
TROT_SPEED = 0.5  # m/s
SIMS = ("mujoco", "pybullet")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("names", nargs="*", metavar="ROBOT",
                        help="robots to show (default all): registry names or robot"
                        " description files; `check ROBOT [ROBOT ...]` checks them instead")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="check: also write DIR/summary.json and each run's files")
    parser.add_argument("--latency", type=number(0, LATENCY_MAX_S, unit="s"), default=None,
                        metavar="S",
                        help="check: a fixed policy lag instead of the measured solve time")
    parser.add_argument("--quiet", action="store_true", help="check: no progress bars")


def run(args: argparse.Namespace) -> int:
    if args.names and args.names[0] == "check":
        return _run_check(args, args.names[1:])
    if args.out is not None or args.latency is not None:
        raise QuadretargetError("--out and --latency belong to `robots check`")
    return _run_list(args)


# ------------------------------------------------------------------------------ listing


def _run_list(args: argparse.Namespace) -> int:
    from quadretarget.robots import get_robot, robot_names

    rows = [get_robot(n).summary() for n in (args.names or robot_names())]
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


# ------------------------------------------------------------------------------ checking


@dataclasses.dataclass
class RobotCheck:
    """What ``robots check`` found for one robot (JSON: :meth:`as_dict`)."""

    robot: str
    spec: str
    mass_kg: float
    leg_length_m: float
    hip_height_m: float
    torque_limits: list[float]  # N m, abad hip knee (front right leg)
    joint_limits: list[list[float]]  # rad, canonical (lower, upper) per joint type, FR
    stand_torque_pct: list[float]  # % of each joint type's limit, the largest over the legs
    warnings: list[str]
    hkd_build_s: float = 0.0
    trot: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def static_checks(robot: Robot) -> RobotCheck:
    """Checks 1-3 of the module docstring on a built robot; raises on a failed one."""
    from quadretarget.robots.build import standing_torque
    from quadretarget.robots.kinematics import foot_positions
    from quadretarget.robots.model import JOINT_NAMES_PER_LEG, LEG_NAMES
    from quadretarget.robots.size import leg_length

    feet = foot_positions(robot, robot.nominal_q)
    spread = float(feet[:, 2].max() - feet[:, 2].min())
    if spread > LEVEL_TOL:
        heights = ", ".join(f"{n} {z:.3f}" for n, z in zip(LEG_NAMES, feet[:, 2]))
        raise QuadretargetError(f"{robot.name}: standing pose: the feet are not level (heights"
                                f" {heights} m in the base frame; a {spread * 100:.1f} cm spread)")
    hips = np.asarray(robot.hip_positions)
    off = np.abs(feet[:, 0] - hips[:, 0]) / leg_length(robot)
    if np.any(off > 0.5):
        leg = int(np.argmax(off))
        raise QuadretargetError(f"{robot.name}: standing pose: foot {LEG_NAMES[leg]} is"
                                f" {off[leg]:.2f} leg lengths ahead of or behind its hip")
    share = standing_torque(robot, robot.total_mass, robot.nominal_q) / robot.torque_limits
    per_type = share.reshape(4, 3).max(axis=0)
    worst = int(np.argmax(share))
    name = f"{LEG_NAMES[worst // 3]} {JOINT_NAMES_PER_LEG[worst % 3]}"
    if share[worst] >= MAX_STAND_SHARE:
        raise QuadretargetError(f"{robot.name}: standing torque: joint {name} needs"
                                f" {share[worst] * 100:.0f} % of its {robot.torque_limits[worst]:g}"
                                " N m limit to hold the robot still")
    warnings = [f"note: {n}" for n in robot.notes]
    if share[worst] >= WARN_STAND_SHARE:
        warnings.append(f"warning: standing takes {share[worst] * 100:.0f} % of joint {name}'s"
                        " torque limit: little is left to walk with")
    lo, hi = robot.joint_lower[:3], robot.joint_upper[:3]
    return RobotCheck(
        robot=robot.name, spec=robot.spec or robot.name, mass_kg=round(robot.total_mass, 4),
        leg_length_m=round(leg_length(robot), 4),
        hip_height_m=round(robot.nominal_height + float(hips[:, 2].mean()), 4),
        torque_limits=[round(float(t), 3) for t in robot.torque_limits[:3]],
        joint_limits=[[round(float(a), 3), round(float(b), 3)] for a, b in zip(lo, hi)],
        stand_torque_pct=[round(float(v) * 100, 1) for v in per_type],
        warnings=warnings,
    )


def _trot(robot: Robot, sim: str, latency: float | None, out: Path | None,
          progress: bool) -> Metrics:
    from quadretarget.eval.commands import execute
    from quadretarget.reference.gait import make_gait

    reference = make_gait(robot, "trot", speed=TROT_SPEED, duration=TROT_S)
    if out is not None:
        return execute(robot, reference, out, sim_kind=sim, latency=latency, progress=progress,
                       title=f"{robot.name}: built-in trot {TROT_SPEED} m/s ({sim})")
    from quadretarget.control.settings import load_control_settings
    from quadretarget.core.metrics import Metrics
    from quadretarget.runtime.experiment import run

    log = run(robot, reference, load_control_settings(), sim_kind=sim, latency=latency)
    return Metrics.from_log(log)


def check_robot(spec: str, latency: float | None = None, out: Path | None = None,
                progress: bool = False, say: Any = None) -> RobotCheck:
    """Every check of the module docstring on robot ``spec``; raises
    :class:`QuadretargetError` (one line) at the first that fails. ``out``: a folder
    for the trot runs' files; ``say``: called with each finished check's line."""
    from quadretarget.mpc.controller import MPCModel
    from quadretarget.mpc.settings import load_mpc_settings
    from quadretarget.robots import get_robot

    say = say or (lambda line: None)
    robot = get_robot(spec)
    say(f"{robot.name}: description: {robot.total_mass:.2f} kg, legs"
        f" {', '.join(robot.foot_links)}, joints {', '.join(robot.joint_names[:3])}, ...")
    result = static_checks(robot)
    for w in result.warnings:
        say(f"{robot.name}: {w}")
    say(f"{robot.name}: standing pose and torque: {max(result.stand_torque_pct):.0f} % of the"
        " most loaded joint's limit")
    t0 = time.perf_counter()
    try:
        MPCModel.build(robot, load_mpc_settings())
    except QuadretargetError as exc:
        raise QuadretargetError(f"{robot.name}: HKD model: {exc}") from None
    result.hkd_build_s = round(time.perf_counter() - t0, 2)
    say(f"{robot.name}: HKD model built ({result.hkd_build_s:.1f} s)")
    for sim in SIMS:
        folder = None
        if out is not None:
            folder = out / robot.name / sim
            folder.parent.mkdir(parents=True, exist_ok=True)
        m = _trot(robot, sim, latency, folder, progress)
        rms = {k: (None if v is None else round(float(v), 4)) for k, v in m.rms.as_dict().items()}
        result.trot[sim] = {"fell": m.fell, "fall_reason": m.fall_reason,
                            "survived_s": m.survived_s, "rms": rms,
                            "replan_median_ms": round(float(m.solve_ms.median), 3)}
        if m.fell:
            raise QuadretargetError(f"{robot.name}: built-in trot in {sim}: fell at"
                                    f" {m.survived_s:.2f} s of {TROT_S:g} ({m.fall_reason})")
        say(f"{robot.name}: built-in trot {TROT_SPEED} m/s, {TROT_S:g} s in {sim}: no fall")
    return result


def _run_check(args: argparse.Namespace, specs: list[str]) -> int:
    from quadretarget.eval.checks import check_latency, check_out_dir
    from quadretarget.fileio import staged_dir, write_text_atomic

    if not specs:
        raise QuadretargetError("robots check needs a robot: a registry name or a robot"
                                " description file (see `quadretarget robots check --help`)")
    latency = check_latency(args.latency)
    say = (lambda line: None) if args.json else (lambda line: print(line, file=sys.stderr))
    results: list[RobotCheck] = []
    if args.out is None:
        for spec in specs:
            results.append(check_robot(spec, latency, None, not args.quiet and not args.json, say))
    else:
        out = check_out_dir(args.out)
        with staged_dir(out) as tmp:
            for spec in specs:
                results.append(check_robot(spec, latency, tmp, not args.quiet and not args.json, say))
            write_text_atomic(tmp / "summary.json",
                              json.dumps([r.as_dict() for r in results], indent=2) + "\n")
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=2))
    else:
        print(table(results))
    return 0


def table(results: list[RobotCheck]) -> str:
    """The check's one table, Markdown."""
    head = ("| robot | mass kg | leg m | hip height m | torque limits N m | joint limits rad"
            " (canonical) | standing torque % | trot RMS MuJoCo vx vy z roll pitch yaw |"
            " trot RMS PyBullet | replan median ms |")
    lines = [head, "|" + "---|" * 10]
    def rms(r: RobotCheck, sim: str) -> str:
        d = r.trot.get(sim, {}).get("rms", {})
        return " ".join("-" if v is None else f"{v:.3f}" for v in d.values())

    for r in results:
        lim = " / ".join(f"{a:g}..{b:g}" for a, b in r.joint_limits)
        med = " / ".join(f"{r.trot[s]['replan_median_ms']:.2f}" for s in SIMS if s in r.trot)
        lines.append(f"| {r.robot} | {r.mass_kg:.2f} | {r.leg_length_m:.3f} | {r.hip_height_m:.3f}"
                     f" | {' / '.join(f'{t:g}' for t in r.torque_limits)} | {lim}"
                     f" | {' / '.join(f'{v:.0f}' for v in r.stand_torque_pct)} | {rms(r, 'mujoco')}"
                     f" | {rms(r, 'pybullet')} | {med} |")
    return "\n".join(lines)
