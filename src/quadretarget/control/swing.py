"""Swing-foot trajectories: cubic Bezier in x, y; z up to lift-off + h and back down.

Notation: ``p0`` lift-off foot position (3,) world, m; ``p1`` touchdown foot position (3,)
world, m; ``T`` swing duration, s; ``s = t / T`` in [0, 1] the swing phase. The cubic Bezier
with control points (p0, p0, p1, p1) is ``p0 + (p1 - p0) b(s)`` with ``b(s) = 3 s^2 - 2 s^3``:
zero velocity at both ends. The height rises on the first half from ``p0z`` to
``p0z + h`` and falls on the second half to ``p1z``, each half the same cubic.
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
