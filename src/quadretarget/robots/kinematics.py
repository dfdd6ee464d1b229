"""Leg kinematics in the canonical joint convention, numeric (numpy) and symbolic (CasADi).

All functions take canonical joint angles of one leg ``q3`` [3] (abad, hip, knee), rad,
and give the foot-sphere centre in the base frame, m. The same chain description
(:class:`~quadretarget.robots.model.LegChain`, read from the URDF) drives both versions.
"""

from __future__ import annotations

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.robots.model import Robot


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix [3,3] about unit ``axis`` [3] by ``angle`` rad."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    return np.array(
        [
            [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
            [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
            [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
        ]
    )


def _leg_urdf_angles(robot: Robot, leg: int, q3: np.ndarray) -> np.ndarray:
    s = slice(3 * leg, 3 * leg + 3)
    return robot.joint_sign[s] * np.asarray(q3, dtype=float) + robot.joint_zero[s]


def _chain(robot: Robot, leg: int, q3: np.ndarray):
    """Joint origins [3,3], joint axes [3,3] (base frame) and the foot position [3]."""
    chain = robot.legs[leg]
    qu = _leg_urdf_angles(robot, leg, q3)
    rot = np.eye(3)
    pos = np.zeros(3)
    origins = np.empty((3, 3))
    axes = np.empty((3, 3))
    for i in range(3):
        pos = pos + rot @ chain.trans[i]
        rot = rot @ chain.rot[i]
        origins[i] = pos
        axes[i] = rot @ chain.axis[i]
        rot = rot @ _axis_rotation(chain.axis[i], qu[i])
    return origins, axes, pos + rot @ chain.foot


def foot_position(robot: Robot, leg: int, q3: np.ndarray) -> np.ndarray:
    """Foot-sphere centre [3] in the base frame, m, for canonical leg angles ``q3`` [3]."""
    return _chain(robot, leg, q3)[2]


def foot_jacobian(robot: Robot, leg: int, q3: np.ndarray) -> np.ndarray:
    """d foot_position / d q3 [3,3] (base frame, m/rad), canonical angles."""
    origins, axes, foot = _chain(robot, leg, q3)
    sign = robot.joint_sign[3 * leg : 3 * leg + 3]
    return np.cross(axes, foot - origins).T * sign


def foot_positions(robot: Robot, q12: np.ndarray) -> np.ndarray:
    """Foot-sphere centres [4,3] in the base frame for canonical joint angles [12]."""
    q12 = np.asarray(q12, dtype=float)
    return np.stack([foot_position(robot, leg, q12[3 * leg : 3 * leg + 3]) for leg in range(4)])


def centred_footprint(robot: Robot) -> np.ndarray:
    """Nominal feet [4,3] relative to the whole-body CoM, base axes, with the horizontal
    footprint centred on the CoM (so that every support line of a symmetric gait passes
    under it, even where the URDF's CoM is off the base's centre); heights as at the
    nominal pose."""
    feet = foot_positions(robot, robot.nominal_q) - robot.com_offset
    feet[:, :2] -= feet[:, :2].mean(axis=0)
    return feet


def nominal_com_height(robot: Robot) -> float:
    """CoM height of ``robot`` standing at its nominal pose (feet on the ground), m."""
    return float(robot.nominal_height + robot.com_offset[2])


def leg_ik(
    robot: Robot, leg: int, p_base: np.ndarray, q_init: np.ndarray | None = None,
    tol: float = 1e-10, max_iter: int = 60,
) -> np.ndarray:
    """Canonical angles [3] that put the foot of ``leg`` at ``p_base`` [3] (base frame).

    Damped Newton from ``q_init`` (default: the nominal pose). Raises QuadretargetError
    when the point is out of reach.
    """
    q = np.array(robot.nominal_q[3 * leg : 3 * leg + 3] if q_init is None else q_init, float)
    target = np.asarray(p_base, dtype=float)
    for _ in range(max_iter):
        err = target - foot_position(robot, leg, q)
        if err @ err < tol * tol:
            return q
        jac = foot_jacobian(robot, leg, q)
        q = q + np.linalg.solve(jac.T @ jac + 1e-8 * np.eye(3), jac.T @ err)
    raise QuadretargetError(
        f"{robot.name} leg {leg}: foot position {np.round(target, 4).tolist()} is out of reach"
    )


def knee_position(robot: Robot, leg: int, q3: np.ndarray) -> np.ndarray:
    """The knee joint's origin [3] in the base frame, m, for canonical leg angles ``q3``."""
    return _chain(robot, leg, q3)[0][2]


def casadi_foot_position(robot: Robot, leg: int, q3):
    """Symbolic foot-sphere centre (CasADi SX/MX [3,1]) in the base frame for canonical q3."""
    import casadi as ca

    chain = robot.legs[leg]
    s = slice(3 * leg, 3 * leg + 3)
    sign, zero = robot.joint_sign[s], robot.joint_zero[s]
    rot = ca.DM.eye(3)
    pos = ca.DM.zeros(3, 1)
    for i in range(3):
        pos = pos + ca.mtimes(rot, ca.DM(chain.trans[i]))
        rot = ca.mtimes(rot, ca.DM(chain.rot[i]))
        angle = float(sign[i]) * q3[i] + float(zero[i])
        x, y, z = (float(v) for v in chain.axis[i])
        c, sn = ca.cos(angle), ca.sin(angle)
        t = 1 - c
        r_i = ca.vertcat(
            ca.horzcat(c + x * x * t, x * y * t - z * sn, x * z * t + y * sn),
            ca.horzcat(y * x * t + z * sn, c + y * y * t, y * z * t - x * sn),
            ca.horzcat(z * x * t - y * sn, z * y * t + x * sn, c + z * z * t),
        )
        rot = ca.mtimes(rot, r_i)
    return pos + ca.mtimes(rot, ca.DM(chain.foot))
