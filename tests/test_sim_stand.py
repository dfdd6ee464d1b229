"""Every robot stands under joint PD in both simulators, at the registry's FK stance height.

Joint PD about ``nominal_q`` plus the static torque that holds a quarter of the weight at
each foot (``-J^T [0, 0, m g / 4]``); after 1.5 s the base-link origin must be within 5 mm
of ``robot.nominal_height`` (feet on the ground at nominal_q), upright, all four feet in
contact and no other body touching the ground. Also: the model's total mass equals the
URDF's, and the simulators' foot positions equal the registry's forward kinematics.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_jacobian, foot_positions
from quadretarget.sim import make_simulator

ROBOTS = ["a1", "laikago", "mini_cheetah", "aliengo"]
SIMS = ["mujoco", "pybullet"]
KP, KD = 100.0, 1.0  # N m/rad, N m s/rad: stable at 500 Hz for all four robots


def stand_torque(robot, q0: np.ndarray, s) -> np.ndarray:
    fz = np.array([0.0, 0.0, robot.total_mass * 9.81 / 4.0])
    ff = np.concatenate(
        [-foot_jacobian(robot, leg, q0[3 * leg : 3 * leg + 3]).T @ fz for leg in range(4)]
    )
    return ff + KP * (q0 - s.q) - KD * s.qd


@pytest.mark.parametrize("kind", SIMS)
@pytest.mark.parametrize("name", ROBOTS)
def test_stand_settles_at_fk_height(kind: str, name: str) -> None:
    robot = get_robot(name)
    q0 = np.asarray(robot.nominal_q, dtype=float)
    with make_simulator(kind, robot, control_dt=0.002) as sim:
        sim.reset(np.array([0.0, 0.0, robot.nominal_height + 0.01]), np.zeros(3), q0)
        heights = []
        for _ in range(750):  # 1.5 s
            s = sim.state()
            sim.step(stand_torque(robot, q0, s))
            heights.append(s.base_pos[2])
        s = sim.state()
    assert abs(s.base_pos[2] - robot.nominal_height) < 0.005, (s.base_pos[2], robot.nominal_height)
    # settled: the height moves less than 1.5 mm over the last 0.2 s (the body still sways
    # a little in x on the soft joint PD, which this test does not judge)
    assert np.ptp(heights[-100:]) < 1.5e-3
    assert np.all(np.abs(s.eul[1:]) < 0.02)
    assert np.all(np.abs(s.base_pos[:2]) < 0.03)
    assert s.foot_contact.all()
    assert not s.body_contact
    np.testing.assert_allclose(s.foot_pos[:, 2], robot.foot_radius, atol=2e-3)


@pytest.mark.parametrize("kind", SIMS)
@pytest.mark.parametrize("name", ROBOTS)
def test_foot_positions_match_registry_fk(kind: str, name: str) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(7)
    lo = np.maximum(robot.joint_lower, robot.nominal_q - 0.5)
    hi = np.minimum(robot.joint_upper, robot.nominal_q + 0.5)
    with make_simulator(kind, robot) as sim:
        for _ in range(3):
            q = rng.uniform(lo, hi)
            pos = np.array([0.1, -0.2, 1.0]) + rng.normal(0, 0.05, 3)
            eul = rng.uniform(-0.4, 0.4, 3)
            sim.reset(pos, eul, q)
            s = sim.state()
            np.testing.assert_allclose(s.q, q, atol=1e-9)
            np.testing.assert_allclose(s.base_pos, pos, atol=1e-9)
            np.testing.assert_allclose(s.eul, eul, atol=1e-9)
            expected = foot_positions(robot, q) @ s.R.T + s.base_pos
            np.testing.assert_allclose(s.foot_pos, expected, atol=1e-6)


@pytest.mark.parametrize("name", ROBOTS)
def test_mujoco_model_mass_and_limits(name: str) -> None:
    robot = get_robot(name)
    with make_simulator("mujoco", robot) as sim:
        model = sim.model
        assert model.body_subtreemass[sim.info.base_body] == pytest.approx(robot.total_mass)
        ranges = model.actuator_ctrlrange[sim.info.actuator_ids]
        np.testing.assert_allclose(ranges[:, 1], robot.torque_limits)
        dofs = sim.info.dof_adr
        np.testing.assert_allclose(model.dof_armature[dofs], robot.armature)
        np.testing.assert_allclose(model.dof_damping[dofs], robot.joint_damping)
        np.testing.assert_allclose(model.dof_frictionloss[dofs], robot.joint_friction)
        # every inertia the simulator uses is physically valid
        w = np.sort(model.body_inertia[1:], axis=1)
        assert np.all(w[:, 0] + w[:, 1] >= w[:, 2] - 1e-12)
        if name == "mini_cheetah":
            assert set(sim.info.fixed_inertia) == {"thigh_fr", "thigh_fl", "thigh_hr", "thigh_hl"}
        else:
            assert sim.info.fixed_inertia == ()
