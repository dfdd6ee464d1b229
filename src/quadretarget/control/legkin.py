"""Fast foot positions and Jacobians of all four legs in one call, for the 500 Hz loop.

The same chain as :mod:`quadretarget.robots.kinematics` (URDF joint placements and axes,
canonical angles ``q_urdf = sign * q + zero``), evaluated for the four legs at once in a
numba kernel; the test checks it against that module to 1e-12.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from quadretarget.control.small3 import leg_chain, mv
from quadretarget.core.jit import njit

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


@njit(fastmath=False)
def fk_jac_kernel(rot, trans, axis, foot, sign, zero, q, pos_out, jac_out):  # pragma: no cover
    """:meth:`LegKinematics.fk_jac` into ``pos_out`` (4, 3), ``jac_out`` (4, 3, 3), from
    the chain's numbers (``LegKinematics.args``) and ``q`` (12,)."""
    origins = np.empty((3, 3))
    axes_w = np.empty((3, 3))
    frames = np.empty((3, 3, 3))
    v = np.empty(3)
    for leg in range(4):
        leg_chain(rot, trans, axis, sign, zero, q, leg, origins, axes_w, frames)
        mv(frames[2], foot[leg], v)
        f0, f1, f2 = origins[2, 0] + v[0], origins[2, 1] + v[1], origins[2, 2] + v[2]
        pos_out[leg, 0], pos_out[leg, 1], pos_out[leg, 2] = f0, f1, f2
        for i in range(3):
            d0, d1, d2 = f0 - origins[i, 0], f1 - origins[i, 1], f2 - origins[i, 2]
            w = axes_w[i]
            sg = sign[3 * leg + i]
            jac_out[leg, 0, i] = (w[1] * d2 - w[2] * d1) * sg
            jac_out[leg, 1, i] = (w[2] * d0 - w[0] * d2) * sg
            jac_out[leg, 2, i] = (w[0] * d1 - w[1] * d0) * sg


class LegKinematics:
    """``fk_jac(q12) -> (pos (4,3) base frame m, jac (4,3,3) d pos_l / d q_l)``."""

    def __init__(self, robot: Robot) -> None:
        self.rot = np.ascontiguousarray(np.stack([leg.rot for leg in robot.legs]), float)
        self.trans = np.ascontiguousarray(np.stack([leg.trans for leg in robot.legs]), float)
        self.axis = np.ascontiguousarray(np.stack([leg.axis for leg in robot.legs]), float)
        self.foot = np.ascontiguousarray(np.stack([leg.foot for leg in robot.legs]), float)
        self.sign = np.ascontiguousarray(robot.joint_sign, float)
        self.zero = np.ascontiguousarray(robot.joint_zero, float)
        # fk_jac_kernel's leading arguments
        self.args = (self.rot, self.trans, self.axis, self.foot, self.sign, self.zero)

    def fk_jac(self, q12: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.empty((4, 3))
        jac = np.empty((4, 3, 3))
        fk_jac_kernel(*self.args, np.ascontiguousarray(q12, dtype=float), pos, jac)
        return pos, jac
