"""Per-robot simulator parameters: the robot description's ``sim:`` -> :class:`SimParams`.

The robot's hardware numbers (torque limits, rotor armature, joint damping and dry
friction) are the robot's own (:class:`quadretarget.robots.Robot`); these settings are only
what the simulators add: ground contact and engine settings, the defaults below unless the
robot's description file says otherwise. :func:`check_payload` and
:func:`check_friction` validate the two perturbations a simulator can be built with (a
trunk payload and a ground friction other than the preset's); the command line uses the
same checks.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Protocol

from quadretarget.config import from_dict
from quadretarget.errors import QuadretargetError


class _HasSimSettings(Protocol):
    """What :func:`sim_params` reads of a :class:`quadretarget.robots.Robot`."""

    @property
    def name(self) -> str: ...

    @property
    def sim_settings(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class SimParams:
    """Contact and engine settings of one robot in the target simulators.

    Attributes:
      foot_friction: Coulomb friction coefficient of every robot-floor contact (both
        simulators; MuJoCo takes the max of the two geoms, so floor and robot share it;
        PyBullet multiplies, so its plane gets 1).
      torsional_friction: MuJoCo torsional friction, m (used with condim >= 4 only).
      rolling_friction: MuJoCo rolling friction, m (used with condim 6 only).
      contact_timeconst: MuJoCo contact ``solref`` time constant, s (>= 2 physics_dt).
      contact_dampratio: MuJoCo contact ``solref`` damping ratio.
      elliptic_cone: MuJoCo friction cone elliptic (True) or pyramidal (False).
      mujoco_dt: default MuJoCo physics step, s.
      pybullet_dt: default PyBullet physics step, s.
      pybullet_solver_iterations: PyBullet constraint-solver iterations per step.
      pybullet_spinning_friction: PyBullet spinning (torsional) friction of every robot
        link, replacing a URDF ``<contact>`` value (the Mini Cheetah's toes carry 0.3,
        which locks a stance foot's rotation about the contact normal: planned +3 N lateral
        stance forces came out as -28..+19 N and the trot fell within 2 s). MuJoCo's
        condim-3 contacts have no torsional friction; 0 keeps the two simulators alike.
    """

    foot_friction: float = 1.0
    torsional_friction: float = 0.005
    rolling_friction: float = 0.0001
    contact_timeconst: float = 0.005
    contact_dampratio: float = 1.0
    elliptic_cone: bool = False
    mujoco_dt: float = 0.001
    pybullet_dt: float = 0.001
    pybullet_solver_iterations: int = 50
    pybullet_spinning_friction: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.foot_friction <= 5.0:
            raise ValueError(f"foot_friction must be in (0, 5], got {self.foot_friction}")
        if self.contact_timeconst <= 0 or self.contact_dampratio <= 0:
            raise ValueError("contact_timeconst and contact_dampratio must be positive")
        if self.mujoco_dt <= 0 or self.pybullet_dt <= 0:
            raise ValueError("mujoco_dt and pybullet_dt must be positive")
        if self.pybullet_spinning_friction < 0:
            raise ValueError("pybullet_spinning_friction must be >= 0")
        if self.pybullet_solver_iterations < 1:
            raise ValueError("pybullet_solver_iterations must be >= 1")


def sim_params(robot: _HasSimSettings) -> SimParams:
    """``robot``'s simulator settings: the defaults of :class:`SimParams`, changed by its
    description's ``sim:``."""
    return from_dict(SimParams, dict(robot.sim_settings), f"{robot.name}: sim")


# the largest payload accepted, as a multiple of the robot's own mass
MAX_PAYLOAD_RATIO = 2.0
# the largest ground friction coefficient accepted
MAX_FRICTION = 3.0


def check_payload(payload: float | None, robot_mass: float, name: str = "payload") -> float:
    """A trunk payload, kg: None -> 0; else finite, >= 0 and at most
    :data:`MAX_PAYLOAD_RATIO` times ``robot_mass``. ``name`` is how the error message calls
    it (``--payload`` on the command line). Raises :class:`QuadretargetError`."""
    if payload is None:
        return 0.0
    limit = MAX_PAYLOAD_RATIO * float(robot_mass)
    try:
        v = float(payload)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and 0.0 <= v <= limit):
        raise QuadretargetError(
            f"{name} must be a mass in kg from 0 to {limit:.2f} ({MAX_PAYLOAD_RATIO:g} x the"
            f" robot's {float(robot_mass):.2f} kg), got {payload}"
        )
    return v


def check_friction(friction: float | None, name: str = "friction") -> float | None:
    """A ground-foot friction coefficient: None (the robot preset's ``foot_friction``) or
    finite with 0 < mu <= :data:`MAX_FRICTION`. Raises :class:`QuadretargetError`."""
    if friction is None:
        return None
    try:
        v = float(friction)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and 0.0 < v <= MAX_FRICTION):
        raise QuadretargetError(
            f"{name} must be a friction coefficient in (0, {MAX_FRICTION:g}], got {friction}"
        )
    return v


def with_friction(params: SimParams, friction: float | None) -> SimParams:
    """``params`` with ``foot_friction`` = ``friction`` (checked); None returns ``params``
    itself, unchanged."""
    mu = check_friction(friction)
    if mu is None:
        return params
    return dataclasses.replace(params, foot_friction=mu)
