"""The robot description every stage uses: numbers read from the URDF, in one convention.

Conventions (fixed for the whole codebase):

- Legs are ordered FR, FL, HR, HL (index 0..3); a joint vector (12,) holds per leg
  (abad, hip, knee).
- *Canonical* joint angles: abad positive about +x of the body, hip and knee positive
  about -y of the body, zero = leg straight down (the MIT Mini Cheetah's URDF convention).
  ``q_canonical = joint_sign * (q_urdf - joint_zero)``; both maps are derived from the URDF
  geometry (see :mod:`quadretarget.robots.registry`), never typed in.
- Body frame = the URDF base link frame; world z up, ground at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

LEG_NAMES = ("FR", "FL", "HR", "HL")
JOINT_NAMES_PER_LEG = ("abad", "hip", "knee")
N_LEGS = 4
N_JOINTS = 12


@dataclass(frozen=True)
class LegChain:
    """Kinematic chain of one leg, base frame to foot-sphere centre, URDF convention.

    Each of the three joints ``i`` has a placement relative to its parent joint (the base
    frame for the abad joint): rotation ``rot[i]`` (3,3) and translation ``trans[i]`` (3,)
    in m, and a unit rotation axis ``axis[i]`` (3,) in its own frame. ``foot`` (3,) is the
    foot-sphere centre in the knee joint's frame, m.
    """

    rot: np.ndarray  # (3, 3, 3)
    trans: np.ndarray  # (3, 3)
    axis: np.ndarray  # (3, 3)
    foot: np.ndarray  # (3,)


@dataclass(frozen=True)
class Robot:
    """A quadruped, every number from its URDF or its description file
    (:mod:`quadretarget.robots.description`).

    Array fields are numpy float arrays; shapes in brackets, units SI, frames as noted.
    """

    name: str
    urdf_path: Path
    total_mass: float  # kg, sum of all URDF link masses
    base_link: str
    base_mass: float  # kg
    base_com: np.ndarray  # [3] base frame, m
    base_inertia: np.ndarray  # [3,3] about the base link's CoM, base frame, kg m^2
    com_offset: np.ndarray  # [3] whole-body CoM in base frame at nominal stance, m
    lumped_inertia: np.ndarray  # [3,3] whole-body inertia about the CoM, base axes, kg m^2
    joint_names: tuple[str, ...]  # [12] URDF joint names in project order
    foot_links: tuple[str, ...]  # [4] URDF foot link names, FR FL HR HL
    joint_sign: np.ndarray  # [12] +-1
    joint_zero: np.ndarray  # [12] URDF angle of the canonical zero, rad
    joint_lower: np.ndarray  # [12] canonical, rad (-inf where unbounded)
    joint_upper: np.ndarray  # [12] canonical, rad (+inf where unbounded)
    torque_limits: np.ndarray  # [12] N m
    velocity_limits: np.ndarray  # [12] rad/s (inf where the URDF gives none)
    armature: np.ndarray  # [12] reflected rotor inertia, kg m^2
    joint_damping: np.ndarray  # [12] N m s
    joint_friction: np.ndarray  # [12] dry friction, N m
    foot_radius: float  # m, the foot link's collision sphere
    hip_positions: np.ndarray  # [4,3] abad joint origins, base frame, m
    link_lengths: dict[str, float]  # abad (lateral leg offset), thigh, calf, m
    nominal_q: np.ndarray  # [12] canonical standing pose, rad
    nominal_height: float  # m, base origin height with the feet on the ground at nominal_q
    legs: tuple[LegChain, ...] = field(repr=False)  # [4]
    # what get_robot takes to load this robot again: a registry name or the description
    # file's absolute path
    spec: str = ""
    description_path: Path | None = None  # the description file (None: none)
    mjcf_path: Path | None = None  # the robot's own MuJoCo model, where its makers publish one
    sim_settings: dict[str, Any] = field(default_factory=dict)  # SimParams keys -> values
    notes: tuple[str, ...] = ()  # what was derived or defaulted, one line each

    def to_project(self, q_urdf: np.ndarray) -> np.ndarray:
        """URDF joint angles [12] (project leg order) -> canonical angles [12]."""
        return self.joint_sign * (np.asarray(q_urdf, dtype=float) - self.joint_zero)

    def to_urdf(self, q: np.ndarray) -> np.ndarray:
        """Canonical joint angles [12] -> URDF joint angles [12] (project leg order)."""
        return self.joint_sign * np.asarray(q, dtype=float) + self.joint_zero

    def summary(self) -> dict:
        """Key numbers as plain JSON-able values (``quadretarget robots --json``)."""

        def r(a: np.ndarray) -> list:
            return np.round(np.asarray(a, dtype=float), 6).tolist()

        return {
            "name": self.name,
            "spec": self.spec or self.name,
            "urdf": str(self.urdf_path.name),
            "total_mass": round(self.total_mass, 6),
            "base_mass": round(self.base_mass, 6),
            "nominal_height": round(self.nominal_height, 6),
            "nominal_q": r(self.nominal_q[:3]),
            "hip_positions": r(self.hip_positions),
            "link_lengths": {k: round(v, 6) for k, v in self.link_lengths.items()},
            "foot_radius": round(self.foot_radius, 6),
            "com_offset": r(self.com_offset),
            "lumped_inertia": r(np.diag(self.lumped_inertia)),
            "torque_limits": r(self.torque_limits[:3]),
            "joint_sign": r(self.joint_sign[:3]),
        }
