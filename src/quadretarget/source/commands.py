"""``quadretarget rollout``: roll a trained policy out on its own robot.

Two kinds of policy:

- a motion-imitation PPO zip: ``--policy ZIP --motion CLIP --robot a1|laikago|mini_cheetah
  [--steps N]``, in its own PyBullet environment;
- a velocity-command policy (TorchScript or ONNX): ``--policy FILE --policy-config
  FILE.yaml [--robot NAME_OR_YAML] [--commands SPEC] [--duration S]``, in MuJoCo on its
  robot at its own rates (:mod:`quadretarget.source.command_source`); SPEC ``vx,vy,wz``,
  ``demo`` (the default) or a YAML of segments (:mod:`quadretarget.source.command_schedule`).

Writes ``DIR/rollout.npz`` (:class:`quadretarget.source.rollout.Rollout`; a command
roll-out also records its ``commands``) and ``DIR/summary.json`` (steps, fell,
mean_forward_speed, mean_height, duty_factor, gait, ...; a command roll-out adds
``command_tracking``: per segment the command and what was achieved over its second
half). Everything is validated before anything is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quadretarget.checks import input_file, number, out_dir
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import staged_dir

MAX_STEPS = 100_000  # policy steps of one roll-out (55 min at 30 Hz)
ROLLOUT_STEPS = 600  # default policy steps of a roll-out (20 s at 33 ms)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_policy_arguments(parser)
    parser.add_argument("--duration", type=number(0, 3600, lo_open=True, unit="s"), default=None,
                        metavar="S", help="s of a command roll-out (default: the schedule's;"
                        " a constant command: 8)")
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
    --steps, --policy-config, --commands: what a roll-out needs (``rollout``, ``retarget
    --policy``); which of them go together is checked by :func:`policy_mode`."""
    from quadretarget.source.env import ROBOTS

    (policy_parser or parser).add_argument(
        "--policy", required=required, type=input_file(), metavar="FILE",
        help="stable-baselines PPO .zip (with --motion), or a TorchScript (.pt) or ONNX"
        " velocity-command policy (with --policy-config)")
    parser.add_argument("--motion", default=None, type=input_file(), metavar="CLIP",
                        help="motion-imitation JSON clip (.txt) the PPO policy imitates")
    parser.add_argument(robot_option, dest=robot_option.lstrip("-").replace("-", "_"),
                        default=None, metavar="ROBOT",
                        help=f"the policy's own robot: with --motion one of {', '.join(ROBOTS)}"
                        " (its environment: presets/source_<robot>.yaml); with --policy-config"
                        " a registry name or robot YAML (default: the description's)")
    parser.add_argument("--steps", type=number(2, MAX_STEPS, integer=True),
                        default=ROLLOUT_STEPS,
                        help=f"policy steps of a motion-imitation roll-out, 33 ms each (2 to"
                        f" {MAX_STEPS}; default: %(default)s)")
    parser.add_argument("--policy-config", default=None, type=input_file(), metavar="FILE.yaml",
                        help="the command policy's description (its own format or"
                        " unitree_rl_gym's deploy YAML): observation, joints, gains, rates")
    parser.add_argument("--commands", default=None, metavar="SPEC",
                        help="velocity commands of a command policy: vx,vy,wz (m/s, m/s,"
                        " rad/s), 'demo' (default: stand, walk 0.5 then 1.0 m/s, turn,"
                        " sideways, stop; 18 s) or a YAML of segments")


def policy_mode(args: argparse.Namespace, robot_option: str = "--robot") -> str:
    """``"commands"`` (with --policy-config) or ``"motion"`` (with --motion); an option of
    the other kind, or neither, is an error."""
    from quadretarget.source.env import ROBOTS

    robot = getattr(args, robot_option.lstrip("-").replace("-", "_"))
    if args.policy_config is not None:
        given = [o for o, bad in (("--motion", args.motion is not None),
                                  ("--steps", args.steps != ROLLOUT_STEPS)) if bad]
        if given:
            raise QuadretargetError(f"{' and '.join(given)}: not with --policy-config (a command"
                                    " policy runs its --commands; --duration sets its length)")
        return "commands"
    if args.commands is not None:
        raise QuadretargetError("--commands needs --policy-config (the command policy's"
                                " description)")
    missing = [o for o, v in (("--motion", args.motion), (robot_option, robot)) if v is None]
    if missing:
        raise QuadretargetError(f"--policy needs {' and '.join(missing)} (a motion-imitation"
                                " PPO zip), or --policy-config (a command policy)")
    if robot not in ROBOTS:
        raise QuadretargetError(f"{robot_option} {robot!r}: a motion-imitation policy runs on"
                                f" {', '.join(ROBOTS)} (its environment)")
    return "motion"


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


def roll_out_from_args(args: argparse.Namespace, robot_option: str = "--robot",
                       duration: float | None = None, progress: bool = True):
    """The roll-out the options ask for (either kind, :func:`policy_mode`), inputs checked
    first; returns (roll-out, the command summary or None)."""
    robot = getattr(args, robot_option.lstrip("-").replace("-", "_"))
    if policy_mode(args, robot_option) == "motion":
        return roll_out(args.policy, args.motion, robot, args.steps, progress=progress), None
    from quadretarget.source.command_source import (
        command_summary,
        load_command_source,
        roll_out_commands,
    )

    src = load_command_source(args.policy, args.policy_config, robot, args.commands, duration)
    ro = roll_out_commands(src, progress=progress)
    return ro, command_summary(src, ro)


def run(args: argparse.Namespace) -> int:
    from quadretarget.source.rollout import run_rollout, write_rollout_dir

    if policy_mode(args) == "commands":
        return _run_commands(args)
    if args.duration is not None:
        raise QuadretargetError("--duration is the length of a command roll-out; a"
                                " motion-imitation roll-out takes --steps")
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


def _run_commands(args: argparse.Namespace) -> int:
    from quadretarget.source.command_source import (
        command_summary,
        load_command_source,
        roll_out_commands,
    )
    from quadretarget.source.rollout import write_rollout_dir

    src = load_command_source(args.policy, args.policy_config, args.robot, args.commands,
                              args.duration)
    with staged_dir(args.out) as tmp:
        ro = roll_out_commands(src, progress=not args.quiet)
        tracking = command_summary(src, ro)
        write_rollout_dir(ro, tmp, extra={"command_tracking": tracking})
    s = ro.summary()
    keys = ("steps", "fell", "survived_s", "mean_forward_speed", "mean_height", "duty_factor", "gait")
    line = {k: s[k] for k in keys}
    line["segments"] = [{"command": g["command"], "achieved": g["achieved"]} for g in tracking["segments"]]
    print(json.dumps(line), file=sys.stdout)
    print(f"wrote {args.out}/rollout.npz and {args.out / 'summary.json'}", file=sys.stderr)
    return 0


def _named(ro, policy: str, motion: str):
    from dataclasses import replace

    return replace(ro, policy=str(policy), motion=str(motion))
