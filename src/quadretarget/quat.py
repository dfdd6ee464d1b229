"""Quaternion helpers in the motion-imitation convention: ``[x, y, z, w]``, Hamilton product.

All functions take and return numpy float arrays of shape (4,) (quaternions) or (3,)
(vectors); nothing here normalises silently unless its name says so.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = np.finfo(float).eps * 4.0
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (rotation ``b`` first, then ``a``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def normalize(q: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(q))
    if n < _EPS:
        return IDENTITY.copy()
    return np.asarray(q, dtype=float) / n


def standardize(q: np.ndarray) -> np.ndarray:
    """The same rotation with ``w >= 0``."""
    return -q if q[3] < 0 else np.asarray(q, dtype=float)


def about_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` (rad) about world z."""
    return np.array([0.0, 0.0, math.sin(0.5 * angle), math.cos(0.5 * angle)])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vector ``v`` (3,) rotated by the unit quaternion ``q``."""
    x, y, z, w = (float(c) for c in q)
    vx, vy, vz = (float(c) for c in v)
    tx = 2.0 * (y * vz - z * vy)  # t = 2 u x v
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.array(
        [
            vx + w * tx + (y * tz - z * ty),  # v + w t + u x t
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx),
        ]
    )


def heading(q: np.ndarray) -> float:
    """Heading (rad) of a rotation: the angle of its rotated x axis in the world x-y plane."""
    d = rotate(q, np.array([1.0, 0.0, 0.0]))
    return math.atan2(d[1], d[0])


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3,3) of a unit quaternion."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def angle(q: np.ndarray) -> float:
    """Rotation angle (rad, in [0, pi]) of a unit quaternion."""
    w = min(1.0, abs(float(q[3])))
    return 2.0 * math.acos(w)


def slerp(q0: np.ndarray, q1: np.ndarray, fraction: float) -> np.ndarray:
    """Spherical interpolation along the shorter arc; ``fraction`` in [0, 1]."""
    a = normalize(q0)
    b = normalize(q1)
    if fraction == 0.0:
        return a
    if fraction == 1.0:
        return b
    d = float(np.dot(a, b))
    if abs(abs(d) - 1.0) < _EPS:
        return a
    if d < 0.0:
        d = -d
        b = -b
    ang = math.acos(d)
    if abs(ang) < _EPS:
        return a
    s = 1.0 / math.sin(ang)
    return a * (math.sin((1.0 - fraction) * ang) * s) + b * (math.sin(fraction * ang) * s)


def euler_zyx(q: np.ndarray) -> np.ndarray:
    """Euler angles ``[yaw, pitch, roll]`` (ZYX, R = Rz Ry Rx) of a unit quaternion."""
    x, y, z, w = q
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    s = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    pitch = math.asin(s)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return np.array([yaw, pitch, roll])
