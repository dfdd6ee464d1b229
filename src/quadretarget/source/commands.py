"""``quadretarget rollout``: roll a trained policy out on its own robot.

Writes ``DIR/rollout.npz`` (:class:`quadretarget.source.rollout.Rollout`) and
``DIR/summary.json`` (steps, fell, mean_forward_speed, mean_height, duty_factor, gait,
...). Everything is validated before anything is written.
"""

from __future__ import annotations

import argparse
import json
import sys

from quadretarget.checks import input_file, number, out_dir
from quadretarget.fileio import staged_dir

MAX_STEPS = 100_000  # policy steps of one roll-out (55 min at 30 Hz)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True, type=input_file(),
                        help="stable-baselines PPO .zip")
    parser.add_argument("--motion", required=True, type=input_file(),
                        help="motion-imitation JSON clip (.txt)")
    from quadretarget.source.env import ROBOTS

    parser.add_argument("--robot", required=True, choices=list(ROBOTS),
                        help="the policy's own robot (its environment: presets/source_<robot>.yaml)")
    parser.add_argument("--steps", type=number(2, MAX_STEPS, integer=True), default=600,
                        help=f"policy steps (33 ms each; 2 to {MAX_STEPS})")
    parser.add_argument("--out", required=True, type=out_dir(), help="output directory")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from quadretarget.source.env import OBS_DIM, env_config
    from quadretarget.source.motion import load_motion
    from quadretarget.source.policy import load_ppo_zip
    from quadretarget.source.rollout import check_motion_matches, run_rollout, write_rollout_dir

    cfg = env_config(args.robot)
    policy = load_ppo_zip(args.policy, cfg.action_bound, OBS_DIM)
    clip = load_motion(args.motion)
    check_motion_matches(clip, cfg, args.motion)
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
