"""Whole-body quantities from the full configuration (Pinocchio, URDF masses).

- :meth:`WholeBody.leg_gravity`: gravity torques of the legs' own links, for compensation
  in the low level. The MPC's single rigid body carries the whole mass, so the stance
  forces it plans already hold the legs up; without compensation ``J^T f`` leaves the
  legs' weight on the joints and the feet push harder than planned. ``g(q)`` is the joint
  part of the generalized gravity for the base orientation ``R``: the torque that holds
  each leg's links against gravity, independent of the base position.
- :meth:`WholeBody.com`: the whole-body CoM and its velocity, world frame, for the
  measured state. ``robot.com_offset`` is the CoM at the nominal stance only: while
  trotting the legs move the Mini Cheetah's CoM about 6 mm back on average (legs are
  more than half its mass), so moments planned about the nominal point are off by
  ``6 mm x m g`` = 0.5 N m of pitch.
The MPC's rigid body takes the inertia the base really shows when the legs are
torque-controlled (:func:`quadretarget.robots.inertia.articulated_inertia`), to go with the
measured CoM above.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


class WholeBody:
    """Pinocchio model of ``robot`` with a free-flyer base (project joint convention)."""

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
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.model.nv)
        self.armature = np.asarray(robot.armature, dtype=float)

    def _set_q(self, R: np.ndarray, q12: np.ndarray, base_pos: np.ndarray | None = None) -> None:
        pin = self._pin
        quat = pin.Quaternion(np.asarray(R, dtype=float))
        quat.normalize()
        if base_pos is not None:
            self.q[0:3] = base_pos
        self.q[3:7] = quat.coeffs()  # x, y, z, w
        qu = np.asarray(self.robot.to_urdf(q12), dtype=float)
        c = self.continuous
        self.q[self.iq[~c]] = qu[~c]
        self.q[self.iq[c]] = np.cos(qu[c])
        self.q[self.iq[c] + 1] = np.sin(qu[c])

    def leg_gravity(self, R: np.ndarray, q12: np.ndarray) -> np.ndarray:
        """(12,) N m joint torques holding the legs' links, project convention."""
        self._set_q(R, q12)
        g = self._pin.computeGeneralizedGravity(self.model, self.data, self.q)
        return self.sign * g[self.iv]

    def leg_mass(self, q12: np.ndarray) -> np.ndarray:
        """(4, 3, 3) kg m^2: per leg its joints' block of the joint-space mass matrix
        (rotor armature on the diagonal), project convention: the inertia a leg's own
        joint torques accelerate while the base is held still (swing feed-forward)."""
        self._set_q(np.eye(3), q12)
        m = self._pin.crba(self.model, self.data, self.q)
        out = np.empty((4, 3, 3))
        for leg in range(4):
            iv = self.iv[3 * leg : 3 * leg + 3]
            blk = m[np.ix_(iv, iv)]
            blk = np.triu(blk) + np.triu(blk, 1).T  # crba fills the upper triangle
            sg = self.sign[3 * leg : 3 * leg + 3]
            out[leg] = sg[:, None] * blk * sg[None, :] + np.diag(self.armature[3 * leg : 3 * leg + 3])
        return out

    def com(
        self, base_pos: np.ndarray, R: np.ndarray, base_vel: np.ndarray, omega: np.ndarray,
        q12: np.ndarray, qd12: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Whole-body CoM (3,) m and its velocity (3,) m/s, world frame.

        base_pos (3,) base origin, world; R (3,3) body->world; base_vel (3,) world velocity
        of the base origin; omega (3,) body-frame angular velocity; q12, qd12 (12,) joint
        angles and velocities, project convention.
        """
        self._set_q(R, q12, base_pos)
        Rm = np.asarray(R, dtype=float)
        self.v[0:3] = Rm.T @ np.asarray(base_vel, dtype=float)  # free flyer: local frame
        self.v[3:6] = omega
        self.v[self.iv] = self.sign * np.asarray(qd12, dtype=float)
        self._pin.centerOfMass(self.model, self.data, self.q, self.v)
        return self.data.com[0].copy(), self.data.vcom[0].copy()
