"""Swing-foot trajectories: cubic Bezier in x, y; z up to lift-off + h and back down; and
the curve kept clear of the other leg of its pair.

Notation: ``p0`` lift-off foot position (3,) world, m; ``p1`` touchdown foot position (3,)
world, m; ``T`` swing duration, s; ``s = t / T`` in [0, 1] the swing phase. The cubic Bezier
with control points (p0, p0, p1, p1) is ``p0 + (p1 - p0) b(s)`` with ``b(s) = 3 s^2 - 2 s^3``:
zero velocity at both ends. The height rises on the first half from ``p0z`` to
``p0z + h`` and falls on the second half to ``p1z``, each half the same cubic.

Keeping clear (:func:`keep_clear`, the collision-free swing): the swing leg's shank (its
knee to the curve's foot point) stays ``clearance`` m, centre line to centre line, from the
other leg of its pair's shank (front: FR, FL; hind: HR, HL; that leg's measured knee and
foot), the closest distance of the two segments in 3-D: a foot lifting next to the other
leg's shank, or a curve that would cross it when the body turns fast over a standing foot
or the touchdown is across the other foot, moves out sideways (the heading frame's lateral
axis, outward: right for a right leg) by what keeps that distance, times
``smoothstep(s / RAMP)`` (no jump at lift-off), and the curve's lateral velocity and
acceleration inward are dropped. A foot well ahead of or behind the other leg passes it
with no push: the shanks are apart fore and aft (or, parallel, above each other).
"""

from __future__ import annotations

import numpy as np

from quadretarget.core.jit import njit


@njit(fastmath=False)
def _bezier(s: float) -> tuple[float, float, float]:  # pragma: no cover
    """b(s) = 3 s^2 - 2 s^3, db/ds and d2b/ds2, s clipped to [0, 1] (derivatives 0 outside)."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    return 3.0 * s * s - 2.0 * s * s * s, 6.0 * s * (1.0 - s), 6.0 - 12.0 * s


@njit(fastmath=False)
def swing_curve(p0, p1, height, duration, t, pos, vel, acc):  # pragma: no cover
    """:func:`swing_state` into ``pos``, ``vel``, ``acc`` (3,) (numba; ``duration`` > 0)."""
    s = t / duration
    b, db, ddb = _bezier(s)
    for i in range(2):
        d = p1[i] - p0[i]
        pos[i] = p0[i] + d * b
        vel[i] = d * db / duration
        acc[i] = d * ddb / duration**2
    top = p0[2] + height
    if s < 0.5:
        bz, dbz, ddbz = _bezier(2.0 * s)
        lo, dz = p0[2], top - p0[2]
    else:
        bz, dbz, ddbz = _bezier(2.0 * s - 1.0)
        lo, dz = top, p1[2] - top
    pos[2] = lo + dz * bz
    vel[2] = dz * dbz * 2.0 / duration
    acc[2] = dz * ddbz * 4.0 / duration**2


def swing_state(
    p0: np.ndarray, p1: np.ndarray, height: float, duration: float, t: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired foot position (3,) m, velocity (3,) m/s and acceleration (3,) m/s^2, world,
    ``t`` s after lift-off.

    ``t`` outside [0, duration] is clipped (before lift-off: at p0; after touchdown: at p1,
    at rest).
    """
    if duration <= 0.0:
        raise ValueError("swing duration must be positive")
    pos, vel, acc = np.empty(3), np.empty(3), np.empty(3)
    swing_curve(np.asarray(p0, dtype=float), np.asarray(p1, dtype=float), float(height),
                float(duration), float(t), pos, vel, acc)
    return pos, vel, acc


def swing_point(
    p0: np.ndarray, p1: np.ndarray, height: float, duration: float, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """Desired foot position (3,) m and velocity (3,) m/s, world (:func:`swing_state`)."""
    pos, vel, _ = swing_state(p0, p1, height, duration, t)
    return pos, vel


RAMP = 0.1  # share of the swing over which the push out of the other leg's way comes in


@njit(fastmath=False)
def segment_distance(p1, q1, p2, q2):  # pragma: no cover
    """Closest distance, m, of the segments p1-q1 and p2-q2 (3,) (Ericson, Real-Time
    Collision Detection, 5.1.9)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = d1 @ d1
    e = d2 @ d2
    f = d2 @ r
    eps = 1e-12
    if a <= eps and e <= eps:
        s, t = 0.0, 0.0
    elif a <= eps:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = d1 @ r
        if e <= eps:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = d1 @ d2
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    d = (p1 + d1 * s) - (p2 + d2 * t)
    return np.sqrt(d @ d)


@njit(fastmath=False)
def keep_clear(out, knee, other_knee, other_foot, clearance, s, pos, vel,
               acc):  # pragma: no cover
    """In place, the swing point ``pos``, ``vel``, ``acc`` (3,) world moved along ``out``
    (3,) (the horizontal outward unit vector) until the swing shank (``knee`` to ``pos``)
    is ``clearance`` m from the other leg's (``other_knee`` to ``other_foot``), times the
    ramp of the swing phase ``s`` (module docstring). Returns the push, m (0: clear)."""
    if segment_distance(knee, pos, other_knee, other_foot) >= clearance:
        return 0.0
    lo, hi = 0.0, 2.0 * clearance
    for _ in range(12):  # the shortest outward move that clears (distance grows with it)
        mid = 0.5 * (lo + hi)
        if segment_distance(knee, pos + mid * out, other_knee, other_foot) >= clearance:
            hi = mid
        else:
            lo = mid
    r = min(max(s / RAMP, 0.0), 1.0)
    push = hi * r * r * (3.0 - 2.0 * r)
    for i in range(2):
        pos[i] += push * out[i]
    for v in (vel, acc):
        lat = v[0] * out[0] + v[1] * out[1]
        if lat < 0.0:
            v[0] -= lat * out[0]
            v[1] -= lat * out[1]
    return push
