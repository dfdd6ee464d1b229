"""The paper's baseline (Fig. 4): the A1 trot policy run directly on the Mini Cheetah.

The policy sees the Mini Cheetah's state in the A1's conventions and drives it through
the A1's action pipeline (pose offset, Butterworth filter, sub-step interpolation, +-0.2
rad clip, PD with the A1 gains): the environment of :mod:`quadretarget.source.env` with
the Mini Cheetah's URDF, its joints mapped to A1 motor angles through the canonical
convention (``m = a1.to_urdf(mc.to_project(q_mc))``, and back for the targets), the A1's
start pose and height, and the Mini Cheetah's actuator torque limits. The paper reports it
falls within a couple of steps.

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


def baseline_env(motion_path: str | Path, target: str = "mini_cheetah") -> SourceEnv:
    """The A1 policy's environment with ``target``'s body (see the module docstring)."""
    from quadretarget.robots import get_robot

    a1 = get_robot("a1")
    tgt = get_robot(target)
    a1cfg = env_config("a1")
    direction = a1.joint_sign * tgt.joint_sign
    offset = tgt.joint_zero - a1.joint_zero * direction
    if np.ptp(offset.reshape(4, 3), axis=0).max() > 1e-9:
        raise QuadretargetError(f"{target}: joint zeros differ between legs; cannot map to the A1")
    rel_urdf = Path(tgt.urdf_path).relative_to(Path(a1.urdf_path).parents[1])
    cfg = replace(
        a1cfg,
        robot=target,
        urdf=str(rel_urdf),
        motor_offset=tuple(offset[:3]),
        motor_direction=tuple(direction),
        toe_links=tuple(tgt.foot_links),
        foot_links=tuple(tgt.foot_links) + _calf_links(tgt),
    )
    return SourceEnv(cfg, load_motion(motion_path), torque_limits=tgt.torque_limits)


def run_baseline(
    policy_path: str | Path,
    motion_path: str | Path,
    duration: float = 3.0,
    target: str = "mini_cheetah",
    stop_on_fall: bool = False,
    progress: bool = False,
) -> BaselineResult:
    """Run the A1 ``policy_path`` (imitating ``motion_path``) on ``target`` for
    ``duration`` s; the log continues after the fall unless ``stop_on_fall``."""
    from quadretarget.robots import get_robot

    if not (np.isfinite(duration) and duration > 0):
        raise QuadretargetError(f"baseline duration must be positive, got {duration}")
    tgt = get_robot(target)
    env = baseline_env(motion_path, target)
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
            pos = st.base_pos + quat.to_matrix(st.base_quat) @ offset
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
