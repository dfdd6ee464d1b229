"""The 500 Hz low-level controller: stand-up, swing legs, stance legs.

Notation: legs l = 0..3 (FR, FL, HR, HL); ``q``, ``qd``, ``tau`` (12,) project convention;
``R`` body->world; foot position ``r_l`` (3,) body frame (``foot_position``), its Jacobian
``J_l = d r_l / d q_l`` (3, 3). Per leg the torque is

- swing:  ``tau_l = J_l^T (Kp (r_des - r) + Kd (rdot_des - J_l qd_l)) - b_sw qd_l``, with
  ``r_des = R^T (p_des - p_base)``, ``rdot_des = R^T (v_des - v_base) - omega x r`` from the
  Bezier swing curve (world) between lift-off and the MPC foothold (40 ms moving average);
- stance: ``tau_l = J_l^T (-R^T f_l + Kd (rdot_st - J_l qd_l)) - b_st qd_l``, with ``f_l`` the
  MPC's world-frame ground reaction force and ``rdot_st = -R^T v_base - omega x r`` the
  body-frame velocity of a foot that stays put on the ground;
- stand-up: joint PD toward a pose interpolated from the start pose to ``robot.nominal_q``;
- while walking, plus the legs' own gravity torques ``g(q)`` (:mod:`.wholebody`) and the
  joints' own losses ``f_c tanh(qd / v_f) + b qd`` (``robot.joint_friction``,
  ``robot.joint_damping``): uncompensated, the Mini Cheetah's 0.2 N m dry friction takes
  about 0.8 N per stance foot off the MPC's forward force (pitch and speed drift) and holds
  the swing feet low.

Gains from :class:`ControlSettings`, scaled by ``robot.total_mass / reference_mass``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from quadretarget.control.legkin import LegKinematics
from quadretarget.control.settings import ControlSettings
from quadretarget.control.swing import swing_state
from quadretarget.control.wholebody import WholeBody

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


class LowLevelController:
    """Joint torques at 500 Hz from the simulator state and the MPC plan.

    Swing windows come from the plan's ``schedule`` (:func:`swing_intervals`, computed
    once per schedule object), so the low level and the MPC share one contact timing.
    """

    def __init__(self, robot: Robot, settings: ControlSettings):
        self.robot = robot
        self.settings = settings
        self.kin = LegKinematics(robot)
        self.body = WholeBody(robot)
        self.gravity = settings.leg_gravity_compensation
        on = settings.joint_friction_compensation
        self.friction = np.asarray(robot.joint_friction, dtype=float) * on
        self.viscous = np.asarray(robot.joint_damping, dtype=float) * on
        self.friction_velocity = settings.friction_velocity
        scale = float(robot.total_mass) / settings.reference_mass
        self.stand_kp = np.tile(settings.stand.kp, 4) * scale
        self.stand_kd = np.tile(settings.stand.kd, 4) * scale
        self.swing_kp = np.array(settings.swing.kp) * scale
        self.swing_kd = np.array(settings.swing.kd) * scale
        self.stance_kd = np.array(settings.stance.kd) * scale
        self.swing_damping = settings.swing.joint_damping * scale
        self.stance_damping = settings.stance.joint_damping * scale
        self.nominal_q = np.asarray(robot.nominal_q, dtype=float).reshape(12)
        self.touchdown_z = float(robot.foot_radius) - settings.swing.touchdown_depth
        self._schedule: ContactSchedule | None = None  # the one ``intervals`` is of
        self.intervals: list[np.ndarray] = []
        n_avg = max(1, round(settings.swing.foothold_window / settings.control_dt))
        self._fh_buf = np.zeros((4, n_avg, 3))
        self._fh_n = np.zeros(4, dtype=int)
        self._swinging = np.zeros(4, dtype=bool)
        self._p0 = np.zeros((4, 3))
        self._t0 = np.zeros(4)
        self._t1 = np.full(4, -np.inf)
        self._landed = np.zeros(4, dtype=bool)  # touched down early in this swing window
        sw = settings.swing
        self.feedforward = sw.feedforward
        self.lead = sw.touchdown_lead
        self.reach_time = sw.reach_time
        self.reach_speed = sw.reach_speed
        self.early_phase = sw.early_contact_phase
        self.last_swing_target = np.full((4, 3), np.nan)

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

    def _swing_intervals(self, schedule: ContactSchedule) -> list[np.ndarray]:
        if schedule is not self._schedule:
            self.intervals = swing_intervals(schedule)
            self._schedule = schedule
        return self.intervals

    def _swing_window(self, leg: int, t: float, schedule: ContactSchedule
                      ) -> tuple[float, float] | None:
        iv = self._swing_intervals(schedule)[leg]
        if len(iv) == 0:
            return None
        k = int(np.searchsorted(iv[:, 0], t, side="right")) - 1
        if k >= 0 and t < iv[k, 1]:
            return float(iv[k, 0]), float(iv[k, 1])
        return None

    def _foothold(self, leg: int, target: np.ndarray, restart: bool) -> np.ndarray:
        buf = self._fh_buf[leg]
        if restart or self._fh_n[leg] == 0:
            buf[:] = target
            self._fh_n[leg] = 1
        else:
            buf[self._fh_n[leg] % len(buf)] = target
            self._fh_n[leg] += 1
        return buf.mean(axis=0)

    def track_torque(
        self, t: float, state: SimState, plan: PlanLike, stance: np.ndarray
    ) -> np.ndarray:
        """(12,) N m torque at reference time ``t`` s; ``stance`` (4,) bool scheduled stance."""
        R = state.R
        Rt = R.T
        pos, jac = self.kin.fk_jac(state.q)  # (4,3) body frame, (4,3,3)
        qd = state.qd.reshape(4, 3)
        rdot = np.einsum("lij,lj->li", jac, qd)  # foot velocity relative to the body
        v_body = Rt @ state.base_vel
        w = state.omega
        # body-frame velocity of a foot fixed in the world, per leg
        still = -v_body - np.cross(w, pos)
        idx = min(max(int(plan.at(t)), 0), len(plan.forces) - 1)
        forces = np.asarray(plan.forces[idx], dtype=float)  # (4,3) world
        force = np.empty((4, 3))
        damping = np.empty(4)
        contact = np.asarray(state.foot_contact, dtype=bool)
        ff_legs = []
        for leg in range(4):
            swing = False
            if stance[leg]:
                # late touchdown: keep reaching down until contact (at most reach_time)
                swing = (self.reach_time > 0.0 and self._swinging[leg] and not contact[leg]
                         and t < self._t1[leg] + self.reach_time)
            else:
                window = self._swing_window(leg, t, plan.schedule)
                if window is not None:
                    if abs(window[1] - self._t1[leg]) > 1e-9:  # a new swing
                        self._swinging[leg] = True
                        self._landed[leg] = False
                        self._p0[leg] = state.base_pos + R @ pos[leg]
                        self._t0[leg] = t
                        self._t1[leg] = window[1]
                    elif (self._swinging[leg] and contact[leg] and self.early_phase < 1.0
                          and t - self._t0[leg]
                          >= self.early_phase * (self._t1[leg] - self._t0[leg])):
                        self._landed[leg] = True  # early touchdown: stand from here
                    swing = self._swinging[leg] and not self._landed[leg]
            if not swing:
                self._swinging[leg] = bool(self._swinging[leg] and not stance[leg]
                                           and not self._landed[leg])
                force[leg] = -Rt @ forces[leg] + self.stance_kd * (still[leg] - rdot[leg])
                damping[leg] = self.stance_damping
                continue
            restart = self._fh_n[leg] == 0 or t <= self._t0[leg] + 1e-12
            target = np.array(plan.footholds[leg], dtype=float)
            if not np.all(np.isfinite(target)):
                target = self._p0[leg].copy()
            target[2] = self.touchdown_z
            p1 = self._foothold(leg, target, restart)
            self.last_swing_target[leg] = p1
            duration = max(self._t1[leg] - self._t0[leg] - self.lead, self.settings.control_dt)
            tau_s = t - self._t0[leg]
            p_des, v_des, a_des = swing_state(
                self._p0[leg], p1, self.settings.swing.height, duration, tau_s
            )
            if tau_s > duration and self.reach_speed > 0.0:  # past the curve: reach down
                p_des[2] -= self.reach_speed * (tau_s - duration)
                v_des[2] = -self.reach_speed
            r_des = Rt @ (p_des - state.base_pos)
            rdot_des = Rt @ v_des + still[leg]
            force[leg] = self.swing_kp * (r_des - pos[leg]) + self.swing_kd * (rdot_des - rdot[leg])
            damping[leg] = self.swing_damping
            if self.feedforward:
                ff_legs.append((leg, Rt @ a_des))
        tau = np.einsum("lji,lj->li", jac, force) - damping[:, None] * qd
        if ff_legs:
            mass = self.body.leg_mass(state.q)
            for leg, acc in ff_legs:
                try:
                    qdd = np.linalg.solve(jac[leg], acc)
                except np.linalg.LinAlgError:
                    continue
                tau[leg] += mass[leg] @ qdd
        tau = tau.reshape(12)
        if self.gravity:
            tau += self.body.leg_gravity(R, state.q)
        tau += self.friction * np.tanh(state.qd / self.friction_velocity) + self.viscous * state.qd
        return tau
