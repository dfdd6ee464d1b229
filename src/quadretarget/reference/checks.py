"""What a reference asks of its target, checked against the target and the MPC's node grid.

:func:`check_reference` measures, over a whole reference (lead-in and lead-out included):

- the schedule against the MPC: phases shorter than its shortest phase (the preset's
  ``min_phase_nodes`` node steps; a reference from a roll-out has none after its clean-up),
  and the shortest swing of each leg;
- the stance footholds against the target's legs: the largest hip-to-foot distance over
  every stance node as a share of thigh + calf, and the stance nodes a foot cannot reach
  at all (no inverse kinematics within the joint limits);
- the body against the support the schedule gives: over the nodes with three or four
  stance feet (the only ones whose support is a polygon), how often and how far the CoM's
  ground projection lies outside it. Two-foot phases (trot, pace) balance dynamically
  over the cycle and are not checked.

``quadretarget reference`` prints the result; ``reproduce`` puts it in its report.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from quadretarget.core.reference import Reference
from quadretarget.core.schedule import true_runs
from quadretarget.errors import QuadretargetError
from quadretarget.robots.kinematics import leg_ik
from quadretarget.robots.model import Robot
from quadretarget.spatial import rot_zyx

SUPPORT_TOL = 0.01  # m, a CoM projection closer than this to the support polygon counts as inside


def leg_extension(robot: Robot, leg: int, p_base: np.ndarray) -> float | None:
    """Hip-to-foot distance / (thigh + calf) of ``leg`` with its foot at ``p_base`` (3,)
    (base frame, m); None where no joint angles within the limits reach it."""
    try:
        q = leg_ik(robot, leg, p_base)
    except QuadretargetError:
        return None
    s = slice(3 * leg, 3 * leg + 3)
    if np.any(q < robot.joint_lower[s] - 1e-9) or np.any(q > robot.joint_upper[s] + 1e-9):
        return None
    l1, l2 = robot.link_lengths["thigh"], robot.link_lengths["calf"]
    return float(np.sqrt(max(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(q[2]), 0.0)) / (l1 + l2))


def outside_distance(points: np.ndarray) -> float:
    """Distance (m) of the origin outside the convex hull of ``points`` (K,2), K >= 3;
    0 inside or on it."""
    p = np.asarray(points, dtype=float)
    order = np.lexsort((p[:, 1], p[:, 0]))
    hull: list[np.ndarray] = []
    for sweep in (order, order[::-1]):  # monotone chain: lower then upper hull
        part: list[np.ndarray] = []
        for i in sweep:
            while len(part) >= 2 and _cross(part[-2], part[-1], p[i]) <= 0:
                part.pop()
            part.append(p[i])
        hull.extend(part[:-1])
    if len(hull) < 3:  # collinear: a segment
        a, b = p[order[0]], p[order[-1]]
        return _segment_distance(a, b)
    inside = all(_cross(hull[i], hull[(i + 1) % len(hull)], np.zeros(2)) >= 0
                 for i in range(len(hull)))
    if inside:
        return 0.0
    return min(_segment_distance(hull[i], hull[(i + 1) % len(hull)]) for i in range(len(hull)))


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _segment_distance(a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(-a @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab))


@dataclass(frozen=True)
class ReferenceChecks:
    """The result of :func:`check_reference`.

    min_phase_s: s, the MPC's shortest phase; phases_below_min: phases shorter (the first
    and last phase excepted: the horizon cuts them); shortest_phase_s: s, of the others.
    shortest_swing_s: per leg FR FL HR HL, s (None: the leg never swings).
    max_extension: largest stance hip-to-foot distance / (thigh + calf); out_of_reach:
    stance nodes (node x leg) that no joint angles within the limits reach.
    support_nodes: nodes with 3-4 stance feet; outside_support: of them, those whose CoM
    projection lies more than ``SUPPORT_TOL`` outside the feet's polygon;
    max_outside_m: the largest such distance, m.
    """

    min_phase_s: float
    phases_below_min: int
    shortest_phase_s: float
    shortest_swing_s: tuple[float | None, ...]
    max_extension: float
    out_of_reach: int
    support_nodes: int
    outside_support: int
    max_outside_m: float

    @property
    def ok(self) -> bool:
        """No phase too short for the MPC, no foothold out of reach, the CoM within the
        support of every three- and four-foot node."""
        return self.phases_below_min == 0 and self.out_of_reach == 0 and self.outside_support == 0

    def line(self) -> str:
        """One line for a report."""
        swing = ", ".join("-" if v is None else f"{v:.3f}" for v in self.shortest_swing_s)
        return (f"{self.phases_below_min} phases shorter than the MPC's {self.min_phase_s:g} s"
                f" (shortest {self.shortest_phase_s:.3f} s); shortest swing per leg {swing} s;"
                f" stance legs extended up to {self.max_extension:.0%} of thigh + calf,"
                f" {self.out_of_reach} stance nodes out of reach; CoM outside the support of"
                f" {self.outside_support} of {self.support_nodes} three- and four-foot nodes"
                f" (by up to {100 * self.max_outside_m:.1f} cm)")

    def as_dict(self) -> dict:
        d = asdict(self)
        d["shortest_swing_s"] = list(self.shortest_swing_s)
        d["ok"] = self.ok
        return {k: round(v, 4) if isinstance(v, float) else v for k, v in d.items()}


def check_reference(ref: Reference, robot: Robot, min_phase: float) -> ReferenceChecks:
    """:class:`ReferenceChecks` of ``ref`` for its target ``robot``; ``min_phase`` (s) is
    the MPC's shortest phase (:func:`quadretarget.core.schedule.node_timing`)."""
    if ref.robot != robot.name:
        raise QuadretargetError(f"reference is for {ref.robot}, not {robot.name}")
    dt = float(ref.dt)
    lengths = ref.schedule.end - ref.schedule.start
    inner = lengths[1:-1]
    below = int(np.sum(inner < min_phase - 1e-9))
    swings = []
    for leg in range(4):
        runs = [(b - a) * dt for a, b in true_runs(~ref.contact[:, leg])
                if a > 0 and b < len(ref.contact)]  # whole swings only
        swings.append(round(min(runs), 4) if runs else None)
    rot = rot_zyx(ref.eul)
    worst, unreachable = 0.0, 0
    for k, leg in zip(*np.nonzero(ref.contact), strict=True):
        p_base = rot[k].T @ ref.foot_rel[k, leg] + robot.com_offset
        e = leg_extension(robot, int(leg), p_base)
        if e is None:
            unreachable += 1
        else:
            worst = max(worst, e)
    many = np.flatnonzero(ref.contact.sum(axis=1) >= 3)
    dist = np.array([outside_distance(ref.foot_rel[k, ref.contact[k], :2]) for k in many])
    outside = int(np.sum(dist > SUPPORT_TOL))
    return ReferenceChecks(
        min_phase_s=round(min_phase, 6),
        phases_below_min=below,
        shortest_phase_s=float(inner.min()) if len(inner) else float(lengths.min()),
        shortest_swing_s=tuple(swings),
        max_extension=worst,
        out_of_reach=unreachable,
        support_nodes=int(len(many)),
        outside_support=outside,
        max_outside_m=float(dist.max()) if len(dist) else 0.0,
    )
