"""The MPC's measured state in the closed loop: swing-leg joint angles from the plan; the
low level's contact timing from the plan's schedule."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from quadretarget.runtime.measure import planned_swing_joints


def _plan():
    n = 4
    contacts = np.ones((n, 4), dtype=bool)
    contacts[1:3, 0] = False  # leg 0 swings on nodes 1 and 2, lands at node 3
    states = np.zeros((n + 1, 24))
    states[1, 12:15] = [0.0, -0.8, 1.8]
    states[2, 12:15] = [0.1, -0.6, 1.4]
    states[3, 12:15] = [0.2, 0.1, 0.015]  # a foot position once standing
    return SimpleNamespace(t0=1.0, dt=0.01, contacts=contacts, states=states)


def test_planned_swing_joints_interpolate_between_swing_nodes():
    plan = _plan()
    q = planned_swing_joints(plan, 1.015, 0)
    assert np.allclose(q, [0.05, -0.7, 1.6])
    # the last swing node before touchdown holds (the next entry is a foot position)
    assert np.allclose(planned_swing_joints(plan, 1.025, 0), [0.1, -0.6, 1.4])


def test_planned_swing_joints_none_where_the_plan_has_the_leg_standing():
    plan = _plan()
    assert planned_swing_joints(plan, 1.005, 0) is None  # stance at node 0
    assert planned_swing_joints(plan, 1.015, 1) is None  # another leg, standing
    assert planned_swing_joints(plan, 0.9, 0) is None  # before the plan
    assert planned_swing_joints(plan, 2.0, 0) is None  # after it
    assert planned_swing_joints(None, 1.015, 0) is None


def test_the_low_level_takes_its_swing_windows_from_the_plans_schedule():
    """One contact timing: the same state and stance flags, two plans that differ only in
    their schedule; leg 0 swings only under the plan whose schedule has it swinging."""
    from quadretarget.control.lowlevel import LowLevelController
    from quadretarget.control.settings import load_control_settings
    from quadretarget.reference import ContactSchedule
    from quadretarget.robots import get_robot
    from quadretarget.sim import make_simulator

    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    swing0 = np.ones((3, 4), bool)
    swing0[1, 0] = False  # leg 0 swings over [0.1, 0.3)
    schedules = {
        "swing": ContactSchedule(swing0, np.array([0.0, 0.1, 0.3]), np.array([0.1, 0.3, 1.0])),
        "stand": ContactSchedule(np.ones((1, 4), bool), np.array([0.0]), np.array([1.0])),
    }
    sim = make_simulator("mujoco", robot, control_dt=settings.control_dt)
    try:
        sim.reset(np.array([0.0, 0.0, robot.nominal_height]), np.zeros(3), robot.nominal_q)
        state = sim.state()
    finally:
        sim.close()
    stance = np.array([False, True, True, True])
    targets = {}
    for name, schedule in schedules.items():
        plan = SimpleNamespace(forces=np.zeros((1, 4, 3)), footholds=state.foot_pos.copy(),
                               schedule=schedule, at=lambda t: 0)
        low = LowLevelController(robot, settings)
        low.track_torque(0.2, state, plan, stance)
        targets[name] = low.last_swing_target[0].copy()
    assert np.all(np.isfinite(targets["swing"]))  # a swing target was computed
    assert np.all(np.isnan(targets["stand"]))  # no swing window: held as stance
