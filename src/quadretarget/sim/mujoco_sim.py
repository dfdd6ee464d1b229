"""MuJoCo target simulator (the default): the robot's URDF compiled by :mod:`.mjcf`.

Rendering uses ``mujoco.Renderer``; headless it needs an OpenGL back end chosen by the
``MUJOCO_GL`` environment variable before mujoco is imported (``egl`` or ``osmesa``;
Debian packages ``libegl1`` / ``libosmesa6``). When it is unset and there is no display,
this module (and :mod:`.mjcf`) sets it before importing mujoco (:mod:`._gl`): ``egl`` if an
EGL library is found, else ``osmesa``.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.core.jit import njit
from quadretarget.errors import QuadretargetError
from quadretarget.sim._gl import choose_gl_backend
from quadretarget.sim.base import Simulator, _fill_state
from quadretarget.sim.mjcf import cached_mujoco_model
from quadretarget.sim.params import SimParams, sim_params, with_friction
from quadretarget.sim.physics import FOOT_ZONE, leg_pair_index

choose_gl_backend()  # before mujoco is imported: MUJOCO_GL is read then

import mujoco  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot
    from quadretarget.sim.terrain import Terrain

# MuJoCo warnings that mean the simulation can no longer be trusted
_BAD_WARNINGS = (
    (mujoco.mjtWarning.mjWARN_BADQPOS, "bad qpos"),
    (mujoco.mjtWarning.mjWARN_BADQVEL, "bad qvel"),
    (mujoco.mjtWarning.mjWARN_BADQACC, "bad qacc (instability)"),
)


@njit
def _contacts(dist, geom, pos, floor, foot_index, geom_body, calf_bodies, feet, zone,
              foot_contact, geom_leg, pair_index, leg_contact):  # pragma: no cover
    """The contacts of :meth:`MujocoSimulator._read_into` from MuJoCo's contact arrays (``dist`` (n,),
    ``geom`` (n, 2), ``pos`` (n, 3)): sets ``foot_contact`` (4,) and ``leg_contact`` (6,)
    (a contact between geoms of two legs, ``geom_leg`` (ngeom,), sets their pair's entry,
    ``pair_index`` (4, 4)), returns whether a non-foot body touches the floor."""
    body_contact = False
    for i in range(dist.shape[0]):
        if dist[i] > 0.0:
            continue
        g1, g2 = geom[i, 0], geom[i, 1]
        if g1 != floor and g2 != floor:
            l1, l2 = geom_leg[g1], geom_leg[g2]
            if l1 >= 0 and l2 >= 0 and l1 != l2:
                leg_contact[pair_index[l1, l2]] = True
            continue
        g = g2 if g1 == floor else g1
        leg = foot_index[g]
        if leg < 0:
            leg = -1
            for k in range(4):
                d0 = feet[k, 0] - pos[i, 0]
                d1 = feet[k, 1] - pos[i, 1]
                d2 = feet[k, 2] - pos[i, 2]
                if np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) <= zone and calf_bodies[k] == geom_body[g]:
                    leg = k
                    break
            if leg < 0:
                body_contact = True
                continue
        foot_contact[leg] = True
    return body_contact


@njit
def _read_state(qpos, qvel, qpos_adr, dof_adr, geom_xpos, foot_geoms, sign, zero, out,
                dist, geom, pos, floor, foot_index, geom_body, calf_bodies, zone,
                foot_contact, geom_leg, pair_index, leg_contact):  # pragma: no cover
    """:meth:`MujocoSimulator._read_into`: the state buffer ``out`` by
    :func:`~quadretarget.sim.base._fill_state` from MuJoCo's ``qpos``, ``qvel`` (the joints
    at ``qpos_adr``, ``dof_adr``) and the foot geoms' positions, then :func:`_contacts`."""
    q = np.empty(12)
    qd = np.empty(12)
    feet = np.empty((4, 3))
    for j in range(12):
        q[j] = qpos[qpos_adr[j]]
        qd[j] = qvel[dof_adr[j]]
    for k in range(4):
        for i in range(3):
            feet[k, i] = geom_xpos[foot_geoms[k], i]
    _fill_state(qpos[0:3], qpos[3:7], qvel[0:3], qvel[3:6], q, qd, feet.reshape(-1), sign,
                zero, out)
    return _contacts(dist, geom, pos, floor, foot_index, geom_body, calf_bodies, feet, zone,
                     foot_contact, geom_leg, pair_index, leg_contact)


@njit
def _problem(warnings, bad, qpos, qvel):  # pragma: no cover
    """:meth:`MujocoSimulator._invalid_state` as a code: ``i`` the first of the warnings
    ``bad`` (their indices in MuJoCo's per-kind counts ``warnings``) raised,
    ``len(bad)`` a NaN or inf in ``qpos`` or ``qvel``, -1 none."""
    for i in range(bad.shape[0]):
        if warnings[bad[i]] > 0:
            return i
    for x in qpos:
        if not np.isfinite(x):
            return bad.shape[0]
    for x in qvel:
        if not np.isfinite(x):
            return bad.shape[0]
    return -1


class MujocoSimulator(Simulator):
    """See :class:`quadretarget.sim.base.Simulator`. ``params`` defaults to the robot's
    ``robot_<name>.yaml`` preset; ``friction`` (not None) replaces its ``foot_friction``
    on the floor and every robot geom (MuJoCo takes the larger of a pair's two, so the
    contact's coefficient is ``friction``); ``payload`` kg is added to the base body
    (:func:`quadretarget.sim.mjcf.build_mujoco_model`, compiled once and then read from
    the cache: :func:`~quadretarget.sim.mjcf.cached_mujoco_model`), at ``payload_offset`` (base frame, m,
    from its CoM) when that is not zero; ``terrain``: a height field
    (:class:`quadretarget.sim.terrain.Terrain`) instead of the flat floor."""

    kind = "mujoco"

    def __init__(
        self,
        robot: Robot,
        control_dt: float = 0.002,
        physics_dt: float | None = None,
        params: SimParams | None = None,
        payload: float = 0.0,
        friction: float | None = None,
        payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
        terrain: Terrain | None = None,
        self_collision: bool = True,
    ) -> None:
        params = params if params is not None else sim_params(robot)
        self.params = with_friction(params, friction)
        dt = self.params.mujoco_dt if physics_dt is None else float(physics_dt)
        super().__init__(robot, control_dt, dt, payload=payload)
        self.friction = self.params.foot_friction
        self.model, self.info = cached_mujoco_model(robot, self.physics_dt, self.params,
                                                   payload=self.payload,
                                                   payload_offset=payload_offset,
                                                   terrain=terrain,
                                                   self_collision=bool(self_collision))
        self.self_collision = bool(self_collision)
        self.data = mujoco.MjData(self.model)
        self._renderer: mujoco.Renderer | None = None
        self._camera: mujoco.MjvCamera | None = None
        # shadows make the feet's ground contact visible but cost ~60 % of a software-GL
        # frame; set False for long videos
        self.render_shadows = True
        self._is_foot = np.zeros(self.model.ngeom, dtype=bool)
        self._is_foot[self.info.foot_geoms] = True
        self._foot_index = np.full(self.model.ngeom, -1)
        self._foot_index[self.info.foot_geoms] = np.arange(4)
        self._ctrl = np.zeros(self.model.nu)
        # a body welded to another (no joint between) moves with it: a contact of any body
        # welded to a calf (the calf, its foot, a lower-calf shape) is a contact of that calf
        weld = self.model.body_weldid
        foot_bodies = self.model.geom_bodyid[self.info.foot_geoms]
        self._calf_bodies = weld[self.model.body_parentid[foot_bodies]]
        # views of MjData's own arrays (they stay where they are), for the per-tick reads
        self._warnings = self.data.warning.number
        c = np.ascontiguousarray
        self._qpos_adr = c(self.info.qpos_adr, dtype=np.int64)
        self._dof_adr = c(self.info.dof_adr, dtype=np.int64)
        self._foot_geoms = c(self.info.foot_geoms, dtype=np.int64)
        self._geom_body = c(weld[self.model.geom_bodyid])  # each geom's welded body
        self._geom_leg = c(self.info.geom_leg, dtype=np.int64)
        self._pair_index = leg_pair_index()
        self._zone = FOOT_ZONE * self.robot.foot_radius
        self._bad_warnings = np.array([int(k) for k, _ in _BAD_WARNINGS], dtype=np.int64)

    # -- hooks --------------------------------------------------------------------------

    def _reset(self, base_pos: np.ndarray, quat: np.ndarray, q_urdf: np.ndarray) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[0:3] = base_pos
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        d.qpos[self.info.qpos_adr] = q_urdf
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)

    def _step(self, tau_urdf: np.ndarray) -> None:
        self._ctrl[self.info.actuator_ids] = tau_urdf
        self.data.ctrl[:] = self._ctrl
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        # positions of bodies/geoms and contacts for the state just reached
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)

    def _read_into(self, buf: np.ndarray, leg_contact: np.ndarray) -> tuple[np.ndarray, bool]:
        """The state and the contacts (:func:`_read_state`). A contact of a foot's parent
        link (the calf, or a body welded to it) within FOOT_ZONE foot radii of the foot
        centre counts as that foot's: some calf meshes (Mini Cheetah) end at the foot
        sphere, some robots' lower calves are shapes of their own (Go2); any other
        robot-floor contact is a body contact. A contact between two legs' geoms sets
        their pair in ``leg_contact``."""
        d, info = self.data, self.info
        foot_contact = np.zeros(4, dtype=bool)
        con = d.contact
        body = _read_state(d.qpos, d.qvel, self._qpos_adr, self._dof_adr, d.geom_xpos,
                           self._foot_geoms, self._sign, self._zero, buf, con.dist, con.geom,
                           con.pos, info.floor_geom, self._foot_index, self._geom_body,
                           self._calf_bodies, self._zone, foot_contact, self._geom_leg,
                           self._pair_index, leg_contact)
        return foot_contact, bool(body)

    def _add_base_velocity(self, dv: np.ndarray) -> None:
        self.data.qvel[0:3] += dv  # the free joint's linear velocity is in the world frame

    def _set_joint_damping(self, damping: np.ndarray) -> None:
        self.model.dof_damping[self.info.dof_adr] = damping

    def total_mass(self) -> float:
        return float(self.model.body_mass.sum())

    def _invalid_state(self) -> str:
        d = self.data
        i = _problem(self._warnings, self._bad_warnings, d.qpos, d.qvel)
        if i < 0:
            return ""
        return _BAD_WARNINGS[i][1] if i < len(_BAD_WARNINGS) else "NaN or inf in qpos/qvel"

    def _close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- rendering ----------------------------------------------------------------------

    def render(self, width: int = 640, height: int = 480) -> np.ndarray:
        self._check_open()
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (
            width,
            height,
        ):
            if self._renderer is not None:
                self._renderer.close()
            try:
                self._renderer = mujoco.Renderer(self.model, height=height, width=width)
            except Exception as exc:
                raise QuadretargetError(
                    f"MuJoCo offscreen rendering unavailable (MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL', '')}): {str(exc).splitlines()[0]}"
                ) from None
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = self.info.base_body
            cam.distance = 4.0 * self.robot.nominal_height + 0.5
            cam.azimuth = 120.0
            cam.elevation = -20.0
            self._camera = cam
        self._renderer.update_scene(self.data, camera=self._camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.render_shadows)
        return np.asarray(self._renderer.render(), dtype=np.uint8).copy()
