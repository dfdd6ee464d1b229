"""Low-level (500 Hz) controller and closed-loop settings, read from ``presets/control_*.yaml``.

Gains are stated for a robot of ``reference_mass`` kg (the Mini Cheetah); for another
robot every gain is multiplied by ``robot.total_mass / reference_mass``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from quadretarget.config import load_preset


def _triple(name: str, v: tuple[float, ...]) -> None:
    if len(v) != 3:
        raise ValueError(f"{name} needs 3 numbers (abad, hip, knee or x, y, z), got {len(v)}")


@dataclass(frozen=True)
class StandSettings:
    """Stand-up by joint PD from ``start_q`` to the robot's nominal pose."""

    start_q: tuple[float, ...] = (0.0, -1.3, 2.6)  # crouched start pose per leg, rad
    duration: float = 1.0  # s, interpolation time
    hold: float = 0.3  # s, holding the nominal pose before the MPC starts
    kp: tuple[float, ...] = (100.0, 50.0, 50.0)  # N m / rad per joint (abad, hip, knee)
    kd: tuple[float, ...] = (2.0, 2.0, 2.0)  # N m s / rad

    def __post_init__(self) -> None:
        for n in ("start_q", "kp", "kd"):
            _triple(n, getattr(self, n))
        if self.duration <= 0 or self.hold < 0:
            raise ValueError("stand duration must be > 0 and hold >= 0")


@dataclass(frozen=True)
class SwingSettings:
    """Swing legs: Bezier curve to the MPC foothold under Cartesian PD (body axes)."""

    height: float = 0.07  # m, apex above the lift-off height
    kp: tuple[float, ...] = (700.0, 700.0, 100.0)  # N/m, x y z
    kd: tuple[float, ...] = (7.0, 7.0, 7.0)  # N s/m
    joint_damping: float = 0.15  # N m s/rad
    foothold_window: float = 0.04  # s, moving average of the MPC foothold
    touchdown_depth: float = 0.0  # m, touchdown target below the foot-on-ground height
    # add the leg's inertia (joint-space mass block, rotors included) times the curve's
    # acceleration: tau += M_l J_l^-1 R^T a_des
    feedforward: bool = False
    touchdown_lead: float = 0.0  # s, the curve reaches the foothold this long before touchdown
    # a scheduled stance foot not yet on the ground keeps the swing law, its target going
    # on down at reach_speed, for at most reach_time s (0: switch to stance at once)
    reach_time: float = 0.0  # s
    reach_speed: float = 0.0  # m/s
    # a swing foot that touches the ground past this fraction of its swing stands (the
    # stance law, with the MPC's force, zero for a leg it plans swinging); >= 1: never
    early_contact_phase: float = 1.0

    def __post_init__(self) -> None:
        _triple("kp", self.kp)
        _triple("kd", self.kd)
        if not 0.0 < self.height < 0.5:
            raise ValueError("swing height must be in (0, 0.5) m")
        if self.touchdown_lead < 0 or self.reach_time < 0 or self.reach_speed < 0:
            raise ValueError("touchdown_lead, reach_time and reach_speed must be >= 0")


@dataclass(frozen=True)
class StanceSettings:
    """Stance legs: tau = J^T (-R^T f_mpc + Kd (v_des - v)) - joint damping qd."""

    kd: tuple[float, ...] = (7.0, 7.0, 7.0)  # N s/m, foot velocity damping, body axes
    joint_damping: float = 0.0  # N m s/rad

    def __post_init__(self) -> None:
        _triple("kd", self.kd)


@dataclass(frozen=True)
class FallSettings:
    """Fall detector thresholds."""

    max_tilt_deg: float = 40.0  # |roll| or |pitch| above this is a fall
    min_height_ratio: float = 0.5  # base below this x nominal height is a fall
    body_contact: bool = True  # a non-foot body touching the ground is a fall


@dataclass(frozen=True)
class ControlSettings:
    """Everything the 500 Hz loop and the receding-horizon runner need."""

    control_dt: float = 0.002  # s, low-level period (500 Hz)
    replan_ticks: int = 11  # control ticks between MPC requests (22 ms)
    reference_mass: float = 8.9  # kg, the mass the gains are stated for
    mpc_preset: str = "mpc_default"  # preset name of the MPC settings
    leg_gravity_compensation: bool = True  # add the legs' own gravity torques while walking
    # add the joints' dry friction (robot.joint_friction) and viscous damping
    # (robot.joint_damping) while walking: tau += f_c tanh(qd / friction_velocity) + b qd
    joint_friction_compensation: bool = True
    friction_velocity: float = 0.05  # rad/s, smoothing of sign(qd)
    # the swing legs' joint angles in the MPC's measured state: "measured", or "planned"
    # (the plan in use predicts them; the low level swings along its own curve)
    swing_joint_state: str = "measured"
    stand: StandSettings = field(default_factory=StandSettings)
    swing: SwingSettings = field(default_factory=SwingSettings)
    stance: StanceSettings = field(default_factory=StanceSettings)
    fall: FallSettings = field(default_factory=FallSettings)

    def __post_init__(self) -> None:
        if self.control_dt <= 0 or self.replan_ticks < 1 or self.reference_mass <= 0:
            raise ValueError("control_dt, replan_ticks and reference_mass must be positive")
        if self.friction_velocity <= 0:
            raise ValueError("friction_velocity must be positive")
        if self.swing_joint_state not in ("measured", "planned"):
            raise ValueError("swing_joint_state must be 'measured' or 'planned'")


def load_control_settings(name: str = "control_default") -> ControlSettings:
    """Read ``presets/<name>.yaml`` (or a YAML path) into :class:`ControlSettings`."""
    return load_preset(ControlSettings, name)
