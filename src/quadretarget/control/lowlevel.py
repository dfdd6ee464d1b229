"""The 500 Hz low-level controller: stand-up, swing legs, stance legs.

Notation: legs l = 0..3 (FR, FL, HR, HL); ``q``, ``qd``, ``tau`` (12,) project convention;
``R`` body->world; foot position ``r_l`` (3,) body frame (``foot_position``), its Jacobian
``J_l = d r_l / d q_l`` (3, 3). Per leg the torque is

- swing:  ``tau_l = J_l^T (Kp (r_des - r) + Kd (rdot_des - J_l qd_l)) - b_sw qd_l``, with
  ``r_des = R^T (p_des - p_base)``, ``rdot_des = R^T (v_des - v_base) - omega x r`` from the
  Bezier swing curve (world) between lift-off and the MPC foothold (moving average over
  ``swing.foothold_window``), with ``leg_avoidance`` its shank kept clear of the other
  leg of its pair's (:func:`~quadretarget.control.swing.keep_clear`: ``clearance`` times
  the pair's nominal lateral foot spacing);
- stance: ``tau_l = J_l^T (-R^T f_l + Kd (rdot_st - J_l qd_l)) - b_st qd_l``, with ``f_l`` the
  MPC's world-frame ground reaction force and ``rdot_st = -R^T v_base - omega x r`` the
  body-frame velocity of a foot that stays put on the ground;
- stand-up: joint PD toward a pose interpolated from the start pose to ``robot.nominal_q``;
- while walking, plus the legs' own gravity torques ``g(q)`` (:mod:`.wholebody`) and the
  joints' own losses ``f_c tanh(qd / v_f) + b qd`` (``robot.joint_friction``,
  ``robot.joint_damping``): uncompensated, the Mini Cheetah's 0.2 N m dry friction takes
  about 0.8 N per stance foot off the MPC's forward force (pitch and speed drift) and holds
  the swing feet low.

Gains from :class:`ControlSettings`, scaled to the robot by its size rules
(:meth:`ControlSettings.sized`).

Model/Data, after Crocoddyl: :class:`LowLevelModel` is the fixed description (robot,
settings, mass-scaled gains, leg kinematics, whole-body model) and never changes after
construction; :class:`LowLevelData` (``model.create_data()``) owns everything one
run changes (the plan schedule's swing windows, the current swing's lift-off point and times,
the foothold moving-average buffer, the last swing target). ``model.track_torque(data,
...)`` reads the model and updates the data; one model serves any number of runs.
:class:`LowLevelController` holds one of each for the closed loop.

The whole-body model's Pinocchio workspace is scratch, set in full by each call (no
value carries from one call to the next).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from quadretarget.control.legkin import LegKinematics, fk_jac_kernel
from quadretarget.control.settings import ControlSettings
from quadretarget.control.small3 import leg_chain
from quadretarget.control.swing import keep_clear, swing_curve
from quadretarget.control.wholebody import WholeBody, leg_terms_kernel
from quadretarget.core.jit import njit
from quadretarget.core.state import LEGS_0
from quadretarget.robots.kinematics import centred_footprint

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.reference import ContactSchedule
    from quadretarget.robots import Robot
    from quadretarget.sim import SimState


class PlanLike(Protocol):
    """What the low level reads from an MPC plan (``quadretarget.mpc.Plan``)."""

    @property
    def forces(self) -> np.ndarray: ...  # (N, 4, 3) world ground reaction forces, N

    @property
    def footholds(self) -> np.ndarray: ...  # (4, 3) world next-touchdown foot positions, m

    @property
    def schedule(self) -> ContactSchedule: ...  # the plan's schedule: the swing windows

    def at(self, t: float) -> int: ...


def swing_intervals(schedule: ContactSchedule) -> list[np.ndarray]:
    """Per leg the (K, 2) [lift-off, touchdown] times, s, of its swing phases."""
    contacts = np.asarray(schedule.contacts, dtype=bool)
    start = np.asarray(schedule.start, dtype=float)
    end = np.asarray(schedule.end, dtype=float)
    out = []
    for leg in range(4):
        rows: list[list[float]] = []
        for p in range(len(start)):
            if contacts[p, leg]:
                continue
            if rows and abs(rows[-1][1] - start[p]) < 1e-9:
                rows[-1][1] = end[p]
            else:
                rows.append([start[p], end[p]])
        out.append(np.array(rows, dtype=float).reshape(-1, 2))
    return out


LOOKAHEAD = 0.05  # s, how far along its curve a swing foot looks for the other leg


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@njit(fastmath=False)
def _track_kernel(R, base_pos, base_vel, w, qd, pos, jac, plan_forces, correction,
                  corrected, foot_contact, force_scale, swing, des, swing_kp, swing_kd,
                  stance_kd, swing_damping, stance_damping, feedforward, mass, gravity,
                  friction, viscous, friction_velocity, tau):  # pragma: no cover
    """The walking torque of :class:`LowLevelModel` (module docstring) into ``tau`` (12,);
    returns the world-vertical stance force commanded, N.

    ``R`` (3,3) body->world, ``base_pos``, ``base_vel`` (3,) world, ``w`` (3,) body
    angular velocity, ``qd`` (12,); ``pos`` (4,3), ``jac`` (4,3,3) the feet (body frame)
    and their Jacobians; ``plan_forces`` (4,3) the MPC's world forces, plus ``correction``
    (4,3) on the feet in ``foot_contact`` where ``corrected`` (vertical part >= 0), times
    ``force_scale``; ``swing`` (4,) bool, ``des`` (4,3,3) per swing leg its curve's
    position, velocity, acceleration (world); ``mass`` (4,3,3) the legs' mass blocks (used
    with ``feedforward``), ``gravity`` (12,) the legs' gravity torques (zeros: none)."""
    applied_fz = 0.0
    rdot = np.empty(3)
    still = np.empty(3)
    f = np.empty(3)
    fw = np.empty(3)
    v_body = np.empty(3)
    _rt_mul(R, base_vel, v_body)
    for leg in range(4):
        J = jac[leg]
        p = pos[leg]
        for i in range(3):
            rdot[i] = J[i, 0] * qd[3 * leg] + J[i, 1] * qd[3 * leg + 1] + J[i, 2] * qd[3 * leg + 2]
        # body-frame velocity of a foot fixed in the world
        still[0] = -v_body[0] - (w[1] * p[2] - w[2] * p[1])
        still[1] = -v_body[1] - (w[2] * p[0] - w[0] * p[2])
        still[2] = -v_body[2] - (w[0] * p[1] - w[1] * p[0])
        if not swing[leg]:
            # element by element, not array arithmetic: numba's array expressions cost
            # seconds to compile, the operations are the same
            add = corrected and foot_contact[leg]
            for i in range(3):
                fw[i] = plan_forces[leg, i] + correction[leg, i] if add else plan_forces[leg, i]
            if corrected:  # only feet on the ground, and the ground only pushes
                fw[2] = max(fw[2], 0.0)
            _rt_mul(R, fw, f)
            for i in range(3):
                f[i] = -force_scale * f[i] + stance_kd[i] * (still[i] - rdot[i])
            applied_fz += force_scale * fw[2]
            damping = stance_damping
        else:
            for i in range(3):
                fw[i] = des[leg, 0, i] - base_pos[i]
            _rt_mul(R, fw, f)  # r_des
            rdot_des = np.empty(3)
            _rt_mul(R, des[leg, 1], rdot_des)
            for i in range(3):
                f[i] = swing_kp[i] * (f[i] - p[i]) + swing_kd[i] * (rdot_des[i] + still[i] - rdot[i])
            damping = swing_damping
        for i in range(3):
            tau[3 * leg + i] = (J[0, i] * f[0] + J[1, i] * f[1] + J[2, i] * f[2]) \
                - damping * qd[3 * leg + i]
        if swing[leg] and feedforward:
            _feedforward(R, J, mass[leg], des[leg, 2], tau[3 * leg : 3 * leg + 3])
    for j in range(12):
        tau[j] += gravity[j]
    for j in range(12):
        tau[j] += friction[j] * np.tanh(qd[j] / friction_velocity) + viscous[j] * qd[j]
    return applied_fz


@njit(fastmath=False)
def _rt_mul(R, v, out):  # pragma: no cover
    """``out = R^T v`` (3,)."""
    for i in range(3):
        out[i] = R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2]


@njit(fastmath=False)
def _feedforward(R, J, M, a_world, tau_leg):  # pragma: no cover
    """``tau_leg += M J^-1 R^T a_world``: a swing foot's acceleration through the leg's mass
    block (nothing where ``J`` is singular)."""
    acc = np.empty(3)
    _rt_mul(R, a_world, acc)
    qdd = np.empty(3)
    if not _solve3(J, acc, qdd):
        return
    for i in range(3):
        tau_leg[i] += M[i, 0] * qdd[0] + M[i, 1] * qdd[1] + M[i, 2] * qdd[2]


@njit(fastmath=False)
def _solve3(A, b, x):  # pragma: no cover
    """``x = A^-1 b`` for a 3x3 ``A`` by Gaussian elimination with partial pivoting (what
    ``np.linalg.solve`` does, without its LAPACK call, which took 2.5 s to compile); False,
    ``x`` unset, where ``A`` or ``b`` is not finite or ``A`` is singular."""
    a = np.empty((3, 4))
    for i in range(3):
        for j in range(3):
            a[i, j] = A[i, j]
        a[i, 3] = b[i]
        for j in range(4):
            if not np.isfinite(a[i, j]):
                return False
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(a[r, c]) > abs(a[p, c]):
                p = r
        if a[p, c] == 0.0:
            return False
        if p != c:
            for j in range(4):
                a[c, j], a[p, j] = a[p, j], a[c, j]
        for r in range(c + 1, 3):
            f = a[r, c] / a[c, c]
            for j in range(c, 4):
                a[r, j] -= f * a[c, j]
    for i in range(2, -1, -1):
        v = a[i, 3]
        for j in range(i + 1, 3):
            v -= a[i, j] * x[j]
        x[i] = v / a[i, i]
    return True


@njit(fastmath=False)
def _swing_target(foothold, p0, touchdown_z, buf, n, restart, capture, out):  # pragma: no cover
    """A swing's target ``out`` (3,) world m: the moving average of the leg's MPC
    footholds in ``buf`` (n_average, 3) with this one added (``foothold`` (3,) plus the
    horizontal ``capture`` offset (3,), its lift-off point ``p0`` where not finite; height
    ``touchdown_z``); ``n`` written so far this swing, ``restart``: the buffer then holds
    this one only. Returns the new count."""
    target = np.empty(3)
    finite = True
    for i in range(3):
        finite = finite and np.isfinite(foothold[i])
    for i in range(3):
        target[i] = foothold[i] if finite else p0[i]
    if finite:  # the horizontal offset (its third entry is the curve's extra height)
        target[0] += capture[0]
        target[1] += capture[1]
    target[2] = touchdown_z
    if restart or n == 0:
        for k in range(buf.shape[0]):
            for i in range(3):
                buf[k, i] = target[i]
        n = 1
    else:
        for i in range(3):
            buf[n % buf.shape[0], i] = target[i]
        n += 1
    for i in range(3):
        acc = 0.0
        for k in range(buf.shape[0]):
            acc += buf[k, i]
        out[i] = acc / buf.shape[0]
    return n


@njit(fastmath=False)
def _swing_windows(t, stance, iv, iv_n, swinging, t0, t1, swing, new):  # pragma: no cover
    """Per leg: whether it swings at ``t`` s (``swing`` (4,)), ``stance`` (4,) the scheduled
    stance, in its swing windows ``iv[leg, :iv_n[leg]]`` ([lift-off, touchdown] s, in
    time order: :func:`swing_intervals`); a window not yet begun (its touchdown is not
    ``t1[leg]``) starts a swing: ``swinging``, ``t0`` (= ``t``), ``t1`` updated and
    ``new[leg]`` set (the caller records the lift-off point)."""
    for leg in range(4):
        on = False
        new[leg] = False
        if not stance[leg]:
            k = -1  # the last window begun by t
            for j in range(iv_n[leg]):
                if iv[leg, j, 0] <= t:
                    k = j
                else:
                    break
            if k >= 0 and t < iv[leg, k, 1]:
                if abs(iv[leg, k, 1] - t1[leg]) > 1e-9:  # a new swing
                    swinging[leg] = True
                    new[leg] = True
                    t0[leg] = t
                    t1[leg] = iv[leg, k, 1]
                on = swinging[leg]
        if not on:
            swinging[leg] = swinging[leg] and not stance[leg]
        swing[leg] = on


@njit(fastmath=False)
def _foot_and_knee(rot, trans, axis, sign, zero, q, R, base_pos, pos, leg,
                   out):  # pragma: no cover
    """``out`` (2, 3) world m: the foot (``pos[leg]``, base frame) and the knee joint's
    origin (the chain's numbers and ``q``) of ``leg``, base at ``base_pos``, ``R``."""
    orig = np.empty((3, 3))
    axes = np.empty((3, 3))
    frames = np.empty((3, 3, 3))
    leg_chain(rot, trans, axis, sign, zero, q, leg, orig, axes, frames)
    for i in range(3):
        out[0, i] = base_pos[i] + R[i, 0] * pos[leg, 0] + R[i, 1] * pos[leg, 1] \
            + R[i, 2] * pos[leg, 2]
        out[1, i] = base_pos[i] + R[i, 0] * orig[2, 0] + R[i, 1] * orig[2, 1] \
            + R[i, 2] * orig[2, 2]


@njit(fastmath=False)
def _swing_points(t, swing, footholds, p0, t0, t1, fh_buf, fh_n, capture, held, held_pos,
                  base_vel, touchdown_z, height, control_dt, target, des, avoid, gaps, chain,
                  q, R, base_pos, pos):  # pragma: no cover
    """Per swinging leg (``swing`` (4,)): its target ``target[leg]`` (the averaged
    foothold, :func:`_swing_target` of ``footholds[leg]`` and ``capture``, whose third
    entry adds to the curve's ``height``) and its curve's position (a ``held`` leg, one
    that swings longer than ``LONG_SWING``: at ``held_pos[leg]``, moving with the base at
    ``base_vel``),
    velocity and acceleration ``des[leg]`` (3, 3) at ``t`` (:func:`swing_curve` from the
    lift-off point ``p0[leg]`` at ``t0[leg]``, touchdown ``t1[leg]``); with ``avoid``
    its shank kept ``gaps[leg // 2]`` m from the other leg of its pair's
    (:func:`~quadretarget.control.swing.keep_clear`; knees and feet from ``q``, ``pos``
    (4, 3) the feet, base frame, ``chain`` the legs' (rot, trans, axis, sign, zero))."""
    rot, trans, axis, sign, zero = chain
    points = np.empty((2, 3))  # the other leg's foot and knee, world
    own = np.empty((2, 3))  # this leg's (its knee used)
    ahead = np.empty((3, 3))  # the curve LOOKAHEAD s on
    out = np.zeros(3)  # outward, horizontal
    left = np.empty(2)
    n = np.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0])
    left[0], left[1] = -R[1, 0] / max(n, 1e-9), R[0, 0] / max(n, 1e-9)
    for leg in range(4):
        if not swing[leg]:
            continue
        if held[leg]:
            for i in range(3):
                target[leg, i] = held_pos[leg, i]
                des[leg, 0, i] = held_pos[leg, i]
                des[leg, 1, i] = base_vel[i]
                des[leg, 2, i] = 0.0
            continue
        restart = fh_n[leg] == 0 or t <= t0[leg] + 1e-12
        fh_n[leg] = _swing_target(footholds[leg], p0[leg], touchdown_z, fh_buf[leg],
                                  fh_n[leg], restart, capture, target[leg])
        duration = max(t1[leg] - t0[leg], control_dt)
        swing_curve(p0[leg], target[leg], height + capture[2], duration, t - t0[leg],
                    des[leg, 0], des[leg, 1], des[leg, 2])
        if avoid:
            other = leg ^ 1  # FR <-> FL, HR <-> HL
            _foot_and_knee(rot, trans, axis, sign, zero, q, R, base_pos, pos, other, points)
            _foot_and_knee(rot, trans, axis, sign, zero, q, R, base_pos, pos, leg, own)
            side = 1.0 if leg % 2 else -1.0
            out[0], out[1] = side * left[0], side * left[1]
            # the push the curve will need LOOKAHEAD s on, taken now if larger: the foot
            # moves out before it reaches the other leg, not when it is there
            swing_curve(p0[leg], target[leg], height + capture[2], duration,
                        min(t - t0[leg] + LOOKAHEAD, duration), ahead[0], ahead[1], ahead[2])
            early = keep_clear(out, own[1], points[1], points[0], gaps[leg // 2],
                               (t - t0[leg]) / duration, ahead[0], ahead[1], ahead[2])
            now = keep_clear(out, own[1], points[1], points[0], gaps[leg // 2],
                             (t - t0[leg]) / duration, des[leg, 0], des[leg, 1], des[leg, 2])
            if early > now:
                for i in range(2):
                    des[leg, 0, i] += (early - now) * out[i]


@njit(fastmath=False)
def _legs_begin(rot, trans, axis, foot, sign, zero, q, t, stance, iv, iv_n, swinging, t0, t1,
                pos, jac, swing, new):  # pragma: no cover
    """A walking tick's first part: the feet ``pos`` (4, 3) and Jacobians ``jac`` (body
    frame, :func:`~quadretarget.control.legkin.fk_jac_kernel` of the chain's numbers and
    ``q``), then :func:`_swing_windows`; returns whether a swing began (``new``)."""
    fk_jac_kernel(rot, trans, axis, foot, sign, zero, q, pos, jac)
    _swing_windows(t, stance, iv, iv_n, swinging, t0, t1, swing, new)
    began = False
    for leg in range(4):
        began = began or new[leg]
    return began


@njit(fastmath=False)
def _legs_torque(rot, trans, axis, sign, zero, lever, link_mass, inertia, armature, gvec,
                 gravity_on, feedforward, touchdown_z, height, control_dt, swing_kp, swing_kd,
                 stance_kd, swing_damping, stance_damping, friction, viscous,
                 friction_velocity, avoid, gaps,
                 p0, t0, t1, fh_buf, fh_n, capture, held, held_pos, target, des, swing, mass,
                 grav, no_mass, no_grav,
                 t, footholds, R, base_pos, base_vel, w, qd, q, pos, jac, plan_forces,
                 correction, corrected, foot_contact, force_scale, tau):  # pragma: no cover
    """A walking tick's second part: :func:`_swing_points` for the swinging legs (kept
    clear of the other leg of their pair with ``avoid``, ``gaps`` (2,) m front and hind),
    the legs' gravity torques (``gravity_on``) and, with ``feedforward`` while a leg swings, their
    mass blocks (:func:`~quadretarget.control.wholebody.leg_terms_kernel` of the whole
    body's numbers, into ``grav`` and ``mass``; ``no_grav``, ``no_mass``: the zeros used
    otherwise), then :func:`_track_kernel` into ``tau``; returns its vertical force.
    Arguments: the model's constants (``LowLevelModel.torque_args``), the run's state and
    scratch (``LowLevelData.torque_args``), then this tick's."""
    any_swing = False
    for leg in range(4):
        any_swing = any_swing or swing[leg]
    if any_swing:
        _swing_points(t, swing, footholds, p0, t0, t1, fh_buf, fh_n, capture, held, held_pos,
                      base_vel, touchdown_z, height, control_dt, target, des, avoid, gaps,
                      (rot, trans, axis, sign, zero), q, R, base_pos, pos)
    ff = feedforward and any_swing
    if gravity_on or ff:
        leg_terms_kernel(rot, trans, axis, sign, zero, lever, link_mass, inertia, armature,
                         gvec, R, q, ff, grav, mass)
    return _track_kernel(R, base_pos, base_vel, w, qd, pos, jac, plan_forces, correction,
                         corrected, foot_contact, force_scale, swing, des, swing_kp, swing_kd,
                         stance_kd, swing_damping, stance_damping, ff,
                         mass if ff else no_mass, grav if gravity_on else no_grav, friction,
                         viscous, friction_velocity, tau)


@njit(fastmath=False)
def _safe_torque(tau, limits, qd, damping, out):  # pragma: no cover
    """:func:`safe_torque` into ``out``."""
    for j in range(tau.shape[0]):
        x = tau[j]
        if not np.isfinite(x):
            x = -damping * qd[j]
            if not np.isfinite(x):
                x = 0.0
        out[j] = min(max(x, -limits[j]), limits[j])


class LowLevelModel:
    """The low level's fixed description: robot, settings, mass-scaled gains, kinematics.

    Immutable: attributes cannot be rebound and its arrays are read-only. Gains (12,) or
    (3,) per joint / body axis: ``stand_kp`` N m/rad, ``stand_kd`` N m s/rad, ``swing_kp``
    N/m, ``swing_kd`` and ``stance_kd`` N s/m; ``swing_damping``, ``stance_damping`` N m s/rad;
    ``friction`` (12,) N m and ``viscous`` (12,) N m s/rad (zero when compensation is off).
    """

    robot: Robot
    settings: ControlSettings
    kin: LegKinematics
    body: WholeBody
    gravity: bool  # add the legs' gravity torques while walking
    friction: np.ndarray
    viscous: np.ndarray
    friction_velocity: float  # rad/s
    stand_kp: np.ndarray
    stand_kd: np.ndarray
    swing_kp: np.ndarray
    swing_kd: np.ndarray
    stance_kd: np.ndarray
    swing_damping: float
    stance_damping: float
    nominal_q: np.ndarray  # (12,) rad, the stand-up's end pose
    touchdown_z: float  # m, world height of a swing curve's end
    n_average: int  # samples in the foothold moving average
    feedforward: bool  # swing acceleration feed-forward through the leg mass block
    swing_height: float  # m, the swing curve's height
    avoid: bool  # swing curves kept clear of the other leg of their pair
    swing_gaps: np.ndarray  # (2,) m, the shanks' clearance kept, front and hind pair
    control_dt: float  # s
    torque_args: tuple[Any, ...]  # _legs_torque's leading arguments: the constants above

    def __init__(self, robot: Robot, settings: ControlSettings) -> None:
        put = super().__setattr__
        settings = settings.sized(robot)
        put("robot", robot)
        put("settings", settings)
        put("kin", LegKinematics(robot))
        put("body", WholeBody(robot))
        put("gravity", settings.leg_gravity_compensation)
        on = settings.joint_friction_compensation
        put("friction", _frozen(np.asarray(robot.joint_friction, dtype=float) * on))
        put("viscous", _frozen(np.asarray(robot.joint_damping, dtype=float) * on))
        put("friction_velocity", settings.friction_velocity)
        put("stand_kp", _frozen(np.tile(settings.stand.kp, 4)))
        put("stand_kd", _frozen(np.tile(settings.stand.kd, 4)))
        put("swing_kp", _frozen(np.array(settings.swing.kp)))
        put("swing_kd", _frozen(np.array(settings.swing.kd)))
        put("stance_kd", _frozen(np.array(settings.stance.kd)))
        put("swing_damping", settings.swing.joint_damping)
        put("stance_damping", settings.stance.joint_damping)
        put("nominal_q", _frozen(np.array(robot.nominal_q, dtype=float).reshape(12)))
        put("touchdown_z", float(robot.foot_radius) - settings.swing.touchdown_depth)
        put("n_average", max(1, round(settings.swing.foothold_window / settings.control_dt)))
        put("feedforward", settings.swing.feedforward)
        put("swing_height", settings.swing.height)
        put("control_dt", settings.control_dt)
        avoid = settings.leg_avoidance
        put("avoid", bool(avoid.enabled and avoid.clearance > 0))
        feet = centred_footprint(robot)
        put("swing_gaps", _frozen(avoid.clearance * np.array(
            [feet[1, 1] - feet[0, 1], feet[3, 1] - feet[2, 1]], dtype=float)))
        put("torque_args", (
            *self.body.kernel_args, self.gravity, self.feedforward, self.touchdown_z,
            self.swing_height, self.control_dt, self.swing_kp, self.swing_kd, self.stance_kd,
            self.swing_damping, self.stance_damping, self.friction, self.viscous,
            self.friction_velocity, self.avoid, self.swing_gaps))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"LowLevelModel is immutable (tried to set {name!r})")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"LowLevelModel is immutable (tried to delete {name!r})")

    def _hold_long_swings(self, data: LowLevelData, state: SimState, plan: PlanLike, idx: int,
                          q: np.ndarray) -> None:
        """``data.held``: the legs swinging now in a window longer than ``LONG_SWING`` s
        (their Bezier curve would run from a lift-off point long left behind); ``held_pos``
        their feet by FK of the plan's joints at node ``idx`` (world m). Without the plan's
        states: none held."""
        held = data.held
        np.logical_and(data.swing_now, (data.t1 - data.t0) > LONG_SWING, out=held)
        states = getattr(plan, "states", None)
        if not held.any() or states is None:
            held[:] = False
            return
        q12 = q.copy()
        for leg in np.flatnonzero(held):
            j = LEGS_0 + 3 * leg  # the swing leg's joints in the plan's state
            q12[3 * leg : 3 * leg + 3] = states[min(idx, len(states) - 1), j : j + 3]
        pos, _jac = self.kin.fk_jac(q12)
        data.held_pos[held] = state.base_pos + pos[held] @ state.R.T

    def create_data(self) -> LowLevelData:
        """A fresh per-run state."""
        return LowLevelData(self.n_average)

    # ------------------------------------------------------------------ stand-up

    def stand_target(self, t: float, q_start: np.ndarray) -> np.ndarray:
        """(12,) joint target ``t`` s into the stand-up: cubic blend start -> nominal."""
        s = min(max(t / self.settings.stand.duration, 0.0), 1.0)
        b = 3.0 * s * s - 2.0 * s**3
        return q_start + (self.nominal_q - q_start) * b

    def stand_torque(self, t: float, state: SimState, q_start: np.ndarray) -> np.ndarray:
        """(12,) N m joint-PD torque ``t`` s into the stand-up from ``q_start`` (12,)."""
        q_des = self.stand_target(t, q_start)
        return self.stand_kp * (q_des - state.q) - self.stand_kd * state.qd

    # ------------------------------------------------------------------ walking

    def track_torque(
        self, data: LowLevelData, t: float, state: SimState, plan: PlanLike, stance: np.ndarray
    ) -> np.ndarray:
        """(12,) N m torque at reference time ``t`` s; ``stance`` (4,) bool scheduled stance.

        Updates ``data`` (the swing in progress, the foothold average, the swing target) in
        two kernels: :func:`_legs_begin` (the legs' kinematics and swing windows), then,
        after a new swing's lift-off point is recorded here, :func:`_legs_torque` (swing
        curves, the legs' gravity torques and mass blocks, the torque).
        """
        R, q = state.R, np.ascontiguousarray(state.q, dtype=float)
        t = float(t)
        pos, jac = data.pos, data.jac  # (4,3) body frame, (4,3,3): this tick's
        iv, iv_n = data.padded_intervals(plan.schedule)
        if _legs_begin(*self.kin.args, q, t, np.asarray(stance, dtype=bool), iv, iv_n,
                       data.swinging, data.t0, data.t1, pos, jac, data.swing_now,
                       data.new_swing):
            base_pos = state.base_pos
            for leg in np.flatnonzero(data.new_swing):  # the lift-off points, world
                data.p0[leg] = base_pos + R @ pos[leg]
        idx = min(max(int(plan.at(t)), 0), len(plan.forces) - 1)
        self._hold_long_swings(data, state, plan, idx, q)
        corr = data.force_correction
        tau = np.empty(12)
        tick: tuple[Any, ...] = (
            t, np.asarray(plan.footholds, dtype=float), R, state.base_pos, state.base_vel,
            state.omega, state.qd, q, pos, jac, np.asarray(plan.forces[idx], dtype=float),
            data.no_correction if corr is None else np.asarray(corr, dtype=float),
            corr is not None, np.asarray(state.foot_contact, dtype=bool), data.force_scale,
            tau)
        data.applied_fz = _legs_torque(*(self.torque_args + data.torque_args + tick))
        return tau


LONG_SWING = 1.0  # s, a swing window longer than this is a leg held up, not a step


class LowLevelData:
    """Everything one run of the low level changes (see :class:`LowLevelModel`).

    ``intervals`` per leg (K, 2) [lift-off, touchdown] s (:func:`swing_intervals`) of the
    plan's schedule (recomputed only when the plan in use brings another schedule); per leg
    l: ``swinging[l]`` in a swing now; ``p0[l]`` (3,) world lift-off foot position, m;
    ``t0[l]``, ``t1[l]`` s its lift-off time and scheduled touchdown (``-inf``: none yet);
    ``fh_buf[l]`` (n_average, 3) the last MPC footholds, world m, ``fh_n[l]`` how many were
    written this swing (their average: :func:`_swing_target`); ``last_swing_target``
    (4, 3) world m, the averaged foothold the curve last aimed at (NaN before a leg's
    first swing).
    """

    def __init__(self, n_average: int) -> None:
        self.schedule: ContactSchedule | None = None  # the one ``intervals`` is of
        self.intervals: list[np.ndarray] = []
        self._padded = (np.zeros((4, 1, 2)), np.zeros(4, dtype=np.int64))
        self.fh_buf = np.zeros((4, n_average, 3))
        self.fh_n = np.zeros(4, dtype=int)
        self.swinging = np.zeros(4, dtype=bool)
        self.p0 = np.zeros((4, 3))
        self.t0 = np.zeros(4)
        self.t1 = np.full(4, -np.inf)
        self.last_swing_target = np.full((4, 3), np.nan)
        self.force_scale = 1.0  # on the MPC's stance forces (runtime.load), 1: as planned
        self.applied_fz = 0.0  # N, world-vertical stance force commanded at the last tick
        # (4, 3) N world, added to the MPC's stance forces (runtime: the plan's feedback
        # gains on the body state error), None: none
        self.force_correction: np.ndarray | None = None
        # per-tick scratch of track_torque: which legs swing, their curve points (4, 3, 3)
        # [position, velocity, acceleration] world; zeros for what a tick does not use
        self.swing_now = np.zeros(4, dtype=bool)
        self.new_swing = np.zeros(4, dtype=bool)  # the legs whose swing began this tick
        self.swing_des = np.zeros((4, 3, 3))
        self.mass = np.zeros((4, 3, 3))  # the legs' mass blocks, gravity torques (12,)
        self.gravity = np.zeros(12)
        self.pos = np.zeros((4, 3))  # the feet, body frame, and their Jacobians
        self.jac = np.zeros((4, 3, 3))
        self.no_mass = np.zeros((4, 3, 3))
        self.no_gravity = np.zeros(12)
        self.no_correction = np.zeros((4, 3))
        # _legs_torque's arguments after the model's: these arrays, changed in place
        # (3,) m: added to every swing target (world x, y; runtime: the capture-point
        # step adjustment) and to the swing curve's height (runtime: the rough-ground
        # adjustment); zeros: none
        self.capture_offset = np.zeros(3)
        # legs held up (a swing longer than LONG_SWING: a leg that does not land, as the A1
        # pace_03's right hind) and where, world m: the plan's joints by FK (track_torque)
        self.held = np.zeros(4, dtype=bool)
        self.held_pos = np.zeros((4, 3))
        self.torque_args: tuple[Any, ...] = (self.p0, self.t0, self.t1, self.fh_buf, self.fh_n,
                            self.capture_offset, self.held, self.held_pos,
                            self.last_swing_target, self.swing_des,
                            self.swing_now, self.mass, self.gravity, self.no_mass,
                            self.no_gravity)

    def padded_intervals(self, schedule: ContactSchedule) -> tuple[np.ndarray, np.ndarray]:
        """``schedule``'s swing windows for the kernels: (4, K, 2) [lift-off, touchdown] s,
        each leg's first ``n[leg]`` rows in use, and ``n`` (4,); rebuilt only when the plan
        in use brings another schedule (``intervals``: the same, per leg)."""
        if schedule is not self.schedule:
            self.intervals = swing_intervals(schedule)
            self.schedule = schedule
            n = np.array([len(iv) for iv in self.intervals], dtype=np.int64)
            pad = np.zeros((4, max(1, int(n.max())), 2))
            for leg, iv in enumerate(self.intervals):
                pad[leg, : len(iv)] = iv
            self._padded = (pad, n)
        return self._padded


def safe_torque(tau: np.ndarray, limits: np.ndarray, qd: np.ndarray,
                damping: float) -> np.ndarray:
    """``tau`` (12,) N m made safe to apply: an entry that is NaN or inf (a measured state
    with NaN, a singular leg) becomes the joint damping ``-damping qd`` (0 where ``qd``
    is not finite either), then every entry is clipped to ``+-limits`` (12,). Finite
    torques within the limits come back unchanged, bit for bit."""
    a = np.asarray(tau, dtype=float)
    out = np.empty(a.shape)
    _safe_torque(a.reshape(-1), np.asarray(limits, dtype=float).reshape(-1),
                 np.asarray(qd, dtype=float).reshape(-1), float(damping), out.reshape(-1))
    return out


class LowLevelController:
    """Joint torques at 500 Hz from the simulator state and the MPC plan (whose
    ``schedule`` gives the swing windows, so the low level and the MPC share one contact
    timing): one :class:`LowLevelModel` and the :class:`LowLevelData` of one run.

    Its torques are always finite and within ``robot.torque_limits``
    (:func:`safe_torque`), whatever the measured state holds."""

    def __init__(self, robot: Robot, settings: ControlSettings):
        self.model = LowLevelModel(robot, settings)
        self.data = self.model.create_data()
        self._limits = np.asarray(robot.torque_limits, dtype=float).reshape(12)

    @property
    def robot(self) -> Robot:
        return self.model.robot

    @property
    def settings(self) -> ControlSettings:
        return self.model.settings

    @property
    def body(self) -> WholeBody:
        return self.model.body

    @property
    def last_swing_target(self) -> np.ndarray:
        """(4, 3) world m, the averaged foothold each leg's swing curve last aimed at."""
        return self.data.last_swing_target

    def stand_target(self, t: float, q_start: np.ndarray) -> np.ndarray:
        return self.model.stand_target(t, q_start)

    def stand_torque(self, t: float, state: SimState, q_start: np.ndarray) -> np.ndarray:
        return self._safe(self.model.stand_torque(t, state, q_start), state.qd)

    def track_torque(
        self, t: float, state: SimState, plan: PlanLike, stance: np.ndarray
    ) -> np.ndarray:
        return self._safe(self.model.track_torque(self.data, t, state, plan, stance), state.qd)

    def _safe(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """:func:`safe_torque` of the model's fresh ``tau`` (12,), in place."""
        _safe_torque(tau, self._limits, np.asarray(qd, dtype=float),
                     self.model.stance_damping, tau)
        return tau
