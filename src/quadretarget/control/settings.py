"""Low-level (500 Hz) controller and closed-loop settings, read from ``presets/control_*.yaml``.

The preset is the only source of these numbers: no field has a default, so a settings
object built without the YAML fails instead of quietly getting other values. Code that
needs a variant loads the preset and ``dataclasses.replace``-s what it changes.

The numbers are stated for one robot (the Mini Cheetah); ``size`` says how each one that
depends on size is scaled for another robot (:mod:`quadretarget.robots.size`):
:meth:`ControlSettings.sized` gives the settings of one robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from quadretarget.config import load_preset
from quadretarget.robots.size import SizeRules, sized

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot


def _triple(name: str, v: tuple[float, ...]) -> None:
    if len(v) != 3:
        raise ValueError(f"{name} needs 3 numbers (abad, hip, knee or x, y, z), got {len(v)}")


@dataclass(frozen=True)
class StandSettings:
    """Stand-up by joint PD from ``start_q`` to the robot's nominal pose."""

    start_q: tuple[float, ...]  # crouched start pose, rad: per leg (3) or of each leg (12)
    duration: float  # s, interpolation time
    hold: float  # s, holding the nominal pose before the MPC starts
    kp: tuple[float, ...]  # N m / rad per joint (abad, hip, knee)
    kd: tuple[float, ...]  # N m s / rad

    def __post_init__(self) -> None:
        for n in ("kp", "kd"):
            _triple(n, getattr(self, n))
        if len(self.start_q) not in (3, 12):
            raise ValueError(f"start_q needs 3 or 12 joint angles, got {len(self.start_q)}")
        if self.duration <= 0 or self.hold < 0:
            raise ValueError("stand duration must be > 0 and hold >= 0")


@dataclass(frozen=True)
class SwingSettings:
    """Swing legs: Bezier curve to the MPC foothold under Cartesian PD (body axes)."""

    height: float  # m, apex above the lift-off height
    kp: tuple[float, ...]  # N/m, x y z
    kd: tuple[float, ...]  # N s/m
    joint_damping: float  # N m s/rad
    foothold_window: float  # s, moving average of the MPC foothold
    touchdown_depth: float  # m, touchdown target below the foot-on-ground height
    # add the leg's inertia (joint-space mass block, rotors included) times the curve's
    # acceleration: tau += M_l J_l^-1 R^T a_des
    feedforward: bool
    # capture-point step adjustment (runtime.loop): every swing target moves horizontally
    # by capture_gain x e sqrt(z_ref / g), e the CoM velocity's error from the reference's
    # less capture_deadband (m/s) in length, at most capture_max m (gain 0: off)
    capture_gain: float
    capture_deadband: float  # m/s
    capture_max: float  # m
    # rough ground (runtime.loop): the curve's height grows by rough_gain x (r - rough_deadband),
    # at most rough_max m, r the running mean of how far each stance foot stands above or
    # below the others (m; 0 on flat ground); gain 0: off
    rough_gain: float
    rough_deadband: float  # m
    rough_max: float  # m

    def __post_init__(self) -> None:
        _triple("kp", self.kp)
        _triple("kd", self.kd)
        if not 0.0 < self.height < 0.5:
            raise ValueError("swing height must be in (0, 0.5) m")
        if not (0.0 <= self.capture_gain <= 5.0 and 0.0 <= self.capture_max <= 0.5
                and 0.0 <= self.capture_deadband <= 5.0 and 0.0 <= self.rough_gain <= 20.0
                and 0.0 <= self.rough_deadband <= 0.2 and 0.0 <= self.rough_max <= 0.2):
            raise ValueError("swing capture_gain must be in [0, 5], capture_deadband in [0, 5] m/s,"
                             " capture_max in [0, 0.5] m, rough_gain in [0, 20], rough_deadband"
                             " and rough_max in [0, 0.2] m")


@dataclass(frozen=True)
class StanceSettings:
    """Stance legs: tau = J^T (-R^T f_mpc + Kd (v_des - v)) - joint damping qd."""

    kd: tuple[float, ...]  # N s/m, foot velocity damping, body axes
    joint_damping: float  # N m s/rad

    def __post_init__(self) -> None:
        _triple("kd", self.kd)


@dataclass(frozen=True)
class LoadSettings:
    """Load estimation (:mod:`quadretarget.runtime.load`): the mass the stance legs carry,
    from the vertical momentum balance over windows, scales the MPC's stance forces."""

    enabled: bool
    window: float  # s, one estimate per window
    gain: float  # share of a new estimate taken into the scale (0, 1]
    min_scale: float  # bounds of the force scale (estimated / model mass)
    max_scale: float

    def __post_init__(self) -> None:
        if self.window <= 0 or not 0 < self.gain <= 1 or not 0 < self.min_scale <= 1 <= self.max_scale:
            raise ValueError("load: window > 0, gain in (0, 1], min_scale <= 1 <= max_scale")


@dataclass(frozen=True)
class RecoverySettings:
    """After a disturbance (runtime.loop): while the CoM velocity's error from the
    reference's is more than ``speed`` m/s above its running mean over ``window`` s, and
    ``hold`` s after, the MPC tracks the reference with its flights filled by the stance
    before them (reference.balance.without_flights)."""

    enabled: bool
    speed: float  # m/s
    window: float  # s
    hold: float  # s

    def __post_init__(self) -> None:
        if not (self.speed > 0 and self.window > 0 and self.hold >= 0):
            raise ValueError("recovery: speed > 0, window > 0 and hold >= 0")


@dataclass(frozen=True)
class LogSettings:
    """The closed loop's per-tick log (:class:`quadretarget.core.log.LogWriter`): a run
    of up to ``in_memory_s`` s of tracking keeps it in memory; a longer one streams it to
    temporary files ``chunk_s`` s of ticks at a time, so its memory does not grow with
    its length."""

    in_memory_s: float  # s of tracking logged in memory
    chunk_s: float  # s of ticks per chunk streamed to disk

    def __post_init__(self) -> None:
        if self.in_memory_s < 0 or self.chunk_s <= 0:
            raise ValueError("log: in_memory_s >= 0 and chunk_s > 0")


@dataclass(frozen=True)
class IntegralSettings:
    """Integral action of the runner (runtime.loop) on a tracking error, integrated into a
    bias on what the MPC tracks: ``velocity_integral`` the CoM velocity error, forward and
    left in the reference's heading (m/s); ``attitude_integral`` the pitch and roll error
    (rad)."""

    enabled: bool
    time: float  # s, integral time: bias += error dt / time
    max: float  # bound on each component of the bias (m/s or rad)

    def __post_init__(self) -> None:
        if self.time <= 0 or self.max < 0:
            raise ValueError("integral: time > 0 and max >= 0")


@dataclass(frozen=True)
class LegAvoidanceSettings:
    """The controller keeps the legs apart (with ``enabled``): the MPC's legs' distance
    constraint (its preset's ``constraints.leg_gap``; ``enabled`` false switches it off
    there too) and the swing curve that keeps the swing shank ``clearance`` times the
    pair's nominal lateral foot spacing from the other leg of its pair's (front or hind;
    :mod:`quadretarget.control.swing`; 0: not kept clear)."""

    enabled: bool
    clearance: float  # share of the pair's nominal lateral foot spacing

    def __post_init__(self) -> None:
        if not 0.0 <= self.clearance < 1.0:
            raise ValueError(f"leg_avoidance.clearance must be in [0, 1), got {self.clearance}")


@dataclass(frozen=True)
class FallSettings:
    """Fall detector thresholds."""

    max_tilt_deg: float  # |roll| or |pitch| above this is a fall
    min_height_ratio: float  # base below this x nominal height is a fall
    body_contact: bool  # a non-foot body touching the ground is a fall


@dataclass(frozen=True)
class ControlSettings:
    """Everything the 500 Hz loop and the receding-horizon runner need."""

    control_dt: float  # s, low-level period (500 Hz)
    replan_ticks: int  # control ticks between MPC requests (22 ms)
    size: SizeRules  # the robot the numbers are stated for, and how they scale to another
    mpc_preset: str  # preset name of the MPC settings
    leg_gravity_compensation: bool  # add the legs' own gravity torques while walking
    # add the joints' dry friction (robot.joint_friction) and viscous damping
    # (robot.joint_damping) while walking: tau += f_c tanh(qd / friction_velocity) + b qd
    joint_friction_compensation: bool
    friction_velocity: float  # rad/s, smoothing of sign(qd)
    # plan from the state predicted for when the plan will be applied (the request time
    # plus the expected lag: the fixed latency, or the last solve's time), along the plan
    # in use (runtime.loop); false: from the state measured at the request
    latency_compensation: bool
    # stance forces corrected at every tick by the plan's feedback gains on the body state
    # error (the MPC's local policy between replans, runtime.loop)
    plan_feedback: bool
    # what the controller reads (runtime.estimator): "true", the simulator's state, or
    # "estimated", the IMU, the encoders and the Kalman filter over the stance legs
    state: str
    # the simulated target's legs collide with each other, as on hardware (each leg against
    # the other legs: quadretarget.sim.factory.make_simulator); false: the paper's
    # simulation, contacts with the floor only
    self_collision: bool
    leg_avoidance: LegAvoidanceSettings
    load: LoadSettings
    velocity_integral: IntegralSettings
    attitude_integral: IntegralSettings
    stand: StandSettings
    swing: SwingSettings
    stance: StanceSettings
    recovery: RecoverySettings
    fall: FallSettings
    log: LogSettings

    def __post_init__(self) -> None:
        if self.control_dt <= 0 or self.replan_ticks < 1:
            raise ValueError("control_dt and replan_ticks must be positive")
        if self.friction_velocity <= 0:
            raise ValueError("friction_velocity must be positive")
        if self.state is True:  # YAML's bare ``true``
            object.__setattr__(self, "state", "true")
        if self.state not in ("true", "estimated"):
            raise ValueError(f"state must be true or estimated, got {self.state!r}")


    def sized(self, robot: Robot) -> ControlSettings:
        """These settings for ``robot``: every number ``size.rules`` names scaled."""
        return sized(self, self.size, robot)


def load_control_settings(name: str = "control_default") -> ControlSettings:
    """Read ``presets/<name>.yaml`` (or a YAML path) into :class:`ControlSettings`."""
    return load_preset(ControlSettings, name)
