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
- :func:`articulated_inertia` / :func:`mpc_robot`: the rotational inertia of the MPC's
  rigid body. The measured CoM above goes with the inertia the base really shows when the
  legs are torque-controlled (its articulated-body inertia), not the locked composite one.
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


def articulated_inertia(
    robot: Robot, q12: np.ndarray | None = None, rotors: bool = False
) -> np.ndarray:
    """(3, 3) kg m^2, base frame: the rotational inertia the floating base presents to a
    pure moment when every joint is free (torque-controlled legs), at ``q12`` (default
    ``robot.nominal_q``).

    This is the angular part of the base's articulated-body inertia, ``(S M^-1 S^T)^-1``
    with ``S`` selecting the base angular velocity from the free-flyer mass matrix ``M``
    (with ``rotors``, the joint diagonal plus ``robot.armature``).
    The locked composite inertia (``robot.lumped_inertia``) treats the legs as welded to
    the body; with force-controlled stance legs and compliant swing legs they are not: for
    the Mini Cheetah the composite roll inertia is 0.125 kg m^2, this one 0.021 (0.032
    with the rotors; the original controller used 0.027), and in MuJoCo the body rolled
    5 times faster than an MPC with the composite inertia predicted.
    """
    import pinocchio as pin

    body = WholeBody(robot)
    q = robot.nominal_q if q12 is None else q12
    body._set_q(np.eye(3), np.asarray(q, dtype=float), np.zeros(3))
    M = pin.crba(body.model, body.data, body.q)
    M = np.triu(M) + np.triu(M, 1).T
    if rotors:
        M[body.iv, body.iv] += np.asarray(robot.armature, dtype=float)  # reflected rotors
    inv = np.linalg.inv(M)
    inertia = np.linalg.inv(inv[3:6, 3:6])
    return 0.5 * (inertia + inertia.T)


def mpc_robot(robot: Robot) -> Robot:
    """``robot`` with ``lumped_inertia`` replaced by :func:`articulated_inertia` (without
    the rotors): the single-rigid-body model the HKD-MPC is built for.

    Without the rotors because it tracks better: built-in trot, MuJoCo, 20 s, fixed lag 4 /
    8 ms: roll RMS 0.017 / 0.009 rad against 0.063 / 0.037 with them (a slowly growing
    roll oscillation); PyBullet, which has no rotor inertia, does not care (0.011 both).
    """
    import dataclasses

    return dataclasses.replace(robot, lumped_inertia=articulated_inertia(robot))
