"""Build :class:`Robot` descriptions from the URDFs shipped in ``pybullet_data``.

The URDF is loaded with Pinocchio; everything physical (masses, inertias, joint placements
and axes, limits) is read from it. ``presets/robots.yaml`` names the URDF and its foot links
and supplies, with citations, what a URDF lacks (standing pose, rotor inertia, missing
torque limits). The description is cached on disk (:mod:`quadretarget.robots.pincache`):
a run whose URDF, preset and this code are unchanged reads it without Pinocchio.
"""

from __future__ import annotations

import dataclasses
import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from quadretarget.config import from_dict, preset_path, read_yaml
from quadretarget.errors import QuadretargetError
from quadretarget.robots.model import LegChain, Robot
from quadretarget.spatial import rot_zyx

_CANONICAL_AXES = (np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), np.array([0, -1.0, 0]))


@dataclasses.dataclass(frozen=True)
class RobotPreset:
    urdf: str
    foot_links: tuple[str, ...]
    nominal_q: tuple[float, ...]
    torque_limits: tuple[float, ...] | None = None
    armature: tuple[float, ...] = (0.0, 0.0, 0.0)
    joint_damping: tuple[float, ...] = (0.0, 0.0, 0.0)
    joint_friction: tuple[float, ...] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if len(self.foot_links) != 4:
            raise ValueError("foot_links needs 4 names (FR, FL, HR, HL)")
        for key in ("nominal_q", "armature", "joint_damping", "joint_friction"):
            if len(getattr(self, key)) != 3:
                raise ValueError(f"{key} needs 3 values (abad, hip, knee)")
        if self.torque_limits is not None and len(self.torque_limits) != 3:
            raise ValueError("torque_limits needs 3 values (abad, hip, knee)")


def _presets() -> dict[str, RobotPreset]:
    raw = read_yaml(preset_path("robots"))
    return {name: from_dict(RobotPreset, d, f"robots.yaml:{name}") for name, d in raw.items()}


def robot_names() -> list[str]:
    """Names of the robots in the registry."""
    return list(_presets())


def urdf_root() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


@functools.lru_cache(maxsize=None)
def get_robot(name: str) -> Robot:
    """The robot ``name`` (``a1``, ``laikago``, ``mini_cheetah``, ``aliengo``).

    Cached: every caller gets the same :class:`Robot`, so its arrays are read-only (copy
    one to change it, or build a variant with ``dataclasses.replace``)."""
    presets = _presets()
    if name not in presets:
        raise QuadretargetError(f"unknown robot {name!r} (known: {', '.join(presets)})")
    preset = presets[name]
    urdf = urdf_root() / preset.urdf
    if not urdf.is_file():
        raise QuadretargetError(f"URDF of robot {name!r} not found: {urdf}")
    return _read_only(_cached_build(name, urdf, preset))


def _cached_build(name: str, urdf: Path, preset: RobotPreset) -> Robot:
    """:func:`_build`, through the disk cache of Pinocchio's numbers."""
    import sys

    from quadretarget import spatial
    from quadretarget.robots import kinematics, model, pincache

    def compute() -> dict:
        robot = _build(name, urdf, preset)
        data = {f.name: getattr(robot, f.name) for f in dataclasses.fields(robot)}
        data["legs"] = tuple({f.name: getattr(leg, f.name) for f in dataclasses.fields(leg)}
                             for leg in robot.legs)
        return data

    data = pincache.cached("robot", urdf, [name, str(urdf), dataclasses.asdict(preset)],
                           (sys.modules[__name__], model, kinematics, spatial), compute)
    data["legs"] = tuple(LegChain(**leg) for leg in data["legs"])
    return Robot(**data)


def _read_only(robot: Robot) -> Robot:
    """``robot`` with every numpy array (its legs' chains included) made read-only."""
    parts: tuple[Robot | LegChain, ...] = (robot, *robot.legs)
    for obj in parts:
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    return robot


def _foot_radius(urdf: Path, link: str) -> float:
    root = ET.parse(urdf).getroot()
    for el in root.findall("link"):
        if el.get("name") == link:
            for sphere in el.findall("collision/geometry/sphere"):
                return float(_attr(urdf, sphere, "radius"))
    raise QuadretargetError(f"{urdf.name}: foot link {link!r} has no collision sphere")


def _base_link_inertia(urdf: Path) -> tuple[str, float, np.ndarray, np.ndarray]:
    """Name, mass, CoM [3] and inertia [3,3] (about its CoM, link axes) of the root link."""
    root = ET.parse(urdf).getroot()
    children = {_attr(urdf, _child(urdf, j, "child"), "link") for j in root.findall("joint")}
    link = next(el for el in root.findall("link") if el.get("name") not in children)
    inertial = _child(urdf, link, "inertial")
    origin = inertial.find("origin")
    xyz = np.array(origin.get("xyz", "0 0 0").split(), float) if origin is not None else np.zeros(3)
    rpy = np.array(origin.get("rpy", "0 0 0").split(), float) if origin is not None else np.zeros(3)
    i = {k: float(v) for k, v in _child(urdf, inertial, "inertia").attrib.items()}
    local = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                      [i["ixz"], i["iyz"], i["izz"]]])
    rot = rot_zyx(rpy[::-1])  # URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)
    mass = float(_attr(urdf, _child(urdf, inertial, "mass"), "value"))
    return _attr(urdf, link, "name"), mass, xyz, rot @ local @ rot.T


def _child(urdf: Path, el: ET.Element, path: str) -> ET.Element:
    """The first element at ``path`` under ``el``; a one-line error where the URDF lacks it."""
    found = el.find(path)
    if found is None:
        raise QuadretargetError(f"{urdf.name}: <{el.tag} name={el.get('name')!r}> has no <{path}>")
    return found


def _attr(urdf: Path, el: ET.Element, name: str) -> str:
    """Attribute ``name`` of ``el``; a one-line error where the URDF lacks it."""
    value = el.get(name)
    if value is None:
        raise QuadretargetError(f"{urdf.name}: <{el.tag}> has no attribute {name!r}")
    return value


def _joint_axis(pin, model, data, joint: int) -> np.ndarray:
    """Unit rotation axis of a revolute joint in its own frame (numerically, any joint type)."""
    q0 = pin.neutral(model)
    dq = np.zeros(model.nv)
    dq[model.joints[joint].idx_v] = 1e-6
    pin.forwardKinematics(model, data, q0)
    r0 = data.oMi[joint].rotation.copy()
    pin.forwardKinematics(model, data, pin.integrate(model, q0, dq))
    w = pin.log3(r0.T @ data.oMi[joint].rotation) / 1e-6
    return w / np.linalg.norm(w)


def _set_joint(model, q: np.ndarray, joint: int, angle: float) -> None:
    j = model.joints[joint]
    if j.nq == 2:  # continuous (unbounded) joint: cos, sin
        q[j.idx_q], q[j.idx_q + 1] = np.cos(angle), np.sin(angle)
    else:
        q[j.idx_q] = angle


def _forward_angle(d: np.ndarray) -> float:
    """Angle of vector d [3] from straight down, positive towards +x (about -y)."""
    return float(np.arctan2(d[0], -d[2]))


def _leg_joints(model, urdf: Path, preset: RobotPreset) -> tuple[list[tuple[int, int, int]], list]:
    """Per leg, the Pinocchio ids of its three joints (base to foot) and its foot frame."""
    legs_joints: list[tuple[int, int, int]] = []
    foot_frames = []
    for link in preset.foot_links:
        if not model.existFrame(link):
            raise QuadretargetError(f"{urdf.name}: no foot link {link!r}")
        frame = model.frames[model.getFrameId(link)]
        j3 = frame.parentJoint
        j2 = model.parents[j3]
        j1 = model.parents[j2]
        if model.parents[j1] != 1:
            raise QuadretargetError(f"{urdf.name}: foot {link!r} is not 3 joints from the base")
        legs_joints.append((j1, j2, j3))
        foot_frames.append(frame)
    return legs_joints, foot_frames


def _chains(pin, model, data, urdf: Path, legs_joints: list[tuple[int, int, int]],
            foot_frames: list) -> tuple[list[LegChain], np.ndarray, np.ndarray]:
    """Each leg's :class:`LegChain`, and the joint signs and canonical zeros [12]."""
    chains, signs, zeros = [], [], []
    for (j1, j2, j3), frame in zip(legs_joints, foot_frames):
        joints = (j1, j2, j3)
        axes = np.array([_joint_axis(pin, model, data, j) for j in joints])
        chain = LegChain(
            rot=np.array([model.jointPlacements[j].rotation for j in joints]),
            trans=np.array([model.jointPlacements[j].translation for j in joints]),
            axis=axes,
            foot=np.array(frame.placement.translation),
        )
        chains.append(chain)
        # base-frame axes at zero angles give the signs
        rot = np.eye(3)
        leg_signs = []
        for i in range(3):
            rot = rot @ chain.rot[i]
            a = rot @ chain.axis[i]
            dot = float(a @ _CANONICAL_AXES[i])
            if abs(abs(dot) - 1.0) > 1e-3:
                raise QuadretargetError(f"{urdf.name}: joint {model.names[joints[i]]} axis "
                                        f"{np.round(a, 3).tolist()} is not along x or y")
            leg_signs.append(np.sign(dot))
        signs.extend(leg_signs)
        zeros.extend(_canonical_zero(chain, np.array(leg_signs)))
    return chains, np.array(signs), np.array(zeros)


def _limits(model, urdf: Path, preset: RobotPreset, joint_ids: list[int], joint_sign: np.ndarray,
            joint_zero: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Canonical joint limits (lower, upper), torque limits (URDF or preset) and velocity
    limits (inf where the URDF gives none), each [12]."""
    lower, upper, effort, velocity = [], [], [], []
    for j in joint_ids:
        jm = model.joints[j]
        if jm.nq == 2:
            lo, hi = -np.inf, np.inf
        else:
            lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
        lower.append(lo)
        upper.append(hi)
        effort.append(model.effortLimit[jm.idx_v])
        vel = model.velocityLimit[jm.idx_v]
        velocity.append(vel if vel > 0 else np.inf)
    lo_c = joint_sign * (np.array(lower) - joint_zero)
    hi_c = joint_sign * (np.array(upper) - joint_zero)
    joint_lower, joint_upper = np.minimum(lo_c, hi_c), np.maximum(lo_c, hi_c)
    if preset.torque_limits is not None:
        torque_limits = np.tile(preset.torque_limits, 4).astype(float)
    else:
        torque_limits = np.array(effort, dtype=float)
        if not np.all(torque_limits > 0) or not np.all(np.isfinite(torque_limits)):
            raise QuadretargetError(f"{urdf.name} lacks effort limits; give torque_limits")
    return joint_lower, joint_upper, torque_limits, np.array(velocity, dtype=float)


def _nominal_com_inertia(pin, model, data, joint_ids: list[int], joint_sign: np.ndarray,
                         joint_zero: np.ndarray, nominal_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whole-body CoM (base frame) and lumped inertia (composite rigid body about the CoM)
    at the nominal stance."""
    q = pin.neutral(model)
    for j, angle in zip(joint_ids, joint_sign * nominal_q + joint_zero):
        _set_joint(model, q, j, angle)
    com = pin.centerOfMass(model, data, q)
    pin.ccrba(model, data, q, np.zeros(model.nv))
    return np.array(com), np.array(data.Ig.inertia)


def _build(name: str, urdf: Path, preset: RobotPreset) -> Robot:
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    legs_joints, foot_frames = _leg_joints(model, urdf, preset)
    chains, joint_sign, joint_zero = _chains(pin, model, data, urdf, legs_joints, foot_frames)
    joint_ids = [j for leg in legs_joints for j in leg]
    joint_names = tuple(model.names[j] for j in joint_ids)
    joint_lower, joint_upper, torque_limits, velocity = _limits(
        model, urdf, preset, joint_ids, joint_sign, joint_zero)
    nominal_q = np.tile(preset.nominal_q, 4).astype(float)
    com, lumped = _nominal_com_inertia(pin, model, data, joint_ids, joint_sign, joint_zero, nominal_q)

    base_name, base_mass, base_com, base_inertia = _base_link_inertia(urdf)
    total_mass = float(sum(inertia.mass for inertia in model.inertias))

    robot_stub = dict(joint_sign=joint_sign, joint_zero=joint_zero, legs=tuple(chains))
    feet_nominal = _feet(robot_stub, nominal_q)
    feet_zero = _feet(robot_stub, np.zeros(12))
    hips = np.array([c.trans[0] for c in chains])
    foot_radius = _foot_radius(urdf, preset.foot_links[0])
    link_lengths = {
        "abad": float(np.mean(np.abs(feet_zero[:, 1] - hips[:, 1]))),
        "thigh": float(np.mean([np.linalg.norm(c.trans[2]) for c in chains])),
        "calf": float(np.mean([np.linalg.norm(c.foot) for c in chains])),
    }
    return Robot(
        name=name,
        urdf_path=urdf,
        total_mass=total_mass,
        base_link=base_name,
        base_mass=base_mass,
        base_com=base_com,
        base_inertia=base_inertia,
        com_offset=com,
        lumped_inertia=lumped,
        joint_names=joint_names,
        foot_links=tuple(preset.foot_links),
        joint_sign=joint_sign,
        joint_zero=joint_zero,
        joint_lower=joint_lower,
        joint_upper=joint_upper,
        torque_limits=torque_limits,
        velocity_limits=velocity,
        armature=np.tile(preset.armature, 4).astype(float),
        joint_damping=np.tile(preset.joint_damping, 4).astype(float),
        joint_friction=np.tile(preset.joint_friction, 4).astype(float),
        foot_radius=foot_radius,
        hip_positions=hips,
        link_lengths=link_lengths,
        nominal_q=nominal_q,
        nominal_height=float(-feet_nominal[:, 2].min() + foot_radius),
        legs=tuple(chains),
    )


def _feet(robot_like: dict, q12: np.ndarray) -> np.ndarray:
    """Feet [4,3] of a robot still being built: ``robot_like`` holds the fields of
    :class:`Robot` that :func:`~quadretarget.robots.kinematics.foot_positions` reads."""
    from types import SimpleNamespace
    from typing import cast

    from quadretarget.robots.kinematics import foot_positions

    return foot_positions(cast(Robot, SimpleNamespace(**robot_like)), q12)


def _canonical_zero(chain: LegChain, signs: np.ndarray) -> list[float]:
    """URDF angles [3] at which the leg hangs straight down (canonical zero)."""
    from quadretarget.robots.kinematics import _axis_rotation

    def frames(qu):
        rot, pos, out = np.eye(3), np.zeros(3), []
        for i in range(3):
            pos = pos + rot @ chain.trans[i]
            rot = rot @ chain.rot[i]
            out.append((pos, rot @ chain.axis[i]))
            rot = rot @ _axis_rotation(chain.axis[i], qu[i])
        return out, pos + rot @ chain.foot

    qu = np.zeros(3)
    # abad: the hip axis horizontal (no z component); rotating by q about x tilts it
    (_, (_, hip_axis), _), _ = frames(qu)
    flip = 1.0 if hip_axis[1] >= 0 else -1.0  # the axis' sign does not matter, only its tilt
    qu[0] = -signs[0] * float(np.arctan2(flip * hip_axis[2], flip * hip_axis[1]))
    (_, (p_hip, _), (p_knee, _)), _ = frames(qu)
    qu[1] = -signs[1] * _forward_angle(p_knee - p_hip)
    (_, _, (p_knee, _)), p_foot = frames(qu)
    qu[2] = -signs[2] * _forward_angle(p_foot - p_knee)
    return [float(v) for v in qu]
