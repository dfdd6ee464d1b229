"""A reference's legs kept apart: the front legs and the hind legs never across each other.

A policy's roll-out may cross its legs: the source robot was simulated without
self-collision, and a fast turn sweeps a standing front foot under the body while the other
front leg swings past it (the A1 left turn near 1 s: the swing foot 6 cm across the standing
one). On the target, whose legs collide, a reference like that asks for the impossible, and
its footholds and swing joints pull the MPC (its foot and swing-joint weights) against the
legs' distance constraint (:mod:`quadretarget.hkd.symbolic`). Per lateral pair (FR, FL and
HR, HL), in the reference's heading frame at each node (left axis ``(-sin yaw, cos yaw)``),
with ``gap`` the smallest lateral gap (``leg_gap`` times the pair's nominal lateral foot
spacing, as the MPC's):

1. Footholds, in the order the feet land: a stance's foothold is moved outward (right for a
   right leg, left for a left one, along the heading's left axis at mid-stance) until it is
   ``gap`` clear of the other leg's foothold at every node where both stand; the same
   reach check as every foothold (:func:`fits`), the move shortened until it holds.
2. Swing joints: a swing foot (the forward kinematics of its joints) closer than ``gap``
   to the other leg's foot (its foothold, or its swing foot) is moved out by the shortfall,
   its joints solved again (:func:`~quadretarget.robots.kinematics.leg_ik` from the old
   ones, within the joint limits); ``foot_rel`` follows.

:func:`keep_apart` returns what it moved (:class:`ApartStats`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from quadretarget.core.schedule import true_runs
from quadretarget.errors import QuadretargetError
from quadretarget.robots import Robot
from quadretarget.robots.kinematics import centred_footprint, foot_position, leg_ik
from quadretarget.spatial import rot_zyx

PAIRS = ((0, 1), (2, 3))  # (right, left): front, hind


@dataclass(frozen=True)
class ApartStats:
    """What :func:`keep_apart` moved: ``footholds`` stances moved outward (their largest
    move ``foothold_max_m``, m), ``swing_nodes`` swing nodes whose joints were solved again
    (largest move ``swing_max_m``, m), ``short_nodes`` nodes still closer than the gap after
    it (out of reach)."""

    footholds: int = 0
    foothold_max_m: float = 0.0
    swing_nodes: int = 0
    swing_max_m: float = 0.0
    short_nodes: int = 0

    def line(self) -> str:
        """One line for the reports."""
        out = (f"legs kept apart: {self.footholds} footholds moved out (up to"
               f" {100 * self.foothold_max_m:.1f} cm), {self.swing_nodes} swing nodes"
               f" (up to {100 * self.swing_max_m:.1f} cm)")
        if self.short_nodes:
            out += f", {self.short_nodes} nodes still closer (out of reach)"
        return out


def pair_gaps(robot: Robot, ratio: float) -> tuple[float, float]:
    """m: the smallest lateral gap of the front legs and of the hind legs, ``ratio`` times
    their nominal lateral foot spacing (the centred footprint)."""
    feet = centred_footprint(robot)
    return (float(ratio * (feet[1, 1] - feet[0, 1])), float(ratio * (feet[3, 1] - feet[2, 1])))


def _lateral(eul: np.ndarray) -> np.ndarray:
    """(n, 2) the heading's left axis of every node."""
    yaw = eul[:, 0]
    return np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)


def keep_apart(
    robot: Robot, ratio: float, contact: np.ndarray, joint: np.ndarray, pos: np.ndarray,
    eul: np.ndarray, feet: np.ndarray, fits: Callable[[int, np.ndarray, list[int]], bool],
) -> ApartStats:
    """In place (module docstring): ``joint`` (n, 12) swing joints, ``feet`` (n, 4, 3)
    ``foot_rel`` (stance: foothold - CoM; swing: FK of the joints), of a reference with
    flags ``contact`` (n, 4), CoM ``pos`` and ``eul`` (n, 3); ``fits(leg, xy, nodes)``:
    whether a foothold at ``xy`` (2,) world is within reach at those nodes."""
    left = _lateral(eul)
    moved, moved_max = 0, 0.0
    for (r, lf), gap in zip(PAIRS, pair_gaps(robot, ratio), strict=True):
        stances = sorted(
            [(k0, k1, i) for i in (r, lf) for k0, k1 in true_runs(contact[:, i])])
        for k0, k1, i in stances:
            j = lf if i == r else r
            d = _move_foothold(i, j, k0, k1, gap, contact, pos, feet, left, fits)
            if d > 0:
                moved += 1
                moved_max = max(moved_max, d)
    nodes, swing_max = _swing_apart(robot, contact, joint, pos, eul, feet, left, ratio)
    short = _short_nodes(robot, ratio, feet, left)
    return ApartStats(moved, moved_max, nodes, swing_max, short)


def _move_foothold(i: int, j: int, k0: int, k1: int, gap: float, contact: np.ndarray,
                   pos: np.ndarray, feet: np.ndarray, left: np.ndarray,
                   fits: Callable[[int, np.ndarray, list[int]], bool]) -> float:
    """Step 1 for the stance [k0, k1) of leg ``i`` against leg ``j``'s footholds that
    stand by then (earlier landings); returns how far it moved, m (0: clear)."""
    both = np.flatnonzero(contact[k0:k1, j]) + k0
    both = both[[_landed_before(contact, j, int(k), k0) for k in both]] if len(both) else both
    if not len(both):
        return 0.0
    side = 1.0 if i % 2 else -1.0
    foothold = pos[k0] + feet[k0, i]
    other = pos[both] + feet[both, j]
    short = gap - side * np.einsum("kd,kd->k", left[both], (foothold - other)[:, :2])
    need = float(short.max())
    if need <= 0.0:
        return 0.0
    km = (k0 + k1 - 1) // 2
    step = side * need * left[km]
    checks = [k0, km, k1 - 1]
    frac = 1.0
    if not fits(i, foothold[:2] + step, checks):
        a, b = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (a + b)
            if fits(i, foothold[:2] + mid * step, checks):
                a = mid
            else:
                b = mid
        frac = a
    if frac <= 0.0:
        return 0.0
    new = foothold.copy()
    new[:2] += frac * step
    feet[k0:k1, i] = new[None, :] - pos[k0:k1]
    return float(frac * need)


def _landed_before(contact: np.ndarray, j: int, k: int, k0: int) -> bool:
    """Whether leg ``j``'s stance holding node ``k`` began at or before node ``k0``."""
    start = k
    while start > 0 and contact[start - 1, j]:
        start -= 1
    return start <= k0


def _swing_apart(robot: Robot, contact: np.ndarray, joint: np.ndarray, pos: np.ndarray,
                 eul: np.ndarray, feet: np.ndarray, left: np.ndarray,
                 ratio: float) -> tuple[int, float]:
    """Step 2: swing feet moved out of the other leg's way; (nodes changed, largest move m)."""
    n_changed, worst = 0, 0.0
    rot = None
    for (r, lf), gap in zip(PAIRS, pair_gaps(robot, ratio), strict=True):
        for i in (r, lf):
            j = lf if i == r else r
            side = 1.0 if i % 2 else -1.0
            for k in np.flatnonzero(~contact[:, i]):
                p = pos[k] + feet[k, i]
                other = pos[k] + feet[k, j]
                short = gap - side * float(left[k] @ (p - other)[:2])
                if short <= 0.0:
                    continue
                if not contact[k, j] and i == lf:
                    short *= 0.5  # both swing: each moves half
                if rot is None:
                    rot = rot_zyx(eul)
                want = p.copy()
                want[:2] += side * short * left[k]
                q = _solve(robot, i, rot[k].T @ (want - pos[k]) + robot.com_offset,
                           joint[k, 3 * i: 3 * i + 3])
                if q is None:
                    continue
                joint[k, 3 * i: 3 * i + 3] = q
                feet[k, i] = rot[k] @ (foot_position(robot, i, q) - robot.com_offset)
                n_changed += 1
                worst = max(worst, short)
    return n_changed, worst


def _solve(robot: Robot, leg: int, p_base: np.ndarray, q0: np.ndarray) -> np.ndarray | None:
    """Joint angles (3,) of ``leg`` putting its foot at ``p_base`` (base frame) from ``q0``,
    clipped to the joint limits; None out of reach."""
    try:
        q = leg_ik(robot, leg, p_base, q_init=q0)
    except QuadretargetError:
        return None
    s = slice(3 * leg, 3 * leg + 3)
    return np.clip(q, robot.joint_lower[s], robot.joint_upper[s])


def _short_nodes(robot: Robot, ratio: float, feet: np.ndarray, left: np.ndarray) -> int:
    """Nodes where a pair's feet are still closer than its gap (1 mm tolerance)."""
    bad = np.zeros(len(feet), dtype=bool)
    for (r, lf), gap in zip(PAIRS, pair_gaps(robot, ratio), strict=True):
        d = np.einsum("kd,kd->k", left, (feet[:, lf] - feet[:, r])[:, :2])
        bad |= d < gap - 1e-3
    return int(bad.sum())
