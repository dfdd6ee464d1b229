"""Faults the closed loop must survive (issue 14).

A fuzz test of the MPC and the low level on 1000 random measured states, taken through
the runner's own path (``controller_state`` -> ``HKDMPC.solve`` -> ``track_torque``):
orientation up to 60 deg, velocities up to 3 m/s and 6 rad/s, joint angles within and up
to 0.3 rad beyond the robot's limits, the body up to 0.25 m off the ground (feet in the
air), and in one of four states NaN or inf in one entry. Every solve returns a plan (a
usable one, or one whose status flags the failure), never raises; every torque is finite
and within the robot's limits.

And a closed loop whose solver fails for 0.2 s mid-run: the robot walks on the previous
plan and recovers.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.control.lowlevel import LowLevelController, safe_torque
from quadretarget.control.settings import load_control_settings
from quadretarget.core.plan import Plan
from quadretarget.core.status import SolveStatus
from quadretarget.mpc import HKDMPC
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.runtime.loop import Runner, plan_ok
from quadretarget.runtime.measure import controller_state
from quadretarget.sim import make_simulator
from quadretarget.sim.base import SimState
from quadretarget.spatial import rot_zyx

N_STATES = 1000
T0 = 1.5  # s, inside the built-in trot


@pytest.fixture(scope="module")
def setup():
    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", speed=0.5, duration=4.0)
    return robot, ref, HKDMPC(robot, ref), load_control_settings()


def _random_state(rng: np.random.Generator, robot, ref, t: float) -> SimState:
    """A measured state near the reference at ``t`` pushed far off it (see the module)."""
    yaw = float(ref.eul[0, 0]) + rng.uniform(-np.pi, np.pi)
    tilt = np.deg2rad(60.0) * rng.uniform(0, 1)
    direction = rng.uniform(0, 2 * np.pi)
    eul = np.array([yaw, tilt * np.cos(direction), tilt * np.sin(direction)])
    speed = rng.uniform(0, 3.0)
    v = rng.normal(size=3)
    v *= speed / np.linalg.norm(v)
    omega = rng.uniform(-6.0, 6.0, 3)
    nominal = np.asarray(robot.nominal_q, dtype=float).reshape(12)
    lo = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, nominal - np.pi)
    hi = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, nominal + np.pi)
    q = rng.uniform(lo - 0.3, hi + 0.3)  # within and up to 0.3 rad beyond the limits
    qd = rng.uniform(-20.0, 20.0, 12)
    base = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2),
                     robot.nominal_height + rng.uniform(-0.1, 0.25)])
    R = rot_zyx(eul)
    contact = rng.random(4) < 0.5
    state = SimState(time=t, base_pos=base, base_quat=np.array([1.0, 0, 0, 0]), eul=eul, R=R,
                     base_vel=v, omega=omega, q=q, qd=qd, foot_pos=np.zeros((4, 3)),
                     foot_contact=contact, body_contact=False, tau=np.zeros(12))
    if rng.random() < 0.25:  # a broken sensor: NaN or inf in one entry of one field
        name = rng.choice(["base_pos", "eul", "base_vel", "omega", "q", "qd"])
        arr = getattr(state, name).copy()
        arr[rng.integers(arr.size)] = rng.choice([np.nan, np.inf, -np.inf])
        state = dataclasses.replace(state, **{name: arr})
        if name == "eul":
            state = dataclasses.replace(state, R=rot_zyx(arr))
    return state


def test_safe_torque_replaces_nonfinite_and_clips():
    limits = np.full(12, 10.0)
    tau = np.linspace(-5, 5, 12)
    np.testing.assert_array_equal(safe_torque(tau, limits, np.zeros(12), 1.0), tau)
    bad = tau.copy()
    bad[[0, 3, 7]] = [np.nan, np.inf, 50.0]
    qd = np.ones(12)
    qd[3] = np.nan
    out = safe_torque(bad, limits, qd, 2.0)
    assert out[0] == -2.0 and out[3] == 0.0 and out[7] == 10.0
    np.testing.assert_array_equal(np.delete(out, [0, 3, 7]), np.delete(tau, [0, 3, 7]))


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # NaN in, arithmetic on it warns
def test_fuzz_measured_states_never_break_mpc_or_low_level(setup):
    robot, ref, mpc, settings = setup
    low = LowLevelController(robot, settings)
    limits = np.asarray(robot.torque_limits, dtype=float).reshape(12)
    rng = np.random.default_rng(14)
    statuses: dict[str, int] = {}
    plan = mpc.solve(T0, mpc.reference_states(T0)[0])
    assert plan_ok(plan)
    good = plan
    for i in range(N_STATES):
        t = T0 + 0.022 * (i % 40)
        state = _random_state(rng, robot, ref, t)
        x = controller_state(mpc, low.body, state, t, good)
        new = mpc.solve(t, x)  # must not raise
        assert isinstance(new, Plan)
        statuses[str(new.status)] = statuses.get(str(new.status), 0) + 1
        if not np.all(np.isfinite(x)):
            assert new.status is SolveStatus.NONFINITE and not plan_ok(new), i
        if plan_ok(new):
            good = new
        stance = np.asarray(good.schedule.contact_at(t), dtype=bool)
        tau = low.track_torque(t, state, good, stance)
        assert tau.shape == (12,) and np.all(np.isfinite(tau)), (i, tau)
        assert np.all(np.abs(tau) <= limits), (i, tau)
        if i % 200 == 199:  # a fresh warm start now and then, as after a fall
            mpc.reset()
    assert sum(statuses.values()) == N_STATES
    # the NaN/inf states (about a quarter) are flagged, most others solve
    assert statuses.get("nonfinite", 0) >= 0.15 * N_STATES, statuses
    print("statuses of", N_STATES, "solves:", statuses)


class _FailingFor:
    """The MPC, except that every solve requested in [t_from, t_to) fails (status
    NONFINITE, as a solver whose numbers blew up reports it)."""

    def __init__(self, mpc: HKDMPC, t_from: float, t_to: float) -> None:
        self.mpc, self.t_from, self.t_to = mpc, t_from, t_to
        self.failed = 0

    def __getattr__(self, name):
        return getattr(self.mpc, name)

    def solve(self, t: float, x: np.ndarray) -> Plan:
        plan = self.mpc.solve(t, x)
        if self.t_from <= t < self.t_to:
            self.failed += 1
            return dataclasses.replace(plan, status=SolveStatus.NONFINITE)
        return plan


@pytest.mark.slow
def test_solver_failing_for_0p2_s_mid_run_keeps_walking(setup):
    robot, ref, _, settings = setup
    failing = _FailingFor(HKDMPC(robot, ref), 1.0, 1.2)
    sim = make_simulator("mujoco", robot, control_dt=settings.control_dt)
    try:
        log = Runner(robot, ref, sim, failing, settings, latency=0.003).run(duration=2.5)
    finally:
        sim.close()
    assert failing.failed >= 9  # 0.2 s of 22 ms replans
    assert not log.fell, log.fall_reason
    window = (log.replan_time >= 1.0) & (log.replan_time < 1.2)
    assert not log.solve_ok[window].any() and log.solve_ok[log.replan_time >= 1.3].all()
    # on the old plan the plan's age grows to 0.2 s, then fresh plans again
    age = log.plan_age
    assert age[(log.time > 1.15) & (log.time < 1.2)].max() > 0.15
    assert age[log.time > 1.5].max() < 0.05
