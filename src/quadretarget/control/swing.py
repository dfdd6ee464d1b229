"""Swing-foot trajectories: cubic Bezier in x, y; z up to lift-off + h and back down.

Notation: ``p0`` lift-off foot position (3,) world, m; ``p1`` touchdown foot position (3,)
world, m; ``T`` swing duration, s; ``s = t / T`` in [0, 1] the swing phase. The cubic Bezier
with control points (p0, p0, p1, p1) is ``p0 + (p1 - p0) b(s)`` with ``b(s) = 3 s^2 - 2 s^3``:
zero velocity at both ends. The height rises on the first half from ``p0z`` to
``p0z + h`` and falls on the second half to ``p1z``, each half the same cubic.
"""

from __future__ import annotations

import numpy as np


def _bezier(s: float) -> tuple[float, float]:
    """Cubic Bezier blend b(s) = 3 s^2 - 2 s^3 and its derivative db/ds, s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 3.0 * s * s - 2.0 * s * s * s, 6.0 * s * (1.0 - s)


def swing_point(
    p0: np.ndarray, p1: np.ndarray, height: float, duration: float, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """Desired foot position (3,) m and velocity (3,) m/s, world, ``t`` s after lift-off.

    ``t`` outside [0, duration] is clipped (before lift-off: at p0; after touchdown: at p1).
    """
    if duration <= 0.0:
        raise ValueError("swing duration must be positive")
    s = t / duration
    b, db = _bezier(s)
    pos = np.empty(3)
    vel = np.empty(3)
    pos[:2] = p0[:2] + (p1[:2] - p0[:2]) * b
    vel[:2] = (p1[:2] - p0[:2]) * db / duration if 0.0 < s < 1.0 else 0.0
    top = p0[2] + height
    if s < 0.5:
        bz, dbz = _bezier(2.0 * s)
        pos[2] = p0[2] + (top - p0[2]) * bz
        vel[2] = (top - p0[2]) * dbz * 2.0 / duration if s > 0.0 else 0.0
    else:
        bz, dbz = _bezier(2.0 * s - 1.0)
        pos[2] = top + (p1[2] - top) * bz
        vel[2] = (p1[2] - top) * dbz * 2.0 / duration if s < 1.0 else 0.0
    return pos, vel
