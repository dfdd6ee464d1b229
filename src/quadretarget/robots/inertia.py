"""Rotational inertias of a robot's floating base, from the URDF (Pinocchio; cached on disk
by :mod:`quadretarget.robots.pincache`)."""

from __future__ import annotations

import numpy as np

from quadretarget.robots.model import Robot


def articulated_inertia(
    robot: Robot, q12: np.ndarray | None = None, rotors: bool = False
) -> np.ndarray:
    """(3, 3) kg m^2, base frame: the rotational inertia the floating base presents to a
    pure moment when every joint is free (torque-controlled legs), at canonical joint
    angles ``q12`` (default ``robot.nominal_q``).

    The angular part of the base's articulated-body inertia, ``(S M^-1 S^T)^-1`` with
    ``S`` selecting the base angular velocity from the free-flyer mass matrix ``M`` (with
    ``rotors``, the joint diagonal plus ``robot.armature``). The locked composite inertia
    (``robot.lumped_inertia``) treats the legs as welded to the body; with force-controlled
    stance legs and compliant swing legs they are not: for the Mini Cheetah the composite
    roll inertia is 0.125 kg m^2, this one 0.021 (0.032 with the rotors; the original
    controller used 0.027), and in MuJoCo the body rolls with this one.
    """
    import sys

    from quadretarget.robots import pincache

    angles = robot.to_urdf(robot.nominal_q if q12 is None else np.asarray(q12, dtype=float))
    armature = np.asarray(robot.armature, dtype=float)
    inputs = [list(robot.joint_names), np.asarray(angles, dtype=float), armature, bool(rotors)]
    return pincache.cached("articulated", robot.urdf_path, inputs, (sys.modules[__name__],),
                           lambda: _articulated(robot, angles, armature, rotors))


def _articulated(robot: Robot, angles: np.ndarray, armature: np.ndarray,
                 rotors: bool) -> np.ndarray:
    """:func:`articulated_inertia` at URDF joint angles ``angles`` (12,), with Pinocchio."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(robot.urdf_path), pin.JointModelFreeFlyer())
    data = model.createData()
    q = pin.neutral(model)
    iv = []
    for name, angle in zip(robot.joint_names, angles):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:  # continuous joint: cos, sin
            q[j.idx_q], q[j.idx_q + 1] = np.cos(angle), np.sin(angle)
        else:
            q[j.idx_q] = angle
        iv.append(j.idx_v)
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    if rotors:
        mass[iv, iv] += armature  # reflected rotor inertia
    inertia = np.linalg.inv(np.linalg.inv(mass)[3:6, 3:6])
    return 0.5 * (inertia + inertia.T)
