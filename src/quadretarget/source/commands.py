"""``quadretarget rollout``: roll a trained policy out on its own robot.

Writes ``DIR/rollout.npz`` (:class:`quadretarget.source.rollout.Rollout`) and
``DIR/summary.json`` (steps, fell, mean_forward_speed, mean_height, duty_factor, gait,
...). Everything is validated before anything is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quadretarget.checks import input_file, number, out_dir
from quadretarget.fileio import staged_dir

MAX_STEPS = 100_000  # policy steps of one roll-out (55 min at 30 Hz)
ROLLOUT_STEPS = 600  # default policy steps of a roll-out (20 s at 33 ms)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_policy_arguments(parser)
    parser.add_argument("--out", required=True, type=out_dir(), help="output directory")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_policy_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    robot_option: str = "--robot",
    required: bool = True,
    policy_parser: argparse.ArgumentParser | argparse._ArgumentGroup | None = None,
) -> None:
    """--policy (added to ``policy_parser`` when given, e.g. a mutually exclusive group),
    --motion, ``robot_option`` (the policy's own robot; dest its name without dashes),
    --steps: what a roll-out needs (``rollout``, ``retarget --policy``)."""
    from quadretarget.source.env import ROBOTS

    (policy_parser or parser).add_argument("--policy", required=required, type=input_file(),
                                           metavar="ZIP", help="stable-baselines PPO .zip")
    parser.add_argument("--motion", required=required, type=input_file(), metavar="CLIP",
                        help="motion-imitation JSON clip (.txt) the policy imitates")
    parser.add_argument(robot_option, dest=robot_option.lstrip("-").replace("-", "_"),
                        required=required, choices=list(ROBOTS),
                        help="the policy's own robot (its environment: presets/source_<robot>.yaml)")
    parser.add_argument("--steps", type=number(2, MAX_STEPS, integer=True),
                        default=ROLLOUT_STEPS,
                        help=f"policy steps of the roll-out, 33 ms each (2 to {MAX_STEPS};"
                        " default: %(default)s)")


def check_policy_inputs(policy: str | Path, motion: str | Path, robot: str):
    """Load the policy and the clip and check the clip fits ``robot`` (nothing runs):
    returns (the environment settings, the policy, the clip)."""
    from quadretarget.source.env import OBS_DIM, env_config
    from quadretarget.source.motion import load_motion
    from quadretarget.source.policy import load_ppo_zip
    from quadretarget.source.rollout import check_motion_matches

    cfg = env_config(robot)
    actor = load_ppo_zip(policy, cfg.action_bound, OBS_DIM)
    clip = load_motion(motion)
    check_motion_matches(clip, cfg, str(motion))
    return cfg, actor, clip


def roll_out(policy: str | Path, motion: str | Path, robot: str, steps: int,
             progress: bool = True):
    """Check the inputs (:func:`check_policy_inputs`), then roll the policy out for
    ``steps`` steps; returns the :class:`~quadretarget.source.rollout.Rollout` naming
    ``policy`` and ``motion``."""
    from quadretarget.source.rollout import run_rollout

    cfg, actor, clip = check_policy_inputs(policy, motion, robot)
    ro = run_rollout(actor, clip, robot, steps, progress=progress, cfg=cfg)
    return _named(ro, str(policy), str(motion))


def run(args: argparse.Namespace) -> int:
    from quadretarget.source.rollout import run_rollout, write_rollout_dir

    cfg, policy, clip = check_policy_inputs(args.policy, args.motion, args.robot)
    with staged_dir(args.out) as tmp:
        ro = run_rollout(policy, clip, args.robot, args.steps, progress=not args.quiet, cfg=cfg)
        ro = _named(ro, args.policy, args.motion)
        write_rollout_dir(ro, tmp)
    js = args.out / "summary.json"
    s = ro.summary()
    keys = (
        "steps",
        "fell",
        "mean_forward_speed",
        "mean_height",
        "duty_factor",
        "gait",
        "gait_period_s",
        "wall_time_s",
    )
    print(json.dumps({k: s[k] for k in keys}), file=sys.stdout)
    print(f"wrote {args.out}/rollout.npz and {js}", file=sys.stderr)
    return 0


def _named(ro, policy: str, motion: str):
    from dataclasses import replace

    return replace(ro, policy=str(policy), motion=str(motion))
