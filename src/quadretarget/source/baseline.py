"""Direct transfer (the paper's baseline, Fig. 4): a source policy run directly on another body.

The policy sees the target's state in the source robot's conventions and drives it through
the source's action pipeline (pose offset, Butterworth filter, sub-step interpolation,
+-0.2 rad clip, PD with the source's gains): the environment of
:mod:`quadretarget.source.env` with the target's URDF, its joints mapped to the source's
motor angles through the canonical convention (:func:`joint_map`: ``m =
to_motor_src(src.to_urdf(tgt.to_project(q_tgt)))``, and back for the targets), the
source's start pose and drop onto the ground (its start height moved by the difference of
the two bodies' standing heights at that pose), the source's settling, the source's warm-up
pose in the observation (its own URDF angles, as in training), and the target's actuator
torque limits. A source URDF that is not z-up (the Laikago's) is handled by reporting the
target body's orientation as that of the source's frame. The paper's case is the A1 trot
policy on the Mini Cheetah, which the paper reports falls within a couple of steps (here
at 3.3 s: with the warm-up frames in the Mini Cheetah's URDF convention, as before the
source's own angles were given, it fell at 0.63 s).

Fall test (as the closed-loop controller's): |roll| or |pitch| above 40 deg, the body
below half its nominal height, a link other than a toe on the ground, or the original's
imitation termination (toes and calves may touch the ground).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from quadretarget import quat
from quadretarget.errors import QuadretargetError
from quadretarget.source.env import OBS_DIM, SourceEnv, env_config
from quadretarget.source.motion import load_motion
from quadretarget.source.policy import load_ppo_zip

MAX_TILT = math.radians(40.0)


@dataclass(frozen=True)
class BaselineResult:
    """Outcome and log (N samples at the policy rate, 0.033 s).

    time [N] s; base_pos [N,3] m world (body-frame origin); base_height [N] m;
    rpy [N,3] rad (roll, pitch, yaw of the body, ZYX); joint [N,12] rad, the target's
    joint angles in the project (canonical) convention; fell, survived_s (time of the first
    fall, or the duration), fell_reason."""

    fell: bool
    survived_s: float
    duration_s: float
    fell_reason: str
    time: np.ndarray
    base_pos: np.ndarray
    base_height: np.ndarray
    rpy: np.ndarray
    joint: np.ndarray

    def summary(self) -> dict:
        return {
            "fell": self.fell,
            "survived_s": round(self.survived_s, 4),
            "duration_s": round(self.duration_s, 4),
            "fell_reason": self.fell_reason,
        }

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(
            tmp,
            time=self.time,
            base_pos=self.base_pos,
            base_height=self.base_height,
            rpy=self.rpy,
            joint=self.joint,
            fell=self.fell,
            survived_s=self.survived_s,
            duration_s=self.duration_s,
            fell_reason=self.fell_reason,
        )
        tmp.replace(path)
        return path


def _calf_links(robot) -> tuple[str, ...]:
    """The links the knee joints move (their collision shapes reach the toe on the Mini
    Cheetah, so they may touch the ground in stance, as the Laikago's lower legs do)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(robot.urdf_path).getroot()
    child: dict[str, str] = {}
    for j in root.iter("joint"):
        c = j.find("child")
        name, link = j.get("name"), None if c is None else c.get("link")
        if name is not None and link is not None:
            child[name] = link
    return tuple(child[robot.joint_names[3 * leg + 2]] for leg in range(4))


def joint_map(source: str, target: str) -> tuple[np.ndarray, np.ndarray]:
    """(direction, offset), each (12,) in the source's motor order: the source policy's
    motor angles on ``target``'s URDF joints, ``m = (q_target[motor_index] - offset) *
    direction``, through the canonical convention (the source's roll-outs' own map,
    ``q = src.to_project(q_urdf_src)``, ``q_urdf_src = to_urdf_env(m)``):
    ``m = to_motor_src(src.to_urdf(tgt.to_project(q_target)))``. Every number from the
    registry (URDF joint signs and zeros) and the source environment preset."""
    from quadretarget.robots import get_robot

    src, tgt = get_robot(source), get_robot(target)
    cfg = env_config(source)
    mi = cfg.motor_index
    d_src = np.asarray(cfg.motor_direction, dtype=float)
    off_src = cfg.per_joint(cfg.motor_offset)
    s = (np.asarray(src.joint_sign) * np.asarray(tgt.joint_sign))[mi]
    direction = d_src * s
    offset = np.asarray(tgt.joint_zero)[mi] - s * (np.asarray(src.joint_zero)[mi] - off_src)
    return direction, offset


def _stand_height(robot, q: np.ndarray) -> float:
    """m: the base origin's height with the lowest foot on the ground at canonical ``q``."""
    from quadretarget.robots.kinematics import foot_positions

    return float(-foot_positions(robot, q)[:, 2].min() + robot.foot_radius)


def _urdf_up_rotation(source: str, target: str) -> np.ndarray | None:
    """The source policy's URDF frame in the target URDF's base frame when both stand
    upright (None: the same, as for every z-up URDF): the source environment's start
    orientation, the target's being the identity (its URDF is z-up)."""
    q0 = np.asarray(env_config(source).init_orientation, dtype=float)
    return None if np.allclose(q0, quat.IDENTITY) else q0


def _env_urdf(robot) -> Path:
    """The URDF the environment loads for ``robot``: its path inside ``pybullet_data``
    where it is one of that package's, else PyBullet's copy of it (visuals whose meshes are
    missing dropped, ``package://`` paths resolved: :func:`quadretarget.sim.collision.
    cached_hull_urdf`), an absolute path."""
    import pybullet_data

    from quadretarget.sim.collision import cached_hull_urdf

    urdf = Path(robot.urdf_path)
    try:
        return urdf.relative_to(Path(pybullet_data.getDataPath()))
    except ValueError:
        pass
    copy = cached_hull_urdf(urdf)
    if copy is None:
        raise QuadretargetError(f"cannot prepare {urdf.name} for PyBullet: the cache folder"
                                " cannot be written")
    return copy


def baseline_env(motion_path: str | Path, target: str = "mini_cheetah",
                 source: str = "a1") -> SourceEnv:
    """The ``source`` policy's environment with ``target``'s body (see the module
    docstring): the source's action pipeline and gains, :func:`joint_map`, the source's
    start pose and drop, the source's warm-up pose in the observation's reference frames
    (the source's URDF angles, as the policy saw in training), the target's actuator
    torque limits and its URDF (toes and calves may touch the ground)."""
    from quadretarget.robots import get_robot

    src, tgt = get_robot(source), get_robot(target)
    scfg = env_config(source)
    direction, offset = joint_map(source, target)
    rel_urdf = _env_urdf(tgt)
    src_urdf = scfg.per_joint(scfg.init_motor_angles) * np.asarray(scfg.motor_direction) \
        + scfg.per_joint(scfg.motor_offset)  # the start pose in the source's URDF, motor order
    default_joints = np.empty(12)
    default_joints[scfg.motor_index] = src_urdf  # URDF leg order
    q_start = src.to_project(default_joints)
    # the source's start height, moved by the difference of the two bodies' standing
    # heights at that pose: the same drop onto the ground (a self-pair: the source's own)
    z0 = float(scfg.init_position[2]) + _stand_height(tgt, q_start) - _stand_height(src, q_start)
    cfg = replace(
        scfg,
        robot=target,
        urdf=str(rel_urdf),
        init_position=(*scfg.init_position[:2], z0),
        motor_offset=tuple(float(x) for x in offset),
        motor_direction=tuple(float(x) for x in direction),
        toe_links=tuple(tgt.foot_links),
        foot_links=tuple(tgt.foot_links) + _calf_links(tgt),
    )
    return SourceEnv(cfg, load_motion(motion_path),
                     torque_limits=np.asarray(tgt.torque_limits)[scfg.motor_index],
                     body_rotation=_urdf_up_rotation(source, target),
                     default_joints=default_joints)


def run_baseline(
    policy_path: str | Path,
    motion_path: str | Path,
    duration: float = 3.0,
    target: str = "mini_cheetah",
    stop_on_fall: bool = False,
    progress: bool = False,
    source: str = "a1",
) -> BaselineResult:
    """Run the ``source`` robot's ``policy_path`` (imitating ``motion_path``) on ``target``
    for ``duration`` s; the log continues after the fall unless ``stop_on_fall``."""
    from quadretarget.robots import get_robot

    if not (np.isfinite(duration) and duration > 0):
        raise QuadretargetError(f"baseline duration must be positive, got {duration}")
    tgt = get_robot(target)
    env = baseline_env(motion_path, target, source)
    policy = load_ppo_zip(policy_path, env.cfg.action_bound, OBS_DIM)
    steps = max(1, int(round(duration / env.cfg.dt)))
    rows_t, rows_p, rows_r, rows_q = [], [], [], []
    fell_at, reason = -1.0, ""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc="baseline", unit="step", leave=False)
    try:
        obs = env.reset()
        offset = -env.base_inertial_pos
        for k in range(steps + 1):
            st = env.state()
            body_q = quat.multiply(st.base_quat, env.init_quat_inv)
            base_q = st.base_quat if env.body_rotation is None else quat.multiply(
                st.base_quat, quat.conjugate(env.body_rotation))  # the target URDF's base
            pos = st.base_pos + quat.to_matrix(base_q) @ offset
            yaw, pitch, roll = quat.euler_zyx(body_q)
            rows_t.append(env.time)
            rows_p.append(pos)
            rows_r.append([roll, pitch, yaw])
            rows_q.append(tgt.to_project(env.to_legs(env.to_urdf(st.motor_q))))
            if fell_at < 0:
                if abs(roll) > MAX_TILT or abs(pitch) > MAX_TILT:
                    fell_at, reason = env.time, "roll or pitch above 40 deg"
                elif pos[2] < 0.5 * tgt.nominal_height:
                    fell_at, reason = env.time, "body below half its nominal height"
                elif env.fallen:
                    fell_at, reason = env.time, env.fall_reason
                if fell_at >= 0 and stop_on_fall:
                    break
            if k == steps:
                break
            obs = env.step(policy(obs))
            if bar is not None:
                bar.update(1)
    finally:
        env.close()
        if bar is not None:
            bar.close()
    time = np.array(rows_t)
    base_pos = np.array(rows_p)
    return BaselineResult(
        fell=fell_at >= 0,
        survived_s=float(fell_at if fell_at >= 0 else time[-1]),
        duration_s=float(time[-1]),
        fell_reason=reason,
        time=time,
        base_pos=base_pos,
        base_height=base_pos[:, 2].copy(),
        rpy=np.array(rows_r),
        joint=np.array(rows_q),
    )
