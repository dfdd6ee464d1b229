"""Robot registry: numbers from the URDF, kinematics against Pinocchio and PyBullet."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.errors import QuadretargetError
from quadretarget.robots import get_robot, kinematics, robot_names

ROBOTS = ["a1", "laikago", "mini_cheetah", "aliengo"]
# sums of the URDF link masses (pybullet_data 3.2.7), as the issue states them
URDF_MASS = {"a1": 12.458, "laikago": 25.567, "mini_cheetah": 8.852}


def _random_q(robot, rng):
    lo = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, robot.nominal_q - 1.0)
    hi = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, robot.nominal_q + 1.0)
    return rng.uniform(np.maximum(lo, robot.nominal_q - 0.7), np.minimum(hi, robot.nominal_q + 0.7))


def test_registry_lists_four_robots():
    assert set(ROBOTS) <= set(robot_names())


@pytest.mark.parametrize("name", URDF_MASS)
def test_total_mass_is_urdf_sum(name):
    assert get_robot(name).total_mass == pytest.approx(URDF_MASS[name], abs=1e-9)


def test_cached_robot_arrays_are_read_only():
    """get_robot hands every caller the same Robot: none of them can change its numbers."""
    robot = get_robot("mini_cheetah")
    assert get_robot("mini_cheetah") is robot
    for arr in (robot.nominal_q, robot.torque_limits, robot.com_offset, robot.lumped_inertia,
                robot.joint_lower, robot.hip_positions, robot.legs[2].trans):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0
    q = robot.nominal_q.copy()  # a copy is the caller's to change
    q[0] = 0.1
    assert robot.nominal_q[0] != 0.1


def test_unknown_robot_is_one_line_error():
    with pytest.raises(QuadretargetError, match="unknown robot 'spot'"):
        get_robot("spot")


def test_conventions_mini_cheetah_is_urdf_a1_flips_hip_knee():
    np.testing.assert_array_equal(get_robot("mini_cheetah").joint_sign, np.ones(12))
    np.testing.assert_array_equal(get_robot("a1").joint_sign[:3], [1, -1, -1])


@pytest.mark.parametrize("name", ROBOTS)
def test_nominal_stance_is_under_the_hips(name):
    r = get_robot(name)
    feet = kinematics.foot_positions(r, r.nominal_q)
    assert np.all(np.abs(feet[:, 0] - r.hip_positions[:, 0]) < 0.08)
    assert np.all(feet[:, 2] < -0.15)
    assert r.nominal_height == pytest.approx(-feet[:, 2].min() + r.foot_radius)


def _pin_feet(robot, q_canonical):
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(robot.urdf_path), pin.JointModelFreeFlyer())
    data = model.createData()
    q = pin.neutral(model)
    for name, angle in zip(robot.joint_names, robot.to_urdf(q_canonical)):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:
            q[j.idx_q : j.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            q[j.idx_q] = angle
    pin.framesForwardKinematics(model, data, q)
    return np.array([data.oMf[model.getFrameId(f)].translation for f in robot.foot_links])


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_matches_pinocchio(name):
    r = get_robot(name)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = _random_q(r, rng)
        np.testing.assert_allclose(kinematics.foot_positions(r, q), _pin_feet(r, q), atol=1e-6)


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_matches_pybullet(name):
    import pybullet as pb

    r = get_robot(name)
    cid = pb.connect(pb.DIRECT)
    try:
        uid = pb.loadURDF(str(r.urdf_path), useFixedBase=True, physicsClientId=cid)
        joints = {pb.getJointInfo(uid, i, physicsClientId=cid)[1].decode(): i
                  for i in range(pb.getNumJoints(uid, physicsClientId=cid))}
        links = {pb.getJointInfo(uid, i, physicsClientId=cid)[12].decode(): i
                 for i in range(pb.getNumJoints(uid, physicsClientId=cid))}
        rng = np.random.default_rng(1)
        for _ in range(5):
            q = _random_q(r, rng)
            for name_j, angle in zip(r.joint_names, r.to_urdf(q)):
                pb.resetJointState(uid, joints[name_j], angle, physicsClientId=cid)
            feet = np.array([pb.getLinkState(uid, links[f], computeForwardKinematics=True,
                                             physicsClientId=cid)[4] for f in r.foot_links])
            np.testing.assert_allclose(kinematics.foot_positions(r, q), feet, atol=1e-6)
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_and_casadi_and_ik(name):
    import casadi as ca

    r = get_robot(name)
    rng = np.random.default_rng(2)
    sym = ca.SX.sym("q", 3)
    for leg in range(4):
        f = ca.Function("fk", [sym], [kinematics.casadi_foot_position(r, leg, sym)])
        q = _random_q(r, rng)[3 * leg : 3 * leg + 3]
        p = kinematics.foot_position(r, leg, q)
        np.testing.assert_allclose(np.array(f(q)).ravel(), p, atol=1e-12)
        jac = kinematics.foot_jacobian(r, leg, q)
        fd = np.stack([(kinematics.foot_position(r, leg, q + e) -
                        kinematics.foot_position(r, leg, q - e)) / 2e-6
                       for e in 1e-6 * np.eye(3)], axis=1)
        np.testing.assert_allclose(jac, fd, atol=1e-7)
        q_ik = kinematics.leg_ik(r, leg, p, q_init=r.nominal_q[3 * leg : 3 * leg + 3])
        np.testing.assert_allclose(kinematics.foot_position(r, leg, q_ik), p, atol=1e-8)


def test_ik_out_of_reach_is_an_error():
    r = get_robot("mini_cheetah")
    with pytest.raises(QuadretargetError, match="out of reach"):
        kinematics.leg_ik(r, 0, np.array([0.19, -0.11, -2.0]))


def test_cli_robots_json(capsys):
    assert main(["robots", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert set(ROBOTS) <= set(rows)
    for row in rows.values():
        for key in ("name", "total_mass", "nominal_height", "hip_positions", "link_lengths",
                    "torque_limits"):
            assert key in row
    assert rows["mini_cheetah"]["total_mass"] == pytest.approx(8.852)


def test_cli_unknown_robot(capsys):
    assert main(["robots", "spot"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown robot" in err


def test_missing_urdf_is_one_line_error(tmp_path):
    desc = tmp_path / "r.yaml"
    desc.write_text("urdf: r.urdf\nfoot_links: [a, b, c, d]\n")
    with pytest.raises(QuadretargetError, match="urdf file not found: .*r.urdf"):
        get_robot(str(desc))
