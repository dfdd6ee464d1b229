"""A velocity-command policy run in MuJoCo with its PD loop (:func:`run_commands`), and its
record as a roll-out of the pipeline (:func:`to_rollout`).

The loop, as the legged_gym family runs its policies sim2sim: every ``decimation``
physics steps (``sim_dt`` s each) the observation is built (:func:`observation_frame`,
terms in the description's order, each times its scale, clipped, stacked with its history)
and the policy gives an action ``a`` (clipped to ``action_clip`` when given); the joint
target is ``q* = default_pose + action_scale a``; at every physics step the torque is
``kp (q* - q) - kd qd`` (no velocity target), limited by the model's actuator ranges.
Angles and torques are in the policy's convention (:class:`~.command_body.CommandBody`).

Start: the base at the origin, level, heading +x, the joints at the default pose, the base
as high as puts the lowest foot on the ground, at rest. Samples are taken at every policy
step ``k`` (time ``k dt``, dt = ``decimation sim_dt``), before the action of step ``k``;
raw foot contacts after every physics step too.

Frames: the base is the model's free-floating body (its frame = the URDF's base link
frame); linear velocity in the observation in the base frame (``lin_vel_frame: base``, as
legged_gym trains; ``world``: MuJoCo's free-joint velocity as it is), angular velocity in
the base frame. Fall: roll or pitch above 40 deg, the base below half its start height, or
a body other than the lower legs on the ground; the run goes on after it (recorded).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from typing import TYPE_CHECKING, Any

import mujoco  # noqa: E402  (command_body chose the GL back end)
import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.source.command_body import CommandBody
from quadretarget.source.command_schedule import CommandSchedule
from quadretarget.source.policy_config import PolicyConfig
from quadretarget.spatial import eul_from_rot, wrap_to_pi

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.rollout import Rollout
    from quadretarget.robots import Robot
    from quadretarget.source.policy import Policy

__all__ = ["CommandRun", "check_policy_fits", "observation_frame", "run_commands", "to_rollout"]

MAX_TILT = math.radians(40.0)
START_CLEARANCE = 0.001  # m between the lowest foot and the ground at the start
MAX_STEPS = 200_000  # policy steps of one run


@dataclasses.dataclass(frozen=True)
class CommandRun:
    """A command roll-out (T policy steps, S = T decimation physics steps); arrays in the
    model's world frame (z up, ground z = 0), joints in the policy's order and convention.

    time [T] s; sub_time [S] s (after each physics step). base_pos [T,3] m (origin of the
    base frame); base_rot [T,3,3] base -> world; base_vel [T,3] m/s world (of the origin);
    base_omega [T,3] rad/s base frame; base_com [T,3], base_com_vel [T,3]: the base body's
    CoM; com [T,3], com_vel [T,3]: the whole robot's. q, qd [T,n] rad, rad/s (policy
    convention); tau [T,n] N m (policy convention, the first physics step of each policy
    step). toe_pos [T,4,3] m (foot sphere centres, FR FL HR HL); contact [T,4],
    sub_contact [S,4] raw foot-ground contact. command [T,3] the schedule's (vx, vy, wz);
    obs_command [T,3] what the policy saw before scaling (yaw: the rate, or the heading's
    rate). action [T,n]; obs [T, obs_dim]. joint_work [T] J, sum |tau qd| dt since the
    start. fell_step -1 (none) or the first step past a fall; fell_reason.
    """

    label: str
    dt: float
    sub_dt: float
    time: np.ndarray
    sub_time: np.ndarray
    base_pos: np.ndarray
    base_rot: np.ndarray
    base_vel: np.ndarray
    base_omega: np.ndarray
    base_com: np.ndarray
    base_com_vel: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    toe_pos: np.ndarray
    contact: np.ndarray
    sub_contact: np.ndarray
    command: np.ndarray
    obs_command: np.ndarray
    action: np.ndarray
    obs: np.ndarray
    joint_work: np.ndarray
    fell_step: int
    fell_reason: str
    wall_time_s: float

    @property
    def fell(self) -> bool:
        return self.fell_step >= 0

    @property
    def steps(self) -> int:
        return int(self.time.size)

    @property
    def eul(self) -> np.ndarray:
        """[T,3] base [yaw, pitch, roll] ZYX, yaw unwrapped."""
        e = np.array([eul_from_rot(r) for r in self.base_rot])
        e[:, 0] = np.unwrap(e[:, 0])
        return e

    def heading_velocity(self) -> np.ndarray:
        """[T,3] (forward, left m/s of the base CoM in the heading frame; yaw rate rad/s, world z)."""
        yaw = self.eul[:, 0]
        c, s = np.cos(yaw), np.sin(yaw)
        v = self.base_com_vel
        wz = (self.base_rot @ self.base_omega[:, :, None])[:, 2, 0]
        return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], wz], axis=1)

    def tracking(self, t0: float, t1: float) -> dict[str, float]:
        """Mean achieved and commanded (vx, vy, wz) over samples in [t0, t1) s."""
        m = (self.time >= t0 - 1e-9) & (self.time < t1 - 1e-9)
        if not np.any(m):
            raise QuadretargetError(f"no samples between {t0:g} and {t1:g} s")
        got, want = self.heading_velocity()[m].mean(axis=0), self.command[m].mean(axis=0)
        return {"vx": float(got[0]), "vy": float(got[1]), "wz": float(got[2]),
                "cmd_vx": float(want[0]), "cmd_vy": float(want[1]), "cmd_wz": float(want[2])}


def check_policy_fits(policy: Policy, cfg: PolicyConfig, body: CommandBody | None = None) -> None:
    """The policy's sizes against the description's (and the model's joints)."""
    if policy.obs_dim != cfg.obs_dim:
        terms = " + ".join(f"{t.name} {t.size}" for t in cfg.terms)
        history = f", x{cfg.history} history" if cfg.history > 1 else ""
        raise QuadretargetError(
            f"policy {getattr(policy, 'source', '')} takes observations of size {policy.obs_dim},"
            f" but {cfg.source} describes {cfg.obs_dim} ({terms}{history})")
    if policy.act_dim != cfg.n_joints:
        raise QuadretargetError(f"policy {getattr(policy, 'source', '')} gives {policy.act_dim}"
                                f" actions, but {cfg.source} has {cfg.n_joints} joints")
    if body is not None and body.n != cfg.n_joints:
        raise QuadretargetError(f"{body.label} drives {body.n} joints, {cfg.source} {cfg.n_joints}")


def observation_frame(cfg: PolicyConfig, values: dict[str, np.ndarray]) -> list[np.ndarray]:
    """Each term's scaled entries, in the description's order; ``values`` maps a term name
    to its raw value (``phase``: the gait clock's time, s)."""
    out = []
    for term in cfg.terms:
        if term.name == "phase":
            assert term.period is not None
            ph = 2.0 * math.pi * ((float(values["phase"]) % term.period) / term.period)
            raw = np.array([math.sin(ph), math.cos(ph)])
        else:
            raw = values[term.name]
        out.append(raw * term.scale)
    return out


class _History:
    """The last ``n`` frames (filled with the first at the start), laid out by time (frame
    after frame, oldest first) or by term (each term's history, oldest first)."""

    def __init__(self, cfg: PolicyConfig) -> None:
        self.n, self.by_term = cfg.history, cfg.history_order == "term"
        self.frames: list[list[np.ndarray]] = []

    def push(self, frame: list[np.ndarray]) -> np.ndarray:
        if not self.frames:
            self.frames = [frame] * self.n
        else:
            self.frames = self.frames[1:] + [frame]
        if self.by_term:
            return np.concatenate([f[i] for i in range(len(frame)) for f in self.frames])
        return np.concatenate([np.concatenate(f) for f in self.frames])


def _start(body: CommandBody, cfg: PolicyConfig, data: mujoco.MjData) -> None:
    m = body.model
    mujoco.mj_resetData(m, data)
    data.qpos[body.root_qpos:body.root_qpos + 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    data.qpos[body.qpos_adr] = body.to_model(cfg.default_pose)
    mujoco.mj_kinematics(m, data)
    radius = m.geom_size[body.foot_geoms, 0]
    lowest = float(np.min(data.geom_xpos[body.foot_geoms, 2] - radius))
    data.qpos[body.root_qpos + 2] = -lowest + START_CLEARANCE
    mujoco.mj_forward(m, data)


def _contacts(body: CommandBody, data: mujoco.MjData, feet: np.ndarray) -> bool:
    """Sets ``feet`` [4] (foot-floor contact); returns whether another body, not a lower
    leg, touches the floor."""
    feet[:] = False
    n = data.ncon
    if n == 0:
        return False
    con = data.contact
    geom, dist = con.geom[:n], con.dist[:n]
    other = np.where(geom[:, 0] == body.floor_geom, geom[:, 1], geom[:, 0])
    on_floor = ((geom[:, 0] == body.floor_geom) | (geom[:, 1] == body.floor_geom)) & (dist <= 0)
    for leg in range(4):
        feet[leg] = bool(np.any(on_floor & (other == body.foot_geoms[leg])))
    rest = other[on_floor & ~np.isin(other, body.foot_geoms)]
    return bool(np.any(~body.lower_leg[body.model.geom_bodyid[rest]])) if rest.size else False


class _Loop:
    """The state of one run: MuJoCo data, the commands' heading, the samples."""

    def __init__(self, body: CommandBody, cfg: PolicyConfig, schedule: CommandSchedule) -> None:
        self.body, self.cfg, self.schedule = body, cfg, schedule
        self.data = mujoco.MjData(body.model)
        _start(body, cfg, self.data)
        self.start_height = float(self.data.qpos[body.root_qpos + 2])
        self.history = _History(cfg)
        self.last_action = np.zeros(cfg.n_joints)
        self.heading_target = 0.0
        self.lo = np.where(body.model.actuator_ctrllimited[body.act_ids] > 0,
                           body.model.actuator_ctrlrange[body.act_ids, 0], -np.inf)
        self.hi = np.where(body.model.actuator_ctrllimited[body.act_ids] > 0,
                           body.model.actuator_ctrlrange[body.act_ids, 1], np.inf)
        self.rows: dict[str, list[Any]] = {k: [] for k in (
            "time", "base_pos", "base_rot", "base_vel", "base_omega", "base_com", "base_com_vel",
            "com", "com_vel", "q", "qd", "tau", "toe_pos", "contact", "command", "obs_command",
            "action", "obs", "joint_work")}
        self.sub_contact: list[np.ndarray] = []
        self.work = 0.0
        self.feet = np.zeros(4, dtype=bool)
        self.fell_step, self.fell_reason = -1, ""

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        b, d = self.body, self.data
        return b.sign * d.qpos[b.qpos_adr] + b.offset, b.sign * d.qvel[b.dof_adr]

    def sample(self, k: int) -> np.ndarray:
        """Record step ``k``'s state and return the observation."""
        b, d, cfg = self.body, self.data, self.cfg
        t = k * cfg.policy_dt
        cmd = self.schedule.at(t)
        rot = d.xmat[b.base_body].reshape(3, 3).copy()
        v_world = d.qvel[b.root_dof:b.root_dof + 3].copy()
        omega = d.qvel[b.root_dof + 3:b.root_dof + 6].copy()  # base frame (free joint)
        q, qd = self.joints()
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        wz = float(cmd[2])
        if cfg.yaw_command == "heading":
            wz = float(np.clip(cfg.heading_gain * wrap_to_pi(self.heading_target - yaw),
                               -cfg.max_yaw_rate, cfg.max_yaw_rate))
            self.heading_target += float(cmd[2]) * cfg.policy_dt
        obs_cmd = np.array([cmd[0], cmd[1], wz])
        values = {"lin_vel": rot.T @ v_world if cfg.lin_vel_frame == "base" else v_world,
                  "ang_vel": omega, "gravity_vec": rot.T @ np.array([0.0, 0.0, -1.0]),
                  "commands": obs_cmd, "dof_pos": q - cfg.default_pose, "dof_vel": qd,
                  "actions": self.last_action, "phase": np.array(t)}
        obs = self.history.push(observation_frame(cfg, values))
        if cfg.obs_clip is not None:
            obs = np.clip(obs, -cfg.obs_clip, cfg.obs_clip)
        mujoco.mj_subtreeVel(b.model, d)
        arm = d.xipos[b.base_body] - d.xpos[b.base_body]
        r = self.rows
        r["time"].append(t)
        r["base_pos"].append(d.xpos[b.base_body].copy())
        r["base_rot"].append(rot)
        r["base_vel"].append(v_world)
        r["base_omega"].append(omega)
        r["base_com"].append(d.xipos[b.base_body].copy())
        r["base_com_vel"].append(v_world + np.cross(rot @ omega, arm))
        r["com"].append(d.subtree_com[b.base_body].copy())
        r["com_vel"].append(d.subtree_linvel[b.base_body].copy())
        r["q"].append(q)
        r["qd"].append(qd)
        r["toe_pos"].append(d.geom_xpos[b.foot_geoms].copy())
        r["contact"].append(self.feet.copy())
        r["command"].append(cmd)
        r["obs_command"].append(obs_cmd)
        r["obs"].append(obs)
        r["joint_work"].append(self.work)
        return obs

    def act(self, k: int, action: np.ndarray) -> None:
        """Apply ``action`` for one policy step (decimation physics steps)."""
        b, d, cfg = self.body, self.data, self.cfg
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (cfg.n_joints,) or not np.all(np.isfinite(a)):
            raise QuadretargetError(f"the policy gave {a.shape} actions with NaN or inf at step {k}")
        if cfg.action_clip is not None:
            a = np.clip(a, -cfg.action_clip, cfg.action_clip)
        self.last_action = a
        self.rows["action"].append(a)
        target = cfg.default_pose + cfg.action_scale * a
        for s in range(cfg.decimation):
            q, qd = self.joints()
            tau = np.clip(cfg.kp * (target - q) - cfg.kd * qd, self.lo, self.hi)  # policy convention
            d.ctrl[b.act_ids] = b.sign * tau
            if s == 0:
                self.rows["tau"].append(tau)
            mujoco.mj_step(b.model, d)
            force = b.sign * d.actuator_force[b.act_ids]
            self.work += float(np.sum(np.abs(force * b.sign * d.qvel[b.dof_adr]))) * cfg.sim_dt
            body_touch = _contacts(b, d, self.feet)
            self.sub_contact.append(self.feet.copy())
            if self.fell_step < 0:
                self._check_fall(k, body_touch)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise QuadretargetError(f"the simulation of {b.label} diverged at step {k} (NaN state)")

    def _check_fall(self, k: int, body_touch: bool) -> None:
        rot = self.data.xmat[self.body.base_body].reshape(3, 3)
        _, pitch, roll = eul_from_rot(rot)
        if abs(roll) > MAX_TILT or abs(pitch) > MAX_TILT:
            self.fell_step, self.fell_reason = k + 1, "roll or pitch above 40 deg"
        elif self.data.qpos[self.body.root_qpos + 2] < 0.5 * self.start_height:
            self.fell_step, self.fell_reason = k + 1, "base below half its start height"
        elif body_touch:
            self.fell_step, self.fell_reason = k + 1, "a body other than the lower legs on the ground"


def run_commands(policy: Policy, cfg: PolicyConfig, body: CommandBody, schedule: CommandSchedule,
                 duration: float | None = None, progress: bool = False,
                 stop_on_fall: bool = False) -> CommandRun:
    """Run ``policy`` (described by ``cfg``) on ``body`` along ``schedule`` for its length
    (or ``duration`` s); see the module docstring."""
    check_policy_fits(policy, cfg, body)
    length = schedule.duration if duration is None else float(duration)
    steps = int(round(length / cfg.policy_dt))
    if not 2 <= steps <= MAX_STEPS:
        raise QuadretargetError(f"a command roll-out needs 2 to {MAX_STEPS} policy steps of"
                                f" {cfg.policy_dt:g} s, got {steps} ({length:g} s)")
    loop = _Loop(body, cfg, schedule)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=f"rollout {body.label}", unit="step", leave=False)
    t0 = _time.perf_counter()
    try:
        for k in range(steps):
            obs = loop.sample(k)
            loop.act(k, policy(obs))
            if bar is not None:
                bar.update(1)
            if stop_on_fall and loop.fell_step >= 0:
                break
    finally:
        if bar is not None:
            bar.close()
    wall = _time.perf_counter() - t0
    a = {k: np.array(v) for k, v in loop.rows.items()}
    a["contact"] = a["contact"].astype(bool)
    n_sub = len(loop.sub_contact)
    return CommandRun(label=body.label, dt=cfg.policy_dt, sub_dt=cfg.sim_dt,
                      sub_time=(np.arange(n_sub) + 1) * cfg.sim_dt,
                      sub_contact=np.array(loop.sub_contact, dtype=bool).reshape(n_sub, 4),
                      fell_step=loop.fell_step, fell_reason=loop.fell_reason, wall_time_s=wall, **a)


def to_rollout(run: CommandRun, robot: Robot, body: CommandBody, policy_name: str,
               commands: str) -> Rollout:
    """``run`` as the pipeline's :class:`~quadretarget.core.rollout.Rollout` of ``robot``:
    joints in the project's order and canonical convention (``robot.to_project`` of the
    robot's own angles), base = the base body's CoM, body = the base frame, CoM = the whole
    robot's; ``motor_q``/``motor_qd``/``action`` stay in the policy's order; ``ref_pos``
    is the commands' own path (their velocities integrated from the start, heading from
    the commanded yaw rate); ``commands`` [T,3] the schedule's."""
    from quadretarget.core.rollout import Rollout

    n = run.q.shape[1]
    q_urdf = np.empty((run.steps, n))
    qd_urdf = np.empty((run.steps, n))
    q_urdf[:, body.project_index] = (run.q - body.offset) * body.sign
    qd_urdf[:, body.project_index] = run.qd * body.sign
    toe = run.toe_pos
    eul = run.eul
    heading = np.concatenate([[0.0], np.cumsum(run.command[:-1, 2] * run.dt)])
    c, s = np.cos(heading), np.sin(heading)
    vxy = np.stack([c * run.command[:, 0] - s * run.command[:, 1],
                    s * run.command[:, 0] + c * run.command[:, 1]], axis=1)
    ref = np.zeros((run.steps, 3))
    ref[:, :2] = run.base_com[0, :2] + np.concatenate([[[0.0, 0.0]], np.cumsum(vxy[:-1] * run.dt, axis=0)])
    ref[:, 2] = run.base_com[0, 2]
    ro = Rollout(
        robot=robot.name, policy=policy_name, motion=f"commands {commands}", dt=run.dt,
        sub_dt=run.sub_dt, fell=run.fell, fell_step=run.fell_step, fell_reason=run.fell_reason,
        wall_time_s=run.wall_time_s, time=run.time, base_pos=run.base_com, base_vel=run.base_com_vel,
        body_pos=run.base_pos, com=run.com, com_vel=run.com_vel, eul=eul, omega=run.base_omega,
        joint=np.array([robot.to_project(x) for x in q_urdf]),
        joint_vel=qd_urdf * np.asarray(robot.joint_sign), motor_q=run.q, motor_qd=run.qd,
        toe_pos=toe, contact=run.contact, sub_time=run.sub_time, sub_contact=run.sub_contact,
        action=run.action, obs=run.obs, ref_pos=ref, joint_work=run.joint_work,
        commands=run.command)
    ro.validate()
    return ro
