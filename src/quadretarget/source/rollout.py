"""A policy roll-out on its own robot: :func:`run_rollout` makes the :class:`Rollout` record
(:mod:`quadretarget.core.rollout`, re-exported here).

Samples are taken at every policy step ``k`` (time ``k dt``, dt = 0.033 s, before the
action of step ``k`` is applied), like the original's logs; raw contacts are also kept
after every 1 kHz sub-step.

Frames. *Base* is PyBullet's base frame of the simulated URDF, i.e. the base link's
inertial frame (the original's "base position"). *Body* is the project's body frame: the
base link frame of the registry's URDF for that robot (:mod:`quadretarget.robots`); for the
A1 it is the URDF trunk frame (origin 13 mm behind the base CoM), for the Mini Cheetah the
URDF body frame (where the environment and the registry load the same URDF, the base link
frame of it), for the Laikago it is the frame of ``laikago_toes_zup.urdf``, which is the
y-up ``laikago_toes_limits.urdf`` chassis inertial frame turned z-up. *CoM* is the
whole-body centre of mass (all PyBullet links).

Orders. ``joint``, ``joint_vel``, ``toe_pos`` and ``contact`` are in the project's leg order
FR, FL, HR, HL (the URDF's); ``motor_q``, ``motor_qd`` and ``action`` stay in the robot's
motor order and convention, as the original logs them (the Mini Cheetah's is FL, RL, FR,
RR).
"""

from __future__ import annotations

import json
import time as _time
from pathlib import Path

import numpy as np

from quadretarget import quat
from quadretarget.core.rollout import FORMAT, Rollout
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import write_text_atomic
from quadretarget.source.env import ACT_DIM, OBS_DIM, SourceEnv, SourceEnvConfig, env_config
from quadretarget.source.motion import MotionClip, load_motion
from quadretarget.source.policy import Policy, load_ppo_zip

__all__ = ["FORMAT", "Rollout", "check_motion_matches", "run_rollout", "write_rollout_dir"]


def check_motion_matches(clip: MotionClip, cfg: SourceEnvConfig, motion_name: str = "") -> None:
    """Refuse a clip made for another robot: its root must stand roughly as this robot does
    at rest (tilt of its first root rotation from the robot's start orientation, up to a
    heading turn, below 30 deg) and its mean root height within 25 % of the start height."""
    q0 = clip.frames[0, 3:7]
    rel = quat.multiply(q0, quat.conjugate(np.asarray(cfg.init_orientation, dtype=float)))
    up = quat.rotate(rel, np.array([0.0, 0.0, 1.0]))
    tilt = float(np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0))))
    height = float(clip.frames[:, 2].mean())
    ratio = height / cfg.init_position[2]
    name = motion_name or clip.name
    if tilt > 30.0 or not 0.75 <= ratio <= 1.25:
        raise QuadretargetError(
            f"motion {name!r} does not fit robot {cfg.robot!r}: its root is tilted {tilt:.0f} deg "
            f"from the robot's rest orientation and stands {height:.3f} m high (robot "
            f"{cfg.init_position[2]:.3f} m); was it made for another robot?"
        )


class _Recorder:
    """Per-step samples, converted to the project's frames and conventions."""

    def __init__(self, env: SourceEnv, steps: int) -> None:
        from quadretarget.robots import get_robot

        self.env = env
        self.robot = get_robot(env.cfg.robot)
        p, c = env.p, env.cid
        self.n_links = p.getNumJoints(env.robot, physicsClientId=c)
        self.link_ids = list(range(self.n_links))
        m = env.link_masses
        self.mass = m / m.sum()  # [base, links...]
        same_urdf = Path(self.robot.urdf_path).resolve() == Path(env.urdf_path).resolve()
        self.body_offset = (
            -env.base_inertial_pos if same_urdf else np.zeros(3)
        )  # body-frame origin in PyBullet's base frame (see module docstring)
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "time",
                "base_pos",
                "base_vel",
                "body_pos",
                "com",
                "com_vel",
                "eul",
                "omega",
                "joint",
                "joint_vel",
                "motor_q",
                "motor_qd",
                "toe_pos",
                "contact",
                "action",
                "obs",
                "ref_pos",
                "joint_work",
            )
        }
        self.sub_contact: list[np.ndarray] = []
        self.prev_yaw = None

    def sample(self, obs: np.ndarray) -> None:
        env, r = self.env, self.rows
        p, c = env.p, env.cid
        st = env.state()
        links = p.getLinkStates(
            env.robot, self.link_ids, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=c
        )
        lpos = np.array([ls[0] for ls in links])
        lvel = np.array([ls[6] for ls in links])
        com = self.mass[0] * st.base_pos + self.mass[1:] @ lpos
        com_vel = self.mass[0] * st.lin_vel + self.mass[1:] @ lvel
        body_q = quat.multiply(st.base_quat, env.init_quat_inv)
        rb = quat.to_matrix(st.base_quat)
        body_pos = st.base_pos + rb @ self.body_offset
        eul = quat.euler_zyx(body_q)
        if self.prev_yaw is not None:
            eul[0] = self.prev_yaw + (eul[0] - self.prev_yaw + np.pi) % (2 * np.pi) - np.pi
        self.prev_yaw = eul[0]
        omega = quat.to_matrix(body_q).T @ st.ang_vel
        q_urdf = env.to_legs(env.to_urdf(st.motor_q))  # URDF angles, legs FR, FL, HR, HL
        qd_urdf = env.to_legs(st.motor_qd * env.direction)
        r["time"].append(env.time)
        r["base_pos"].append(st.base_pos)
        r["base_vel"].append(st.lin_vel)
        r["body_pos"].append(body_pos)
        r["com"].append(com)
        r["com_vel"].append(com_vel)
        r["eul"].append(eul)
        r["omega"].append(omega)
        r["joint"].append(self.robot.to_project(q_urdf))
        r["joint_vel"].append(self.robot.joint_sign * qd_urdf)
        r["motor_q"].append(st.motor_q)
        r["motor_qd"].append(st.motor_qd)
        r["toe_pos"].append(lpos[env.toe_ids])
        r["contact"].append(env.contacts_now.copy())
        r["obs"].append(obs)
        r["ref_pos"].append(env.reference.current[0:3].copy())
        r["joint_work"].append(env.joint_work)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.array(v) for k, v in self.rows.items()}
        out["contact"] = out["contact"].astype(bool)
        return out


def run_rollout(
    policy: Policy | str | Path,
    motion: MotionClip | str | Path,
    robot: str,
    steps: int = 600,
    progress: bool = True,
    cfg: SourceEnvConfig | None = None,
) -> Rollout:
    """Roll ``policy`` out on ``robot`` (``a1``, ``laikago``, ``mini_cheetah``: the packaged
    environments, :data:`quadretarget.source.env.ROBOTS`) imitating ``motion`` for
    ``steps`` policy steps; the run goes on after a fall (recorded in ``fell_step``)."""
    cfg = cfg or env_config(robot)
    if steps < 2:
        raise QuadretargetError(f"a roll-out needs at least 2 steps, got {steps}")
    clip = motion if isinstance(motion, MotionClip) else load_motion(motion)
    motion_name = clip.name if isinstance(motion, MotionClip) else str(motion)
    check_motion_matches(clip, cfg, motion_name)
    actor: Policy
    if isinstance(policy, (str, Path)):
        policy_name = str(policy)
        actor = load_ppo_zip(policy, cfg.action_bound, OBS_DIM)
    else:
        actor = policy
        policy_name = getattr(policy, "source", type(policy).__name__)
    if actor.obs_dim != OBS_DIM or actor.act_dim != ACT_DIM:
        raise QuadretargetError(
            f"policy maps {actor.obs_dim} observations to {actor.act_dim} actions; the "
            f"{robot} environment needs {OBS_DIM} -> {ACT_DIM}"
        )
    env = SourceEnv(cfg, clip)
    t_start = _time.perf_counter()
    try:
        obs = env.reset()
        rec = _Recorder(env, steps)
        fell_step = -1
        reason = ""
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, desc=f"rollout {robot}", unit="step", leave=False)
        for k in range(steps):
            rec.sample(obs)
            action = np.asarray(actor(obs), dtype=float)
            rec.rows["action"].append(action)
            obs = env.step(action)
            rec.sub_contact.append(env.sub_contacts.copy())
            if env.fallen and fell_step < 0:
                fell_step, reason = k + 1, env.fall_reason
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        a = rec.arrays()
    finally:
        env.close()
    wall = _time.perf_counter() - t_start
    sub_contact = np.concatenate(rec.sub_contact).astype(bool)
    sub_time = (np.arange(len(sub_contact)) + 1) * cfg.time_step
    ro = Rollout(
        robot=robot,
        policy=policy_name,
        motion=motion_name,
        dt=cfg.dt,
        sub_dt=cfg.time_step,
        fell=fell_step >= 0,
        fell_step=fell_step,
        fell_reason=reason,
        wall_time_s=wall,
        sub_time=sub_time,
        sub_contact=sub_contact,
        **a,
    )
    ro.validate()
    return ro


def write_rollout_dir(ro: Rollout, out: str | Path, extra: dict | None = None) -> tuple[Path, Path]:
    """``out/rollout.npz`` and ``out/summary.json`` (both written atomically); ``extra``:
    more keys of the summary (a command roll-out's ``command_tracking``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    npz = ro.save_npz(out / "rollout.npz")
    summary = {**ro.summary(), **(extra or {})}
    js = write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return npz, js
