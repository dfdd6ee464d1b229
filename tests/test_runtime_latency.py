"""Latency compensation: a plan requested at t is solved from the state predicted for the
time it will be applied, along the plan in use, and starts there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.control.settings import load_control_settings
from quadretarget.core import state as S
from quadretarget.core.plan import Plan
from quadretarget.core.schedule import ContactSchedule
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.runtime.experiment import run
from quadretarget.runtime.measure import plan_state_at, predicted_state


def _plan(n=10, dt=0.011):
    states = np.zeros((n + 1, S.NX))
    states[:, S.POS.start] = 0.5 * dt * np.arange(n + 1)  # x moves at 0.5 m/s
    states[:, S.EUL.start] = 0.1 * dt * np.arange(n + 1)  # yaw at 0.1 rad/s
    contacts = np.ones((n, 4), bool)
    contacts[:5, 1] = False  # leg 1 lands at node 5
    footholds = np.arange(12, dtype=float).reshape(4, 3)
    sched = ContactSchedule(np.ones((1, 4), bool), np.zeros(1), np.ones(1))
    return Plan(t0=1.0, dt=dt, states=states, forces=np.zeros((n, 4, 3)), contacts=contacts,
                footholds=footholds, status="converged", solve_ms=1.0, schedule=sched)


def test_predicted_state_moves_the_body_along_the_plan_and_lands_feet():
    plan = _plan()
    assert plan_state_at(plan, 1.0 + 0.5 * 0.011)[S.POS.start] == pytest.approx(0.5 * 0.0055)
    x = np.full(S.NX, 7.0)
    t, ts = 1.0 + 0.011, 1.0 + 0.011 * 6.5
    y = predicted_state(x, plan, t, ts)
    assert y[S.POS.start] == pytest.approx(7.0 + 0.5 * (ts - t))
    assert y[S.EUL.start] == pytest.approx(7.0 + 0.1 * (ts - t))
    np.testing.assert_array_equal(y[S.leg(1)], plan.footholds[1])  # landed within the lag
    np.testing.assert_array_equal(y[S.leg(0)], x[S.leg(0)])  # stance throughout: as measured
    np.testing.assert_array_equal(predicted_state(x, plan, t, t), x)


@pytest.mark.slow
def test_compensated_plans_start_when_they_are_applied():
    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", speed=0.5, duration=2.0)
    settings = load_control_settings()
    assert settings.latency_compensation
    seen: list[tuple[float, float]] = []

    class Record:
        def on_start(self, *a): ...
        def on_tick(self, *a): ...
        def on_end(self, *a): ...

        def on_plan(self, t, plan, accepted):
            seen.append((t, plan.t0))

    log = run(robot, ref, settings, duration=1.0, latency=0.02, observers=[Record()])
    assert not log.fell
    assert seen[0][1] == seen[0][0]  # the initial solve, during the stand-up: no lag
    assert all(t0 == pytest.approx(t + 0.02) for t, t0 in seen[1:])
    # a lag between ticks: the plan starts at the tick that takes it up, not mid-tick
    for latency in (0.003, None):  # fixed, and each solve's measured wall time
        seen.clear()
        run(robot, ref, settings, duration=0.5, latency=latency, observers=[Record()])
        ticks = [(t0 - t) / settings.control_dt for t, t0 in seen[1:]]
        assert all(k == pytest.approx(round(k)) and round(k) >= 1 for k in ticks), ticks
        if latency is not None:
            assert all(round(k) == 2 for k in ticks)
    off = dataclasses.replace(settings, latency_compensation=False)
    seen.clear()
    run(robot, ref, off, duration=0.5, latency=0.02, observers=[Record()])
    assert all(t0 == t for t, t0 in seen)


def test_plan_feedback_is_the_gains_on_the_body_error():
    from quadretarget.runtime.measure import plan_feedback
    from quadretarget.sim import SimState

    plan = _plan()
    gains = np.zeros((10, 12, 12))
    gains[:, 2, S.POS.start + 2] = -100.0  # FR vertical force against a height error
    gains[:, 5, S.EUL.start] = 3.0  # FL vertical force on a yaw error
    plan = dataclasses.replace(plan, gains=gains)
    t = 1.0 + 0.011 * 2
    x = plan_state_at(plan, t)
    state = SimState(time=t, base_pos=np.zeros(3), base_quat=np.array([1.0, 0, 0, 0]),
                     R=np.eye(3), eul=x[S.EUL] + np.array([2 * np.pi + 0.01, 0, 0]),
                     base_vel=np.zeros(3), omega=x[S.OMEGA], q=np.zeros(12), qd=np.zeros(12),
                     foot_pos=np.zeros((4, 3)), foot_contact=np.ones(4, bool), body_contact=False,
                     tau=np.zeros(12))
    com = x[S.POS] + np.array([0.0, 0.0, 0.02])
    f = plan_feedback(plan, t, state, com, x[S.VEL])
    assert f.shape == (4, 3)
    assert f[0, 2] == pytest.approx(-2.0)  # 2 cm high: push less
    assert f[1, 2] == pytest.approx(0.03)  # yaw error 0.01 (the 2 pi wrapped away)
    assert np.count_nonzero(f) == 2
    assert plan_feedback(dataclasses.replace(plan, gains=None), t, state, com, x[S.VEL]) is None


@pytest.mark.slow
def test_plan_feedback_holds_a_trot_under_40_ms_of_lag():
    """The built-in trot at 1 m/s with a fixed 40 ms policy lag: with the plan's feedback
    between replans it holds; its roll error stays small."""
    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", speed=1.0, duration=4.0)
    log = run(robot, ref, load_control_settings(), duration=3.0, latency=0.04)
    assert not log.fell, log.fall_reason
    assert np.sqrt(np.mean((log.eul[:, 2] - log.ref_state[:, 2]) ** 2)) < 0.08


def _integral_on_off(ref, switch: str, error) -> list[float]:
    """|mean error| over the last of 4 s (true state, 3 ms lag) with the control preset's
    integral ``switch`` on, then off; ``error(log, last)`` the per-tick error."""
    robot = get_robot("mini_cheetah")
    on = dataclasses.replace(load_control_settings(), state="true")
    assert getattr(on, switch).enabled
    off = dataclasses.replace(on, **{switch: dataclasses.replace(getattr(on, switch),
                                                                 enabled=False)})
    errs = []
    for settings in (on, off):
        log = run(robot, ref, settings, duration=4.0, latency=0.003)
        assert not log.fell
        errs.append(abs(float(np.mean(error(log, log.time > 3.0)))))
    return errs


@pytest.mark.slow
def test_velocity_integral_takes_out_a_steady_speed_deficit():
    """A trot asked for more speed than the loop gives: with the integral on, the MPC is
    handed a forward bias and the mean forward-speed error over the last second is smaller
    than with it off. On the true state: the integral removes the error of the velocity the
    controller reads, and the state estimator's forward velocity has a bias of its own (+0.009
    m/s mean on the 0.5 m/s demo trot, from its rolling-foot term), which the integral then
    takes out of the true speed (with the estimator here: 0.014 m/s on, 0.009 off)."""
    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=1.5, duration=5.0)
    on, off = _integral_on_off(
        ref, "velocity_integral",
        lambda log, last: log.ref_state[last, S.VEL.start] - log.com_vel[last, 0])
    assert on < off


@pytest.mark.slow
def test_attitude_integral_takes_out_a_steady_pitch_offset():
    """A trot whose reference leans 0.06 rad nose-down (a learned motion's own pitch): the
    single rigid body stays short of it by a steady offset; with the integral on the mean
    pitch error over the last second is less than half that with it off."""
    base = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=5.0)
    ref = dataclasses.replace(base, eul=base.eul + np.array([0.0, 0.06, 0.0]))
    on, off = _integral_on_off(
        ref, "attitude_integral",
        lambda log, last: log.ref_state[last, S.EUL_0 + S.PITCH] - log.eul[last, S.PITCH])
    assert on < 0.5 * off
