"""Build a :class:`Robot` from its description and URDF (Pinocchio).

Everything physical is read from the URDF: masses and inertias (checked physical), the
legs' joints (the three movable joints between the base and each foot), their placements
and axes, the joint signs and zeros of the canonical convention
(:mod:`quadretarget.robots.model`), the limits, and which foot is which leg (by where its
hip is). What the URDF may lack comes from the description, or is derived by the rules of
``presets/robot_defaults.yaml`` with a note (``Robot.notes``): the standing pose (each
foot under its hip, the leg extended to a stated share of thigh + calf, the knee bent the
way its limits allow) and torque limits (a multiple of the standing torque); continuous
joints stay unbounded (noted).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import numpy as np

from quadretarget.config import load_preset
from quadretarget.errors import QuadretargetError
from quadretarget.robots.description import RobotDescription
from quadretarget.robots.model import LEG_NAMES, LegChain, Robot
from quadretarget.robots.urdf import base_link_inertia, check_inertials, foot_shape, parse_urdf

_CANONICAL_AXES = (np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), np.array([0, -1.0, 0]))
GRAVITY = 9.81


@dataclasses.dataclass(frozen=True)
class RobotDefaults:
    """How what a description leaves out is derived (``presets/robot_defaults.yaml``)."""

    nominal_extension: float  # standing pose: hip-to-foot distance / (thigh + calf)
    torque_factor: float  # torque limit where the URDF has none: x the standing torque

    def __post_init__(self) -> None:
        if not 0.2 <= self.nominal_extension <= 0.98:
            raise ValueError("nominal_extension must be in [0.2, 0.98]")
        if not self.torque_factor > 1:
            raise ValueError("torque_factor must be > 1")


def robot_defaults() -> RobotDefaults:
    return load_preset(RobotDefaults, "robot_defaults")


def build_robot(desc: RobotDescription, spec: str) -> Robot:
    """The :class:`Robot` of ``desc`` (``spec``: what :func:`get_robot` takes to load it
    again). Raises :class:`QuadretargetError` where the URDF or the description is not a
    quadruped this project can control."""
    import pinocchio as pin

    urdf = desc.urdf
    root = parse_urdf(urdf)
    check_inertials(urdf, root)
    try:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with long texts
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise QuadretargetError(f"Pinocchio cannot load {urdf.name}: {msg}") from None
    data = model.createData()
    notes: list[str] = []
    feet = _order_legs(pin, model, data, urdf, desc.foot_links)
    legs_joints, foot_frames = _leg_joints(model, urdf, feet)
    shapes = [foot_shape(urdf, root, link, desc.foot_radius) for link in feet]
    chains, joint_sign, joint_zero = _chains(pin, model, data, urdf, legs_joints, foot_frames,
                                             [c for _, c in shapes])
    joint_ids = [j for leg in legs_joints for j in leg]
    joint_names = tuple(model.names[j] for j in joint_ids)
    defaults = robot_defaults()
    joint_lower, joint_upper, effort, velocity = _limits(model, joint_ids, joint_sign, joint_zero)
    stub = SimpleNamespace(joint_sign=joint_sign, joint_zero=joint_zero, legs=tuple(chains))
    _note_unbounded(joint_lower, joint_upper, joint_names, notes)
    nominal_q = _nominal(desc, stub, joint_names, joint_lower, joint_upper, chains, defaults, notes)
    _check_inside(urdf, nominal_q, joint_lower, joint_upper, joint_names)
    com, lumped = _nominal_com_inertia(pin, model, data, joint_ids, joint_sign, joint_zero, nominal_q)

    base_name, base_mass, base_com, base_inertia = base_link_inertia(urdf, root)
    total_mass = float(sum(inertia.mass for inertia in model.inertias))
    foot_radius = shapes[0][0]
    feet_nominal = _feet(stub, nominal_q)
    feet_zero = _feet(stub, np.zeros(12))
    hips = np.array([c.trans[0] for c in chains])
    link_lengths = {
        "abad": float(np.mean(np.abs(feet_zero[:, 1] - hips[:, 1]))),
        "thigh": float(np.mean([np.linalg.norm(c.trans[2]) for c in chains])),
        "calf": float(np.mean([np.linalg.norm(c.foot) for c in chains])),
    }
    nominal_height = float(-feet_nominal[:, 2].min() + foot_radius)
    torque_limits = _torque_limits(desc, effort, urdf, total_mass, nominal_q, stub, defaults, notes)
    return Robot(
        name=desc.name,
        urdf_path=urdf,
        total_mass=total_mass,
        base_link=base_name,
        base_mass=base_mass,
        base_com=base_com,
        base_inertia=base_inertia,
        com_offset=com,
        lumped_inertia=lumped,
        joint_names=joint_names,
        foot_links=feet,
        joint_sign=joint_sign,
        joint_zero=joint_zero,
        joint_lower=joint_lower,
        joint_upper=joint_upper,
        torque_limits=torque_limits,
        velocity_limits=velocity,
        armature=_per_joint(desc, "armature"),
        joint_damping=_per_joint(desc, "joint_damping"),
        joint_friction=_per_joint(desc, "joint_friction"),
        foot_radius=foot_radius,
        hip_positions=hips,
        link_lengths=link_lengths,
        nominal_q=nominal_q,
        nominal_height=nominal_height,
        legs=tuple(chains),
        spec=spec,
        description_path=desc.path,
        mjcf_path=desc.mjcf,
        sim_settings=dict(desc.sim),
        notes=tuple(notes),
    )


def _per_joint(desc: RobotDescription, key: str) -> np.ndarray:
    values = desc.per_joint(key)
    return np.zeros(12) if values is None else np.array(values, dtype=float)


def _feet(robot_like: Any, q12: np.ndarray) -> np.ndarray:
    """Feet [4,3] of a robot still being built (``robot_like`` holds the fields of
    :class:`Robot` that :func:`~quadretarget.robots.kinematics.foot_positions` reads)."""
    from quadretarget.robots.kinematics import foot_positions

    return foot_positions(cast(Robot, robot_like), q12)


# ----------------------------------------------------------------------------- the legs


def _order_legs(pin, model, data, urdf: Path, links: tuple[str, ...]) -> tuple[str, ...]:
    """The four foot links ordered FR, FL, HR, HL by where they stand at the neutral pose
    (front: ahead of the feet's mean; right: to its right)."""
    for link in links:
        if not model.existFrame(link):
            raise QuadretargetError(f"{urdf.name}: no foot link {link!r}")
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    pos = np.array([data.oMf[model.getFrameId(link)].translation for link in links])
    rel = pos[:, :2] - pos[:, :2].mean(axis=0)
    slot = {(True, True): 0, (True, False): 1, (False, True): 2, (False, False): 3}
    order: list[str | None] = [None] * 4
    for link, (x, y) in zip(links, rel):
        i = slot[(bool(x > 0), bool(y < 0))]
        if order[i] is not None or abs(x) < 1e-6 or abs(y) < 1e-6:
            raise QuadretargetError(f"{urdf.name}: cannot tell the legs apart from the feet"
                                    f" {', '.join(links)} (one foot per corner: FR, FL, HR, HL)")
        order[i] = link
    return tuple(cast(list[str], order))


def _leg_joints(model, urdf: Path, feet: tuple[str, ...]) -> tuple[list[tuple[int, int, int]], list]:
    """Per leg, the Pinocchio ids of its three joints (base to foot) and its foot frame."""
    legs_joints: list[tuple[int, int, int]] = []
    foot_frames = []
    for link in feet:
        frame = model.frames[model.getFrameId(link)]
        chain = []
        j = frame.parentJoint
        while j > 1:  # 1: the free flyer
            chain.append(j)
            j = model.parents[j]
        if j != 1 or len(chain) != 3:
            raise QuadretargetError(f"{urdf.name}: foot {link!r} is {len(chain)} movable joints"
                                    " from the base (a leg needs 3: abad, hip, knee)")
        j3 = frame.parentJoint
        if any(model.parents[k] == j3 for k in range(1, model.njoints)):
            raise QuadretargetError(f"{urdf.name}: foot {link!r} does not end its leg (a joint"
                                    " moves below it)")
        if model.joints[j3].nv != 1 or any(model.joints[k].nv != 1 for k in chain):
            raise QuadretargetError(f"{urdf.name}: the joints of foot {link!r} must be revolute")
        j3, j2, j1 = chain
        legs_joints.append((j1, j2, j3))
        foot_frames.append(frame)
    return legs_joints, foot_frames


def _joint_axis(pin, model, data, joint: int) -> np.ndarray:
    """Unit rotation axis of a revolute joint in its own frame (numerically, any joint type)."""
    q0 = pin.neutral(model)
    dq = np.zeros(model.nv)
    dq[model.joints[joint].idx_v] = 1e-6
    pin.forwardKinematics(model, data, q0)
    r0 = data.oMi[joint].rotation.copy()
    pin.forwardKinematics(model, data, pin.integrate(model, q0, dq))
    w = pin.log3(r0.T @ data.oMi[joint].rotation) / 1e-6
    norm = np.linalg.norm(w)
    if not norm > 0.5:
        raise QuadretargetError(f"joint {model.names[joint]} does not rotate (a prismatic joint?)")
    return w / norm


def _chains(pin, model, data, urdf: Path, legs_joints: list[tuple[int, int, int]],
            foot_frames: list, centres: list[np.ndarray],
            ) -> tuple[list[LegChain], np.ndarray, np.ndarray]:
    """Each leg's :class:`LegChain` (to the centre of its foot's contact sphere, given in
    the foot link's frame), and the joint signs and canonical zeros [12]."""
    chains, signs, zeros = [], [], []
    for (j1, j2, j3), frame, centre in zip(legs_joints, foot_frames, centres):
        joints = (j1, j2, j3)
        axes = np.array([_joint_axis(pin, model, data, j) for j in joints])
        foot = np.array(frame.placement.translation)
        if np.any(centre):
            foot = foot + np.array(frame.placement.rotation) @ centre
        chain = LegChain(
            rot=np.array([model.jointPlacements[j].rotation for j in joints]),
            trans=np.array([model.jointPlacements[j].translation for j in joints]),
            axis=axes,
            foot=foot,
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
                                        f"{np.round(a, 3).tolist()} is not along "
                                        f"{'x' if i == 0 else 'y'} (abad about x, hip and knee about y)")
            leg_signs.append(np.sign(dot))
        signs.extend(leg_signs)
        zeros.extend(_canonical_zero(chain, np.array(leg_signs)))
    return chains, np.array(signs), np.array(zeros)


def _forward_angle(d: np.ndarray) -> float:
    """Angle of vector d [3] from straight down, positive towards +x (about -y)."""
    return float(np.arctan2(d[0], -d[2]))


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


# ----------------------------------------------------------------------------- limits, pose


def _set_joint(model, q: np.ndarray, joint: int, angle: float) -> None:
    j = model.joints[joint]
    if j.nq == 2:  # continuous (unbounded) joint: cos, sin
        q[j.idx_q], q[j.idx_q + 1] = np.cos(angle), np.sin(angle)
    else:
        q[j.idx_q] = angle


def _limits(model, joint_ids: list[int], joint_sign: np.ndarray, joint_zero: np.ndarray,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Canonical joint limits (lower, upper; +-inf where the URDF gives none), the URDF's
    efforts (0 where none) and velocity limits (inf where none), each [12]."""
    lower, upper, effort, velocity = [], [], [], []
    for j in joint_ids:
        jm = model.joints[j]
        lo, hi = -np.inf, np.inf
        if jm.nq == 1:
            lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
            if not hi > lo or hi - lo > 1e6:  # a URDF without a range: Pinocchio's +-max float
                lo, hi = -np.inf, np.inf
        lower.append(lo)
        upper.append(hi)
        e = model.effortLimit[jm.idx_v]
        effort.append(e if np.isfinite(e) and 0 < e < 1e6 else 0.0)
        vel = model.velocityLimit[jm.idx_v]
        velocity.append(vel if 0 < vel < 1e6 else np.inf)
    lo_c = joint_sign * (np.array(lower) - joint_zero)
    hi_c = joint_sign * (np.array(upper) - joint_zero)
    return (np.minimum(lo_c, hi_c), np.maximum(lo_c, hi_c), np.array(effort, dtype=float),
            np.array(velocity, dtype=float))


def knee_signs(joint_lower: np.ndarray, joint_upper: np.ndarray) -> np.ndarray:
    """(4,) +1 where a leg's knee bends to positive canonical angles (the knee behind the
    hip-foot line, as on the Unitree robots and the Mini Cheetah), -1 where to negative
    (forward): the side of zero where its range lies, or the larger part of it; +1 for an
    unbounded knee."""
    lo, hi = joint_lower[2::3], joint_upper[2::3]
    pos = np.clip(hi, 0, np.pi) - np.clip(lo, 0, np.pi)
    neg = np.clip(-lo, 0, np.pi) - np.clip(-hi, 0, np.pi)
    return np.where(neg > pos, -1.0, 1.0)


def _note_unbounded(lower: np.ndarray, upper: np.ndarray, names: tuple[str, ...],
                    notes: list[str]) -> None:
    """A note for each joint without a range in the URDF (a continuous joint)."""
    free = [names[i] for i in np.flatnonzero(~(np.isfinite(lower) & np.isfinite(upper)))]
    if free:
        notes.append(f"no joint limits in the URDF (continuous, left unbounded): {', '.join(free)}")


def _nominal(desc: RobotDescription, stub: Any, names: tuple[str, ...], lower: np.ndarray,
             upper: np.ndarray, chains: list[LegChain], d: RobotDefaults,
             notes: list[str]) -> np.ndarray:
    """The standing pose [12], canonical: the description's, else derived."""
    given = desc.nominal_q
    if isinstance(given, dict) and "canonical" in given:
        values = np.asarray(given["canonical"], dtype=float)
        return np.tile(values, 4) if values.size == 3 else values.copy()
    if isinstance(given, dict):
        unknown = sorted(set(given) - set(names))
        if unknown or len(given) != 12:
            where = desc.path.name if desc.path else desc.name
            raise QuadretargetError(f"{where}: nominal_q names joints {', '.join(unknown) or '-'}"
                                    f" not among the legs' 12 ({', '.join(names)})")
        urdf_q = np.array([given[n] for n in names], dtype=float)
        return stub.joint_sign * (urdf_q - stub.joint_zero)
    if given is not None:
        return stub.joint_sign * (np.asarray(given, dtype=float) - stub.joint_zero)
    q = _derived_nominal(stub, lower, upper, chains, d.nominal_extension)
    notes.append(f"nominal_q derived: each foot under its hip at {d.nominal_extension:.2f} of"
                 f" thigh + calf, canonical {np.round(q[:3], 3).tolist()} (FR)")
    return q


def _derived_nominal(stub: Any, lower: np.ndarray, upper: np.ndarray, chains: list[LegChain],
                     extension: float) -> np.ndarray:
    """Each leg's foot straight under its hip joint, its abad at zero, the hip-to-foot
    distance ``extension`` of thigh + calf, the knee bent the way its range allows."""
    from quadretarget.robots.kinematics import foot_jacobian, foot_position

    knees = knee_signs(lower, upper)
    q = np.zeros(12)
    for leg in range(4):
        hip = chains[leg].trans[0] + chains[leg].rot[0] @ chains[leg].trans[1]  # at zero angles
        straight = foot_position(cast(Robot, stub), leg, np.zeros(3))
        length = float(np.linalg.norm(chains[leg].trans[2]) + np.linalg.norm(chains[leg].foot))
        target = np.array([hip[0], straight[1], hip[2] - extension * length])
        s = slice(3 * leg, 3 * leg + 3)
        q3 = np.array([0.0, -0.5 * knees[leg], 1.0 * knees[leg]])
        for _ in range(100):
            err = target - foot_position(cast(Robot, stub), leg, q3)
            if err @ err < 1e-20:
                break
            jac = foot_jacobian(cast(Robot, stub), leg, q3)[:, 1:]  # abad stays at zero
            q3[1:] += np.linalg.lstsq(jac, err, rcond=None)[0]
        if np.any(q3 < lower[s] - 1e-9) or np.any(q3 > upper[s] + 1e-9) or err @ err > 1e-12:
            raise QuadretargetError(
                f"cannot derive a standing pose for leg {LEG_NAMES[leg]} within its joint limits"
                f" (its foot under its hip at {extension:.2f} of the leg's length needs canonical"
                f" {np.round(q3, 3).tolist()}): give nominal_q in the robot description")
        q[s] = q3
    return q


def _check_inside(urdf: Path, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  names: tuple[str, ...]) -> None:
    bad = np.flatnonzero((q < lower - 1e-6) | (q > upper + 1e-6))
    if bad.size:
        i = int(bad[0])
        raise QuadretargetError(
            f"{urdf.name}: the nominal pose puts joint {names[i]} ({LEG_NAMES[i // 3]}) at"
            f" {q[i]:.3f} rad, outside its limits {lower[i]:.3f} .. {upper[i]:.3f} (canonical)")


def standing_torque(robot_like: Any, mass: float, q12: np.ndarray) -> np.ndarray:
    """(12,) N m: |J^T f| of each leg carrying a quarter of ``mass`` straight up at the
    canonical pose ``q12`` (the legs' own weight left out)."""
    from quadretarget.robots.kinematics import foot_jacobian

    f = np.array([0.0, 0.0, mass * GRAVITY / 4.0])
    return np.abs(np.concatenate([foot_jacobian(cast(Robot, robot_like), leg, q12[3 * leg:3 * leg + 3]).T @ f
                                  for leg in range(4)]))


def _torque_limits(desc: RobotDescription, effort: np.ndarray, urdf: Path, mass: float,
                   nominal_q: np.ndarray, stub: Any, d: RobotDefaults,
                   notes: list[str]) -> np.ndarray:
    """The description's torque limits, else the URDF's efforts, else ``torque_factor`` x
    the largest standing torque of each joint type (noted)."""
    given = desc.per_joint("torque_limits")
    if given is not None:
        return np.array(given, dtype=float)
    if np.all(effort > 0):
        return effort
    stand = standing_torque(stub, mass, nominal_q).reshape(4, 3).max(axis=0)
    per_type = d.torque_factor * np.array([stand[1], stand[1], stand[2]])  # abad as the hip
    out = np.where(effort > 0, effort, np.tile(per_type, 4))
    notes.append(f"{urdf.name} gives no effort limit for {int(np.sum(effort <= 0))} joints:"
                 f" {d.torque_factor:g} x the standing torque, {np.round(per_type, 1).tolist()} N m")
    return out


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
