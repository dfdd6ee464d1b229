"""The description of a velocity-command policy (``--policy-config FILE.yaml``): everything
a deployed policy needs to run, as the legged_gym family keeps it beside the weights.

Two formats, told apart by their keys:

- **The project's** (``presets``-style, unknown keys rejected)::

    robot: go2                    # registry name or a robot YAML path (or --robot)
    joint_names: [FL_hip_joint, ...]   # the policy's joint order (the robot's joint names);
                                  # null: the robot's MuJoCo model's actuator order
    default_pose: [0.1, 0.8, -1.5, ...]  # rad, policy order, the robot's own joint angles
    sim_dt: 0.002                 # s, physics step
    decimation: 10                # physics steps per policy step
    action: {scale: 0.25, clip: null}  # scale: one number or one per joint; clip: |a| cap
    pd: {kp: 20.0, kd: 0.5}       # one number or one per joint; N m / rad, N m s / rad
    observation:
      terms:                      # in order; scale: one number or one per entry
        - {name: lin_vel, scale: 2.0}
        - {name: ang_vel, scale: 0.25}
        - {name: gravity_vec}
        - {name: commands, scale: [2.0, 2.0, 0.25]}
        - {name: dof_pos, scale: 1.0}
        - {name: dof_vel, scale: 0.05}
        - {name: actions}
      clip: null                  # |obs| cap after scaling (legged_gym: 100)
      history: 1                  # observations stacked (1: none)
      history_order: time         # time: whole frames, oldest first; term: each term's
                                  # history (oldest first), term after term (Isaac Lab)
      lin_vel_frame: base         # base (as trained) or world
    commands: {yaw: rate}         # rate, or heading (see below)

- **unitree_rl_gym's deploy YAML** as it is (``deploy/deploy_mujoco/configs/*.yaml``:
  ``kps``, ``kds``, ``default_angles``, ``simulation_dt``, ``control_decimation``,
  ``*_scale``, ``cmd_scale``, ``num_actions``, ``num_obs``, ...): the robot comes from
  ``--robot``; it names no joints, so the joint order is the robot's MuJoCo model's
  actuator order; the observation is the deploy script's: ``lin_vel`` (where it gives
  ``lin_vel_scale``), ``ang_vel``, ``gravity_vec``, ``commands``, ``dof_pos``,
  ``dof_vel``, ``actions`` (and ``phase`` where ``num_obs`` has its two more entries).
  The base linear velocity is read in the base frame, as legged_gym trains it (the
  published Go2 deploy script feeds MuJoCo's world-frame velocity, with which the Go2
  policy falls turning in place).

Observation terms (:data:`TERMS`; Isaac Lab's names are aliases): ``lin_vel`` base linear
velocity (3, m/s), ``ang_vel`` base angular velocity (3, rad/s, base frame),
``gravity_vec`` gravity's unit vector in the base frame (3), ``commands`` (vx, vy, wz)
(3), ``dof_pos`` joint angles minus the default pose (n, rad), ``dof_vel`` joint velocities
(n, rad/s), ``actions`` the last action (n), ``phase`` (sin, cos) of a gait clock of
``period`` s (2). Commands: with ``yaw: rate`` the third command is the schedule's yaw
rate; with ``yaw: heading`` the schedule's yaw rate moves a heading target and the policy
sees ``clip(heading_gain * wrap(target - yaw), +-max_yaw_rate)`` (legged_gym's and Isaac
Lab's heading command). ``commands.scale`` may stand in the term or, as the deploy YAML
has it, in ``cmd_scale``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quadretarget.config import from_dict
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import read_text_bounded

__all__ = ["TERMS", "ObsTerm", "PolicyConfig", "load_policy_config", "policy_config_from_dict"]

# term -> its size (None: the number of joints)
TERMS: dict[str, int | None] = {
    "lin_vel": 3, "ang_vel": 3, "gravity_vec": 3, "commands": 3, "dof_pos": None,
    "dof_vel": None, "actions": None, "phase": 2,
}
ALIASES = {"base_lin_vel": "lin_vel", "base_ang_vel": "ang_vel", "projected_gravity": "gravity_vec",
           "velocity_commands": "commands", "joint_pos": "dof_pos", "joint_pos_rel": "dof_pos",
           "joint_vel": "dof_vel", "joint_vel_rel": "dof_vel", "last_action": "actions"}
MAX_JOINTS = 64
MAX_HISTORY = 100


@dataclasses.dataclass(frozen=True)
class ObsTerm:
    """One observation term: ``name`` (:data:`TERMS`), ``scale`` [size] applied to it,
    ``period`` s (``phase`` only)."""

    name: str
    scale: np.ndarray
    period: float | None = None

    @property
    def size(self) -> int:
        return int(self.scale.size)


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """A validated policy description (see the module docstring); per-joint arrays [n] in
    the policy's joint order.

    robot: registry name or robot YAML path (None: not given, e.g. a deploy YAML without
    ``--robot``). joint_names: the policy's joint order (None: the MuJoCo model's actuator
    order). default_pose [n] rad; action_scale [n]; action_clip (None: none); kp [n] N m/rad;
    kd [n] N m s/rad; sim_dt s; decimation (policy step = decimation x sim_dt). terms: the
    observation in order; obs_clip (None: none); history (frames stacked); history_order
    ``time`` or ``term``; lin_vel_frame ``base`` or ``world``. yaw_command ``rate`` or
    ``heading``; heading_gain 1/s; max_yaw_rate rad/s. source: the file read."""

    robot: str | None
    joint_names: tuple[str, ...] | None
    default_pose: np.ndarray
    action_scale: np.ndarray
    action_clip: float | None
    kp: np.ndarray
    kd: np.ndarray
    sim_dt: float
    decimation: int
    terms: tuple[ObsTerm, ...]
    obs_clip: float | None
    history: int
    history_order: str
    lin_vel_frame: str
    yaw_command: str
    heading_gain: float
    max_yaw_rate: float
    source: str = ""

    @property
    def n_joints(self) -> int:
        return int(self.default_pose.size)

    @property
    def policy_dt(self) -> float:
        """s between two policy steps."""
        return self.sim_dt * self.decimation

    @property
    def frame_size(self) -> int:
        """Entries of one observation frame (before history)."""
        return sum(t.size for t in self.terms)

    @property
    def obs_dim(self) -> int:
        """Entries of what the policy sees (history included)."""
        return self.frame_size * self.history

    def term_names(self) -> list[str]:
        return [t.name for t in self.terms]

    def with_robot(self, robot: str | None) -> PolicyConfig:
        """``robot`` (``--robot``) in place of the description's, when given."""
        return self if robot is None else dataclasses.replace(self, robot=str(robot))


# --------------------------------------------------------------------------- the project's format


@dataclasses.dataclass(frozen=True)
class _TermSpec:
    name: str
    scale: Any = 1.0
    period: float | None = None


@dataclasses.dataclass(frozen=True)
class _ObservationSpec:
    terms: Any
    clip: float | None = None
    history: int = 1
    history_order: str = "time"
    lin_vel_frame: str = "base"


@dataclasses.dataclass(frozen=True)
class _ActionSpec:
    scale: Any
    clip: float | None = None


@dataclasses.dataclass(frozen=True)
class _PdSpec:
    kp: Any
    kd: Any


@dataclasses.dataclass(frozen=True)
class _CommandSpec:
    yaw: str = "rate"
    heading_gain: float = 0.5
    max_yaw_rate: float = 1.0


@dataclasses.dataclass(frozen=True)
class _ConfigSpec:
    default_pose: Any
    sim_dt: float
    decimation: int
    action: Any
    pd: Any
    observation: Any
    robot: str | None = None
    joint_names: Any = None
    commands: Any = None


@dataclasses.dataclass(frozen=True)
class _DeploySpec:
    """unitree_rl_gym's deploy YAML, every key it has (unknown keys are errors)."""

    simulation_dt: float
    control_decimation: int
    kps: Any
    kds: Any
    default_angles: Any
    ang_vel_scale: float
    dof_pos_scale: float
    dof_vel_scale: float
    action_scale: float
    cmd_scale: Any
    num_actions: int
    num_obs: int
    lin_vel_scale: float | None = None
    policy_path: str | None = None
    xml_path: str | None = None
    simulation_duration: float | None = None
    cmd_init: Any = None


DEPLOY_KEYS = ("kps", "kds", "default_angles", "control_decimation", "simulation_dt")
DEPLOY_PHASE_PERIOD = 0.8  # s, the gait clock unitree_rl_gym's deploy scripts hard-code


def _number(where: str, key: str, v: Any, lo: float | None = None, lo_open: bool = False,
            integer: bool = False) -> float:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok and integer:
        ok = float(v).is_integer()
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if not ok:
        bound = "" if lo is None else f" {'>' if lo_open else '>='} {lo:g}"
        kind = "an integer" if integer else "a finite number"
        raise QuadretargetError(f"{where}: {key} must be {kind}{bound}, got {v!r}")
    return float(v)


def _vector(where: str, key: str, v: Any, n: int, lo: float | None = None) -> np.ndarray:
    """One number (repeated) or ``n`` numbers, each finite (and >= ``lo``)."""
    items = list(v) if isinstance(v, (list, tuple)) else [v]
    if len(items) not in (1, n):
        raise QuadretargetError(f"{where}: {key} needs 1 or {n} numbers, got {len(items)}")
    vals = [_number(where, key, x, lo) for x in items]
    return np.array(vals * n if len(vals) == 1 else vals, dtype=float)


def _choice(where: str, key: str, v: Any, options: tuple[str, ...]) -> str:
    if v not in options:
        raise QuadretargetError(f"{where}: {key} must be one of {', '.join(options)}, got {v!r}")
    return str(v)


def _optional_positive(where: str, key: str, v: Any) -> float | None:
    return None if v is None else _number(where, key, v, 0.0, lo_open=True)


def _terms(where: str, raw: Any, n: int, cmd_scale: Any = None) -> tuple[ObsTerm, ...]:
    if not isinstance(raw, (list, tuple)) or not raw:
        raise QuadretargetError(f"{where}: observation.terms must be a list of terms")
    out = []
    for i, item in enumerate(raw):
        spec = from_dict(_TermSpec, {"name": item} if isinstance(item, str) else dict(item),
                         f"{where} observation term {i}") if isinstance(item, (str, dict)) else None
        if spec is None:
            raise QuadretargetError(f"{where}: observation term {i} must be a name or a mapping")
        name = ALIASES.get(spec.name, spec.name)
        if name not in TERMS:
            raise QuadretargetError(f"{where}: unknown observation term {spec.name!r} (known:"
                                    f" {', '.join(TERMS)})")
        size = TERMS[name] or n
        scale = spec.scale if not (name == "commands" and cmd_scale is not None) else cmd_scale
        period = None
        if name == "phase":
            period = _number(where, "phase period", spec.period, 0.0, lo_open=True)
        elif spec.period is not None:
            raise QuadretargetError(f"{where}: only the phase term has a period")
        out.append(ObsTerm(name, _vector(where, f"the scale of {spec.name}", scale, size), period))
    return tuple(out)


def _joint_names(where: str, raw: Any, n: int) -> tuple[str, ...] | None:
    if raw is None:
        return None
    if not isinstance(raw, (list, tuple)) or not all(isinstance(x, str) for x in raw):
        raise QuadretargetError(f"{where}: joint_names must be a list of joint names")
    if len(raw) != n:
        raise QuadretargetError(f"{where}: joint_names has {len(raw)} names, default_pose"
                                f" {n} angles")
    if len(set(raw)) != len(raw):
        raise QuadretargetError(f"{where}: joint_names repeats a name")
    return tuple(raw)


def _common(where: str, n: int, **kw: Any) -> dict[str, Any]:
    if not 1 <= n <= MAX_JOINTS:
        raise QuadretargetError(f"{where}: default_pose needs 1 to {MAX_JOINTS} angles, got {n}")
    history = int(_number(where, "observation.history", kw.pop("history"), 1, integer=True))
    if history > MAX_HISTORY:
        raise QuadretargetError(f"{where}: observation.history is at most {MAX_HISTORY}")
    return dict(
        action_clip=_optional_positive(where, "action.clip", kw.pop("action_clip")),
        kp=_vector(where, "kp", kw.pop("kp"), n, lo=0.0),
        kd=_vector(where, "kd", kw.pop("kd"), n, lo=0.0),
        sim_dt=_number(where, "sim_dt", kw.pop("sim_dt"), 0.0, lo_open=True),
        decimation=int(_number(where, "decimation", kw.pop("decimation"), 1, integer=True)),
        obs_clip=_optional_positive(where, "observation.clip", kw.pop("obs_clip")),
        history=history, **kw)


def _from_project(data: dict[str, Any], where: str) -> PolicyConfig:
    spec = from_dict(_ConfigSpec, data, where)
    pose = spec.default_pose
    if not isinstance(pose, (list, tuple)):
        raise QuadretargetError(f"{where}: default_pose must be a list of joint angles")
    n = len(pose)
    default_pose = _vector(where, "default_pose", list(pose), n) if n else np.zeros(0)
    obs = from_dict(_ObservationSpec, _mapping(where, "observation", spec.observation),
                    f"{where} observation")
    act = from_dict(_ActionSpec, _mapping(where, "action", spec.action), f"{where} action")
    pd = from_dict(_PdSpec, _mapping(where, "pd", spec.pd), f"{where} pd")
    cmd = from_dict(_CommandSpec, _mapping(where, "commands", spec.commands or {}), f"{where} commands")
    return PolicyConfig(
        robot=None if spec.robot is None else str(spec.robot),
        joint_names=_joint_names(where, spec.joint_names, n),
        default_pose=default_pose,
        action_scale=_vector(where, "action.scale", act.scale, n),
        terms=_terms(where, obs.terms, n),
        history_order=_choice(where, "observation.history_order", obs.history_order, ("time", "term")),
        lin_vel_frame=_choice(where, "observation.lin_vel_frame", obs.lin_vel_frame, ("base", "world")),
        yaw_command=_choice(where, "commands.yaw", cmd.yaw, ("rate", "heading")),
        heading_gain=_number(where, "commands.heading_gain", cmd.heading_gain, 0.0, lo_open=True),
        max_yaw_rate=_number(where, "commands.max_yaw_rate", cmd.max_yaw_rate, 0.0, lo_open=True),
        source=where,
        **_common(where, n, action_clip=act.clip, kp=pd.kp, kd=pd.kd, sim_dt=spec.sim_dt,
                  decimation=spec.decimation, obs_clip=obs.clip, history=obs.history),
    )


def _mapping(where: str, key: str, v: Any) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise QuadretargetError(f"{where}: {key} must be a mapping")
    return v


# --------------------------------------------------------------------------- the deploy YAML


def _from_deploy(data: dict[str, Any], where: str) -> PolicyConfig:
    spec = from_dict(_DeploySpec, data, f"{where} (a deploy YAML)")
    pose = spec.default_angles
    if not isinstance(pose, (list, tuple)):
        raise QuadretargetError(f"{where}: default_angles must be a list of joint angles")
    n = len(pose)
    if spec.num_actions != n:
        raise QuadretargetError(f"{where}: num_actions is {spec.num_actions} but default_angles"
                                f" has {n} angles")
    terms: list[dict[str, Any]] = []
    if spec.lin_vel_scale is not None:
        terms.append({"name": "lin_vel", "scale": spec.lin_vel_scale})
    terms += [{"name": "ang_vel", "scale": spec.ang_vel_scale}, {"name": "gravity_vec"},
              {"name": "commands", "scale": spec.cmd_scale},
              {"name": "dof_pos", "scale": spec.dof_pos_scale},
              {"name": "dof_vel", "scale": spec.dof_vel_scale}, {"name": "actions"}]
    size = sum(TERMS[t["name"]] or n for t in terms)
    if spec.num_obs == size + 2:  # the deploy scripts' gait clock (sin, cos)
        terms.append({"name": "phase", "period": DEPLOY_PHASE_PERIOD})
    elif spec.num_obs != size:
        raise QuadretargetError(
            f"{where}: num_obs is {spec.num_obs}, but the deploy observation"
            f" ({', '.join(t['name'] for t in terms)}) has {size} entries")
    return PolicyConfig(
        robot=None, joint_names=None,
        default_pose=_vector(where, "default_angles", list(pose), n),
        action_scale=_vector(where, "action_scale", spec.action_scale, n),
        terms=_terms(where, terms, n), history_order="time", lin_vel_frame="base",
        yaw_command="rate", heading_gain=0.5, max_yaw_rate=1.0, source=where,
        **_common(where, n, action_clip=None, kp=spec.kps, kd=spec.kds, sim_dt=spec.simulation_dt,
                  decimation=spec.control_decimation, obs_clip=None, history=1),
    )


# --------------------------------------------------------------------------- loading


def policy_config_from_dict(data: dict[str, Any], where: str = "policy description") -> PolicyConfig:
    """A :class:`PolicyConfig` from a parsed YAML mapping of either format."""
    if not isinstance(data, dict):
        raise QuadretargetError(f"{where} must hold a mapping at top level")
    if any(k in data for k in DEPLOY_KEYS):
        return _from_deploy(data, where)
    return _from_project(data, where)


def load_policy_config(path: str | Path, robot: str | None = None) -> PolicyConfig:
    """Read and validate the policy description ``path`` (either format); ``robot``
    (``--robot``) replaces the robot it names."""
    p = Path(path)
    where = f"policy description {p}"
    text = read_text_bounded(p, "policy description", 1 << 20)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = " ".join(str(exc).split())[:160]
        raise QuadretargetError(f"{where} is not valid YAML: {first}") from None
    return policy_config_from_dict(data, where).with_robot(robot)
