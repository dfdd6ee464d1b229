"""Typed MPC settings, read from ``presets/mpc_*.yaml`` (unknown and missing keys are rejected).

The preset is the only source of these numbers: no field of :class:`MPCSettings`,
:class:`Weights`, :class:`Terminal` or :class:`Constraints` has a default. Code that needs a
variant loads the preset and ``dataclasses.replace``-s what it changes. The numbers are
stated for one robot (the Mini Cheetah); ``size`` scales them to another
(:mod:`quadretarget.robots.size`, :meth:`MPCSettings.sized`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from quadretarget.config import load_preset
from quadretarget.hkd.problem import PenaltyRules
from quadretarget.robots.size import SizeRules, sized
from quadretarget.solver.ddp import DDPSettings

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot

Vec3 = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class Weights:
    """Running-cost weights (diagonals; the running cost is multiplied by dt).

    eul, pos, omega, vel: body tracking (yaw pitch roll; forward left up in the reference's
    heading frame; body axes; forward left up).
    swing_joint: per joint (abad, hip, knee) of a swinging leg, tracking the reference.
    foot: per heading-frame axis, stance foot minus CoM vs the reference ``foot_rel``.
    force, joint_velocity: controls vs reference (m g / n_stance up; zero).
    smooth_force, smooth_joint_velocity: pull toward the previous solution.
    """

    eul: Vec3
    pos: Vec3
    omega: Vec3
    vel: Vec3
    swing_joint: Vec3
    foot: Vec3
    force: float
    joint_velocity: float
    smooth_force: float
    smooth_joint_velocity: float


@dataclasses.dataclass(frozen=True)
class Terminal:
    """Terminal weights: ``scale * state_scale * Q`` (24 entries: body 12, then per leg
    joint weights of a swinging leg), and the foot regularization times ``foot_scale``."""

    scale: float
    body_scale: tuple[float, ...]
    joint_scale: float
    foot_scale: float


@dataclasses.dataclass(frozen=True)
class LegGap:
    """The legs' distance constraint (:mod:`quadretarget.hkd.symbolic`): the front legs and
    the hind legs keep a lateral gap (feet, footholds, swing knees; the body's heading
    frame) of at least ``ratio`` times the pair's nominal lateral distance between its
    feet (the robot's centred footprint), less ``slope (sqrt(dx^2 + soft^2) - soft)`` for
    feet ``dx`` apart fore and aft (shanks pass each other closer when the feet are not
    side by side), a relaxed barrier of weight ``eps`` and
    relaxation ``delta`` (m); a leg that lifted off counts with its last foothold for
    the first ``lifting`` share of its swing (:func:`quadretarget.mpc._horizon.fill_leg_gap`).
    ``enabled`` false: the model without it (its own generated code, the one the MPC had
    before)."""

    enabled: bool
    ratio: float
    slope: float  # the gap's relief per m of the feet's fore-aft distance
    soft: float  # m, the relief's rounding length
    eps: float
    delta: float  # m
    lifting: float

    def __post_init__(self) -> None:
        if not 0.0 < self.ratio < 1.0:
            raise ValueError(f"leg_gap.ratio must be in (0, 1), got {self.ratio}")
        if not 0.0 <= self.lifting <= 1.0:
            raise ValueError(f"leg_gap.lifting must be in [0, 1], got {self.lifting}")
        if self.eps < 0 or self.delta <= 0 or self.slope < 0 or self.soft <= 0:
            raise ValueError("leg_gap: eps >= 0, delta > 0, slope >= 0 and soft > 0")


@dataclasses.dataclass(frozen=True)
class Constraints:
    """Friction pyramid, swing clearance and the legs' gap (relaxed barriers), touchdown
    (AL)."""

    friction_mu: float
    friction_eps: float
    friction_delta: float  # N
    clearance_eps: float
    clearance_delta: float  # m
    touchdown_sigma: float
    touchdown_lambda: float
    leg_gap: LegGap
    rules: PenaltyRules


@dataclasses.dataclass(frozen=True)
class MPCSettings:
    """Everything the HKD-MPC needs besides the robot and the reference."""

    dt: float
    nodes: int
    # shortest contact phase a reference should hold, in nodes (read by references through
    # quadretarget.core.schedule.node_timing; here it is validated with the rest)
    min_phase_nodes: int
    # rigid-body inertia of the model: "articulated" (what the base shows with torque-
    # controlled legs, robots.inertia.articulated_inertia) or "composite" (legs welded,
    # robot.lumped_inertia)
    body_inertia: str
    q_default: tuple[float, ...]  # swing joints after lift-off (canonical, rad): 3 or 12
    # horizontal force reference: "static" zero (paper era) or "accelerating", the
    # reference's own m a_xy over the stance feet (quadretarget.mpc.forces)
    force_reference: str
    weights: Weights
    terminal: Terminal
    constraints: Constraints
    solver: DDPSettings
    first_solver: DDPSettings  # the first (cold) solve's budget
    size: SizeRules  # the robot the numbers are stated for, and how they scale to another

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.nodes >= 2):
            raise ValueError("dt must be > 0 and nodes >= 2")
        if not 1 <= self.min_phase_nodes < self.nodes:
            raise ValueError("min_phase_nodes must be 1 .. nodes - 1")
        if self.body_inertia not in ("articulated", "composite"):
            raise ValueError(f"body_inertia must be articulated or composite, got {self.body_inertia!r}")
        if self.force_reference not in ("static", "accelerating"):
            raise ValueError(f"force_reference must be static or accelerating, got {self.force_reference!r}")
        if len(self.terminal.body_scale) != 12:
            raise ValueError("terminal.body_scale needs 12 entries")
        if len(self.q_default) not in (3, 12):
            raise ValueError("q_default needs 3 or 12 joint angles")

    def sized(self, robot: Robot) -> MPCSettings:
        """These settings for ``robot``: every number ``size.rules`` names scaled."""
        return sized(self, self.size, robot)

    @property
    def horizon(self) -> float:
        return self.dt * self.nodes


def load_mpc_settings(name: str = "mpc_default") -> MPCSettings:
    """Read ``presets/<name>.yaml`` (or a YAML path) into :class:`MPCSettings`."""
    return load_preset(MPCSettings, name)
