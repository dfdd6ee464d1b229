"""The receding-horizon closed loop: stand-up, then HKD-MPC replans and the 500 Hz low level.

Timing (shared/facts/hkd-mpc.md, "MPC timing"): the loop ticks every ``control_dt`` (2 ms);
every ``replan_ticks`` ticks (22 ms) it requests a plan from the state measured at that
tick, at reference time ``t``. The plan is applied from ``t + lag``: ``lag`` is the solve's
measured wall time (the paper's "policy lag") or, for reproducible runs, a fixed latency;
until then the previous plan stays in use. With latency compensation the plan starts at
the first tick at or after the expected lag, from the state predicted for that tick. The
low level reads the plan entry for the current time (``plan.at(t)``), so entries that
expired while solving are skipped. While a solve is in flight no new request is made. A
failed solve (or one with non-finite numbers) keeps the previous plan; a non-finite torque
is replaced by the last finite one.

Contact timing has one source, the plan in use: the low level takes its swing windows
from ``plan.schedule`` and the per-tick scheduled ``stance`` is ``plan.schedule`` at ``t``.

Reference time ``t = 0`` is the first MPC tick; the stand-up runs at negative times.

What the controller reads is :class:`~quadretarget.runtime.estimator.Sensing`'s state: the
simulator's true state (preset ``state: true``) or the state estimator's (``state:
estimated``); the fall check and the log always take the true state. A run's
:class:`~quadretarget.core.perturb.Perturbations` act here with their pushes (a base
velocity change at a reference time, in the heading then), extra latency (added to every
plan's lag) and sensor noise; the simulator has the rest.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.constants import GRAVITY
from quadretarget.control.fall import detect_fall
from quadretarget.control.lowlevel import LowLevelController
from quadretarget.control.settings import ControlSettings
from quadretarget.core.jit import CompileClock, njit
from quadretarget.core.log import ClosedLoopLog, LogWriter
from quadretarget.core.perturb import Perturbations
from quadretarget.core.state import EUL_0, PITCH, POS_0, ROLL, VEL_0, YAW
from quadretarget.runtime.estimator import Sensing
from quadretarget.runtime.load import LoadEstimator
from quadretarget.runtime.measure import (
    com_state,
    controller_state,
    plan_feedback,
    predicted_state,
    start_pose,
)
from quadretarget.runtime.observers import TickTimer

ROUGH_TICKS = 10  # control ticks into a stance at which its foot's height is taken (20 ms)
ROUGH_WEIGHT = 0.3  # of each new stance in the running mean of the ground's roughness

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.controller import Controller
    from quadretarget.mpc.plan import Plan
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot
    from quadretarget.runtime.observers import Observer
    from quadretarget.sim import SimState, Simulator


@njit
def _all_finite(a):  # pragma: no cover
    """Whether the 1-D array ``a`` holds no NaN or inf (``np.isfinite(a).all()``)."""
    for x in a:
        if not np.isfinite(x):
            return False
    return True


def plan_ok(plan: Plan) -> bool:
    """A plan is usable unless the solver flagged non-finite numbers or it holds any.

    (A failed line search or regularization returns the last accepted iterate: usable.)
    """
    if str(getattr(plan, "status", "")).lower() == "nonfinite":
        return False
    return bool(np.all(np.isfinite(plan.forces)) and np.all(np.isfinite(plan.footholds)))


class Runner:
    """One closed-loop run of ``controller`` + the low level on ``sim`` along ``reference``.

    ``controller``: ``contact_at(t)``, ``solve(t, x) -> Plan`` (``quadretarget.mpc.HKDMPC``).
    ``latency``: fixed policy lag, s; None uses each solve's measured wall time.
    ``observers``: :class:`~quadretarget.runtime.observers.Observer` hooks. The runner owns
    its low level, and through it the robot's :class:`~quadretarget.control.WholeBody`.
    """

    def __init__(
        self, robot: Robot, reference: Reference, sim: Simulator, controller: Controller,
        settings: ControlSettings, latency: float | None = None,
        observers: Sequence[Observer] = (),
        perturbations: Perturbations | None = None,
    ) -> None:
        self.dt = settings.control_dt
        if abs(sim.control_dt - self.dt) > 1e-12:
            raise ValueError(f"simulator control_dt {sim.control_dt} != settings {self.dt}")
        self.robot, self.reference, self.sim = robot, reference, sim
        self.controller, self.settings = controller, settings
        self.latency = latency
        self.perturbations = perturbations or Perturbations()
        self.extra_lag = float(self.perturbations.latency)
        self.observers = tuple(observers)
        # the tick timer among the observers (bench loop), None: nothing is timed
        self.timer: TickTimer | None = next(
            (o for o in self.observers if isinstance(o, TickTimer)), None)
        self.low = LowLevelController(robot, settings)
        self.settings = settings = self.low.settings  # scaled to the robot (its size rules)
        self._capture_gain = float(settings.swing.capture_gain)
        self._rough_gain = float(settings.swing.rough_gain)
        # rough ground: ticks each leg has stood, its last stance's height (m), roughness (m)
        self._stance_ticks = [0, 0, 0, 0]
        self._stance_z = [math.nan] * 4
        self._rough = 0.0
        # recovery: the reference without flights (None: off, or it has none), whether the
        # controller tracks it now, until when, and how many times it began in a run
        self._no_flights: Reference | None = None
        if settings.recovery.enabled and hasattr(controller, "reference"):
            from quadretarget.reference.balance import without_flights

            self._no_flights = without_flights(reference)
        self._recovering = False
        self._recover_until = -math.inf
        self._err_mean = 0.0  # m/s, the velocity error's running mean
        self.recoveries = 0
        self.n_stand = int(round((settings.stand.duration + settings.stand.hold) / self.dt))
        self.n_rise = int(round(settings.stand.duration / self.dt))  # then the hold
        # per-run state, set by run()
        self.load: LoadEstimator | None = None
        self.sensing: Sensing | None = None
        # the velocity and attitude integrals as floats (vbias, abias: as arrays)
        self._vb = (0.0, 0.0)
        self._ab = (0.0, 0.0)
        self.plan: Plan | None = None
        self.plan_t = 0.0
        self.pending: tuple[float, float, Plan] | None = None  # (apply_from, requested_at, plan)
        self.replan_t: list[float] = []
        self.solve_ms: list[float] = []
        self.solve_ok: list[bool] = []

    # ------------------------------------------------------------------ ticks

    def _expected_lag(self) -> float:
        """s until a plan requested now is applied: the first control tick at or after the
        fixed latency, else after the last solve's wall time (0 for the first, which runs
        during the stand-up hold). The plan starts at that tick, as the low level takes it
        up there: with the lag itself, the start (and every node and phase switch of the
        plan) moved with each solve's wall-time jitter against the 2 ms ticks that switch
        the legs. Measured lag, MuJoCo, A1 trot roll-out with +30 % payload, 20 s: RMS vx
        0.05-0.09 over 6 runs -> 0.046 in 2 (0.046-0.052 at any fixed lag of 1-6 ms)."""
        if self.plan is None or not self.settings.latency_compensation:
            return 0.0
        if self.latency is not None:
            lag = float(self.latency)
        else:
            lag = float(self.solve_ms[-1]) * 1e-3 if self.solve_ms else 0.0
        lag += self.extra_lag
        return math.ceil(lag / self.dt - 1e-9) * self.dt

    def _replan(self, t: float, state: SimState,
                com_vel: tuple[np.ndarray, np.ndarray] | None = None) -> str:
        """Request a plan at ``t``; returns a fall reason if the initial solve failed.

        The plan starts at ``t + lag`` (:meth:`_expected_lag`), from the measured state
        moved along the plan in use over the lag (:func:`predicted_state`); ``com_vel``:
        ``state``'s :func:`com_state` where the caller has it."""
        ts = t + self._expected_lag()
        if self.settings.velocity_integral.enabled:
            self.controller.set_velocity_bias(self.vbias)
        if self.settings.attitude_integral.enabled:
            self.controller.set_attitude_bias(self.abias)
        if self.settings.leg_avoidance.enabled:
            self.controller.set_measured_feet(state.foot_pos)
        x = controller_state(self.controller, self.low.body, state, ts, self.plan, com_vel)
        if ts > t and self.plan is not None:
            x = predicted_state(x, self.plan, t, ts)
        w0 = _time.perf_counter()
        new = self.controller.solve(ts, x)
        ms = (_time.perf_counter() - w0) * 1e3
        ok = plan_ok(new)
        self.replan_t.append(t)
        self.solve_ms.append(ms)
        self.solve_ok.append(ok)
        for obs in self.observers:
            obs.on_plan(t, new, ok)
        if self.plan is None:  # the initial solve runs during the stand-up hold
            if not ok:
                return "the initial MPC solve failed"
            self.plan, self.plan_t = new, t
        elif ok:
            lag = (ms * 1e-3 if self.latency is None else float(self.latency)) + self.extra_lag
            self.pending = (t + lag, t, new)
        return ""

    def _capture(self, ref_x: np.ndarray, vel: np.ndarray) -> None:
        """The swing targets' capture-point offset (the low level's ``capture_offset``,
        world m): gain x e sqrt(z_ref / g) horizontally, ``e`` the CoM velocity's error
        (v - v_ref) shortened by the preset's ``capture_deadband``; its length at most
        ``capture_max``."""
        sw = self.settings.swing
        ex = vel.item(0) - ref_x.item(VEL_0)
        ey = vel.item(1) - ref_x.item(VEL_0 + 1)
        err = math.hypot(ex, ey)
        off = self.low.data.capture_offset
        if err <= sw.capture_deadband:
            off[0] = off[1] = 0.0
            return
        k = self._capture_gain * math.sqrt(max(ref_x.item(POS_0 + 2), 0.0) / GRAVITY)
        step = min(k * (err - sw.capture_deadband), sw.capture_max) / err
        off[0], off[1] = ex * step, ey * step

    def _recover(self, t: float, ref_x: np.ndarray, vel: np.ndarray, standing: bool) -> None:
        """The MPC's reference: the one without flights while the CoM velocity's error from
        the reference's is more than the preset's ``recovery.speed`` above its own running
        mean over ``recovery.window`` s (a disturbance, not a motion tracked loosely all
        along) and ``recovery.hold`` s after, else the reference itself (the change takes
        effect at the next solve); it changes only while some leg stands (``standing``: in
        a flight the legs in the air would be told to stand)."""
        rec = self.settings.recovery
        err = math.hypot(vel.item(0) - ref_x.item(VEL_0), vel.item(1) - ref_x.item(VEL_0 + 1))
        if err - self._err_mean > rec.speed:
            self._recover_until = t + rec.hold
        self._err_mean += (err - self._err_mean) * min(self.dt / rec.window, 1.0)
        want = t < self._recover_until
        if want != self._recovering and standing and self._no_flights is not None:
            self._recovering = want
            self.controller.reference = (  # type: ignore[misc]
                self._no_flights if want else self.reference)
            self.recoveries += int(want)

    def _rough_ground(self, state: SimState, stance: np.ndarray) -> None:
        """The swing curve's extra height (the low level's ``capture_offset[2]``, m) from the
        ground's roughness: each stance foot's height ``ROUGH_TICKS`` ticks into its
        stance, against the mean of the other feet's last ones, into a running mean of the
        absolute difference ``r`` (weight ``ROUGH_WEIGHT`` per stance); extra height
        ``rough_gain`` x (r - ``rough_deadband``), within [0, ``rough_max``]."""
        sw = self.settings.swing
        ticks = self._stance_ticks
        for leg in range(4):
            if not stance[leg]:
                ticks[leg] = 0
                continue
            ticks[leg] += 1
            if ticks[leg] != ROUGH_TICKS:
                continue
            z = float(state.foot_pos[leg][2])
            last = self._stance_z
            others = [last[j] for j in range(4) if j != leg and not math.isnan(last[j])]
            if others:
                d = abs(z - sum(others) / len(others))
                self._rough = (1.0 - ROUGH_WEIGHT) * self._rough + ROUGH_WEIGHT * d
            last[leg] = z
        extra = self._rough_gain * (self._rough - sw.rough_deadband)
        self.low.data.capture_offset[2] = min(max(extra, 0.0), sw.rough_max)

    def _integrate_velocity(self, ref_x: np.ndarray, vel: np.ndarray) -> None:
        """bias += (v_ref - v) dt / time, forward and left in the reference's heading."""
        vi = self.settings.velocity_integral
        yaw, r0, r1 = ref_x.item(EUL_0 + YAW), ref_x.item(VEL_0), ref_x.item(VEL_0 + 1)
        c, s = math.cos(yaw), math.sin(yaw)
        e0 = r0 - vel.item(0)
        e1 = r1 - vel.item(1)
        k = self.dt / vi.time
        b0, b1 = self._vb
        self._vb = (min(max(b0 + (c * e0 + s * e1) * k, -vi.max), vi.max),
                    min(max(b1 + (-s * e0 + c * e1) * k, -vi.max), vi.max))

    def _integrate_attitude(self, ref_x: np.ndarray, eul: np.ndarray) -> None:
        """bias += (reference - measured) dt / time for pitch and roll."""
        ai = self.settings.attitude_integral
        k = self.dt / ai.time
        b0, b1 = self._ab
        self._ab = (
            min(max(b0 + (ref_x.item(EUL_0 + PITCH) - eul.item(PITCH)) * k, -ai.max), ai.max),
            min(max(b1 + (ref_x.item(EUL_0 + ROLL) - eul.item(ROLL)) * k, -ai.max), ai.max))

    @property
    def vbias(self) -> np.ndarray:
        """(2,) m/s, the velocity integral (forward, left)."""
        return np.array(self._vb)

    @property
    def abias(self) -> np.ndarray:
        """(2,) rad, the attitude integral (pitch, roll)."""
        return np.array(self._ab)

    def _track(self, i: int, state: SimState, rec: LogWriter,
               truth: SimState | None = None) -> tuple[np.ndarray | None, str]:
        """Tracking tick ``i`` from the controller's ``state`` (``truth``: the simulator's,
        when that differs): (torque, fall reason); torque None if the run must stop."""
        t = i * self.dt
        timer = self.timer
        c0 = _time.perf_counter() if timer is not None else 0.0
        com, vel = com_state(self.low.body, state)
        if timer is not None:
            timer.add(TickTimer.STATE, _time.perf_counter() - c0)
        if i % self.settings.replan_ticks == 0 and self.pending is None:
            c0 = _time.perf_counter() if timer is not None else 0.0
            reason = self._replan(t, state, (com, vel))
            if timer is not None:
                timer.add(TickTimer.MPC, _time.perf_counter() - c0)
            if reason:
                return None, reason
        if self.pending is not None and t + 1e-12 >= self.pending[0]:
            self.plan, self.plan_t = self.pending[2], self.pending[1]
            self.pending = None
        plan = self.plan
        assert plan is not None  # the initial solve at i = 0 set it or stopped the run
        stance = np.asarray(plan.schedule.contact_at(t), dtype=bool)
        if self.settings.plan_feedback:
            self.low.data.force_correction = plan_feedback(plan, t, state, com, vel)
        ref_x = self.reference.state24_at(t)
        if self._capture_gain > 0.0:
            self._capture(ref_x, vel)
        if self._no_flights is not None:
            self._recover(t, ref_x, vel, bool(stance.any()))
        if self._rough_gain > 0.0:
            self._rough_ground(state, stance)
        tau = self.low.track_torque(t, state, plan, stance)
        if self.load is not None:
            self.low.data.force_scale = self.load.update(self.low.data.applied_fz, vel[2])
        if self.settings.velocity_integral.enabled:
            self._integrate_velocity(ref_x, vel)
        if self.settings.attitude_integral.enabled:
            self._integrate_attitude(ref_x, state.eul)
        if truth is not None:
            state = truth
            com, vel = com_state(self.low.body, state)
        c0 = _time.perf_counter() if timer is not None else 0.0
        rec.add_row(t, com, vel, state.eul, state.omega, state.base_pos, state.q, state.qd,
                    tau, state.foot_contact, stance, ref_x, t - self.plan_t,
                    state.leg_contact)  # TICK_FIELDS' order
        if timer is not None:
            timer.add(TickTimer.LOG, _time.perf_counter() - c0)
        return tau, detect_fall(state, self.robot.nominal_height, self.settings.fall) or ""

    # ------------------------------------------------------------------ run

    def run(self, duration: float | None = None) -> ClosedLoopLog:
        """Stand up, then track the reference for ``duration`` s (default: its length)."""
        dt, sim, settings = self.dt, self.sim, self.settings
        total = float(self.reference.duration) if duration is None else float(duration)
        n_track = int(round(total / dt))
        n_all = self.n_stand + n_track
        q_start = np.resize(np.asarray(settings.stand.start_q, dtype=float), 12)  # 3: every leg
        base_pos, eul = start_pose(self.robot, self.reference, q_start)
        sim.reset(base_pos, eul, q_start)
        self.plan, self.plan_t, self.pending = None, 0.0, None
        self._vb = (0.0, 0.0)
        self._ab = (0.0, 0.0)
        self.low.data.force_scale = 1.0
        self.low.data.capture_offset[:] = 0.0
        if self._recovering:
            self.controller.reference = self.reference  # type: ignore[misc]
        self._recovering, self._recover_until, self.recoveries = False, -math.inf, 0
        self._err_mean = 0.0
        self._stance_ticks = [0, 0, 0, 0]
        self._stance_z = [math.nan] * 4
        self._rough = 0.0
        self.load = (LoadEstimator(settings.load, self.robot.total_mass, dt)
                     if settings.load.enabled else None)
        self.replan_t, self.solve_ms, self.solve_ok = [], [], []
        rec = self._log_writer(n_track)
        for obs in self.observers:
            obs.on_start(sim, self.n_stand, n_all)
        fell, reason = False, ""
        tau_prev = np.zeros(12)
        timer = self.timer
        c0 = 0.0
        wall0 = _time.perf_counter()
        self.sensing = sensing = Sensing(self.robot, settings.state, dt, self.perturbations)
        # each push at its reference time (a stride phase: on the reference's schedule)
        pushes = sorted(((p.at(self.reference.schedule), p) for p in self.perturbations.pushes),
                        key=lambda tp: tp[0])
        with CompileClock() as compiling:  # a machine's first run compiles in the loop
            for k in range(n_all):
                if pushes and k >= self.n_stand:
                    pushes = self._push(k - self.n_stand, pushes)
                if timer is not None:
                    c0 = _time.perf_counter()
                    if k == 0:
                        timer.first_tick = c0
                    timer.begin()
                state = sim.state()
                seen = state if sensing.is_truth else sensing.read(state, self._scheduled_stance(k))
                if timer is not None:
                    timer.add(TickTimer.STATE, _time.perf_counter() - c0)
                if k < self.n_stand:
                    tau = self.low.stand_torque(k * dt, seen, q_start)
                    reason = detect_fall(state, self.robot.nominal_height, settings.fall,
                                         check_height=False,
                                         check_contact=k >= self.n_rise) or ""
                else:
                    tau_or_none, reason = self._track(k - self.n_stand, seen, rec,
                                                      None if seen is state else state)
                    if tau_or_none is None:
                        fell = True
                        break
                    tau = tau_or_none
                if reason:
                    fell = True
                    break
                if not _all_finite(tau):
                    tau = tau_prev
                tau_prev = tau
                for obs in self.observers:
                    obs.on_tick(k, n_all, state)
                if timer is None:
                    sim.step(tau)
                else:
                    c1 = _time.perf_counter()
                    sim.step(tau)
                    c2 = _time.perf_counter()
                    timer.add(TickTimer.SIM, c2 - c1)
                    timer.end(k, c2 - c0)
        wall = _time.perf_counter() - wall0
        log = self._log(rec, fell, reason, total, wall, compiling.seconds)
        for obs in self.observers:
            obs.on_end(log)
        return log

    def _log_writer(self, n_track: int) -> LogWriter:
        """The per-tick log of ``n_track`` ticks: in memory up to the preset's
        ``log.in_memory_s`` of tracking, else streamed to temporary files in chunks of
        ``log.chunk_s`` (:class:`~quadretarget.core.log.LogWriter`)."""
        log = self.settings.log
        if n_track * self.dt <= log.in_memory_s + 1e-9:
            return LogWriter(n_track)
        return LogWriter(n_track, chunk=max(1, int(round(log.chunk_s / self.dt))))

    def _scheduled_stance(self, k: int) -> np.ndarray:
        """(4,) the contact the estimator assumes at tick ``k``: all feet in the stand-up,
        then the plan in use's schedule."""
        if k < self.n_stand or self.plan is None:
            return np.ones(4, dtype=bool)
        return np.asarray(self.plan.schedule.contact_at((k - self.n_stand) * self.dt), dtype=bool)

    def _push(self, i: int, pushes: list[Any]) -> list[Any]:
        """Apply the pushes due by tracking tick ``i``; returns those still to come."""
        t = i * self.dt
        while pushes and pushes[0][0] <= t + 1e-12:
            p = pushes.pop(0)[1]
            yaw = float(self.sim.state().eul[0]) + np.deg2rad(p.direction)
            self.sim.push(p.dv * np.array([np.cos(yaw), np.sin(yaw), 0.0]))
        return pushes

    def _log(self, rec: LogWriter, fell: bool, reason: str, total: float,
             wall: float, compile_s: float = 0.0) -> ClosedLoopLog:
        arrays = rec.arrays()
        dt = self.dt
        survived = float(arrays["time"][-1] + dt) if rec.n and not fell else (
            float(arrays["time"][-1]) if rec.n else 0.0
        )
        return ClosedLoopLog(
            **arrays,
            replan_time=np.array(self.replan_t), solve_ms=np.array(self.solve_ms),
            solve_ok=np.array(self.solve_ok, dtype=bool),
            fell=fell, fall_reason=reason or "", survived_s=survived, duration_s=total,
            wall_s=wall, sim_s=self.sim.time, compile_s=compile_s,
            mass_kg=float(self.robot.total_mass),
            torque_limits=np.asarray(self.sim.torque_limits, dtype=float).copy(),
        )


def run_closed_loop(
    robot: Robot,
    reference: Reference,
    sim: Simulator,
    controller: Controller,
    settings: ControlSettings,
    duration: float | None = None,
    latency: float | None = None,
    observers: Sequence[Observer] = (),
    perturbations: Perturbations | None = None,
) -> ClosedLoopLog:
    """Stand up, then track ``reference`` for ``duration`` s (default: its length):
    :meth:`Runner.run` of a new :class:`Runner`."""
    return Runner(robot, reference, sim, controller, settings, latency, observers,
                  perturbations).run(duration)
