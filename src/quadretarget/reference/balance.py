"""A reference's start made balanceable, :func:`balance_lead_in`: the lateral CoM of its
lead-in moved so that the target's dynamics allow it (the cart-table model's zero-moment
point inside each phase's support); and a reference's flights filled with support,
:func:`without_flights` (what the closed loop's recovery steps to after a push).

Why. A lead-in blends a gait in from a stand: the body's motion by a weight w (0 -> 1),
the contact schedule at once. A pace stands on one side's pair of feet at a time: a body
centred between them falls toward the side in the air (the zero-moment point, ZMP, cannot
leave the support line) unless it sways, over each stance, toward the feet that carry it.
A learned pace has that sway (times w in the blend: too little), a reference made as the
authors' post-processing makes it (``level_body``) has none, and a first phase on one
side's pair of feet needs the weight on that side before the step.

What. A balanced lead-in's four-leg stand lasts ``WEIGHT_SHIFT`` s longer than its still
part, so the body can shift its weight before the first step. From the still stand's end
to ``k_end`` (the shift, the blend and ``settle_time`` s more) the CoM's lateral
coordinate (the stand's heading frame) is the least-squares compromise of

- the ZMP of the cart-table model, ``p_k = c_k - (z_k / g) c''_k`` (``c''`` by central
  differences, ``z_k`` the reference's CoM height), on the support of node k: the convex
  hull of its stance footholds (the reference's, fixed in the world; one foot: its point;
  in flight ``c''_k = 0``), weight 1; the support target is the projection of the current
  ZMP onto that hull, iterated (``iterations``);
- the reference's own CoM, weight ``track_weight`` during the lead-in, rising to 1e3 over
  the last ``settle_time`` s so the motion joins the reference's at ``k_end``, and its
  velocity, weight ``VELOCITY_WEIGHT`` (without it the body bought millimetres of ZMP
  with tenths of m/s);
- the still stand and the last two nodes held (the body stands still, as
  :func:`~quadretarget.reference.leadout.starts_in_stand` has it, and ends on the
  reference's position and velocity).

The forward coordinate stays the reference's: shaped forward, the authors' A1 trot CSV
(its positions and velocities not each other's integral) asked 1.1 m/s of a 0.5 m/s blend
and tracked worse (RMS vx 0.020 -> 0.049 over 8 s). CoM velocity is the reference's plus
the shift's central difference; stance feet stay where the reference put them
(``foot_rel`` = foothold - new CoM); swing feet keep their offset from the body. One
banded linear solve per iteration, once per reference (tens of ms).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.linalg import solveh_banded

from quadretarget.constants import GRAVITY
from quadretarget.core.reference import Reference
from quadretarget.robots import Robot
from quadretarget.spatial import rot2

WEIGHT_SHIFT = 0.2  # s, four-leg stance added to a balanced lead-in's stand, the body free
ITERATIONS = 12
TRACK_WEIGHT = 0.02  # on the reference's CoM during the lead-in, against 1 on the ZMP
VELOCITY_WEIGHT = 0.01  # on the reference's CoM velocity (s^2): 0.1 m/s costs as 1 cm of ZMP
END_WEIGHT = 1e3  # at the end of the shaped window
HOLD_WEIGHT = 1e9  # on the first and last two nodes: held where the reference has them


def project_support(p: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """(2,) the point of the convex hull of ``feet`` (m, 2) nearest to ``p`` (2,) (m >= 1)."""
    return _project_hull(p, _hull(feet))


def _project_hull(p: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """:func:`project_support` onto a counter-clockwise hull (:func:`_hull`)."""
    if len(hull) == 1:
        return hull[0].copy()
    if len(hull) >= 3 and _inside(p, hull):
        return p.copy()
    best, best_d = hull[0].copy(), np.inf
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        ab = b - a
        den = float(ab @ ab)
        s = 0.0 if den <= 1e-18 else min(max(float((p - a) @ ab) / den, 0.0), 1.0)
        q = a + s * ab
        d = float((p - q) @ (p - q))
        if d < best_d:
            best, best_d = q, d
    return best


def _hull(pts: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (monotone chain) of 2-D points (m, 2)."""
    pts = np.unique(np.round(pts, 12), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    upper: list[np.ndarray] = []
    for q in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def _inside(p: np.ndarray, hull: np.ndarray) -> bool:
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) < 0:
            return False
    return True


def _node_hulls(contact: np.ndarray, feet: np.ndarray) -> list[np.ndarray]:
    """Per node the hull (:func:`_hull`) of its stance feet ``feet`` (m, 4, 2), one per run
    of equal feet (empty for a flight)."""
    out: list[np.ndarray] = []
    last_key: bytes | None = None
    hull = np.zeros((0, 2))
    for k in range(len(contact)):
        pts = feet[k, contact[k]]
        key = contact[k].tobytes() + np.round(pts, 9).tobytes()
        if key != last_key:
            hull = _hull(pts) if len(pts) else np.zeros((0, 2))
            last_key = key
        out.append(hull)
    return out


def _first_difference(m: int, dt: float) -> sparse.csr_matrix:
    """(m, m) sparse D with (D c)_k = (c_{k+1} - c_{k-1}) / (2 dt) for 0 < k < m-1 (rows 0 and
    m-1 zero)."""
    inner = np.r_[0.0, np.ones(m - 2), 0.0] / (2 * dt)
    return sparse.diags([-inner[1:], inner[:-1]], [-1, 1], format="csr")


def _second_difference(m: int, dt: float) -> sparse.csr_matrix:
    """(m, m) sparse D with (D c)_k = (c_{k+1} - 2 c_k + c_{k-1}) / dt^2 for 0 < k < m-1
    (rows 0 and m-1 zero)."""
    inner = np.r_[0.0, np.ones(m - 2), 0.0] / dt**2
    return sparse.diags([inner[1:], -2.0 * inner, inner[:-1]], [-1, 0, 1], format="csr")


def balance_lead_in(ref: Reference, robot: Robot, t_start: float, t_end: float,
                    settle_time: float = 0.3, track_weight: float = TRACK_WEIGHT,
                    iterations: int = ITERATIONS) -> Reference:
    """``ref`` with its horizontal CoM over [``t_start``, ``t_end`` + ``settle_time``] s
    shaped for balance (see the module docstring); ``t_start``: s, where the lead-in's
    stand ends (before, the body stands still where the reference has it), ``t_end``: s,
    where its blend ends. A reference shorter than that, or whose window needs no change,
    comes back as it is."""
    if robot.name != ref.robot:
        raise ValueError(f"balance for {robot.name!r} of a reference for {ref.robot!r}")
    dt = ref.dt
    m = int(round((t_end + settle_time) / dt)) + 1
    n0 = max(int(round(t_start / dt)), 1)  # nodes 0..n0 held: the stand, still
    if m - n0 < 8 or m > len(ref.time) - 2:
        return ref
    contact = np.asarray(ref.contact[:m], dtype=bool)
    # in the stand's heading frame (forward, left): only the lateral part is shaped
    head = rot2(-float(ref.eul[0, 0]))
    feet = (ref.pos[:m, None, :2] + ref.foot_rel[:m, :, :2]) @ head.T  # (m, 4, 2)
    z = ref.pos[:m, 2]
    r = ref.pos[:m, :2] @ head.T
    h = sparse.diags(z / GRAVITY) @ _second_difference(m, dt)  # c'' x z / g
    a_zmp = (sparse.identity(m) - h).tocsr()  # ZMP rows
    inner = np.zeros(m, dtype=bool)
    inner[1:-1] = True
    flight = ~contact.any(axis=1)
    wz = np.where(inner, 1.0, 0.0)
    n_settle = max(1, int(round(settle_time / dt)))
    ramp = np.clip((np.arange(m) - (m - 1 - n_settle)) / n_settle, 0.0, 1.0)
    wt = track_weight * (END_WEIGHT / track_weight) ** ramp
    wt[: n0 + 1] = HOLD_WEIGHT
    wt[-2:] = HOLD_WEIGHT
    # normal equations of sum wz |A c - target|^2 + wt |c - r|^2, A = a_zmp (stance) or h (flight)
    a = (sparse.diags(flight.astype(float)) @ h + sparse.diags((~flight).astype(float)) @ a_zmp).tocsr()
    at_w = (a.T @ sparse.diags(wz)).tocsr()
    d1 = _first_difference(m, dt)
    d1t_w = (d1.T @ sparse.diags(np.where(inner, VELOCITY_WEIGHT, 0.0))).tocsr()
    lhs = (at_w @ a + d1t_w @ d1 + sparse.diags(wt)).toarray()  # symmetric, bandwidth 2
    v_rhs = d1t_w @ (ref.vel[:m, :2] @ head.T)
    banded = np.zeros((3, m))  # the upper form of scipy.linalg.solveh_banded
    for d in range(3):
        banded[2 - d, d:] = np.diagonal(lhs, d)
    hulls = _node_hulls(contact, feet)
    c = r.copy()
    target = np.zeros((m, 2))
    for _ in range(iterations):
        p = a_zmp @ c
        for k in np.flatnonzero(~flight):
            target[k] = _project_hull(p[k], hulls[k])
        c_new = solveh_banded(banded, at_w @ target + v_rhs + wt[:, None] * r)
        c_new[:, 0] = r[:, 0]  # forward: the reference's
        done = np.abs(c_new - c).max() < 1e-6
        c = c_new
        if done:
            break
    c[: n0 + 1] = r[: n0 + 1]
    c[-2:] = r[-2:]
    if np.abs(c - r).max() < 1e-9:
        return ref
    c, r = c @ head, r @ head  # back to world axes
    pos = ref.pos.copy()
    vel = ref.vel.copy()
    shift = c - r
    pos[:m, :2] = c
    # the reference's velocity plus the shift's (central differences)
    vel[n0 + 1 : m - 1, :2] += (shift[n0 + 2 :] - shift[n0 : m - 2]) / (2 * dt)
    foot_rel = ref.foot_rel.copy()
    stance = contact[:, :, None] & np.array([True, True, False])
    foot_rel[:m] = np.where(stance, foot_rel[:m] - np.concatenate(
        [shift, np.zeros((m, 1))], axis=1)[:, None, :], foot_rel[:m])
    return Reference(
        robot=ref.robot, time=ref.time, eul=ref.eul, pos=pos, omega=ref.omega, vel=vel,
        joint=ref.joint, foot_rel=foot_rel, contact=ref.contact, schedule=ref.schedule,
        source=ref.source + " balanced_lead_in",
    )


def without_flights(ref: Reference) -> Reference | None:
    """``ref`` with every flight (no leg in stance) after its first node filled with the
    stance before it: the legs that would lift off stay where they stand until the next
    ones land (their swings start later and are shorter, the touchdowns keep their times).
    None if ``ref`` has no flight. What a disturbed body steps to for a while
    (:mod:`quadretarget.runtime.loop`: the recovery), a stride with flight giving it no
    support to recover with."""
    contact = np.asarray(ref.contact, dtype=bool)
    flight: np.ndarray = np.asarray(~contact.any(axis=1))
    flight[0] = False
    if not flight.any():
        return None
    contact = contact.copy()
    foot_rel = ref.foot_rel.copy()
    from quadretarget.core.schedule import ContactSchedule, true_runs

    for k0, k1 in true_runs(flight):
        legs = contact[k0 - 1]
        feet = ref.pos[k0 - 1] + foot_rel[k0 - 1]  # (4, 3) world
        contact[k0:k1] = legs
        foot_rel[k0:k1, legs] = feet[legs][None] - ref.pos[k0:k1, None]
    return Reference(
        robot=ref.robot, time=ref.time, eul=ref.eul, pos=ref.pos, omega=ref.omega,
        vel=ref.vel, joint=ref.joint, foot_rel=foot_rel, contact=contact,
        schedule=ContactSchedule.from_samples(ref.time, contact),
        source=ref.source + " without_flights",
    )
