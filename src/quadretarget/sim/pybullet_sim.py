"""PyBullet target simulator: the robot's URDF loaded from ``pybullet_data`` in DIRECT mode.

- ``loadURDF`` with ``URDF_USE_INERTIA_FROM_FILE`` (masses and inertias from the URDF),
  a plane at z = 0. With ``self_collision`` (the default, as on hardware) also
  ``URDF_USE_SELF_COLLISION``, and then every pair of the robot's links that are not of
  two different legs (the trunk and its other links against anything, two links of one
  leg: adjacent links among them) is switched off by ``setCollisionFilterPair``, and so is
  every pair of different legs that touches in the nominal stance (none for the four
  registry robots): each leg collides with the other legs only. Without it (the paper's
  setting) the robot is loaded as PyBullet's default, no self-collision at all.
- Every joint motor is disabled (``VELOCITY_CONTROL`` with force 0) and the joints are
  driven by ``TORQUE_CONTROL``. A joint's dry friction (registry ``joint_friction``) is
  modelled the usual PyBullet way, as a velocity motor with target 0 and force limit equal
  to the friction torque; viscous damping is PyBullet's own ``jointDamping``.
- Rotor armature cannot be expressed in PyBullet's multibody and is left out (it is zero
  for every robot but the Mini Cheetah).
- Inertias the importer rejects (the Mini Cheetah thighs, set to zero with a warning) get
  the same valid tensor as in MuJoCo (see :mod:`quadretarget.sim.mjcf`).
- Collision meshes are replaced at load time by their convex hulls, reduced to at most
  96 vertices (:mod:`quadretarget.sim.collision`): PyBullet used convex shapes over every
  raw mesh vertex, which made it several times slower; link-floor contacts are unchanged
  up to the reduced hull's few-millimetre inner approximation. The feet are spheres.
- Friction: the robot's links get the preset ``foot_friction`` (or the ``friction``
  given), the plane 1 (PyBullet multiplies the two). The URDF's own contact
  stiffness/damping on the toes is kept. Links other than the feet get no speculative
  contacts (contact processing threshold 0 instead of 1 mm; see ``_NO_SPECULATIVE``).
- A trunk ``payload`` (kg) is added to the base's mass (``changeDynamics``), with the
  isotropic inertia of a solid sphere (:func:`quadretarget.sim.physics.payload_inertia`)
  added to its principal moments; the base's inertial frame (its CoM) is unchanged.

PyBullet reports the base's centre-of-mass frame; the state is converted to the base-link
origin (the project body frame) using the URDF's base inertial offset.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pybullet
import pybullet_data
from pybullet_utils import bullet_client

from quadretarget.constants import GRAVITY
from quadretarget.core.jit import njit
from quadretarget.errors import QuadretargetError
from quadretarget.quat import multiply as quat_multiply_xyzw
from quadretarget.sim.base import Simulator, _fill_state
from quadretarget.sim.collision import cached_hull_urdf, hull_urdf
from quadretarget.sim.params import SimParams, sim_params, with_friction
from quadretarget.sim.physics import FOOT_ZONE, leg_pair_index, payload_inertia, physical_inertia
from quadretarget.spatial import rot_from_quat

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


# lateral friction of the plane; PyBullet's contact coefficient is the product of the two
# bodies', so the robot's links carry the coefficient wanted
_PLANE_FRICTION = 1.0

# contact processing threshold (m) of every link but the feet. PyBullet's 1 mm makes the
# solver carry a contact for each link within 1 mm of the floor; a Mini Cheetah shank's
# hull ends 1 mm above its toe sphere, so a standing leg carried two such contacts and the
# solver spent 15-20 % of the step on them. A speculative contact acts only on a link that
# closes the gap at over 1 m/s (1 mm per 1 ms step): a body hitting the floor in a fall,
# which then lands up to a millimetre differently. At 0 a link's contact is solved once it
# touches; the feet keep theirs (tests/test_sim_collision.py).
_NO_SPECULATIVE = 0.0


class PybulletSimulator(Simulator):
    """See :class:`quadretarget.sim.base.Simulator`. ``params`` defaults to the robot's
    ``robot_<name>.yaml`` preset. ``hull_collision`` (default) loads the URDF with its
    collision meshes replaced by light convex hulls (:mod:`quadretarget.sim.collision`);
    False loads the raw meshes (slower, same floor contacts up to a few millimetres).
    ``friction`` (not None) replaces the preset's ``foot_friction``; ``payload`` kg is
    added to the base at its CoM; ``self_collision``: the legs collide with each other
    (module docstring)."""

    kind = "pybullet"

    def __init__(
        self,
        robot: Robot,
        control_dt: float = 0.002,
        physics_dt: float | None = None,
        params: SimParams | None = None,
        hull_collision: bool = True,
        payload: float = 0.0,
        friction: float | None = None,
        self_collision: bool = True,
    ) -> None:
        self.hull_collision = bool(hull_collision)
        params = params if params is not None else sim_params(robot)
        self.params = with_friction(params, friction)
        dt = self.params.pybullet_dt if physics_dt is None else float(physics_dt)
        super().__init__(robot, control_dt, dt, payload=payload)
        self.friction = self.params.foot_friction * _PLANE_FRICTION
        self.self_collision = bool(self_collision)
        with _quiet_c_output():  # PyBullet prints connection and importer chatter
            self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        c = self._client
        c.setPhysicsEngineParameter(
            fixedTimeStep=self.physics_dt,
            numSubSteps=0,
            numSolverIterations=self.params.pybullet_solver_iterations,
            deterministicOverlappingPairs=1,
        )
        c.setGravity(0, 0, -GRAVITY)
        self._plane = c.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"))
        c.changeDynamics(self._plane, -1, lateralFriction=_PLANE_FRICTION)
        self._robot_id = self._load_robot()
        self._map_joints()
        self.excluded: tuple[str, ...] = ()  # leg pairs touching in the nominal stance
        if self.self_collision:
            self._filter_self_collision()
        self._configure_dynamics()
        if self.payload > 0:
            self._add_payload(self.payload)
        # base inertial frame (COM) relative to the base-link origin
        info = c.getDynamicsInfo(self._robot_id, -1)
        self._com_pos = np.array(info[3], dtype=float)
        self._com_orn = np.array(info[4], dtype=float)  # xyzw
        self._com_R = rot_from_quat(_wxyz(self._com_orn))
        self._raw: tuple | None = None  # see _raw_state
        self._cid = c._client  # the client's id, for the module's functions
        self._zone = FOOT_ZONE * self.robot.foot_radius
        # restored on every reset so that no contact cache/warm start carries over
        self._initial_state = c.saveState()

    # -- construction ---------------------------------------------------------------------

    def _load_robot(self) -> int:
        path = str(self.robot.urdf_path)
        if not os.path.exists(path):
            raise QuadretargetError(f"URDF not found: {path}")
        flags = pybullet.URDF_USE_INERTIA_FROM_FILE
        if self.self_collision:
            flags |= pybullet.URDF_USE_SELF_COLLISION
        tmp = None
        load_path: str | Path
        if self.hull_collision:
            cached = cached_hull_urdf(path)  # the copy in the cache folder, else a fresh one
            if cached is not None:
                load_path = cached
            else:
                load_path, tmp = hull_urdf(path)
        else:
            load_path = path
        try:
            with _quiet_c_output():  # e.g. "Bad inertia tensor" for the Mini Cheetah thighs
                rid = self._client.loadURDF(str(load_path), [0, 0, 1], flags=flags)
        except pybullet.error:
            rid = -1
        finally:
            if tmp is not None:  # PyBullet has read every file
                shutil.rmtree(tmp, ignore_errors=True)
        if rid < 0:
            raise QuadretargetError(f"PyBullet cannot load {path}")
        return rid

    def _map_joints(self) -> None:
        c, rid = self._client, self._robot_id
        by_joint: dict[str, int] = {}
        by_link: dict[str, int] = {}
        for i in range(c.getNumJoints(rid)):
            info = c.getJointInfo(rid, i)
            by_joint[info[1].decode()] = i
            by_link[info[12].decode()] = i
        missing = [n for n in self.robot.joint_names if n not in by_joint]
        missing += [n for n in self.robot.foot_links if n not in by_link]
        if missing:
            raise QuadretargetError(
                f"{self.robot.urdf_path.name} lacks joints/links {', '.join(missing)}"
            )
        self._joints = [by_joint[n] for n in self.robot.joint_names]
        self._feet = [by_link[n] for n in self.robot.foot_links]
        self._calves = np.array([c.getJointInfo(rid, f)[16] for f in self._feet])
        self._calf_list = self._calves.tolist()
        # each link welded to a calf (fixed joints up to it: the foot, lower-calf shapes)
        self._calf_of_link = _welded_to(c, rid, self._calf_list)
        self._leg_of_foot = {link: leg for leg, link in enumerate(self._feet)}
        self._links = list(range(c.getNumJoints(rid)))
        self._link_names = {i: name for name, i in by_link.items()}
        # the leg of every link (-1: the base and the trunk's other links), index link + 1
        parent = {i: c.getJointInfo(rid, i)[16] for i in self._links}
        roots = {self._joints[3 * leg]: leg for leg in range(4)}
        leg_of = [-1] * (len(self._links) + 1)
        for i in self._links:
            k = i
            while k >= 0 and k not in roots:
                k = parent[k]
            leg_of[i + 1] = roots.get(k, -1)
        self._leg_of_link = leg_of
        self._pair_index = leg_pair_index()

    def _filter_self_collision(self) -> None:
        """Switch off every self-collision pair but those of two different legs, then the
        leg pairs that touch in the nominal stance (their link names in ``excluded``)."""
        c, rid, leg_of = self._client, self._robot_id, self._leg_of_link
        links = [-1, *self._links]
        for a, b in itertools.combinations(links, 2):
            la, lb = leg_of[a + 1], leg_of[b + 1]
            if la < 0 or lb < 0 or la == lb:
                c.setCollisionFilterPair(rid, rid, a, b, 0)
        q = np.asarray(self.robot.to_urdf(np.asarray(self.robot.nominal_q, float).reshape(12)))
        c.resetBasePositionAndOrientation(rid, [0.0, 0.0, self.robot.nominal_height + 1.0],
                                          [0.0, 0.0, 0.0, 1.0])
        for j, qj in zip(self._joints, q):
            c.resetJointState(rid, j, float(qj), 0.0)
        c.performCollisionDetection()
        touching = set()
        for pt in c.getContactPoints(bodyA=rid, bodyB=rid):
            a, b = sorted((pt[3], pt[4]))
            if pt[8] <= 0.0 and leg_of[a + 1] >= 0 and leg_of[b + 1] >= 0:
                touching.add((a, b))
        for a, b in sorted(touching):
            c.setCollisionFilterPair(rid, rid, a, b, 0)
        self.excluded = tuple(sorted(f"{self._link_names.get(a, 'base')}/{self._link_names[b]}"
                                     for a, b in touching))

    def _configure_dynamics(self) -> None:
        c, rid, p = self._client, self._robot_id, self.params
        for link in [-1, *self._links]:
            c.changeDynamics(rid, link, lateralFriction=p.foot_friction,
                             spinningFriction=p.pybullet_spinning_friction)
            if link not in self._feet:
                # no speculative contacts: see _NO_SPECULATIVE
                c.changeDynamics(rid, link, contactProcessingThreshold=_NO_SPECULATIVE)
        for name, full in _urdf_inertias(self.robot.urdf_path).items():
            good = physical_inertia(full)
            if not np.array_equal(good, full) and name in self._link_index_by_name():
                # only diagonal tensors are replaced, in the URDF's own inertial frame
                c.changeDynamics(
                    rid, self._link_index_by_name()[name], localInertiaDiagonal=good[:3].tolist()
                )
        c.setJointMotorControlArray(
            rid,
            self._joints,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=[0.0] * 12,
            forces=[0.0] * 12,
        )
        # dry friction as a zero-velocity motor capped at the friction torque
        friction = np.asarray(self.robot.joint_friction, dtype=float)
        if np.any(friction > 0):
            c.setJointMotorControlArray(
                rid,
                self._joints,
                pybullet.VELOCITY_CONTROL,
                targetVelocities=[0.0] * 12,
                forces=friction.tolist(),
            )
        for j, d in zip(self._joints, np.asarray(self.robot.joint_damping, dtype=float)):
            c.changeDynamics(rid, j, linearDamping=0.0, angularDamping=0.0, jointDamping=float(d))
        c.changeDynamics(rid, -1, linearDamping=0.0, angularDamping=0.0)

    def _add_payload(self, payload: float) -> None:
        """``payload`` kg on the base at its CoM: mass and principal moments grow."""
        c, rid = self._client, self._robot_id
        info = c.getDynamicsInfo(rid, -1)
        mass, diag = float(info[0]), np.array(info[2], dtype=float)
        c.changeDynamics(rid, -1, mass=mass + payload,
                         localInertiaDiagonal=(diag + payload_inertia(payload)).tolist())

    def total_mass(self) -> float:
        c, rid = self._client, self._robot_id
        return float(sum(c.getDynamicsInfo(rid, i)[0] for i in [-1, *self._links]))

    def _link_index_by_name(self) -> dict[str, int]:
        return {name: i for i, name in self._link_names.items()}

    # -- hooks ----------------------------------------------------------------------------

    def _reset(self, base_pos: np.ndarray, quat: np.ndarray, q_urdf: np.ndarray) -> None:
        c, rid = self._client, self._robot_id
        c.restoreState(stateId=self._initial_state)
        R = rot_from_quat(quat)
        com_world = base_pos + R @ self._com_pos
        orn = quat_multiply_xyzw(_xyzw(quat), self._com_orn)
        c.resetBasePositionAndOrientation(rid, com_world.tolist(), orn.tolist())
        c.resetBaseVelocity(rid, [0, 0, 0], [0, 0, 0])
        for j, qj in zip(self._joints, q_urdf):
            c.resetJointState(rid, j, float(qj), 0.0)
        c.performCollisionDetection()  # contacts of the new pose, not the last step's
        self._raw = None

    def _step(self, tau_urdf: np.ndarray) -> None:
        # the module's functions with the client id (the client's own attributes cost a
        # partial each time)
        cid, rid, joints = self._cid, self._robot_id, self._joints
        self._raw = None
        forces = tau_urdf.tolist()
        control, step = pybullet.setJointMotorControlArray, pybullet.stepSimulation
        for _ in range(self.n_substeps):  # PyBullet clears joint torques after each step
            control(rid, joints, pybullet.TORQUE_CONTROL, forces=forces, physicsClientId=cid)
            step(physicsClientId=cid)

    def _add_base_velocity(self, dv: np.ndarray) -> None:
        c, rid = self._client, self._robot_id
        v, w = c.getBaseVelocity(rid)
        c.resetBaseVelocity(rid, (np.asarray(v, float) + dv).tolist(), list(w))
        self._raw = None

    def _set_joint_damping(self, damping: np.ndarray) -> None:
        for j, d in zip(self._joints, damping):
            self._client.changeDynamics(self._robot_id, j, jointDamping=float(d))

    def _raw_state(self) -> tuple:
        """Base COM position, orientation (x, y, z, w), velocity and angular velocity
        (world), the joints' angles and velocities (URDF), read once per step (the
        validity check after a step and the next state read share it)."""
        if self._raw is None:
            cid, rid = self._cid, self._robot_id
            com, orn_com = pybullet.getBasePositionAndOrientation(rid, physicsClientId=cid)
            v_com, w_world = pybullet.getBaseVelocity(rid, physicsClientId=cid)
            states = pybullet.getJointStates(rid, self._joints, physicsClientId=cid)
            self._raw = (com, orn_com, v_com, w_world, [s[0] for s in states],
                         [s[1] for s in states])
        return self._raw

    def _read_into(self, buf: np.ndarray, leg_contact: np.ndarray) -> tuple[np.ndarray, bool]:
        """The base-link state from PyBullet's centre-of-mass frame: ``R = R_com com_R^T``,
        origin ``com - R com_pos``, velocity ``v_com - w x (R com_pos)``, body angular
        velocity ``R^T w``, quaternion of ``R`` (the products and norms in numpy, the rest
        in kernels: the same numbers as :mod:`quadretarget.spatial`'s functions)."""
        com, orn, v_com, w, q, qd = self._raw_state()
        links = pybullet.getLinkStates(self._robot_id, self._feet, computeForwardKinematics=True,
                                       physicsClientId=self._cid)
        feet = [ls[4] for ls in links]
        quat_com = np.array((orn[3], orn[0], orn[1], orn[2]))
        R_com = np.empty((3, 3))
        _rotation(quat_com, math.sqrt(quat_com.dot(quat_com)), R_com)  # np.linalg.norm's
        R = R_com @ self._com_R.T
        w_world = np.array(w)
        parts = np.empty(4)
        _quat_parts(R, parts)
        _base_state(np.array(com), np.array(v_com), w_world, R @ self._com_pos, parts,
                    math.sqrt(parts.dot(parts)), R.T @ w_world, np.array(q), np.array(qd),
                    np.array(feet), self._sign, self._zero, buf)
        if self.self_collision:
            self._leg_contacts(leg_contact)
        return self._contacts(feet)

    def _leg_contacts(self, leg_contact: np.ndarray) -> None:
        """``leg_contact`` (6,): the pairs of legs whose links touch (distance <= 0)."""
        leg_of, pairs = self._leg_of_link, self._pair_index
        for pt in pybullet.getContactPoints(bodyA=self._robot_id, bodyB=self._robot_id,
                                            physicsClientId=self._cid):
            if pt[8] > 0.0:
                continue
            la, lb = leg_of[pt[3] + 1], leg_of[pt[4] + 1]
            if la >= 0 and lb >= 0 and la != lb:
                leg_contact[pairs[la, lb]] = True

    def _contacts(self, feet: list[tuple[float, float, float]]) -> tuple[np.ndarray, bool]:
        """Foot contacts (4,) and whether a non-foot link touches the floor; a contact of a
        calf (or a link welded to it) within FOOT_ZONE foot radii of its foot centre
        (``feet``, world) counts as the foot's."""
        foot_contact = np.zeros(4, dtype=bool)
        body_contact = False
        zone = self._zone
        leg_of_foot, calf_of_link = self._leg_of_foot, self._calf_of_link
        for pt in pybullet.getContactPoints(bodyA=self._robot_id, bodyB=self._plane,
                                            physicsClientId=self._cid):
            if pt[8] > 0.0:  # positive distance: not touching
                continue
            link = pt[3]
            leg = leg_of_foot.get(link, -1)
            if leg < 0:
                k = calf_of_link.get(link, -1)
                if k >= 0:
                    x, y, z = pt[5]
                    f = feet[k]
                    d0, d1, d2 = f[0] - x, f[1] - y, f[2] - z
                    if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) <= zone:
                        leg = k
            if leg >= 0:
                foot_contact[leg] = True
            else:
                body_contact = True
        return foot_contact, body_contact

    def _invalid_state(self) -> str:
        if not all(map(math.isfinite, itertools.chain(*self._raw_state()))):
            return "NaN or inf in base or joint state"
        return ""

    def _close(self) -> None:
        try:
            self._client.disconnect()
        except pybullet.error:
            pass

    def render(self, width: int = 640, height: int = 480) -> np.ndarray:
        self._check_open()
        c = self._client
        pos = self.state().base_pos
        dist = 4.0 * self.robot.nominal_height + 0.5
        view = c.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=pos.tolist(),
            distance=dist,
            yaw=30.0,
            pitch=-20.0,
            roll=0.0,
            upAxisIndex=2,
        )
        proj = c.computeProjectionMatrixFOV(
            fov=45.0, aspect=width / height, nearVal=0.05, farVal=50.0
        )
        _, _, rgba, _, _ = c.getCameraImage(
            width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        return img[:, :, :3].copy()


# --------------------------------------------------------------------------- helpers


@njit(fastmath=False)
def _rotation(quat, norm, R):  # pragma: no cover
    """``R`` (3, 3) of the quaternion ``quat`` (4,) [w, x, y, z] divided by its ``norm``:
    :func:`~quadretarget.spatial.rot_from_quat`'s arithmetic (its norm is numpy's, BLAS's
    dot, so the caller takes it)."""
    w, x, y, z = quat[0] / norm, quat[1] / norm, quat[2] / norm, quat[3] / norm
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(fastmath=False)
def _quat_parts(R, out):  # pragma: no cover
    """``out`` (4,): :func:`~quadretarget.spatial.quat_from_rot` of ``R`` (3, 3) before its
    normalization."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        out[0], out[1] = 0.25 * s, (R[2, 1] - R[1, 2]) / s
        out[2], out[3] = (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        out[0], out[1] = (R[2, 1] - R[1, 2]) / s, 0.25 * s
        out[2], out[3] = (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        out[0], out[1] = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s
        out[2], out[3] = 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        out[0], out[1] = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s
        out[2], out[3] = (R[1, 2] + R[2, 1]) / s, 0.25 * s


@njit(fastmath=False)
def _base_state(com, v_com, w_world, offset, parts, norm, omega, q, qd, feet, sign, zero,
                out):  # pragma: no cover
    """The state buffer ``out`` (:func:`~quadretarget.sim.base._fill_state`) from
    PyBullet's base centre-of-mass frame: base-link origin ``com - offset``, its velocity
    ``v_com - w_world x offset`` (``offset`` = R times the base's inertial offset, world),
    the quaternion ``parts / norm`` with w >= 0 (:func:`_quat_parts`), body angular
    velocity ``omega``; ``q``, ``qd`` (12,) URDF joints, ``feet`` (4, 3) world."""
    pos = np.empty(3)
    vel = np.empty(3)
    quat = np.empty(4)
    for i in range(3):
        pos[i] = com[i] - offset[i]
    vel[0] = v_com[0] - (w_world[1] * offset[2] - w_world[2] * offset[1])
    vel[1] = v_com[1] - (w_world[2] * offset[0] - w_world[0] * offset[2])
    vel[2] = v_com[2] - (w_world[0] * offset[1] - w_world[1] * offset[0])
    for i in range(4):
        quat[i] = parts[i] / norm
    if not quat[0] >= 0:
        for i in range(4):
            quat[i] = -quat[i]
    _fill_state(pos, quat, vel, omega, q, qd, feet.reshape(-1), sign, zero, out)


@contextlib.contextmanager
def _quiet_c_output():
    """Silence what C code writes to the process's stdout/stderr inside the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _welded_to(client, rid: int, calves: list[int]) -> dict[int, int]:
    """Link index -> leg, for every link joined to leg ``k``'s calf ``calves[k]`` by fixed
    joints only (the calf itself included)."""
    out = {link: k for k, link in enumerate(calves)}
    for i in range(client.getNumJoints(rid)):
        link, chain = i, []
        while link not in out and link >= 0:
            info = client.getJointInfo(rid, link)
            if info[2] != pybullet.JOINT_FIXED:
                link = -1
                break
            chain.append(link)
            link = info[16]  # the parent link
        if link >= 0:
            out.update({c: out[link] for c in chain})
    return out


def _urdf_inertias(path) -> dict[str, np.ndarray]:
    """Link name -> URDF inertia (ixx iyy izz ixy ixz iyz) for links with a non-zero
    <inertia> (an all-zero one is a massless link's, such as a sensor frame)."""
    out: dict[str, np.ndarray] = {}
    for link in ET.parse(path).getroot().iter("link"):
        inertia = link.find("inertial/inertia")
        if inertia is None:
            continue
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        full = np.array([float(inertia.get(k, 0.0)) for k in keys])
        if np.any(full):
            out[link.get("name", "")] = full
    return out


def _wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]], dtype=float)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    return np.array([q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]], dtype=float)
