"""A velocity-command policy as a source of the pipeline: its files loaded and checked
(:func:`load_command_source`), its roll-out on its own robot as a
:class:`~quadretarget.core.rollout.Rollout` (:func:`roll_out_commands`), and its direct
transfer onto another robot (:func:`run_command_baseline`, the baseline beside the
retarget).

Policy files: a TorchScript archive (:mod:`.torchscript`) or an ONNX model
(:mod:`.onnx_policy`), told apart by their content; a motion-imitation PPO zip is refused
here (it needs ``--motion``, not ``--policy-config``). The robot: the description's
``robot`` or ``--robot`` (a registry name or a robot YAML; a relative YAML path is taken
from the description's folder).
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.source.command_schedule import CommandSchedule, parse_commands
from quadretarget.source.policy_config import PolicyConfig, load_policy_config

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.rollout import Rollout
    from quadretarget.robots import Robot
    from quadretarget.source.baseline import BaselineResult
    from quadretarget.source.command_body import CommandBody
    from quadretarget.source.command_rollout import CommandRun
    from quadretarget.source.policy import Policy

__all__ = ["CommandSource", "load_command_policy", "load_command_source", "roll_out_commands",
           "run_command_baseline"]


def load_command_policy(path: str | Path) -> Policy:
    """The actor of a TorchScript archive or an ONNX file (by content)."""
    from quadretarget.source.onnx_policy import load_onnx
    from quadretarget.source.torchscript import is_torchscript, load_torchscript

    p = Path(path)
    if not p.is_file():
        raise QuadretargetError(f"policy file not found: {p}")
    if zipfile.is_zipfile(p):
        if is_torchscript(p):
            return load_torchscript(p)
        try:
            with zipfile.ZipFile(p) as zf:
                names = set(zf.namelist())
        except (OSError, zipfile.BadZipFile):
            names = set()
        if "parameter_list" in names:
            raise QuadretargetError(f"policy file {p} is a motion-imitation PPO zip: run it with"
                                    " --motion CLIP, not --policy-config")
        return load_torchscript(p)  # its own one-line error
    if p.suffix.lower() == ".pt":
        return load_torchscript(p)  # "not a zip archive": a truncated or damaged archive
    return load_onnx(p)


def resolve_robot(cfg: PolicyConfig) -> str:
    """The registry name or robot YAML path the description (or ``--robot``) names."""
    if cfg.robot is None:
        raise QuadretargetError(f"{cfg.source} names no robot: give --robot NAME_OR_YAML")
    name = cfg.robot
    if name.endswith((".yaml", ".yml")) and not Path(name).is_absolute():
        src = cfg.source.removeprefix("policy description ")
        candidate = Path(src).parent / name
        if candidate.is_file():
            return str(candidate.resolve())
    return name


@dataclasses.dataclass(frozen=True)
class CommandSource:
    """A command policy ready to run: its actor, description, robot (``robot_spec``: the
    name or YAML it was found by), model, schedule and where they came from."""

    policy: Any
    cfg: PolicyConfig
    robot: Robot
    robot_spec: str
    body: CommandBody
    schedule: CommandSchedule
    policy_path: Path
    commands: str

    def run(self, progress: bool = False) -> CommandRun:
        from quadretarget.source.command_rollout import run_commands

        return run_commands(self.policy, self.cfg, self.body, self.schedule, progress=progress)


def load_command_source(policy: str | Path, config: str | Path, robot: str | None = None,
                        commands: str | Path | None = None, duration: float | None = None
                        ) -> CommandSource:
    """Load and check everything a command roll-out needs (nothing runs): the policy, its
    description, the robot and its MuJoCo model, the schedule; their sizes agree."""
    from quadretarget.robots import get_robot
    from quadretarget.source.command_body import body_for_robot
    from quadretarget.source.command_rollout import check_policy_fits

    actor = load_command_policy(policy)
    cfg = load_policy_config(config, robot)
    schedule = parse_commands(commands, duration)
    check_policy_fits(actor, cfg)
    spec = resolve_robot(cfg)
    rob = get_robot(spec)
    body = body_for_robot(rob, cfg.sim_dt, cfg.joint_names)
    check_policy_fits(actor, cfg, body)
    steps = int(round(schedule.duration / cfg.policy_dt))
    if steps < 2:
        raise QuadretargetError(f"the command schedule lasts {schedule.duration:g} s, less than"
                                f" two policy steps of {cfg.policy_dt:g} s")
    return CommandSource(actor, cfg, rob, spec, body, schedule, Path(policy),
                         str(commands if commands is not None else "demo"))


def roll_out_commands(src: CommandSource, progress: bool = False) -> Rollout:
    """The roll-out of ``src`` on its own robot, as the pipeline's roll-out record."""
    from quadretarget.source.command_rollout import to_rollout

    run = src.run(progress=progress)
    ro = to_rollout(run, src.robot, src.body, str(src.policy_path), src.commands)
    return dataclasses.replace(ro, robot=src.robot_spec)


def command_summary(src: CommandSource, ro: Rollout) -> dict[str, Any]:
    """What ``summary.json`` adds for a command roll-out: the schedule, and per segment the
    mean achieved (vx, vy heading frame, wz) over its second half against the command."""
    t0, out = 0.0, []
    yaw = ro.eul[:, 0]
    c, s = np.cos(yaw), np.sin(yaw)
    v = ro.base_vel
    fwd, lat = c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]
    wz = np.gradient(yaw, ro.time)
    for seg in src.schedule.segments:
        t1 = t0 + seg.duration
        m = (ro.time >= 0.5 * (t0 + t1) - 1e-9) & (ro.time < t1 - 1e-9)
        if np.any(m):
            out.append({"label": seg.label, "from_s": round(t0, 4), "to_s": round(t1, 4),
                        "command": [seg.vx, seg.vy, seg.wz],
                        "achieved": [round(float(fwd[m].mean()), 4), round(float(lat[m].mean()), 4),
                                     round(float(wz[m].mean()), 4)]})
        t0 = t1
    return {"commands": src.commands, "policy_config": src.cfg.source.removeprefix("policy description "),
            "policy_dt": src.cfg.policy_dt, "sim_dt": src.cfg.sim_dt, "segments": out}


# --------------------------------------------------------------------------- the baseline


def run_command_baseline(src: CommandSource, target: Robot, duration: float | None = None,
                         stop_on_fall: bool = False, progress: bool = False) -> BaselineResult:
    """``src``'s policy run directly on ``target`` in MuJoCo: joints mapped by leg and
    joint type, angles through the canonical convention (its default pose so mapped), its
    own PD gains and rates, the target's actuator limits, along ``src``'s schedule for its
    length (or ``duration`` s). The record of the motion-imitation baseline."""
    from quadretarget.source.baseline import BaselineResult
    from quadretarget.source.command_body import body_for_target
    from quadretarget.source.command_rollout import run_commands

    body = body_for_target(target, src.robot, src.cfg.sim_dt, src.body.joint_names)
    run = run_commands(src.policy, src.cfg, body, src.schedule, duration=duration,
                       progress=progress, stop_on_fall=stop_on_fall)
    q_urdf = np.empty(run.q.shape)
    q_urdf[:, body.project_index] = body.to_model(run.q)  # the target's angles, project order
    eul = run.eul
    fell_at = float(run.time[min(run.fell_step, run.steps - 1)]) if run.fell else float(run.time[-1])
    return BaselineResult(
        fell=run.fell, survived_s=fell_at, duration_s=float(run.time[-1]),
        fell_reason=run.fell_reason, time=run.time, base_pos=run.base_pos,
        base_height=run.base_pos[:, 2].copy(), rpy=eul[:, ::-1].copy(),
        joint=np.array([target.to_project(x) for x in q_urdf]))
