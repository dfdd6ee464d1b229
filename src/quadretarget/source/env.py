"""The motion-imitation environment of the policies, rebuilt in PyBullet (DIRECT mode).

Everything here follows ``shared/facts/motion-imitation.md``. Notation: ``n`` policy steps
of ``dt = action_repeat * time_step`` (33 x 1 ms); motor angles ``m = (q_urdf - offset) *
direction`` (12,), in the robot's motor order (``motor_legs``: FR, FL, RR, RL on the A1 and
Laikago, FL, RL, FR, RR on the Mini Cheetah); quaternions xyzw. Toe contacts and the
motion clip's joints are in the URDF's leg order FR, FL, RR, RL whatever the motor order.

Reset: the robot placed at its start pose, then (``settle_steps`` > 0, the Mini Cheetah) that
many sub-steps of the PD below holding the start pose, not counted in time; the latency
history of the settle carries over into the episode.

Per policy step: joint target ``m* = pose_offset + action``; a 2nd-order Butterworth
low-pass (4 Hz at 1/dt) whose history starts at the motor angles; linear interpolation
from the previous filtered target over the sub-steps; at each 1 kHz sub-step the target
clipped to the (latency-delayed) motor angle +- 0.2 rad, then PD ``tau = -kp (m - m*) - kd
dm`` on the current angles, times the joint direction, as joint torques.

Observation (160,): IMU ``[roll, pitch, wx, wy]`` x 3, last absolute target x 3, motor
angles x 3 (newest first; IMU and motor angles delayed by ``control_latency``), then 4
reference frames of 19 for times ``t + k dt``, ``k`` in ``target_frame_steps``: root
position minus the current reference root and root rotation, both in the robot's heading
frame, and the clip's 12 joint angles. Orientation for the IMU and heading is relative to
the start orientation (``q * q_init^-1``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadretarget import quat
from quadretarget.config import load_preset
from quadretarget.errors import QuadretargetError
from quadretarget.source.motion import JOINTS, POS, ROT, MotionClip

OBS_DIM = 160
ACT_DIM = 12
LEGS = ("FR", "FL", "RR", "RL")  # the motion-imitation leg names, in URDF (clip, toe) order


def source_robots() -> tuple[str, ...]:
    """The robots with a packaged environment (``presets/source_<robot>.yaml``)."""
    from quadretarget.config import PRESET_DIR

    return tuple(sorted(f.stem[len("source_"):] for f in PRESET_DIR.glob("source_*.yaml")))


ROBOTS = source_robots()


@dataclass(frozen=True)
class SourceEnvConfig:
    """Settings of the original environment for one robot (presets/source_<robot>.yaml).

    Per-leg triples (abad, hip, knee) are repeated over the four legs; angles in the motor
    convention, rad; gains in N m/rad and N m s/rad; links by URDF name."""

    robot: str
    urdf: str  # path inside pybullet_data (or an absolute path)
    init_position: tuple[float, ...]  # (3,) m
    init_orientation: tuple[float, ...]  # (4,) xyzw
    init_motor_angles: tuple[float, ...]  # (3,)
    pose_offset: tuple[float, ...]  # (3,) added to the policy's action
    motor_offset: tuple[float, ...]  # (3,) per leg, or (12,) in motor order
    motor_direction: tuple[float, ...]  # (12,) +-1
    kp: tuple[float, ...]  # (3,)
    kd: tuple[float, ...]  # (3,)
    action_bound: float  # |action| clip, rad
    toe_links: tuple[str, ...]  # (4,) FR, FL, RR, RL
    foot_links: tuple[str, ...]  # links allowed to touch the ground
    motor_legs: tuple[str, ...] = LEGS  # (4,) the legs of the motor blocks, in motor order
    settle_steps: int = 0  # sub-steps of PD on the start pose at reset, before t = 0
    time_step: float = 0.001
    action_repeat: int = 33
    num_solver_iterations: int = 9
    gravity: float = -10.0
    control_latency: float = 0.002
    filter_cutoff_hz: float = 4.0
    filter_order: int = 2
    max_motor_angle_change: float = 0.2
    warmup_time: float = 0.25
    target_frame_steps: tuple[int, ...] = (1, 2, 10, 30)
    history_length: int = 3
    fail_distance: float = 1.0  # m, root to reference root
    fail_rotation: float = 1.5707963267948966  # rad, root rotation error

    def __post_init__(self) -> None:
        sizes = {
            "init_position": 3,
            "init_orientation": 4,
            "init_motor_angles": 3,
            "pose_offset": 3,
            "motor_direction": 12,
            "kp": 3,
            "kd": 3,
            "toe_links": 4,
        }
        for name, n in sizes.items():
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} needs {n} values, got {len(getattr(self, name))}")
        if len(self.motor_offset) not in (3, 12):
            raise ValueError(f"motor_offset needs 3 or 12 values, got {len(self.motor_offset)}")
        if sorted(self.motor_legs) != sorted(LEGS):
            raise ValueError(f"motor_legs must order the legs {', '.join(LEGS)}, got {self.motor_legs}")
        if self.settle_steps < 0:
            raise ValueError(f"settle_steps must be >= 0, got {self.settle_steps}")
        ratio = self.control_latency / self.time_step
        if abs(ratio - round(ratio)) > 1e-9 or not 0 <= round(ratio) < self.action_repeat:
            raise ValueError("control_latency must be a whole number of sub-steps below dt")

    @property
    def dt(self) -> float:
        return self.time_step * self.action_repeat

    @property
    def latency_steps(self) -> int:
        return int(round(self.control_latency / self.time_step))

    def per_joint(self, values: tuple[float, ...]) -> np.ndarray:
        """(12,) in motor order: a triple (abad, hip, knee) repeated per leg, or 12 values."""
        v = np.asarray(values, dtype=float)
        return v.copy() if v.size == 12 else np.tile(v, 4)

    @property
    def motor_index(self) -> np.ndarray:
        """(12,) int: motor ``i`` is joint ``motor_index[i]`` of the URDF leg order (FR, FL,
        RR, RL = the registry's FR, FL, HR, HL), so ``legs[motor_index] = motor``."""
        return np.array([3 * LEGS.index(leg) + j for leg in self.motor_legs for j in range(3)])


def env_config(robot: str) -> SourceEnvConfig:
    """The packaged environment settings of ``robot`` (one of :data:`ROBOTS`)."""
    if robot not in ROBOTS:
        raise QuadretargetError(
            f"no motion-imitation environment for robot {robot!r} (known: {', '.join(ROBOTS)})"
        )
    return load_preset(SourceEnvConfig, f"source_{robot}")


def butter_lowpass(order: int, cutoff_hz: float, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Digital Butterworth low-pass ``(b, a)``, normalised to ``a[0] = 1``."""
    from scipy.signal import butter

    b, a = butter(order, cutoff_hz / (0.5 * rate_hz), btype="low")
    return np.asarray(b, dtype=float) / a[0], np.asarray(a, dtype=float) / a[0]


class ActionFilter:
    """Per-joint IIR filter ``y = b0 x + sum b_i x_-i - sum a_i y_-i`` (direct form I)."""

    def __init__(self, b: np.ndarray, a: np.ndarray, n: int) -> None:
        self.b = b
        self.a = a
        self.order = len(b) - 1
        self.x = np.zeros((self.order, n))  # newest first
        self.y = np.zeros((self.order, n))

    def init_history(self, value: np.ndarray) -> None:
        self.x[:] = value
        self.y[:] = value

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x * self.b[0] + (self.b[1:, None] * self.x).sum(axis=0) - (self.a[1:, None] * self.y).sum(axis=0)
        self.x[1:] = self.x[:-1]
        self.x[0] = x
        self.y[1:] = self.y[:-1]
        self.y[0] = y
        return y


def wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angles mapped to [-pi, pi) as the original does (fmod, then one shift)."""
    m = np.fmod(a, 2.0 * math.pi)
    m = np.where(m >= math.pi, m - 2.0 * math.pi, m)
    return np.where(m < -math.pi, m + 2.0 * math.pi, m)


class ImitationReference:
    """The reference the policy imitates: warm-up pose, then the clip, plus origin offsets.

    Times are motion times ``tm = t - warmup_time``. The origin offset (a heading rotation
    and an x-y shift) aligns the reference with the simulated root at reset; when the clip
    wraps into a new cycle the x-y shift re-syncs to the simulated root."""

    def __init__(self, clip: MotionClip, cfg: SourceEnvConfig, default_joints: np.ndarray):
        self.clip = clip
        self.warmup = cfg.warmup_time
        self.default_rot = np.asarray(cfg.init_orientation, dtype=float)
        self.default_pos = np.asarray(cfg.init_position, dtype=float)
        self.default_joints = np.asarray(default_joints, dtype=float)  # (12,) URDF
        self.off_rot = quat.IDENTITY.copy()
        self.off_pos = np.zeros(3)
        self.cycle = 0
        self.current = np.zeros(19)

    def raw(self, tm: float) -> np.ndarray:
        """Pose (19,) without the origin offset."""
        if tm < 0.0 and self.warmup > 0.0:
            dh = quat.heading(self.clip.frames[0, ROT]) - quat.heading(self.default_rot)
            r = quat.about_z(dh)
            out = np.empty(19)
            out[POS] = quat.rotate(r, self.default_pos)
            out[ROT] = quat.multiply(r, self.default_rot)
            out[JOINTS] = self.default_joints
            return out
        return self.clip.frame(tm)

    def pose(self, tm: float) -> np.ndarray:
        f = self.raw(tm)
        f[POS] = quat.rotate(self.off_rot, f[POS]) + self.off_pos
        f[ROT] = quat.multiply(self.off_rot, f[ROT])
        return f

    def _cycle_of(self, tm: float) -> int:
        return -1 if tm < 0.0 and self.warmup > 0.0 else self.clip.cycle_count(tm)

    def _sync_position(self, tm: float, sim_pos: np.ndarray) -> None:
        p = quat.rotate(self.off_rot, self.raw(tm)[POS])
        self.off_pos = np.asarray(sim_pos, dtype=float) - p
        self.off_pos[2] = 0.0

    def reset(self, tm: float, sim_pos: np.ndarray, sim_rot: np.ndarray) -> None:
        raw = self.raw(tm)
        self.off_rot = quat.about_z(quat.heading(sim_rot) - quat.heading(raw[ROT]))
        self._sync_position(tm, sim_pos)
        self.cycle = self._cycle_of(tm)
        self.current = self.pose(tm)

    def update(self, tm: float, sim_pos: np.ndarray) -> None:
        c = self._cycle_of(tm)
        if c != self.cycle:
            self.cycle = c
            self._sync_position(tm, sim_pos)
        self.current = self.pose(tm)


@dataclass
class BodyState:
    """True state of the simulated robot at one instant (PyBullet's base = base link CoM)."""

    base_pos: np.ndarray  # (3,) world, m: base link CoM (PyBullet's base frame)
    base_quat: np.ndarray  # (4,) xyzw, world orientation of PyBullet's base frame
    lin_vel: np.ndarray  # (3,) world, m/s, of the base link CoM
    ang_vel: np.ndarray  # (3,) world, rad/s
    motor_q: np.ndarray  # (12,) motor convention, rad
    motor_qd: np.ndarray  # (12,) rad/s


class SourceEnv:
    """One robot on a plane, stepped by absolute policy actions; see the module docstring.

    ``reset() -> obs (160,)``; ``step(action (12,)) -> obs``. After each step,
    ``sub_contacts`` (action_repeat, 4) holds the raw toe contacts after every sub-step,
    ``fallen`` / ``fall_reason`` the original's termination test and ``joint_work`` (J) the
    sum over joints of ``|tau qd|`` times the sub-step, accumulated since reset (the
    settling before t = 0 not counted): each sub-step's torque at the velocity it was
    computed from."""

    def __init__(
        self, cfg: SourceEnvConfig, clip: MotionClip, torque_limits: np.ndarray | None = None,
        body_rotation: np.ndarray | None = None, default_joints: np.ndarray | None = None,
    ) -> None:
        """``torque_limits`` (12,) N m, in motor order: optional symmetric clip of the joint
        torques (the original has none; the baseline on another body uses its actuator
        limits). The baseline's other two (None: this URDF is the policy's own):
        ``body_rotation`` (4,) xyzw, the policy's URDF frame in the simulated URDF's base
        frame: every orientation is reported (and ``init_orientation`` read) as that of the
        policy's frame, and the URDF is loaded at ``init_orientation * body_rotation^-1``;
        ``default_joints`` (12,) rad, URDF leg order, the warm-up pose's joints in the
        reference frames of the observation (else the start pose in this URDF)."""
        import pybullet as p
        import pybullet_data

        self.p = p
        self.cfg = cfg
        self.clip = clip
        self.cid = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.cid)
        self.urdf_path = Path(pybullet_data.getDataPath()) / cfg.urdf
        if not self.urdf_path.is_file():
            raise QuadretargetError(f"URDF not found: {self.urdf_path}")
        self.direction = np.asarray(cfg.motor_direction, dtype=float)
        self.motor_offset = cfg.per_joint(cfg.motor_offset)
        self.kp = cfg.per_joint(cfg.kp)
        self.kd = cfg.per_joint(cfg.kd)
        self.torque_limits = None if torque_limits is None else np.asarray(torque_limits, float)
        self.pose_offset = cfg.per_joint(cfg.pose_offset)
        self.init_motor = cfg.per_joint(cfg.init_motor_angles)
        self.init_quat = np.asarray(cfg.init_orientation, dtype=float)
        self.init_quat_inv = quat.conjugate(self.init_quat)
        self.body_rotation = (None if body_rotation is None
                              else quat.normalize(np.asarray(body_rotation, dtype=float)))
        self.load_quat = (self.init_quat if self.body_rotation is None else
                          quat.multiply(self.init_quat, quat.conjugate(self.body_rotation)))
        b, a = butter_lowpass(cfg.filter_order, cfg.filter_cutoff_hz, 1.0 / cfg.dt)
        self.filter = ActionFilter(b, a, ACT_DIM)
        self.motor_index = cfg.motor_index
        if default_joints is None:
            default_joints = self.to_legs(self.to_urdf(self.init_motor))
        self.reference = ImitationReference(clip, cfg, np.asarray(default_joints, dtype=float))
        self.robot = -1
        self.ground = -1
        self.fallen = False
        self.fall_reason = ""
        self.sub_contacts = np.zeros((cfg.action_repeat, 4), dtype=bool)
        self.joint_work = 0.0  # J, sum over joints of |tau qd| dt since t = 0

    # -- conventions ------------------------------------------------------------------
    def to_motor(self, q_urdf: np.ndarray) -> np.ndarray:
        return (q_urdf - self.motor_offset) * self.direction

    def to_urdf(self, motor: np.ndarray) -> np.ndarray:
        return motor * self.direction + self.motor_offset

    def to_legs(self, x: np.ndarray) -> np.ndarray:
        """Per-motor values (12,) in motor order -> URDF leg order FR, FL, RR, RL."""
        out = np.empty_like(np.asarray(x, dtype=float))
        out[self.motor_index] = x
        return out

    def from_legs(self, x: np.ndarray) -> np.ndarray:
        """Per-joint values (12,) in URDF leg order -> motor order."""
        return np.asarray(x, dtype=float)[self.motor_index]

    def close(self) -> None:
        if self.cid >= 0:
            self.p.disconnect(physicsClientId=self.cid)
            self.cid = -1

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # -- world ------------------------------------------------------------------------
    def _build(self) -> None:
        p, c, cfg = self.p, self.cid, self.cfg
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=cfg.num_solver_iterations,
            enableConeFriction=0,
            physicsClientId=c,
        )
        p.setTimeStep(cfg.time_step, physicsClientId=c)
        p.setGravity(0, 0, cfg.gravity, physicsClientId=c)
        self.ground = p.loadURDF("plane_implicit.urdf", physicsClientId=c)
        orient = self.load_quat.tolist()
        self.robot = p.loadURDF(str(self.urdf_path), cfg.init_position, orient, physicsClientId=c)
        # The original resets the base after loading: PyBullet's base frame is the base
        # link's inertial frame, so this puts the base CoM (not the URDF link origin) at
        # init_position. It also zeroes the multibody's default velocity damping (0.04).
        p.resetBasePositionAndOrientation(self.robot, cfg.init_position, orient, physicsClientId=c)
        p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        p.changeDynamics(self.robot, -1, linearDamping=0, angularDamping=0, physicsClientId=c)
        names = {}
        for j in range(p.getNumJoints(self.robot, physicsClientId=c)):
            info = p.getJointInfo(self.robot, j, physicsClientId=c)
            names[info[1].decode()] = j
            names[info[12].decode()] = j  # link j's name
            p.setJointMotorControl2(
                self.robot, j, p.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=c
            )
        from quadretarget.robots import get_robot

        joint_names = get_robot(cfg.robot).joint_names  # legs FR, FL, HR, HL
        try:
            self.motor_ids = [names[joint_names[i]] for i in self.motor_index]
            self.toe_ids = [names[n] for n in cfg.toe_links]
            foot_ids = {names[n] for n in cfg.foot_links}
        except KeyError as exc:
            raise QuadretargetError(f"{cfg.urdf} has no joint or link {exc}") from None
        self.toe_leg = {lid: i for i, lid in enumerate(self.toe_ids)}
        self.foot_ids = foot_ids
        n_links = p.getNumJoints(self.robot, physicsClientId=c)
        self.link_masses = np.array(
            [p.getDynamicsInfo(self.robot, i, physicsClientId=c)[0] for i in range(-1, n_links)]
        )
        self.base_inertial_pos = np.array(
            p.getDynamicsInfo(self.robot, -1, physicsClientId=c)[3], dtype=float
        )
        q0 = self.to_urdf(self.init_motor)
        for jid, angle in zip(self.motor_ids, q0, strict=True):
            p.resetJointState(self.robot, jid, float(angle), 0.0, physicsClientId=c)

    def _read_joints(self) -> tuple[np.ndarray, np.ndarray]:
        st = self.p.getJointStates(self.robot, self.motor_ids, physicsClientId=self.cid)
        q = np.array([s[0] for s in st])
        qd = np.array([s[1] for s in st])
        return (q - self.motor_offset) * self.direction, qd * self.direction

    def _read_base(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        p, c = self.p, self.cid
        pos, orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        v, w = p.getBaseVelocity(self.robot, physicsClientId=c)
        q = np.array(orn)
        if self.body_rotation is not None:
            q = quat.multiply(q, self.body_rotation)
        return np.array(pos), q, np.array(v), np.array(w)

    def _imu(self, orn: np.ndarray, w_world: np.ndarray) -> tuple[np.ndarray, float]:
        """IMU reading [roll, pitch, wx, wy] and heading of the start-relative orientation."""
        rel = quat.multiply(orn, self.init_quat_inv)
        roll, pitch, yaw = self.p.getEulerFromQuaternion(rel, physicsClientId=self.cid)
        w = quat.rotate(quat.conjugate(rel), w_world)
        head_q = self.p.getQuaternionFromEuler((roll, pitch, yaw), physicsClientId=self.cid)
        return np.array([roll, pitch, w[0], w[1]]), quat.heading(np.array(head_q))

    def state(self) -> BodyState:
        """The true (not delayed) state now."""
        pos, orn, v, w = self._read_base()
        return BodyState(pos, orn, v, w, self.q.copy(), self.qd.copy())

    # -- episode ----------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.substeps * self.cfg.time_step

    def reset(self) -> np.ndarray:
        cfg = self.cfg
        self._build()
        self.substeps = 0
        self.steps = 0
        self.fallen = False
        self.fall_reason = ""
        self.q, self.qd = self._read_joints()
        self.q_hist: deque[np.ndarray] = deque([self.q], maxlen=cfg.latency_steps + 1)
        pos, orn, v, w = self._read_base()
        seen_orn, seen_w = orn, w  # the IMU's (delayed) view
        self.contacts_now = np.zeros(4, dtype=bool)
        if cfg.settle_steps > 0:
            seen_orn, seen_w = self._settle(orn, w)
            pos, orn, v, w = self._read_base()
        imu, head = self._imu(seen_orn, seen_w)
        self.delayed_imu, self.delayed_heading = imu, head
        self.joint_work = 0.0
        h = cfg.history_length
        self.imu_hist = deque([imu] * h, maxlen=h)
        self.act_hist = deque([np.zeros(ACT_DIM)] * h, maxlen=h)
        self.mot_hist = deque([wrap_pi(self.q_hist[0])] * h, maxlen=h)
        self.prev_filtered: np.ndarray | None = None
        self.reference.reset(-cfg.warmup_time, pos, orn)
        self.sub_contacts[:] = False
        self.obs_time = 0.0
        return self._observation(0.0)

    def _settle(self, orn: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``settle_steps`` sub-steps of the PD holding the start pose (the target clipped
        to the delayed motor angle +- max_motor_angle_change, as in a step), filling the
        latency history and ``contacts_now`` (the toes after the last sub-step); returns the
        delayed base orientation and angular velocity."""
        p, c, cfg = self.p, self.cid, self.cfg
        dmax = cfg.max_motor_angle_change
        base_hist = deque([(orn, w)], maxlen=cfg.latency_steps + 1)
        for _ in range(cfg.settle_steps):
            qd_ = wrap_pi(self.q_hist[0])
            cmd = np.clip(self.init_motor, qd_ - dmax, qd_ + dmax)
            tau = (-(self.kp * (self.q - cmd)) - self.kd * self.qd) * self.direction
            if self.torque_limits is not None:
                tau = np.clip(tau, -self.torque_limits, self.torque_limits)
            p.setJointMotorControlArray(
                self.robot, self.motor_ids, p.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=c
            )
            p.stepSimulation(physicsClientId=c)
            self.q, self.qd = self._read_joints()
            self.q_hist.append(self.q)
            _, o, _, wv = self._read_base()
            base_hist.append((o, wv))
        for cp in p.getContactPoints(bodyA=self.robot, bodyB=self.ground, physicsClientId=c):
            leg = self.toe_leg.get(cp[3])
            if leg is not None:
                self.contacts_now[leg] = True
        return base_hist[0]

    def _observation(self, t: float) -> np.ndarray:
        """Observation with target frames for env time ``t`` (s)."""
        cfg = self.cfg
        tm = t - cfg.warmup_time
        ref_root = self.reference.current[POS]
        inv_h = quat.about_z(-self.delayed_heading)
        frames = []
        for k in cfg.target_frame_steps:
            f = self.reference.pose(tm + k * cfg.dt)
            f[POS] = quat.rotate(inv_h, f[POS] - ref_root)
            f[ROT] = quat.standardize(quat.multiply(inv_h, f[ROT]))
            frames.append(f)
        return np.concatenate([*self.imu_hist, *self.act_hist, *self.mot_hist, *frames])

    def step(self, action: np.ndarray) -> np.ndarray:
        """Advance one policy step with the policy output ``action`` (12,) (already
        clipped to the bound); returns the next observation (160,)."""
        p, c, cfg = self.p, self.cid, self.cfg
        action = np.asarray(action, dtype=float)
        if action.shape != (ACT_DIM,) or not np.all(np.isfinite(action)):
            raise QuadretargetError(f"action must be 12 finite numbers, got shape {action.shape}")
        target = self.pose_offset + action
        if self.steps == 0:
            self.filter.init_history(wrap_pi(self.q_hist[0]))
        filtered = self.filter(target)
        prev = self.prev_filtered
        n = cfg.action_repeat
        lat = cfg.latency_steps
        record_at = n - 1 - lat
        dmax = cfg.max_motor_angle_change
        kp, kd, direction = self.kp, self.kd, self.direction
        robot, ids, ground, toe_leg = self.robot, self.motor_ids, self.ground, self.toe_leg
        torque_mode = p.TORQUE_CONTROL
        tau_max = self.torque_limits
        sub = self.sub_contacts
        sub[:] = False
        work = 0.0
        bad_contact = False
        delayed_base = None
        for i in range(n):
            cmd = filtered if prev is None else prev + ((i + 1) / n) * (filtered - prev)
            qd_ = wrap_pi(self.q_hist[0])
            cmd = np.clip(cmd, qd_ - dmax, qd_ + dmax)
            tau = (-(kp * (self.q - cmd)) - kd * self.qd) * direction
            if tau_max is not None:
                tau = np.clip(tau, -tau_max, tau_max)
            p.setJointMotorControlArray(robot, ids, torque_mode, forces=tau.tolist(), physicsClientId=c)
            work += float(np.abs(tau * self.qd).sum())  # |tau qd|, either sign convention
            p.stepSimulation(physicsClientId=c)
            self.q, self.qd = self._read_joints()
            self.q_hist.append(self.q)
            for cp in p.getContactPoints(bodyA=robot, bodyB=ground, physicsClientId=c):
                leg = toe_leg.get(cp[3])
                if leg is not None:
                    sub[i, leg] = True
                if cp[3] not in self.foot_ids:
                    bad_contact = True
            if i == record_at:
                delayed_base = self._read_base()
        self.prev_filtered = filtered
        self.joint_work += work * cfg.time_step
        self.substeps += n
        self.steps += 1
        self.contacts_now = sub[-1].copy()
        assert delayed_base is not None
        imu, head = self._imu(delayed_base[1], delayed_base[3])
        self.delayed_imu, self.delayed_heading = imu, head
        self.imu_hist.appendleft(imu)
        self.act_hist.appendleft(target)
        self.mot_hist.appendleft(wrap_pi(self.q_hist[0]))
        # The original builds the target frames from the reference as it stood before
        # this step's update (motion time one step behind, current heading); the oracle
        # roll-outs show it. The update (and x-y re-sync) comes after.
        obs = self._observation(self.obs_time)
        pos, orn, _, _ = self._read_base()
        self.obs_time = self.time
        self.reference.update(self.time - cfg.warmup_time, pos)
        self._check_fall(bad_contact, pos, orn)
        return obs

    def _check_fall(self, bad_contact: bool, pos: np.ndarray, orn: np.ndarray) -> None:
        if self.fallen:
            return
        ref = self.reference.current
        if bad_contact:
            self.fall_reason = "a link other than a foot touched the ground"
        elif float(np.linalg.norm(ref[POS] - pos)) > self.cfg.fail_distance:
            self.fall_reason = "root more than fail_distance from the reference root"
        else:
            err = quat.multiply(ref[ROT], quat.conjugate(orn))
            if quat.angle(quat.normalize(err)) > self.cfg.fail_rotation:
                self.fall_reason = "root rotation error above fail_rotation"
        self.fallen = bool(self.fall_reason)
