"""``quadretarget demo``: the built-in trot (0.5 m/s, 20 s) on the Mini Cheetah in MuJoCo.

Needs no files: the reference comes from the gait generator. Writes the same files as
``quadretarget retarget`` into ``./quadretarget-demo/`` (or ``--out DIR``).
"""

from __future__ import annotations

import argparse

from quadretarget.checks import out_dir
from quadretarget.eval.commands import add_run_arguments, print_summary

DEMO_ROBOT = "mini_cheetah"
DEMO_GAIT = "trot"
DEMO_SPEED = 0.5  # m/s
DEMO_DURATION = 20.0  # s
# the gait runs one MPC horizon (42 x 0.011 s) longer than the demo tracks it: past the
# end of a reference the MPC would plan on its last phase held forever (two diagonal feet
# for 0.46 s), which tipped the robot over in the last 30 ms of the run
DEMO_TAIL = 0.5  # s


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="quadretarget-demo", metavar="DIR", type=out_dir(),
                        help="output directory (default: ./%(default)s)")
    add_run_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.checks import check_duration, check_latency, check_out_dir
    from quadretarget.eval.commands import execute, validate_reference
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    robot = get_robot(DEMO_ROBOT)
    settings = load_control_settings(args.preset)
    check_out_dir(args.out)
    check_duration(args.duration)
    check_latency(args.latency)
    reference = make_gait(robot, DEMO_GAIT, speed=DEMO_SPEED, duration=DEMO_DURATION + DEMO_TAIL)
    validate_reference(reference, robot, settings, f"built-in {DEMO_GAIT}")
    duration = DEMO_DURATION if args.duration is None else min(args.duration, DEMO_DURATION)
    metrics = execute(robot, reference, args.out, sim_kind=args.sim, duration=duration,
                      settings=settings, latency=args.latency, video=args.video,
                      title=f"demo: {DEMO_GAIT} {DEMO_SPEED} m/s, {robot.name} ({args.sim})")
    print_summary(metrics, args.out)
    return 0
