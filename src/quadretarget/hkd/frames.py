"""Rotation conventions of the HKD model (numpy): eul = [yaw, pitch, roll], ZYX."""

from __future__ import annotations

import numpy as np


def rotation_matrix(eul: np.ndarray) -> np.ndarray:
    """R (3,3) = Rz(yaw) Ry(pitch) Rx(roll), body -> world."""
    y, p, r = eul
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def wrap_to_pi(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
