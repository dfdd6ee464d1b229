"""Rotations in the project's conventions, numpy, one place for every stage.

Euler angles ``eul = [yaw, pitch, roll]`` (ZYX): ``R = Rz(yaw) Ry(pitch) Rx(roll)``, body
to world. Quaternions here are ``[w, x, y, z]`` (the simulators' state convention); the
PyBullet-order ``[x, y, z, w]`` algebra of the policies' environment is :mod:`quadretarget.quat`.
"""

from __future__ import annotations

import math

import numpy as np


def rot_zyx(eul: np.ndarray) -> np.ndarray:
    """Body->world rotation(s) [..., 3, 3] for Euler angles [..., 3] (yaw, pitch, roll)."""
    e = np.asarray(eul, dtype=float)
    y, p, r = e[..., 0], e[..., 1], e[..., 2]
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    R = np.empty(e.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def rot2(yaw: float) -> np.ndarray:
    """Rotation [2, 2] of the horizontal plane by ``yaw`` rad (heading frame -> world)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def rot_z(yaw: float) -> np.ndarray:
    """Rotation [3, 3] about world z by ``yaw`` rad."""
    return rot_zyx(np.array([yaw, 0.0, 0.0]))


def eul_from_rot(R: np.ndarray) -> np.ndarray:
    """(3, 3) body->world rotation -> (3,) [yaw, pitch, roll] with R = Rz Ry Rx."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    return np.array([yaw, pitch, roll])


def wrap_to_pi(a):
    """Angle(s) mapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def quat_from_eul(eul: np.ndarray) -> np.ndarray:
    """(3,) [yaw, pitch, roll] ZYX -> (4,) quaternion [w, x, y, z] of Rz Ry Rx."""
    y, p, r = (0.5 * float(a) for a in eul)
    cy, sy, cp, sp, cr, sr = (
        math.cos(y), math.sin(y), math.cos(p), math.sin(p), math.cos(r), math.sin(r)
    )
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def rot_from_quat(quat: np.ndarray) -> np.ndarray:
    """(4,) [w, x, y, z] (normalized here) -> (3, 3) rotation matrix."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_rot(R: np.ndarray) -> np.ndarray:
    """(3,3) rotation -> (4,) [w, x, y, z] with w >= 0."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        parts = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        parts = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        parts = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        parts = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(parts)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q
