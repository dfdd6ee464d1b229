"""The target-simulator interface shared by every physics back end.

Notation (fixed for the whole ``quadretarget.sim`` package):

- World frame: z up, ground plane at z = 0. Body frame = the URDF base link frame.
- ``eul`` = [yaw, pitch, roll] (ZYX), ``R = Rz(yaw) Ry(pitch) Rx(roll)`` maps body to world.
- Quaternions are scalar first, ``[w, x, y, z]``.
- Joint vectors ``q``, ``qd``, ``tau`` are (12,) in the project ("canonical") convention:
  legs FR, FL, HR, HL, per leg (abad, hip, knee); mapped to each simulator's own joint
  order and signs only through ``robot.joint_names`` and ``robot.to_project/to_urdf``.

A simulator is made by :func:`quadretarget.sim.factory.make_simulator`, then driven by the closed loop as::

    sim = make_simulator("mujoco", robot, control_dt=0.002)
    sim.reset(base_pos, eul, q)          # zero velocities
    for k in range(n):
        s = sim.state()                  # SimState, frozen
        sim.step(tau)                    # clipped to robot.torque_limits, held control_dt
    sim.close()

``step`` holds the torque for ``n_substeps = control_dt / physics_dt`` physics steps (an
integer, checked once at construction) and raises :class:`SimulationError` if the state
becomes NaN/inf or the simulator reports an instability.

Two perturbations, both fixed at construction (``make_simulator(..., payload=P,
friction=mu)``), change the simulated robot but not the robot model the controller uses:

- ``payload``: P kg rigidly added to the base link at its centre of mass (a uniform solid
  sphere of radius :data:`quadretarget.sim.physics.PAYLOAD_RADIUS`, so the base's inertia
  grows by 2/5 P r^2 about every axis); the model's total mass is the robot's + P.
- ``friction``: the Coulomb coefficient of every robot-floor contact (default: the robot
  preset's ``foot_friction``).

The other perturbations of :class:`quadretarget.core.perturb.Perturbations` that act on the
simulated robot: ``make_simulator(..., perturbations=p)`` builds MuJoCo's model with the
payload at ``p.payload_offset`` and the height field of ``p.terrain_rms`` (MuJoCo only), and
:meth:`Simulator.set_motor_strength` / :meth:`Simulator.add_joint_damping` change the
motors and joints of a built one. :meth:`Simulator.push` changes the base's velocity (the
closed loop's pushes).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import TYPE_CHECKING, Literal

import numpy as np

from quadretarget.core.jit import njit
from quadretarget.errors import QuadretargetError
from quadretarget.sim.params import check_payload
from quadretarget.spatial import quat_from_eul

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot

SimKind = Literal["mujoco", "pybullet"]
SIM_KINDS: tuple[str, ...] = ("mujoco", "pybullet")


class SimulationError(QuadretargetError):
    """The simulated state became invalid (NaN/inf or a simulator instability warning)."""


@dataclasses.dataclass(frozen=True)
class SimState:
    """Ground-truth state read from a simulator after a step (all arrays float64, its own:
    nothing the engine changes later).

    Attributes:
      time: simulated time, s.
      base_pos: (3,) world position of the base-link origin, m.
      base_quat: (4,) base orientation, body->world, [w, x, y, z].
      eul: (3,) [yaw, pitch, roll] ZYX Euler angles of ``R``, rad.
      R: (3, 3) rotation matrix body->world.
      base_vel: (3,) world-frame linear velocity of the base-link origin, m/s.
      omega: (3,) body-frame angular velocity of the base, rad/s.
      q: (12,) joint angles, project convention, rad.
      qd: (12,) joint velocities, project convention, rad/s.
      foot_pos: (4, 3) world positions of the foot-sphere centres (FR, FL, HR, HL), m.
      foot_contact: (4,) bool, the foot touches the ground.
      body_contact: bool, some non-foot body touches the ground (a fall).
      tau: (12,) torque applied during the last step after clipping, project
        convention, N m (zeros after reset).
      leg_contact: (6,) bool, two legs touch each other, per pair of
        :data:`quadretarget.core.contacts.LEG_PAIRS` (FR-FL, FR-HR, FR-HL, FL-HR, FL-HL,
        HR-HL); all False without self-collision. Not a fall.
    """

    time: float
    base_pos: np.ndarray
    base_quat: np.ndarray
    eul: np.ndarray
    R: np.ndarray
    base_vel: np.ndarray
    omega: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    foot_pos: np.ndarray
    foot_contact: np.ndarray
    body_contact: bool
    tau: np.ndarray
    leg_contact: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(6, dtype=bool))


# --------------------------------------------------------------------------- state

# the layout of the buffer a SimState's arrays view
_POS, _QUAT, _EUL, _ROT = slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 19)
_VEL, _OMEGA, _Q, _QD, _FEET = (slice(19, 22), slice(22, 25), slice(25, 37), slice(37, 49),
                                slice(49, 61))
_STATE_LEN = 61


@njit(fastmath=False)
def _fill_state(pos, quat, vel, omega, q_urdf, qd_urdf, feet, sign, zero,
                out):  # pragma: no cover
    """``out`` (_STATE_LEN,): the state's numbers in the layout above, from the engine's
    (URDF joint convention): R from the normalized quaternion as
    :func:`~quadretarget.spatial.rot_from_quat`, eul from R as ``eul_from_rot``, the
    joints in the project convention (``sign * (q - zero)``, ``sign * qd``)."""
    for i in range(3):
        out[i] = pos[i]
        out[19 + i] = vel[i]
        out[22 + i] = omega[i]
    n = np.sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3])
    w, x, y, z = quat[0] / n, quat[1] / n, quat[2] / n, quat[3] / n
    for i in range(4):
        out[3 + i] = quat[i]
    R = out[10:19]
    R[0] = 1 - 2 * (y * y + z * z)
    R[1] = 2 * (x * y - w * z)
    R[2] = 2 * (x * z + w * y)
    R[3] = 2 * (x * y + w * z)
    R[4] = 1 - 2 * (x * x + z * z)
    R[5] = 2 * (y * z - w * x)
    R[6] = 2 * (x * z - w * y)
    R[7] = 2 * (y * z + w * x)
    R[8] = 1 - 2 * (x * x + y * y)
    out[7] = np.arctan2(R[3], R[0])
    out[8] = np.arcsin(max(-1.0, min(1.0, -R[6])))
    out[9] = np.arctan2(R[7], R[8])
    for j in range(12):
        out[25 + j] = sign[j] * (q_urdf[j] - zero[j])
        out[37 + j] = sign[j] * qd_urdf[j]
    for i in range(12):
        out[49 + i] = feet[i]


@njit(fastmath=False)
def _clip_torque(tau, limits, sign, clipped, tau_urdf):  # pragma: no cover
    """``clipped`` = ``tau`` (12,) clipped to +-``limits``, ``tau_urdf`` = ``sign *
    clipped``; False (nothing written) if ``tau`` holds NaN or inf."""
    for j in range(12):
        if not np.isfinite(tau[j]):
            return False
    for j in range(12):
        clipped[j] = min(max(tau[j], -limits[j]), limits[j])
        tau_urdf[j] = sign[j] * clipped[j]
    return True


# --------------------------------------------------------------------------- rates


def compute_n_substeps(control_dt: float, physics_dt: float) -> int:
    """Number of physics steps per control step; ``control_dt`` must be an integer multiple."""
    if not (control_dt > 0 and physics_dt > 0):
        raise QuadretargetError(
            f"control_dt and physics_dt must be positive (got {control_dt}, {physics_dt})"
        )
    n = round(control_dt / physics_dt)
    if n < 1 or abs(n * physics_dt - control_dt) > 1e-9 * max(1.0, control_dt):
        raise QuadretargetError(
            f"control_dt {control_dt} s is not an integer multiple of physics_dt {physics_dt} s"
        )
    return int(n)


# --------------------------------------------------------------------------- interface


class Simulator(abc.ABC):
    """One robot on a flat floor in one physics engine, driven by joint torques.

    Attributes:
      robot: the :class:`quadretarget.robots.Robot` simulated.
      kind: "mujoco" or "pybullet".
      control_dt: duration one :meth:`step` holds its torque, s.
      physics_dt: the physics engine's own step, s.
      n_substeps: control_dt / physics_dt (integer).
      time: simulated time since the last reset, s.
      payload: mass added to the base at its CoM, kg (0: none).
      friction: Coulomb friction coefficient of the robot-floor contacts (set by the back
        end: the given one or the preset's).
      self_collision: whether the legs collide with each other (set by the back end).
    """

    kind: str = ""

    def __init__(
        self, robot: Robot, control_dt: float, physics_dt: float, payload: float = 0.0
    ) -> None:
        self.payload = check_payload(payload, robot.total_mass)
        self.friction = float("nan")
        self.self_collision = False
        self.robot = robot
        self.control_dt = float(control_dt)
        self.physics_dt = float(physics_dt)
        self.n_substeps = compute_n_substeps(self.control_dt, self.physics_dt)
        self.torque_limits = np.asarray(robot.torque_limits, dtype=float).reshape(12)
        self._tau = np.zeros(12)
        self._n_steps = 0
        self._closed = False
        self._sign = np.ascontiguousarray(robot.joint_sign, dtype=float)
        self._zero = np.ascontiguousarray(robot.joint_zero, dtype=float)
        self.motor_strength = 1.0
        self.extra_damping = 0.0

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s (control steps times control_dt)."""
        return self._n_steps * self.control_dt

    # -- public API, shared checks ------------------------------------------------------

    def reset(self, base_pos: np.ndarray, eul: np.ndarray, q: np.ndarray) -> None:
        """Place the robot: base-link origin ``base_pos`` (3,) world m, orientation ``eul``
        (3,) [yaw, pitch, roll] rad, joints ``q`` (12,) project convention rad; all velocities
        zero, time 0."""
        base_pos = _vector(base_pos, 3, "base_pos")
        eul = _vector(eul, 3, "eul")
        q = _vector(q, 12, "q")
        self._check_open()
        self._tau = np.zeros(12)
        self._n_steps = 0
        self._reset(base_pos, quat_from_eul(eul), np.asarray(self.robot.to_urdf(q), float))

    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques ``tau`` (12,) N m, project convention, clipped to
        ``robot.torque_limits``, for ``control_dt`` (``n_substeps`` physics steps)."""
        a = np.asarray(tau, dtype=float)
        if a.shape != (12,):
            raise QuadretargetError(f"tau must have shape (12,), got {a.shape}")
        self._check_open()
        clipped, tau_urdf = np.empty(12), np.empty(12)
        # clipped to the limits, then project -> URDF convention: torques map with the
        # joint sign, like velocities
        if not _clip_torque(a, self.torque_limits, self._sign, clipped, tau_urdf):
            raise QuadretargetError("tau contains NaN or inf")
        self._tau = clipped
        if self.motor_strength != 1.0:
            clipped *= self.motor_strength
            tau_urdf *= self.motor_strength
        self._step(tau_urdf)
        self._n_steps += 1
        problem = self._invalid_state()
        if problem:
            raise SimulationError(
                f"{self.kind} simulation became invalid at t = {self.time:.4f} s: {problem}"
            )

    def state(self) -> SimState:
        """The current ground-truth :class:`SimState` (its arrays: views of one fresh
        buffer, filled by one kernel from the engine's arrays)."""
        self._check_open()
        buf = np.empty(_STATE_LEN)
        leg_contact = np.zeros(6, dtype=bool)
        foot_contact, body_contact = self._read_into(buf, leg_contact)
        # the frozen dataclass's fields set as its __init__ would (object.__setattr__ per
        # field costs ~2 us a tick), in one dict update
        st = object.__new__(SimState)
        st.__dict__.update(
            time=self.time,
            base_pos=buf[_POS],
            base_quat=buf[_QUAT],
            eul=buf[_EUL],
            R=buf[_ROT].reshape(3, 3),
            base_vel=buf[_VEL],
            omega=buf[_OMEGA],
            q=buf[_Q],
            qd=buf[_QD],
            foot_pos=buf[_FEET].reshape(4, 3),
            foot_contact=foot_contact,
            body_contact=body_contact,
            tau=self._tau.copy(),
            leg_contact=leg_contact,
        )
        return st

    def _fill(self, buf: np.ndarray, pos: np.ndarray, quat: np.ndarray, vel: np.ndarray,
              omega: np.ndarray, q_urdf: np.ndarray, qd_urdf: np.ndarray,
              feet: np.ndarray) -> None:
        """``buf`` (:data:`_STATE_LEN`,) from the engine's numbers (float64 arrays: base
        position, [w, x, y, z] quaternion, world velocity, body angular velocity, URDF
        joint angles and velocities, foot positions (4, 3)) by :func:`_fill_state`."""
        _fill_state(pos, quat, vel, omega, q_urdf, qd_urdf, feet.reshape(-1), self._sign,
                    self._zero, buf)

    def push(self, dv: np.ndarray) -> None:
        """Add ``dv`` (3,) m/s, world frame, to the base's linear velocity now (a push)."""
        self._check_open()
        self._add_base_velocity(_vector(dv, 3, "push dv"))

    def set_motor_strength(self, scale: float) -> None:
        """Every motor delivers ``scale`` (0, 2] times the commanded torque after clipping
        to ``robot.torque_limits`` (1: nominal)."""
        if not (np.isfinite(scale) and 0.0 < scale <= 2.0):
            raise QuadretargetError(f"motor strength must be in (0, 2], got {scale}")
        self.motor_strength = float(scale)

    def add_joint_damping(self, damping: float) -> None:
        """Add ``damping`` N m s/rad of viscous damping to every joint (on top of the
        registry's ``robot.joint_damping``)."""
        if not (np.isfinite(damping) and damping >= 0.0):
            raise QuadretargetError(f"joint damping must be >= 0, got {damping}")
        self._check_open()
        self.extra_damping += float(damping)
        self._set_joint_damping(np.asarray(self.robot.joint_damping, float) + self.extra_damping)

    @abc.abstractmethod
    def total_mass(self) -> float:
        """Total mass of the simulated model, kg, read from the engine (the robot's mass
        plus ``payload``)."""

    @abc.abstractmethod
    def render(self, width: int = 640, height: int = 480) -> np.ndarray:
        """(height, width, 3) uint8 RGB image from the engine's offscreen renderer, the
        camera tracking the base."""

    def close(self) -> None:
        """Release the engine's resources; the simulator cannot be used afterwards."""
        if not self._closed:
            self._close()
            self._closed = True

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # -- back-end hooks (URDF joint order = robot.joint_names, URDF signs) --------------

    @abc.abstractmethod
    def _reset(self, base_pos: np.ndarray, quat: np.ndarray, q_urdf: np.ndarray) -> None:
        """Set base pose (origin, [w,x,y,z]) and URDF joint angles; zero velocities."""

    @abc.abstractmethod
    def _step(self, tau_urdf: np.ndarray) -> None:
        """Hold URDF-convention torques for n_substeps physics steps."""

    @abc.abstractmethod
    def _read_into(self, buf: np.ndarray, leg_contact: np.ndarray) -> tuple[np.ndarray, bool]:
        """Fill ``buf`` (:data:`_STATE_LEN`,) with the state (:meth:`_fill`, or a kernel
        of the same layout) and ``leg_contact`` (6,) bool (zeros on entry) with the leg
        pairs in contact, and return (foot_contact (4,) bool, a fresh array;
        body_contact)."""

    @abc.abstractmethod
    def _add_base_velocity(self, dv: np.ndarray) -> None:
        """Add ``dv`` (3,) world m/s to the base's linear velocity."""

    @abc.abstractmethod
    def _set_joint_damping(self, damping: np.ndarray) -> None:
        """Viscous damping (12,) N m s/rad of the joints, project order."""

    @abc.abstractmethod
    def _invalid_state(self) -> str:
        """Empty string when the state is valid, else a short description of the problem."""

    @abc.abstractmethod
    def _close(self) -> None:
        """Free engine resources."""

    def _check_open(self) -> None:
        if self._closed:
            raise QuadretargetError(f"{self.kind} simulator is closed")


def _vector(x: np.ndarray, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise QuadretargetError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise QuadretargetError(f"{name} contains NaN or inf")
    return a
