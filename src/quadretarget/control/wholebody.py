"""Gravity torques of the legs' own links, for compensation in the low level.

The MPC's single rigid body carries the whole mass, so the stance forces it plans already
hold the legs up; without compensation ``J^T f`` leaves the legs' weight on the joints and
the feet push harder than planned. ``g(q)`` here is the joint part of the generalized
gravity (Pinocchio, URDF masses) for the base orientation ``R``: the torque that holds each
leg's links against gravity, independent of the base position.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


class LegGravity:
    """``torques(R, q12) -> (12,)`` N m, project convention (legs FR, FL, HR, HL)."""

    def __init__(self, robot: Robot) -> None:
        import pinocchio as pin

        self._pin = pin
        self.robot = robot
        self.model = pin.buildModelFromUrdf(str(robot.urdf_path), pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        ids = [self.model.getJointId(n) for n in robot.joint_names]
        self.iq = np.array([self.model.idx_qs[j] for j in ids])
        self.iv = np.array([self.model.idx_vs[j] for j in ids])
        # continuous joints hold (cos, sin) in q
        self.continuous = np.array([self.model.nqs[j] == 2 for j in ids])
        self.sign = np.asarray(robot.joint_sign, dtype=float)
        self.q = self._pin.neutral(self.model)

    def torques(self, R: np.ndarray, q12: np.ndarray) -> np.ndarray:
        pin = self._pin
        quat = pin.Quaternion(np.asarray(R, dtype=float))
        quat.normalize()
        self.q[3:7] = quat.coeffs()  # x, y, z, w
        qu = np.asarray(self.robot.to_urdf(q12), dtype=float)
        c = self.continuous
        self.q[self.iq[~c]] = qu[~c]
        self.q[self.iq[c]] = np.cos(qu[c])
        self.q[self.iq[c] + 1] = np.sin(qu[c])
        g = pin.computeGeneralizedGravity(self.model, self.data, self.q)
        return self.sign * g[self.iv]
