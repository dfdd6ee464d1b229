"""HKD-MPC on the built-in Mini Cheetah trot: constraints after a solve, replans, Plan API."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.mpc import HKDMPC, Plan, measured_state
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_positions
from quadretarget.spatial import rot_zyx

T_TROT = 2.05  # s, inside the steady trot of the built-in gait (after stand and ramp)


@pytest.fixture(scope="module")
def robot():
    return get_robot("mini_cheetah")


@pytest.fixture(scope="module")
def reference(robot):
    return make_gait(robot, "trot", speed=0.5, duration=5.0)


def _start_state(mpc: HKDMPC, t: float) -> np.ndarray:
    return mpc.reference_states(t)[0]


def _touchdown_heights(mpc: HKDMPC, plan: Plan) -> list[float]:
    """Foot-sphere bottom height (world, m) of each leg at each planned touchdown,
    computed independently with the numpy kinematics from the pre-reset state."""
    res, robot = mpc.last_result, mpc.robot
    flags = mpc.node_contacts(plan.t0)
    out = []
    for k in range(1, mpc.N + 1):
        for leg in range(4):
            if not flags[k - 1, leg] and flags[k, leg]:
                x = res.xs[k]
                R = rot_zyx(x[0:3])
                q = x[12:24]
                foot = x[3:6] + R @ (foot_positions(robot, q)[leg] - robot.com_offset)
                out.append(foot[2] - robot.foot_radius)
    return out


def _friction_margin(plan: Plan, mu: float) -> float:
    f = plan.forces[plan.contacts]
    fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
    return float(np.min([fz, mu * fz - np.abs(fx), mu * fz - np.abs(fy)]))


def test_first_solve_meets_touchdown_and_friction(robot, reference):
    mpc = HKDMPC(robot, reference)
    plan = mpc.solve(T_TROT, _start_state(mpc, T_TROT))
    assert plan.status in ("converged", "iteration_limit")
    heights = _touchdown_heights(mpc, plan)
    assert len(heights) >= 4  # a trot horizon of 0.462 s holds touchdowns of all legs
    assert max(abs(h) for h in heights) < 3e-3
    assert _friction_margin(plan, mpc.settings.constraints.friction_mu) >= 0.0
    # the plan is in the expected gait and supports the weight on average
    assert plan.contacts.sum(axis=1).max() == 2
    mean_fz = plan.forces[:, :, 2].sum(axis=1).mean()
    assert mean_fz == pytest.approx(robot.total_mass * 9.81, rel=0.25)


def test_replans_closed_on_themselves_stay_feasible(robot, reference):
    mpc = HKDMPC(robot, reference)
    t = T_TROT
    plan = mpc.solve(t, _start_state(mpc, t))
    worst_td = 0.0
    for _ in range(15):
        x = plan.states[2].copy()  # the plan's own prediction 22 ms ahead
        t += 2 * mpc.dt
        plan = mpc.solve(t, x)
        assert plan.status in ("converged", "iteration_limit")
        assert mpc.last_result.iterations >= 1
        assert np.isfinite(plan.states).all() and np.isfinite(plan.forces).all()
        assert _friction_margin(plan, mpc.settings.constraints.friction_mu) > -0.01
        worst_td = max([worst_td] + [abs(h) for h in _touchdown_heights(mpc, plan)])
    assert worst_td < 5e-3


def test_plan_api(robot, reference):
    mpc = HKDMPC(robot, reference)
    plan = mpc.solve(T_TROT, _start_state(mpc, T_TROT))
    n = mpc.N
    assert plan.states.shape == (n + 1, 24) and plan.forces.shape == (n, 4, 3)
    assert plan.contacts.shape == (n, 4) and plan.contacts.dtype == bool
    assert plan.footholds.shape == (4, 3) and np.isfinite(plan.footholds).all()
    np.testing.assert_allclose(plan.footholds[:, 2], robot.foot_radius)
    assert not plan.forces[~plan.contacts].any()
    assert plan.at(T_TROT) == 0
    assert plan.at(T_TROT + 0.0109) == 0 and plan.at(T_TROT + 0.0111) == 1
    assert plan.at(T_TROT - 1.0) == 0 and plan.at(T_TROT + 10.0) == n - 1
    assert plan.solve_ms > 0
    with pytest.raises(AttributeError):
        plan.t0 = 0.0  # frozen


def test_footholds_near_the_reference(robot, reference):
    mpc = HKDMPC(robot, reference)
    plan = mpc.solve(T_TROT, _start_state(mpc, T_TROT))
    flags = mpc.node_contacts(T_TROT)
    for leg in range(4):
        td = np.flatnonzero(~flags[:-1, leg] & flags[1:, leg])
        if len(td) == 0:
            continue
        tk = T_TROT + mpc.dt * (td[0] + 1)
        r = reference.interp(tk)
        want = r["pos"][0] + r["foot_rel"][0, leg]
        assert np.linalg.norm(plan.footholds[leg, :2] - want[:2]) < 0.08


def test_nonconvergent_solve_is_flagged_not_nan(robot, reference):
    mpc = HKDMPC(robot, reference)
    x = _start_state(mpc, T_TROT)
    x[1] = np.pi / 2  # pitch at the Euler singularity, huge spin: the roll-out overflows
    x[6:9] = 1e6
    plan = mpc.solve(T_TROT, x)
    assert plan.status == "nonfinite"
    for a in (plan.states, plan.forces, plan.footholds):
        assert np.isfinite(a).all()
    # the next solve from a sane state starts cold and works again
    plan = mpc.solve(T_TROT, _start_state(mpc, T_TROT))
    assert plan.status in ("converged", "iteration_limit")


def test_measured_state_uses_full_fk_for_stance(robot):
    rng = np.random.default_rng(0)
    q = robot.nominal_q + rng.normal(0, 0.1, 12)
    p, eul = np.array([0.0, 0.0, 0.3]), np.array([0.3, 0.05, -0.04])
    c = np.array([True, False, False, True])
    x = measured_state(robot, p, eul, np.zeros(3), np.zeros(3), q, None, c)
    feet = p + (foot_positions(robot, q) - robot.com_offset) @ rot_zyx(eul).T
    np.testing.assert_allclose(x[12:15], feet[0])  # z not zeroed
    np.testing.assert_allclose(x[15:18], q[3:6])
    np.testing.assert_allclose(x[21:24], feet[3])
    with pytest.raises(QuadretargetError):
        measured_state(robot, p, eul, np.zeros(3), np.zeros(3), q[:6], None, c)


def test_a1_csv_reference_horizon(shared_dir):
    from quadretarget.reference import Reference

    ref = Reference.from_csv(shared_dir / "data/references/hkd_csv/trot_a1")
    mpc = HKDMPC("mini_cheetah", ref)
    t = 3.0
    plan = mpc.solve(t, _start_state(mpc, t))
    assert plan.status in ("converged", "iteration_limit")
    assert max(abs(h) for h in _touchdown_heights(mpc, plan)) < 3e-3
    assert _friction_margin(plan, mpc.settings.constraints.friction_mu) >= 0.0


def test_long_horizon_cold_solve_and_replans(robot, reference):
    """84 nodes (0.92 s): the open-loop first roll-out would tumble the body; the cold
    solve starts from the reference tracked with LQR gains and must converge, and the
    replans closed on themselves must stay usable and finite."""
    import dataclasses

    from quadretarget.mpc import load_mpc_settings

    settings = dataclasses.replace(load_mpc_settings(), nodes=84)
    mpc = HKDMPC(robot, reference, settings)
    t = T_TROT
    plan = mpc.solve(t, _start_state(mpc, t))
    assert plan.status in ("converged", "iteration_limit")
    assert max(abs(h) for h in _touchdown_heights(mpc, plan)) < 3e-3
    assert _friction_margin(plan, mpc.settings.constraints.friction_mu) >= 0.0
    for _ in range(20):
        x = plan.states[2].copy()
        t += 2 * mpc.dt
        plan = mpc.solve(t, x)
        assert plan.status in ("converged", "iteration_limit")
        assert np.isfinite(plan.states).all() and np.isfinite(plan.forces).all()


@pytest.mark.parametrize("noise, body_inertia", [(2.0, "articulated"), (3.0, "composite")])
def test_noisy_long_horizon_replans_stay_usable(robot, noise, body_inertia):
    """84-node replans closed on themselves with a noisy "measurement" each time (noise 2:
    0.04 rad, 1 cm, 0.6 rad/s, 0.2 m/s, 1 cm on feet and joints, per replan): no solve may
    fail. With all penalty parameters carried over replans they ratcheted to their caps
    and 52 of the 199 solves at noise 2 failed in cascades; at noise 3, 24 of 199 failed
    (diverging warm starts) before failed warm solves were retried from the reference.
    The same absolute noise is a 6x larger disturbance for the articulated body inertia
    (roll 0.021 against 0.125 kg m^2 composite): noise 3 is checked on the composite model."""
    import dataclasses

    from quadretarget.mpc import load_mpc_settings

    reference = make_gait(robot, "trot", speed=0.5, duration=12.0)
    settings = dataclasses.replace(load_mpc_settings(), nodes=84, body_inertia=body_inertia)
    mpc = HKDMPC(robot, reference, settings)
    rng = np.random.default_rng(0)
    scale = noise * np.r_[[0.02] * 3, [0.005] * 3, [0.3] * 3, [0.1] * 3, [0.005] * 12]
    t = 2.0
    plan = mpc.solve(t, _start_state(mpc, t))
    statuses = set()
    for _ in range(199):
        x = plan.states[2].copy() + scale * rng.standard_normal(24)
        t += 0.022
        plan = mpc.solve(t, x)
        statuses.add(plan.status)
        assert np.isfinite(plan.states).all() and np.isfinite(plan.forces).all()
    assert statuses <= {"converged", "iteration_limit"}
