"""Fast foot positions and Jacobians of all four legs in one call, for the 500 Hz loop.

The same chain as :mod:`quadretarget.robots.kinematics` (URDF joint placements and axes,
canonical angles ``q_urdf = sign * q + zero``), evaluated for the four legs at once in a
numba kernel; the test checks it against that module to 1e-12.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


@numba.njit(cache=True, fastmath=False)
def _fk_jac(rot, trans, axis, foot, sign, zero, q, pos_out, jac_out):  # pragma: no cover
    for leg in range(4):
        R = np.eye(3)
        p = np.zeros(3)
        origins = np.zeros((3, 3))
        axes_w = np.zeros((3, 3))
        for i in range(3):
            p = p + R @ trans[leg, i]
            R = R @ rot[leg, i]
            a = axis[leg, i]
            origins[i] = p
            axes_w[i] = R @ a
            ang = sign[3 * leg + i] * q[3 * leg + i] + zero[3 * leg + i]
            c, s = np.cos(ang), np.sin(ang)
            t = 1.0 - c
            x, y, z = a[0], a[1], a[2]
            Ri = np.empty((3, 3))
            Ri[0, 0] = c + x * x * t
            Ri[0, 1] = x * y * t - z * s
            Ri[0, 2] = x * z * t + y * s
            Ri[1, 0] = y * x * t + z * s
            Ri[1, 1] = c + y * y * t
            Ri[1, 2] = y * z * t - x * s
            Ri[2, 0] = z * x * t - y * s
            Ri[2, 1] = z * y * t + x * s
            Ri[2, 2] = c + z * z * t
            R = R @ Ri
        f = p + R @ foot[leg]
        pos_out[leg] = f
        for i in range(3):
            d = f - origins[i]
            w = axes_w[i]
            sg = sign[3 * leg + i]
            jac_out[leg, 0, i] = (w[1] * d[2] - w[2] * d[1]) * sg
            jac_out[leg, 1, i] = (w[2] * d[0] - w[0] * d[2]) * sg
            jac_out[leg, 2, i] = (w[0] * d[1] - w[1] * d[0]) * sg


class LegKinematics:
    """``fk_jac(q12) -> (pos (4,3) base frame m, jac (4,3,3) d pos_l / d q_l)``."""

    def __init__(self, robot: Robot) -> None:
        self.rot = np.ascontiguousarray(np.stack([leg.rot for leg in robot.legs]), float)
        self.trans = np.ascontiguousarray(np.stack([leg.trans for leg in robot.legs]), float)
        self.axis = np.ascontiguousarray(np.stack([leg.axis for leg in robot.legs]), float)
        self.foot = np.ascontiguousarray(np.stack([leg.foot for leg in robot.legs]), float)
        self.sign = np.ascontiguousarray(robot.joint_sign, float)
        self.zero = np.ascontiguousarray(robot.joint_zero, float)

    def fk_jac(self, q12: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.empty((4, 3))
        jac = np.empty((4, 3, 3))
        _fk_jac(self.rot, self.trans, self.axis, self.foot, self.sign, self.zero,
                np.ascontiguousarray(q12, dtype=float), pos, jac)
        return pos, jac
