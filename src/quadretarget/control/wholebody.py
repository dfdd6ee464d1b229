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
- :meth:`WholeBody.leg_mass`: per leg the joints' block of the joint-space mass matrix.

All three run every control tick, so they are numba kernels over the four leg chains
(:func:`_links`), fed with the numbers of the robot's Pinocchio model (joint placements,
axes, link masses, CoMs and inertias, fixed links merged as Pinocchio merges them, and its
gravity); the tests check them against Pinocchio's ``centerOfMass``,
``computeGeneralizedGravity`` and ``crba`` to 1e-12.
The MPC's rigid body takes the inertia the base really shows when the legs are
torque-controlled (:func:`quadretarget.robots.inertia.articulated_inertia`), to go with the
measured CoM above.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.control.small3 import leg_chain, mv
from quadretarget.core.jit import njit
from quadretarget.errors import QuadretargetError

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


@njit(fastmath=False)
def _links(rot, trans, axis, sign, zero, lever, q, axes, com, frame, dcom):  # pragma: no cover
    """Per leg l and joint i (base frame, URDF angles ``sign * q + zero``): its axis
    ``axes[l, i]``, the CoM ``com[l, i]`` and frame rotation ``frame[l, i]`` of the link
    rigidly attached to it, and ``dcom[l, j, b]`` = d com[l, b] / d angle_j (j <= b)."""
    orig = np.empty((3, 3))
    v = np.empty(3)
    for leg in range(4):
        leg_chain(rot, trans, axis, sign, zero, q, leg, orig, axes[leg], frame[leg])
        for i in range(3):
            mv(frame[leg, i], lever[3 * leg + i], v)
            for r in range(3):
                com[leg, i, r] = orig[i, r] + v[r]
        for b in range(3):
            for jj in range(b + 1):
                a = axes[leg, jj]
                d0 = com[leg, b, 0] - orig[jj, 0]
                d1 = com[leg, b, 1] - orig[jj, 1]
                d2 = com[leg, b, 2] - orig[jj, 2]
                dcom[leg, jj, b, 0] = a[1] * d2 - a[2] * d1
                dcom[leg, jj, b, 1] = a[2] * d0 - a[0] * d2
                dcom[leg, jj, b, 2] = a[0] * d1 - a[1] * d0


@njit(fastmath=False)
def _gravity_of(dcom, sign, mass, g_body, out):  # pragma: no cover
    """(12,) project-convention joint torques holding the legs' links against ``g_body``
    (3,), gravity in the base frame, from :func:`_links`'s ``dcom``."""
    for leg in range(4):
        for j in range(3):
            g = 0.0
            for b in range(j, 3):
                dc = dcom[leg, j, b]
                g -= mass[3 * leg + b] * (dc[0] * g_body[0] + dc[1] * g_body[1]
                                          + dc[2] * g_body[2])
            out[3 * leg + j] = sign[3 * leg + j] * g


@njit(fastmath=False)
def _mass_of(axes, frame, dcom, sign, mass, inertia, armature, out):  # pragma: no cover
    """(4, 3, 3) per leg its joints' block of the joint-space mass matrix, project
    convention, rotor ``armature`` (12,) on the diagonal, from :func:`_links`'s ``axes``,
    ``frame`` and ``dcom``."""
    u = np.empty((3, 3))  # u[j] = F_b^T a_j, the axes in link b's frame
    Iu = np.empty((3, 3))
    for leg in range(4):
        for r in range(3):
            for k in range(3):
                out[leg, r, k] = 0.0
        for b in range(3):
            ib = 3 * leg + b
            F = frame[leg, b]
            I = inertia[ib]
            for j in range(b + 1):
                a = axes[leg, j]
                for r in range(3):
                    u[j, r] = F[0, r] * a[0] + F[1, r] * a[1] + F[2, r] * a[2]
                mv(I, u[j], Iu[j])
            for j in range(b + 1):
                dj = dcom[leg, j, b]
                for k in range(j, b + 1):
                    dk = dcom[leg, k, b]
                    out[leg, j, k] += (mass[ib] * (dj[0] * dk[0] + dj[1] * dk[1] + dj[2] * dk[2])
                                       + (u[j, 0] * Iu[k, 0] + u[j, 1] * Iu[k, 1]
                                          + u[j, 2] * Iu[k, 2]))
        for j in range(3):
            for k in range(j, 3):
                m = out[leg, j, k] * (sign[3 * leg + j] * sign[3 * leg + k])
                out[leg, j, k] = m
                out[leg, k, j] = m
            out[leg, j, j] += armature[3 * leg + j]


@njit(fastmath=False)
def leg_terms_kernel(rot, trans, axis, sign, zero, lever, mass, inertia, armature, gravity,
                     R, q, want_mass, grav_out, mass_out):  # pragma: no cover
    """The legs' gravity torques (:func:`_gravity_of`; base orientation ``R`` (3,3)
    body->world, ``gravity`` (3,) world) into ``grav_out`` and, if ``want_mass``, their
    mass blocks (:func:`_mass_of`) into ``mass_out``: the leg chains turned once for both
    (the low level's tick; :meth:`WholeBody.leg_gravity`, :meth:`WholeBody.leg_mass`)."""
    axes = np.empty((4, 3, 3))
    com = np.empty((4, 3, 3))
    frame = np.empty((4, 3, 3, 3))
    dcom = np.empty((4, 3, 3, 3))
    _links(rot, trans, axis, sign, zero, lever, q, axes, com, frame, dcom)
    g_body = np.empty(3)
    for i in range(3):
        g_body[i] = R[0, i] * gravity[0] + R[1, i] * gravity[1] + R[2, i] * gravity[2]
    _gravity_of(dcom, sign, mass, g_body, grav_out)
    if want_mass:
        _mass_of(axes, frame, dcom, sign, mass, inertia, armature, mass_out)


@njit(fastmath=False)
def _com(rot, trans, axis, sign, zero, lever, mass, base_mass, base_lever, q, qd, v_base, w,
         out):  # pragma: no cover
    """Base frame: ``out[0]`` the whole-body CoM relative to the base origin, ``out[1]``
    its velocity: the base's own ``v_base`` (3,), ``w`` x the CoM (``w`` (3,) the base's
    angular velocity) and the legs' motion from the joint velocities ``qd`` (12,)."""
    axes = np.empty((4, 3, 3))
    com = np.empty((4, 3, 3))
    frame = np.empty((4, 3, 3, 3))
    dcom = np.empty((4, 3, 3, 3))
    _links(rot, trans, axis, sign, zero, lever, q, axes, com, frame, dcom)
    total = base_mass
    c = np.empty(3)
    v = np.zeros(3)
    for r in range(3):
        c[r] = base_mass * base_lever[r]
    for leg in range(4):
        for b in range(3):
            ib = 3 * leg + b
            m = mass[ib]
            total += m
            for r in range(3):
                c[r] += m * com[leg, b, r]
            for j in range(b + 1):
                s = m * sign[3 * leg + j] * qd[3 * leg + j]
                for r in range(3):
                    v[r] += s * dcom[leg, j, b, r]
    for r in range(3):
        out[0, r] = c[r] / total
        v[r] = v[r] / total
    c = out[0]
    out[1, 0] = v_base[0] + (w[1] * c[2] - w[2] * c[1] + v[0])
    out[1, 1] = v_base[1] + (w[2] * c[0] - w[0] * c[2] + v[1])
    out[1, 2] = v_base[2] + (w[0] * c[1] - w[1] * c[0] + v[2])


class WholeBody:
    """Pinocchio model of ``robot`` with a free-flyer base (project joint convention) and
    the four leg chains' numbers for the per-tick kernels.

    Pinocchio's model (``model``, ``data``; ``iq``/``iv`` the joints' configuration and
    velocity indices, ``continuous`` the joints that hold (cos, sin)) is what the kernels'
    numbers are read from and what the tests check them against. The numbers are cached
    on disk (:mod:`quadretarget.robots.pincache`), so a run builds no Pinocchio model:
    ``model``, ``data`` and :meth:`configuration` build it (and import Pinocchio) on first
    use.
    """

    def __init__(self, robot: Robot) -> None:
        import sys

        from quadretarget.robots import pincache

        self.robot = robot
        nums = pincache.cached("wholebody", robot.urdf_path, list(robot.joint_names),
                               (sys.modules[__name__],), lambda: _pinocchio_numbers(robot))
        self.iq, self.iv, self.continuous = nums["iq"], nums["iv"], nums["continuous"]
        self.sign = np.asarray(robot.joint_sign, dtype=float)
        self.armature = np.ascontiguousarray(robot.armature, dtype=float)
        # the kernels' numbers: the leg chains (robot.legs: this model's joint
        # placements), per joint (project order) its link's mass, CoM and inertia about
        # it in the joint's frame, the base's, and gravity
        c = np.ascontiguousarray
        self._rot = c(np.stack([leg.rot for leg in robot.legs]), float)
        self._trans = c(np.stack([leg.trans for leg in robot.legs]), float)
        self._axis = c(nums["axis"], float)
        self._zero = c(robot.joint_zero, float)
        self._mass = c(nums["mass"], float)
        self._lever = c(nums["lever"], float)
        self._inertia = c(nums["inertia"], float)
        self._base_mass = float(nums["base_mass"])
        self._base_lever = c(nums["base_lever"], float)
        self.gravity = c(nums["gravity"], float)  # world, m/s^2
        self._c = np.empty((2, 3))
        self._no_mass = np.zeros((4, 3, 3))  # the mass output when none is wanted
        # leg_terms_kernel's leading arguments
        self.kernel_args = (self._rot, self._trans, self._axis, self.sign, self._zero,
                            self._lever, self._mass, self._inertia, self.armature,
                            self.gravity)

    @functools.cached_property
    def _pin(self) -> Any:
        import pinocchio as pin

        return pin

    @functools.cached_property
    def model(self) -> Any:
        """Pinocchio's model of the robot (free-flyer base), built on first use."""
        return _pinocchio_model(self.robot)

    @functools.cached_property
    def data(self) -> Any:
        """Pinocchio's data for :attr:`model`."""
        return self.model.createData()

    def configuration(
        self, R: np.ndarray, q12: np.ndarray, base_pos: np.ndarray | None = None
    ) -> np.ndarray:
        """Pinocchio's configuration vector for base orientation ``R`` (3,3), joints ``q12``
        (12,) project convention and base origin ``base_pos`` (3,; None: 0)."""
        pin = self._pin
        q = pin.neutral(self.model)
        quat = pin.Quaternion(np.asarray(R, dtype=float))
        quat.normalize()
        if base_pos is not None:
            q[0:3] = base_pos
        q[3:7] = quat.coeffs()  # x, y, z, w
        qu = np.asarray(self.robot.to_urdf(q12), dtype=float)
        c = self.continuous
        q[self.iq[~c]] = qu[~c]
        q[self.iq[c]] = np.cos(qu[c])
        q[self.iq[c] + 1] = np.sin(qu[c])
        return q

    def leg_gravity(self, R: np.ndarray, q12: np.ndarray) -> np.ndarray:
        """(12,) N m joint torques holding the legs' links, project convention, base
        orientation ``R`` (3,3) body->world."""
        out = np.empty(12)
        leg_terms_kernel(*self.kernel_args, np.ascontiguousarray(R, dtype=float),
                         np.ascontiguousarray(q12, dtype=float), False, out, self._no_mass)
        return out

    def leg_mass(self, q12: np.ndarray) -> np.ndarray:
        """(4, 3, 3) kg m^2: per leg its joints' block of the joint-space mass matrix
        (rotor armature on the diagonal), project convention: the inertia a leg's own
        joint torques accelerate while the base is held still (swing feed-forward)."""
        out = np.empty((4, 3, 3))
        leg_terms_kernel(*self.kernel_args, np.eye(3), np.ascontiguousarray(q12, dtype=float),
                         True, np.empty(12), out)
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
        out = self._c
        f = np.ascontiguousarray
        Rm = np.asarray(R, dtype=float)
        # base-frame velocity of the CoM: the base's own, omega x c, the legs' motion
        _com(self._rot, self._trans, self._axis, self.sign, self._zero, self._lever,
             self._mass, self._base_mass, self._base_lever, f(q12, dtype=float),
             f(qd12, dtype=float), np.dot(Rm.T, np.asarray(base_vel, dtype=float)),
             f(omega, dtype=float), out)
        # np.dot: the same BLAS call as @ for these (3, 3) x (3,) products, less overhead
        return np.asarray(base_pos, dtype=float) + np.dot(Rm, out[0]), np.dot(Rm, out[1])


def _pinocchio_model(robot: Robot) -> Any:
    """Pinocchio's model of ``robot`` with a free-flyer base; one-line error where it has
    more than the base and the 12 leg joints."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(robot.urdf_path), pin.JointModelFreeFlyer())
    ids = [model.getJointId(n) for n in robot.joint_names]
    if model.njoints != 2 + len(ids) or sorted(ids) != list(range(2, model.njoints)):
        raise QuadretargetError(
            f"{robot.name}: the whole-body model needs exactly the free-flyer base and the"
            f" 12 leg joints (Pinocchio has {model.njoints - 1} joints)")
    return model


def _pinocchio_numbers(robot: Robot) -> dict[str, Any]:
    """What :class:`WholeBody` reads from Pinocchio's model of ``robot`` (cached)."""
    import pinocchio as pin

    model = _pinocchio_model(robot)
    data = model.createData()
    ids = [model.getJointId(n) for n in robot.joint_names]
    # the axes exactly as Pinocchio turns the joints: the angular part of each joint's
    # motion subspace (robot.legs holds them by finite differences, to ~1e-10)
    pin.forwardKinematics(model, data, pin.neutral(model))
    inert = [model.inertias[j] for j in ids]
    base = model.inertias[1]
    return {
        "iq": np.array([model.idx_qs[j] for j in ids]),
        "iv": np.array([model.idx_vs[j] for j in ids]),
        # continuous joints hold (cos, sin) in q
        "continuous": np.array([model.nqs[j] == 2 for j in ids]),
        "axis": np.array([np.asarray(data.joints[j].S).reshape(6)[3:6] for j in ids],
                         dtype=float).reshape(4, 3, 3),
        "mass": np.array([i.mass for i in inert], dtype=float),
        "lever": np.array([i.lever for i in inert], dtype=float),
        "inertia": np.array([i.inertia for i in inert], dtype=float),
        "base_mass": float(base.mass),
        "base_lever": np.array(base.lever, dtype=float),
        "gravity": np.array(model.gravity.linear, dtype=float),
    }
