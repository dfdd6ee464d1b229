"""The receding-horizon closed loop: stand-up, then HKD-MPC replans and the 500 Hz low level.

Timing (shared/facts/hkd-mpc.md, "MPC timing"): the loop ticks every ``control_dt`` (2 ms);
every ``replan_ticks`` ticks (22 ms) it requests a plan from the state measured at that
tick, at reference time ``t``. The plan is applied from ``t + lag``: ``lag`` is the solve's
measured wall time (the paper's "policy lag") or, for reproducible runs, a fixed latency;
until then the previous plan stays in use. The low level reads the plan entry for the
current time (``plan.at(t)``), so entries that expired while solving are skipped. While a
solve is in flight no new request is made. A failed solve (or one with non-finite numbers)
keeps the previous plan; a non-finite torque is replaced by the last finite one.

Reference time ``t = 0`` is the first MPC tick; the stand-up runs at negative times.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.control.fall import detect_fall
from quadretarget.control.lowlevel import LowLevelController
from quadretarget.control.settings import ControlSettings
from quadretarget.control.wholebody import WholeBody
from quadretarget.robots.kinematics import foot_positions

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot
    from quadretarget.sim import SimState, Simulator


@dataclasses.dataclass(frozen=True)
class ClosedLoopLog:
    """Per control tick (K ticks of the tracking part, reference time >= 0) and per replan.

    Attributes:
      time: (K,) reference time, s.
      com: (K, 3) CoM position, world, m.  com_vel: (K, 3) CoM velocity, world, m/s.
      eul: (K, 3) [yaw, pitch, roll], rad.  omega: (K, 3) body angular velocity, rad/s.
      base_pos: (K, 3) base-link origin, world, m.
      q, qd: (K, 12) joint angles rad / velocities rad/s, project convention.
      tau: (K, 12) commanded torque, N m (before the simulator's clipping).
      foot_contact: (K, 4) bool, feet touching the ground in the simulator.
      stance: (K, 4) bool, scheduled stance from the reference.
      ref_state: (K, 24) reference state [eul, p, omega, v, qd] at ``time``.
      plan_age: (K,) s since the plan in use was requested.
      replan_time: (M,) reference time of each request, s.
      solve_ms: (M,) wall time of each solve, ms.  solve_ok: (M,) bool, plan accepted.
      fell: whether the fall detector fired.  fall_reason: why ("" if not).
      survived_s: reference time reached, s.  duration_s: requested duration, s.
      wall_s: wall time of the loop (stand-up included), s.  sim_s: simulated time, s.
    """

    time: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    eul: np.ndarray
    omega: np.ndarray
    base_pos: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    foot_contact: np.ndarray
    stance: np.ndarray
    ref_state: np.ndarray
    plan_age: np.ndarray
    replan_time: np.ndarray
    solve_ms: np.ndarray
    solve_ok: np.ndarray
    fell: bool
    fall_reason: str
    survived_s: float
    duration_s: float
    wall_s: float
    sim_s: float

    def save_npz(self, path: str) -> None:
        """Write every field to ``path`` (.npz; strings and scalars as 0-d arrays)."""
        data = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **data)


_BODIES: dict[str, WholeBody] = {}


def _body(robot: Robot) -> WholeBody:
    """One cached :class:`WholeBody` per robot."""
    body = _BODIES.get(robot.name)
    if body is None or body.robot is not robot:
        body = _BODIES[robot.name] = WholeBody(robot)
    return body


def com_state(
    robot: Robot, state: SimState, body: WholeBody | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Whole-body CoM position (3,) and velocity (3,), world, from the full configuration.

    The MPC's rigid body is the whole robot, so its state is the true CoM of the current
    configuration (:meth:`WholeBody.com`), not the nominal-stance ``robot.com_offset``
    point of the base. ``body`` (default: one cached per robot) is the Pinocchio model.
    """
    body = body or _body(robot)
    return body.com(state.base_pos, state.R, state.base_vel, state.omega, state.q, state.qd)


def measured_state(
    robot: Robot, state: SimState, stance: np.ndarray, body: WholeBody | None = None
) -> np.ndarray:
    """(24,) HKD state [eul, CoM, omega (body), CoM vel (world), qd(12)] from the simulator.

    CoM and its velocity: the whole-body ones (:func:`com_state`); ``omega``: the base's.
    Per leg ``qd`` holds the world foot position (full FK) when ``stance`` (4,) says stance,
    else the joint angles (shared/facts/hkd-mpc.md, "Model").
    """
    com, vel = com_state(robot, state, body)
    x = np.empty(24)
    x[0:3] = state.eul
    x[3:6] = com
    x[6:9] = state.omega
    x[9:12] = vel
    for leg in range(4):
        j = slice(12 + 3 * leg, 15 + 3 * leg)
        x[j] = state.foot_pos[leg] if stance[leg] else state.q[3 * leg : 3 * leg + 3]
    return x


def planned_swing_joints(plan: Any, t: float, leg: int) -> np.ndarray | None:
    """(3,) joint angles of swing leg ``leg`` at ``t`` in ``plan`` (linear between nodes),
    or None where the plan does not have it swinging then."""
    if plan is None:
        return None
    u = (t - float(plan.t0)) / float(plan.dt)
    k = int(np.floor(u + 1e-9))
    n = len(plan.contacts)
    if k < 0 or k >= n or plan.contacts[k, leg]:
        return None
    j = slice(12 + 3 * leg, 15 + 3 * leg)
    a = np.asarray(plan.states[k, j], dtype=float)
    if k + 1 < n and plan.contacts[k + 1, leg]:
        return a  # touches down at the next node: its entry holds a foot position
    b = np.asarray(plan.states[k + 1, j], dtype=float)
    return a + (b - a) * min(max(u - k, 0.0), 1.0)


def _mpc_state(
    mpc: Any, robot: Robot, state: SimState, t: float, body: WholeBody | None = None,
    plan: Any = None,
) -> np.ndarray:
    """The MPC's measured state at ``t``: stance flags as the MPC's node 0 expects them.

    With ``plan`` (the plan in use), a swinging leg's joint angles are the plan's own
    prediction for ``t`` instead of the measured ones: the low level swings the foot along
    its own curve, not the MPC's joint plan, so measured swing angles feed back a foot
    that the MPC then tries to bring down (by lowering the body) for its touchdown.
    """
    contact = mpc.contact_at(t) if hasattr(mpc, "contact_at") else None
    if contact is None:
        raise TypeError("the MPC must provide contact_at(t)")
    contact = np.asarray(contact, dtype=bool)
    x = measured_state(robot, state, contact, body)
    if plan is not None:
        for leg in np.flatnonzero(~contact):
            q = planned_swing_joints(plan, t, int(leg))
            if q is not None:
                x[12 + 3 * leg : 15 + 3 * leg] = q
    return x


def start_pose(
    robot: Robot, reference: Reference, q_start: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Base position (3,) and eul (3,) that put the feet of pose ``q_start`` on the ground
    under the reference's first CoM position and heading."""
    feet = foot_positions(robot, q_start)
    yaw = float(reference.eul[0, 0])
    eul = np.array([yaw, 0.0, 0.0])
    c, s = math.cos(yaw), math.sin(yaw)
    off = np.asarray(robot.com_offset, dtype=float)
    off_w = np.array([c * off[0] - s * off[1], s * off[0] + c * off[1]])
    z = float(robot.foot_radius) - float(feet[:, 2].min()) + 1e-3
    xy = np.asarray(reference.pos[0, :2], dtype=float) - off_w
    return np.array([xy[0], xy[1], z]), eul


def _plan_ok(plan: Any) -> bool:
    """A plan is usable unless the solver flagged non-finite numbers or it holds any.

    (A failed line search or regularization returns the last accepted iterate: usable.)
    """
    if str(getattr(plan, "status", "")).lower() == "nonfinite":
        return False
    return bool(np.all(np.isfinite(plan.forces)) and np.all(np.isfinite(plan.footholds)))


class _Recorder:
    def __init__(self, n: int) -> None:
        self.n = 0
        self.a = {
            "time": np.zeros(n), "com": np.zeros((n, 3)), "com_vel": np.zeros((n, 3)),
            "eul": np.zeros((n, 3)), "omega": np.zeros((n, 3)), "base_pos": np.zeros((n, 3)),
            "q": np.zeros((n, 12)), "qd": np.zeros((n, 12)), "tau": np.zeros((n, 12)),
            "foot_contact": np.zeros((n, 4), bool), "stance": np.zeros((n, 4), bool),
            "ref_state": np.zeros((n, 24)), "plan_age": np.zeros(n),
        }

    def add(self, **values: Any) -> None:
        for k, v in values.items():
            self.a[k][self.n] = v
        self.n += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: v[: self.n].copy() for k, v in self.a.items()}


def run_closed_loop(  # noqa: C901
    robot: Robot,
    reference: Reference,
    sim: Simulator,
    mpc: Any,
    settings: ControlSettings,
    duration: float | None = None,
    latency: float | None = None,
    on_tick: Callable[[int, int], None] | None = None,
    on_frame: Callable[[SimState], None] | None = None,
    frame_every: int = 0,
) -> ClosedLoopLog:
    """Stand up, then track ``reference`` for ``duration`` s (default: its length).

    ``mpc``: ``solve(t, x) -> Plan`` (``quadretarget.mpc.HKDMPC``). ``latency``: fixed policy
    lag, s; None uses each solve's measured wall time. ``on_tick(k, n)`` is called every
    tick (progress); ``on_frame(state)`` every ``frame_every`` ticks (video), 0 = never.
    """
    dt = settings.control_dt
    if abs(sim.control_dt - dt) > 1e-12:
        raise ValueError(f"simulator control_dt {sim.control_dt} != settings {dt}")
    total = float(reference.duration) if duration is None else float(duration)
    n_track = int(round(total / dt))
    n_stand = int(round((settings.stand.duration + settings.stand.hold) / dt))
    n_all = n_stand + n_track
    low = LowLevelController(robot, settings, reference.schedule)
    q_start = np.tile(np.asarray(settings.stand.start_q, dtype=float), 4)
    base_pos, eul = start_pose(robot, reference, q_start)
    sim.reset(base_pos, eul, q_start)
    rec = _Recorder(n_track)
    replan_t: list[float] = []
    solve_ms: list[float] = []
    solve_ok: list[bool] = []
    fell, reason = False, ""
    tau_prev = np.zeros(12)
    plan: Any = None
    plan_t = 0.0
    pending: tuple[float, float, Any] | None = None  # (apply_from, requested_at, plan)
    frame_count = 0
    wall0 = _time.perf_counter()
    for k in range(n_all):
        state = sim.state()
        if k < n_stand:
            tau = low.stand_torque(k * dt, state, q_start)
            reason = detect_fall(state, robot.nominal_height, settings.fall, check_height=False)
        else:
            i = k - n_stand
            t = i * dt
            stance = np.asarray(reference.contact_at(t), dtype=bool)
            if i % settings.replan_ticks == 0 and pending is None:
                x = _mpc_state(mpc, robot, state, t, low.body, plan)
                w0 = _time.perf_counter()
                new = mpc.solve(t, x)
                ms = (_time.perf_counter() - w0) * 1e3
                ok = _plan_ok(new)
                replan_t.append(t)
                solve_ms.append(ms)
                solve_ok.append(ok)
                if plan is None:  # the initial solve runs during the stand-up hold
                    if not ok:
                        fell, reason = True, "the initial MPC solve failed"
                        break
                    plan, plan_t = new, t
                elif ok:
                    lag = ms * 1e-3 if latency is None else float(latency)
                    pending = (t + lag, t, new)
            if pending is not None and t + 1e-12 >= pending[0]:
                plan, plan_t = pending[2], pending[1]
                pending = None
            tau = low.track_torque(t, state, plan, stance)
            com, vel = com_state(robot, state, low.body)
            rec.add(
                time=t, com=com, com_vel=vel, eul=state.eul, omega=state.omega,
                base_pos=state.base_pos, q=state.q, qd=state.qd, tau=tau,
                foot_contact=state.foot_contact, stance=stance,
                ref_state=reference.state24_at(t), plan_age=t - plan_t,
            )
            reason = detect_fall(state, robot.nominal_height, settings.fall)
        if reason:
            fell = True
            break
        if not np.all(np.isfinite(tau)):
            tau = tau_prev
        tau_prev = tau
        if on_frame is not None and frame_every > 0 and k % frame_every == 0:
            on_frame(state)
            frame_count += 1
        sim.step(tau)
        if on_tick is not None:
            on_tick(k, n_all)
    wall = _time.perf_counter() - wall0
    arrays = rec.arrays()
    survived = float(arrays["time"][-1] + dt) if rec.n and not fell else (
        float(arrays["time"][-1]) if rec.n else 0.0
    )
    return ClosedLoopLog(
        **arrays,
        replan_time=np.array(replan_t), solve_ms=np.array(solve_ms),
        solve_ok=np.array(solve_ok, dtype=bool),
        fell=fell, fall_reason=reason or "", survived_s=survived, duration_s=total,
        wall_s=wall, sim_s=sim.time,
    )
