"""One preset for every robot: the size rules that scale a preset's numbers to a robot.

A control or MPC preset states its numbers for one reference robot (``size.robot``, the
Mini Cheetah) and says, in its ``size.rules``, how each number that depends on size
changes for another robot::

    size:
      robot: mini_cheetah   # the robot the numbers are stated for
      mass: 8.9             # kg, the mass they are stated for (default: that robot's)
      rules:
        swing.kp: [1, -1]   # value x (m / mass)^1 x (l / l_ref)^-1
        stand.start_q: pose # a pose: joint by joint x the robot's standing pose / the reference's

``m`` is the robot's total mass, ``l`` its leg length (thigh + calf), ``l_ref`` the
reference robot's. The exponents follow dynamic similarity (lengths with ``l``, times
with ``sqrt(l / g)``, forces with ``m g``): a stiffness in N/m goes as ``m / l``, a
damping in N s/m as ``m / sqrt(l)``, a joint stiffness in N m/rad as ``m l``, a height
as ``l``, a time as ``sqrt(l)``, a weight on a squared force as ``m^-2``. A pose (a
3-tuple per leg, or 12 values) is scaled joint by joint by the robot's standing pose over
the reference's (and kept inside the robot's joint limits), so a knee that bends the other
way keeps its bend. A number a rule does
not name is the same for every robot. For the reference robot itself every rule is the
identity, bit for bit (its ratios are exactly 1).

:func:`sized` returns the settings dataclass with every ruled field scaled.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, TypeVar

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.robots.model import Robot

T = TypeVar("T")
POSE = "pose"


@dataclasses.dataclass(frozen=True)
class SizeRules:
    """A preset's ``size:`` block (module docstring)."""

    robot: str  # the reference robot's registry name
    rules: dict[str, Any]  # field path -> [mass exponent, leg exponent] or "pose"
    mass: float | None = None  # kg, the mass the numbers are stated for (None: the robot's)

    def __post_init__(self) -> None:
        if self.mass is not None and not (math.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"size.mass must be a positive mass, got {self.mass}")
        for key, rule in self.rules.items():
            if rule == POSE:
                continue
            if (not isinstance(rule, (list, tuple)) or len(rule) != 2
                    or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in rule)):
                raise ValueError(f"size rule {key}: needs [mass exponent, leg exponent] or"
                                 f" {POSE!r}, got {rule!r}")


def leg_length(robot: Robot) -> float:
    """Characteristic leg length of ``robot``: thigh + calf, m."""
    return float(robot.link_lengths["thigh"] + robot.link_lengths["calf"])


def _pose_ratio(robot: Robot, reference: Robot) -> np.ndarray:
    """(12,) the robot's standing pose over the reference's, joint by joint (1 where the
    reference's joint is at zero: that joint's stated value is kept)."""
    ref = np.asarray(reference.nominal_q, dtype=float)
    own = np.asarray(robot.nominal_q, dtype=float)
    safe = np.where(ref != 0.0, ref, 1.0)
    return np.where(ref != 0.0, own / safe, 1.0)


def sized(settings: T, rules: SizeRules, robot: Robot) -> T:
    """``settings`` (a dataclass) with every field ``rules`` names scaled to ``robot``."""
    from quadretarget.robots.registry import get_robot

    reference = get_robot(rules.robot)
    m = float(robot.total_mass) / (reference.total_mass if rules.mass is None else rules.mass)
    length = leg_length(robot) / leg_length(reference)
    pose = _pose_ratio(robot, reference)
    out = settings
    for path, rule in rules.rules.items():
        if rule == POSE:
            change = functools.partial(_pose, ratio=pose, lower=robot.joint_lower,
                                       upper=robot.joint_upper, path=path)
        else:
            a, b = (float(e) for e in rule)
            change = functools.partial(_scale, factor=m**a * length**b, path=path)
        out = _replace(out, path.split("."), change, path)
    return out


def _scale(value: Any, factor: float, path: str) -> Any:
    if isinstance(value, bool) or value is None:
        raise QuadretargetError(f"size rule {path}: not a number")
    if isinstance(value, (int, float)):
        return type(value)(value * factor) if isinstance(value, float) else value * factor
    if isinstance(value, tuple):
        return tuple(float(v) * factor for v in value)
    raise QuadretargetError(f"size rule {path}: not a number")


def _pose(value: Any, ratio: np.ndarray, lower: np.ndarray, upper: np.ndarray,
          path: str) -> tuple[float, ...]:
    v = np.asarray(value, dtype=float)
    if v.shape == (3,):
        v = np.tile(v, 4)
    if v.shape != (12,):
        raise QuadretargetError(f"size rule {path}: a pose needs 3 or 12 joint angles")
    return tuple(float(x) for x in np.clip(v * ratio, lower, upper))


def _replace(obj: Any, parts: list[str], change: Any, path: str) -> Any:
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise QuadretargetError(f"size rule {path}: {parts[0]!r} is not a setting")
    names = {f.name for f in dataclasses.fields(obj)}
    if parts[0] not in names:
        raise QuadretargetError(f"size rule {path}: no setting {parts[0]!r}"
                                f" (known: {', '.join(sorted(names))})")
    value = getattr(obj, parts[0])
    new = change(value) if len(parts) == 1 else _replace(value, parts[1:], change, path)
    return dataclasses.replace(obj, **{parts[0]: new})
