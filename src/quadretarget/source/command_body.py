"""A robot's MuJoCo model as a command policy drives it (:class:`CommandBody`): its joints
in the policy's order and the policy's angle convention, its base, feet and floor.

Where the model comes from:

- :func:`body_from_mjcf`: a MuJoCo model file (a robot's own sim2sim model, e.g. the Go2's
  ``scene.xml``); a floor plane is added where it has none. Joints: the names given, else
  the model's actuator order (what a deploy YAML means: it names no joints). The legs and
  joint types are read from the model's geometry at its reference pose: each actuated
  hinge's depth below the free-floating base (abad, hip, knee) and the side of the base its
  leg's first body sits on (front/hind, right/left).
- :func:`body_for_robot`: a registry :class:`~quadretarget.robots.Robot`: its own MJCF
  where it has one (``robot.mjcf_path``), else the project's model compiled from its URDF
  (:func:`quadretarget.sim.mjcf.cached_mujoco_model`); legs and types from the robot's
  joint names (project order FR, FL, HR, HL x abad, hip, knee).
- :func:`body_for_target`: another robot driven by the policy of ``source`` (the direct
  transfer): the policy's joint ``i`` (leg ``L``, type ``T`` on the source) is the target's
  joint of the same leg and type; angles pass through the canonical convention,
  ``q_policy = src.to_urdf(tgt.to_project(q_target))``, i.e. ``sign * q_target + offset``.

Feet: per leg, the collision sphere of the knee's body (or below it) lowest at the
reference pose. Lower legs: the knee bodies and everything below them (they may touch
the ground; any other body touching it is a fall).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.sim._gl import choose_gl_backend

choose_gl_backend()  # before mujoco is imported

import mujoco  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot

__all__ = ["CommandBody", "body_for_robot", "body_for_target", "body_from_mjcf"]

FLOOR_NAME = "floor"
LEGS = ("FR", "FL", "HR", "HL")


@dataclasses.dataclass(frozen=True)
class CommandBody:
    """Indices into ``model`` (shapes in brackets; n the policy's joints, policy order).

    label: what the model is (robot name or file). joint_names [n]: the model's joints.
    qpos_adr, dof_adr, act_ids [n]. sign, offset [n]: the policy's angle of joint ``i`` is
    ``sign[i] * qpos + offset[i]`` rad (velocities ``sign * qvel``, torques back by
    ``sign``). project_index [n]: the project-order slot (3 leg + type) of each joint.
    root_qpos, root_dof: the free joint's addresses. base_body; foot_geoms [4] FR FL HR HL;
    floor_geom; lower_leg [nbody] bool: bodies allowed on the ground.
    """

    model: mujoco.MjModel
    label: str
    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    act_ids: np.ndarray
    sign: np.ndarray
    offset: np.ndarray
    project_index: np.ndarray
    root_qpos: int
    root_dof: int
    base_body: int
    foot_geoms: np.ndarray
    floor_geom: int
    lower_leg: np.ndarray

    @property
    def n(self) -> int:
        return int(self.qpos_adr.size)

    def to_model(self, q_policy: np.ndarray) -> np.ndarray:
        """The model's joint angles [n] of policy angles [n]."""
        return self.sign * (np.asarray(q_policy, dtype=float) - self.offset)


def _load_spec(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with a multi-line text
        msg = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise QuadretargetError(f"MuJoCo cannot load {path}: {msg}") from None


def _compile(spec: mujoco.MjSpec, sim_dt: float, where: str) -> mujoco.MjModel:
    spec.option.timestep = float(sim_dt)
    if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in spec.geoms):
        spec.worldbody.add_geom(name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE,
                                size=[0, 0, 0.05])
    try:
        return spec.compile()
    except Exception as exc:
        msg = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise QuadretargetError(f"MuJoCo cannot compile {where}: {msg}") from None


def _root(model: mujoco.MjModel, where: str) -> tuple[int, int, int]:
    """(free joint qpos address, its dof address, its body)."""
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise QuadretargetError(f"{where} has {len(free)} free joints; a floating-base robot"
                                " has one")
    j = free[0]
    return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j]), int(model.jnt_bodyid[j])


def _floor(model: mujoco.MjModel, where: str) -> int:
    planes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    named = [g for g in planes if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) == FLOOR_NAME]
    if not planes:
        raise QuadretargetError(f"{where} has no floor plane")
    return (named or planes)[0]


def _actuated_joints(model: mujoco.MjModel, where: str) -> dict[str, int]:
    """Hinge joint name -> the actuator that drives it (joint transmission)."""
    out: dict[str, int] = {}
    for a in range(model.nu):
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            continue
        j = int(model.actuator_trnid[a, 0])
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
        out.setdefault(name, a)
    if not out:
        raise QuadretargetError(f"{where} has no actuated hinge joints")
    return out


def _geometric_slots(model: mujoco.MjModel, names: list[str], base: int, where: str) -> np.ndarray:
    """Project slot (3 leg + type) of each named joint, from the model's geometry at qpos0."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    rb, pb = data.xmat[base].reshape(3, 3), data.xpos[base]
    slots = []
    for name in names:
        j = model.joint(name).id
        body = int(model.jnt_bodyid[j])
        chain = []  # hinge-joint bodies from this one up to the base
        b = body
        while b != base and b > 0:
            if any(model.jnt_type[k] == mujoco.mjtJoint.mjJNT_HINGE
                   for k in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])):
                chain.append(b)
            b = int(model.body_parentid[b])
        if b != base or not 1 <= len(chain) <= 3:
            raise QuadretargetError(f"{where}: joint {name!r} is not 1 to 3 joints below the base")
        top = rb.T @ (data.xpos[chain[-1]] - pb)  # the leg's first body, base frame
        leg = (0 if top[0] > 0 else 2) + (1 if top[1] > 0 else 0)
        slots.append(3 * leg + len(chain) - 1)
    arr = np.array(slots)
    if sorted(slots) != list(range(12)):
        raise QuadretargetError(f"{where}: its {len(names)} joints are not four legs of abad,"
                                " hip and knee (one each)")
    return arr


def _feet(model: mujoco.MjModel, knee_bodies: list[int], where: str) -> tuple[np.ndarray, np.ndarray]:
    """The four foot geoms (FR FL HR HL) and the lower-leg body flags."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    below = np.zeros(model.nbody, dtype=bool)
    feet = []
    for leg, knee in enumerate(knee_bodies):
        sub = [b for b in range(model.nbody) if _descends(model, b, knee)]
        below[sub] = True
        spheres = [g for g in range(model.ngeom) if model.geom_bodyid[g] in sub
                   and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
                   and (model.geom_contype[g] or model.geom_conaffinity[g])]
        if not spheres:
            raise QuadretargetError(f"{where}: leg {LEGS[leg]} has no collision sphere at its foot")
        feet.append(min(spheres, key=lambda g: data.geom_xpos[g, 2]))
    return np.array(feet), below


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    b = body
    while b > 0:
        if b == ancestor:
            return True
        b = int(model.body_parentid[b])
    return False


def _assemble(model: mujoco.MjModel, label: str, names: list[str], slots: np.ndarray,
              sign: np.ndarray | None = None, offset: np.ndarray | None = None) -> CommandBody:
    where = label
    root_qpos, root_dof, base = _root(model, where)
    acts = _actuated_joints(model, where)
    missing = [n for n in names if n not in acts]
    if missing:
        raise QuadretargetError(f"{where}: joint(s) {', '.join(missing)} are not actuated"
                                f" hinge joints of the model (it has {', '.join(acts)})")
    ids = [model.joint(n).id for n in names]
    knees = [int(model.jnt_bodyid[ids[int(np.flatnonzero(slots == 3 * leg + 2)[0])]])
             for leg in range(4)]
    feet, below = _feet(model, knees, where)
    n = len(names)
    return CommandBody(
        model=model, label=label, joint_names=tuple(names),
        qpos_adr=np.array([model.jnt_qposadr[j] for j in ids]),
        dof_adr=np.array([model.jnt_dofadr[j] for j in ids]),
        act_ids=np.array([acts[nm] for nm in names]),
        sign=np.ones(n) if sign is None else sign, offset=np.zeros(n) if offset is None else offset,
        project_index=slots, root_qpos=root_qpos, root_dof=root_dof, base_body=base,
        foot_geoms=feet, floor_geom=_floor(model, where), lower_leg=below)


def body_from_mjcf(path: str | Path, sim_dt: float, joint_names: tuple[str, ...] | None = None
                   ) -> CommandBody:
    """The model file ``path`` with physics step ``sim_dt`` s (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise QuadretargetError(f"MuJoCo model not found: {p}")
    model = _compile(_load_spec(p), sim_dt, str(p))
    _, _, base = _root(model, str(p))
    acts = _actuated_joints(model, str(p))
    names = list(joint_names) if joint_names is not None else sorted(acts, key=acts.__getitem__)
    unknown = [n for n in names if n not in acts]
    if unknown:
        raise QuadretargetError(f"joint name(s) {', '.join(unknown)} not in {p.name} (its"
                                f" actuated joints: {', '.join(acts)})")
    if len(names) != 12:
        raise QuadretargetError(f"{p.name}: the policy drives {len(names)} joints; a quadruped"
                                " of 12 (4 legs x abad, hip, knee) is read")
    return _assemble(model, str(p), names, _geometric_slots(model, names, base, str(p)))


def _robot_slots(robot: Robot, names: list[str]) -> np.ndarray:
    unknown = [n for n in names if n not in robot.joint_names]
    if unknown:
        raise QuadretargetError(f"joint name(s) {', '.join(unknown)} not in robot"
                                f" {robot.name!r} (its joints: {', '.join(robot.joint_names)})")
    if len(names) != len(robot.joint_names):
        raise QuadretargetError(f"the policy drives {len(names)} joints; robot {robot.name!r}"
                                f" has {len(robot.joint_names)}")
    return np.array([robot.joint_names.index(n) for n in names])


def _robot_model(robot: Robot, sim_dt: float) -> tuple[mujoco.MjModel, str]:
    mjcf = getattr(robot, "mjcf_path", None)
    if mjcf is not None:
        return _compile(_load_spec(Path(mjcf)), sim_dt, str(mjcf)), f"{robot.name} ({Path(mjcf).name})"
    from quadretarget.sim.mjcf import cached_mujoco_model
    from quadretarget.sim.params import sim_params

    model, _ = cached_mujoco_model(robot, sim_dt, sim_params(robot))
    return model, f"{robot.name} (its URDF)"


def body_for_robot(robot: Robot, sim_dt: float, joint_names: tuple[str, ...] | None = None
                   ) -> CommandBody:
    """``robot``'s MuJoCo model, joints in the order ``joint_names`` (None: its own MJCF's
    actuator order, or the project order for a model of its URDF)."""
    model, label = _robot_model(robot, sim_dt)
    if joint_names is None:
        if getattr(robot, "mjcf_path", None) is not None:
            acts = _actuated_joints(model, label)
            joint_names = tuple(sorted(acts, key=acts.__getitem__))
        else:
            joint_names = tuple(robot.joint_names)
    names = list(joint_names)
    return _assemble(model, label, names, _robot_slots(robot, names))


def body_for_target(target: Robot, source: Robot, sim_dt: float,
                    joint_names: tuple[str, ...] | None = None) -> CommandBody:
    """``target``'s model driven by a policy of ``source`` whose joints are
    ``joint_names`` of the source (None: the source's own MJCF actuator order, or its
    project order); see the module docstring."""
    if joint_names is None:
        joint_names = body_for_robot(source, sim_dt).joint_names
    src_slots = _robot_slots(source, list(joint_names))
    model, label = _robot_model(target, sim_dt)
    tgt_names = [target.joint_names[s] for s in src_slots]
    s_src, s_tgt = np.asarray(source.joint_sign)[src_slots], np.asarray(target.joint_sign)[src_slots]
    sign = s_src * s_tgt
    offset = np.asarray(source.joint_zero)[src_slots] - sign * np.asarray(target.joint_zero)[src_slots]
    return _assemble(model, label, tgt_names, src_slots, sign, offset)
