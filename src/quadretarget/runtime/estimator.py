"""What the controller reads: simulated sensors and the state estimator.

With the control preset's ``state: true`` the controller reads the simulator's true state
(noisy when a run's perturbations ask for sensor noise); with ``state: estimated``, the
state of :class:`StateEstimator`:

- orientation and angular velocity from a simulated IMU (:class:`Sensors`: white noise and a
  constant bias per run, seeded), joint angles and velocities from noisy encoders;
- base position and velocity from a linear Kalman filter over the IMU's acceleration and
  the stance legs' kinematics, as Cheetah-Software's PositionVelocityEstimator (Bledt et
  al., MIT Cheetah 3, IROS 2018): state [p, v, p_foot x 4] (18) in the world frame,
  predicted by p += v dt, v += a dt with a = R a_imu + g, corrected by each foot's position
  relative to the base (R fk(q)), the base velocity that foot gives if it stands still
  (-R (omega x r + J qd)) and its height (the foot sphere on z = 0); the contact from the
  schedule (the plan in use; all four feet in the stand-up), a swing foot distrusted, and
  a stance foot whose kinematics give a base velocity more than ``slip_gate`` from the
  IMU's prediction taken as slipping (or still in the air): distrusted as in swing, its
  trust ramping up again once it agrees; a tick (the readings, the legs' kinematics, the
  filter step) is one numba kernel (:func:`quadretarget.runtime._kalman.estimate_step`);
- the contact flags the controller sees are the schedule's.

The IMU's acceleration is the true base-origin acceleration (the velocity's change over
the last control tick) minus gravity, in the body frame, plus noise and bias.
Settings: preset ``estimator_default.yaml``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.config import load_preset
from quadretarget.constants import GRAVITY
from quadretarget.runtime._kalman import N_Z, Z_ACC, Z_EUL, Z_OMEGA, Z_Q, Z_QD, estimate_step, readings
from quadretarget.runtime._kalman import PARAMS as KALMAN_PARAMS
from quadretarget.sim.base import SimState
from quadretarget.spatial import quat_from_eul, rot_zyx

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.perturb import Perturbations
    from quadretarget.robots import Robot

STATE_MODES = ("true", "estimated")
# the filter's state [p, v, p_foot x 4] (18), world frame
KF_POS, KF_VEL, KF_FEET = slice(0, 3), slice(3, 6), slice(6, 18)
# ticks of sensor noise drawn at once
_NOISE_BLOCK = 1024


@dataclass(frozen=True)
class ImuNoise:
    orientation_std: float
    orientation_bias: float
    gyro_std: float
    gyro_bias: float
    accel_std: float
    accel_bias: float


@dataclass(frozen=True)
class EncoderNoise:
    q_std: float
    qd_std: float


@dataclass(frozen=True)
class KalmanSettings:
    process_position: float
    process_velocity: float
    process_foot: float
    sensor_foot_position: float
    sensor_foot_velocity: float
    sensor_foot_height: float
    swing_scale: float
    trust_time: float
    rolling_feet: bool
    slip_gate: float


@dataclass(frozen=True)
class EstimatorSettings:
    """Preset ``estimator_default.yaml``: sensor noise, its default multiple, the filter."""

    imu: ImuNoise
    encoder: EncoderNoise
    default_noise: float
    kalman: KalmanSettings

    def __post_init__(self) -> None:
        values = [*dataclasses.astuple(self.imu), *dataclasses.astuple(self.encoder),
                  *dataclasses.astuple(self.kalman), self.default_noise]
        if not all(np.isfinite(v) and v >= 0 for v in values):
            raise ValueError("estimator: every noise and covariance must be finite and >= 0")


def load_estimator_settings(name: str = "estimator_default") -> EstimatorSettings:
    return load_preset(EstimatorSettings, name)


class Sensors:
    """The IMU and encoders: the true state with noise (``imu_scale`` and
    ``encoder_scale`` times the preset's standard deviations; biases drawn once, from
    ``seed``)."""

    def __init__(self, settings: EstimatorSettings, imu_scale: float, encoder_scale: float,
                 seed: int, dt: float) -> None:
        self.s, self.ki, self.ke, self.dt = settings, float(imu_scale), float(encoder_scale), dt
        self.rng = np.random.default_rng(seed)
        imu, enc = settings.imu, settings.encoder
        # the readings [eul, omega, acc (3 each), q, qd (12 each)]: a constant bias per run
        # (the IMU's; drawn in this order), white noise of these std devs, one draw a tick
        self.bias = np.concatenate([
            self.rng.normal(0.0, imu.orientation_bias * self.ki, 3),
            self.rng.normal(0.0, imu.gyro_bias * self.ki, 3),
            self.rng.normal(0.0, imu.accel_bias * self.ki, 3), np.zeros(24)])
        self.std = np.repeat([imu.orientation_std * self.ki, imu.gyro_std * self.ki,
                              imu.accel_std * self.ki, enc.q_std * self.ke,
                              enc.qd_std * self.ke], [3, 3, 3, 12, 12])
        self.v_prev: np.ndarray | None = None
        self._noise = np.empty((0, N_Z))  # white noise drawn ahead, a row a tick
        self._row = 0

    @property
    def noisy(self) -> bool:
        return self.ki > 0 or self.ke > 0

    def next_noise(self) -> np.ndarray:
        """This tick's (33,) standard normal draws: the generator's next 33 numbers (drawn
        ahead in blocks; the same numbers as one draw of 33 a tick)."""
        if self._row == len(self._noise):
            self._noise = self.rng.standard_normal((_NOISE_BLOCK, N_Z))
            self._row = 0
        self._row += 1
        return self._noise[self._row - 1]

    def advance(self, state: SimState) -> tuple[np.ndarray, bool]:
        """The last tick's base velocity (``state``'s own on the first tick) and whether
        this is the first tick; ``state``'s becomes the last."""
        first = self.v_prev is None
        v_prev = state.base_vel if self.v_prev is None else self.v_prev
        self.v_prev = state.base_vel
        return v_prev, first

    def read(self, state: SimState) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                             np.ndarray]:
        """(eul, omega body, acceleration body without gravity, q, qd), each with noise
        (:func:`quadretarget.runtime._kalman.readings`)."""
        v_prev, first = self.advance(state)
        z = np.empty(N_Z)
        readings(state.eul, state.omega, state.R, state.base_vel, v_prev, first, state.q,
                 state.qd, self.bias, self.std, self.next_noise(), self.dt, GRAVITY, z)
        return (z[Z_EUL:Z_EUL + 3], z[Z_OMEGA:Z_OMEGA + 3], z[Z_ACC:Z_ACC + 3],
                z[Z_Q:Z_Q + 12], z[Z_QD:Z_QD + 12])

    def noisy_state(self, state: SimState) -> SimState:
        """The true state with the sensors' noise on orientation, rates and joints."""
        eul, omega, _, q, qd = self.read(state)
        return dataclasses.replace(state, eul=eul, R=rot_zyx(eul), base_quat=quat_from_eul(eul),
                                   omega=omega, q=q, qd=qd)


class StateEstimator:
    """The Kalman filter of the module docstring over :class:`Sensors` readings."""

    def __init__(self, robot: Robot, settings: EstimatorSettings, sensors: Sensors,
                 dt: float) -> None:
        from quadretarget.control.legkin import LegKinematics

        self.robot, self.k, self.sensors, self.dt = robot, settings.kalman, sensors, dt
        self.kin = LegKinematics(robot)
        self.params = np.array([getattr(self.k, name) for name in KALMAN_PARAMS], float)
        self.radius = float(robot.foot_radius)
        n = 18
        self.xhat = np.zeros(n)
        self.P = np.eye(n) * 1e-4
        self.started = False
        self.since = np.zeros(4)  # s in scheduled stance, per leg

    def reset(self, state: SimState) -> None:
        """Start from the true base position (the robot knows where it is put down)."""
        self.xhat[:] = 0.0
        self.xhat[KF_POS] = state.base_pos
        self.xhat[KF_VEL] = state.base_vel
        self.xhat[KF_FEET] = np.asarray(state.foot_pos, float).ravel()
        self.since = np.full(4, self.k.trust_time)
        self.P = np.eye(18) * 1e-4
        self.started = True

    def update(self, state: SimState, stance: np.ndarray) -> SimState:
        """The estimated :class:`SimState` for this tick, from the sensors read from the
        true ``state`` and the scheduled ``stance`` (4,) bool."""
        if not self.started:
            self.reset(state)
        sensors = self.sensors
        v_prev, first = sensors.advance(state)
        z, R, feet_w, quat = np.empty(N_Z), np.empty((3, 3)), np.empty((4, 3)), np.empty(4)
        stance = np.asarray(stance, dtype=np.bool_)
        estimate_step(self.xhat, self.P, self.since, state.eul, state.omega, state.R,
                      state.base_vel, v_prev, first, state.q, state.qd, sensors.bias,
                      sensors.std, sensors.next_noise(), *self.kin.args, stance, self.dt,
                      GRAVITY, self.radius, self.k.rolling_feet, self.params, z, R, feet_w,
                      quat)
        return SimState(
            time=state.time, base_pos=self.xhat[KF_POS].copy(),
            base_quat=quat, eul=z[Z_EUL:Z_EUL + 3], R=R, base_vel=self.xhat[KF_VEL].copy(),
            omega=z[Z_OMEGA:Z_OMEGA + 3], q=z[Z_Q:Z_Q + 12], qd=z[Z_QD:Z_QD + 12],
            foot_pos=feet_w, foot_contact=stance.copy(), body_contact=state.body_contact,
            leg_contact=state.leg_contact,
            tau=state.tau)


class Sensing:
    """The state the controller reads each tick, by the preset's ``state`` mode and the
    run's sensor-noise perturbations (see the module docstring). ``read`` returns the true
    state itself (the same object) when the mode is ``true`` and there is no noise."""

    def __init__(self, robot: Robot, mode: str, dt: float,
                 perturbations: Perturbations | None = None) -> None:
        if mode not in STATE_MODES:
            raise ValueError(f"state must be one of {STATE_MODES}, got {mode!r}")
        self.mode = mode
        self.estimator: StateEstimator | None = None
        self.sensors: Sensors | None = None
        imu = None if perturbations is None else perturbations.imu_noise
        enc = None if perturbations is None else perturbations.encoder_noise
        seed = 0 if perturbations is None else perturbations.noise_seed
        if mode == "true" and not imu and not enc:
            return
        settings = load_estimator_settings()
        default = settings.default_noise if mode == "estimated" else 0.0
        self.sensors = Sensors(settings, default if imu is None else imu,
                               default if enc is None else enc, seed, dt)
        if mode == "estimated":
            self.estimator = StateEstimator(robot, settings, self.sensors, dt)

    @property
    def is_truth(self) -> bool:
        """Whether :meth:`read` returns the true state itself (no estimator, no noise)."""
        return self.estimator is None and self.sensors is None

    def read(self, state: SimState, stance: np.ndarray) -> SimState:
        if self.estimator is not None:
            return self.estimator.update(state, stance)
        if self.sensors is not None:
            return self.sensors.noisy_state(state)
        return state
