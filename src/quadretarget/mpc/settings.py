"""Typed MPC settings, read from ``presets/mpc_*.yaml`` (unknown keys are rejected)."""

from __future__ import annotations

import dataclasses

from quadretarget.config import load_preset
from quadretarget.hkd.problem import PenaltyRules
from quadretarget.solver.ddp import DDPSettings

Vec3 = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class Weights:
    """Running-cost weights (diagonals; the running cost is multiplied by dt).

    eul, pos, omega, vel: body tracking (yaw pitch roll; x y z world; body; world).
    swing_joint: per joint (abad, hip, knee) of a swinging leg, tracking the reference.
    foot: per world axis, stance foot minus CoM vs the reference ``foot_rel``.
    force, joint_velocity: controls vs reference (m g / n_stance up; zero).
    smooth_force, smooth_joint_velocity: pull toward the previous solution.
    """

    eul: Vec3 = (10.0, 5.0, 5.0)
    pos: Vec3 = (0.0, 0.0, 20.0)
    omega: Vec3 = (0.1, 0.1, 0.5)
    vel: Vec3 = (4.0, 4.0, 10.0)
    swing_joint: Vec3 = (0.5, 0.5, 0.5)
    foot: Vec3 = (0.0, 20.0, 0.0)
    force: float = 0.2
    joint_velocity: float = 0.5
    smooth_force: float = 0.0
    smooth_joint_velocity: float = 0.0


@dataclasses.dataclass(frozen=True)
class Terminal:
    """Terminal weights: ``scale * state_scale * Q`` (24 entries: body 12, then per leg
    joint weights of a swinging leg), and the foot regularization times ``foot_scale``."""

    scale: float = 20.0
    body_scale: tuple[float, ...] = (0.5, 0.5, 0.5, 0, 0, 15, 1, 0.5, 1, 1, 1, 1)
    joint_scale: float = 0.5
    foot_scale: float = 20.0


@dataclasses.dataclass(frozen=True)
class Constraints:
    """Friction pyramid and swing clearance (relaxed barrier), touchdown (AL)."""

    friction_mu: float = 0.6
    friction_eps: float = 0.1
    friction_delta: float = 1.0  # N
    clearance_eps: float = 0.1
    clearance_delta: float = 0.01  # m
    touchdown_sigma: float = 100.0
    touchdown_lambda: float = 0.0
    rules: PenaltyRules = dataclasses.field(default_factory=PenaltyRules)


@dataclasses.dataclass(frozen=True)
class MPCSettings:
    """Everything the HKD-MPC needs besides the robot and the reference."""

    dt: float = 0.011
    nodes: int = 42
    # rigid-body inertia of the model: "articulated" (what the base shows with torque-
    # controlled legs, robots.inertia.articulated_inertia) or "composite" (legs welded,
    # robot.lumped_inertia)
    body_inertia: str = "articulated"
    q_default: Vec3 = (0.0, -0.8, 1.8)  # swing joints after lift-off (canonical, rad)
    weights: Weights = dataclasses.field(default_factory=Weights)
    terminal: Terminal = dataclasses.field(default_factory=Terminal)
    constraints: Constraints = dataclasses.field(default_factory=Constraints)
    solver: DDPSettings = dataclasses.field(default_factory=DDPSettings)
    first_solver: DDPSettings = dataclasses.field(
        default_factory=lambda: DDPSettings(max_outer=15, max_inner=10)
    )

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.nodes >= 2):
            raise ValueError("dt must be > 0 and nodes >= 2")
        if self.body_inertia not in ("articulated", "composite"):
            raise ValueError(f"body_inertia must be articulated or composite, got {self.body_inertia!r}")
        if len(self.terminal.body_scale) != 12:
            raise ValueError("terminal.body_scale needs 12 entries")

    @property
    def horizon(self) -> float:
        return self.dt * self.nodes


def load_mpc_settings(name: str = "mpc_default") -> MPCSettings:
    """Read ``presets/<name>.yaml`` (or a YAML path) into :class:`MPCSettings`."""
    return load_preset(MPCSettings, name)
