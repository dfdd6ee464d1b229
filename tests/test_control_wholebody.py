"""Whole-body CoM, its velocity, leg gravity and the articulated inertia of the MPC's body,
checked against the registry, finite differences and MuJoCo's own dynamics."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from quadretarget.control.wholebody import WholeBody
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.robots.inertia import articulated_inertia
from quadretarget.sim import make_simulator
from quadretarget.spatial import rot_from_quat


@pytest.fixture(scope="module")
def robot():
    return get_robot("mini_cheetah")


def _pose(rng):
    quat = rng.normal(size=4)
    return rot_from_quat(quat / np.linalg.norm(quat))


def test_com_at_nominal_is_the_registry_offset(robot):
    body = WholeBody(robot)
    R = _pose(np.random.default_rng(0))
    base = np.array([0.3, -0.2, 0.4])
    com, vel = body.com(base, R, np.zeros(3), np.zeros(3), robot.nominal_q, np.zeros(12))
    assert np.allclose(com, base + R @ robot.com_offset, atol=1e-9)
    assert np.allclose(vel, 0.0)


def test_com_velocity_is_the_derivative_of_com(robot):
    body = WholeBody(robot)
    rng = np.random.default_rng(1)
    R = _pose(rng)
    base, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    q = robot.nominal_q + 0.3 * rng.normal(size=12)
    qd = rng.normal(size=12)
    _, vel = body.com(base, R, v, w, q, qd)
    h = 1e-6
    wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    Rh = R @ (np.eye(3) + h * wx)  # body-frame omega
    u, _, vt = np.linalg.svd(Rh)
    c1, _ = body.com(base + h * v, u @ vt, v, w, q + h * qd, qd)
    c0, _ = body.com(base, R, v, w, q, qd)
    assert np.allclose((c1 - c0) / h, vel, atol=1e-5)


def test_leg_gravity_holds_a_leg_in_the_air(robot):
    """Gravity torques = the static torques of the legs alone: zero for a leg along g."""
    body = WholeBody(robot)
    q = robot.nominal_q.copy()
    g = body.leg_gravity(np.eye(3), q)
    assert np.all(np.isfinite(g)) and np.abs(g).max() > 0.1
    q_down = np.zeros(12)  # legs straight down: knee torque ~ 0 (centroids on the axis line)
    assert np.abs(body.leg_gravity(np.eye(3), q_down)[2::3]).max() < 0.05


@pytest.mark.parametrize("rotors", [False, True])
def test_articulated_inertia_is_what_mujoco_rotates_with(robot, rotors):
    """A pure moment on the free-floating base, joints free (no dry friction, zero torque,
    armature as asked): MuJoCo's angular acceleration is I_art^-1 M, not lumped^-1 M."""
    inertia = articulated_inertia(robot, rotors=rotors)
    assert np.allclose(inertia, inertia.T) and np.all(np.linalg.eigvalsh(inertia) > 0)
    # the legs are not welded to the body: smaller than the composite inertia
    assert np.all(np.linalg.eigvalsh(robot.lumped_inertia - inertia) > -1e-9)
    sim = make_simulator("mujoco", robot, control_dt=0.002)
    try:
        m, d = sim.model, sim.data
        m.opt.gravity[:] = 0.0
        m.dof_frictionloss[:] = 0.0
        if not rotors:
            m.dof_armature[:] = 0.0
        sim.reset(np.array([0.0, 0.0, 1.0]), np.zeros(3), robot.nominal_q)
        base = m.jnt_bodyid[0]
        for moment in 0.1 * np.eye(3):
            d.qvel[:] = 0.0
            d.xfrc_applied[:] = 0.0
            d.xfrc_applied[base, 3:6] = moment
            mujoco.mj_forward(m, d)
            expected = np.linalg.solve(inertia, moment)
            assert np.allclose(d.qacc[3:6], expected, rtol=0.01, atol=2e-3 * np.abs(expected).max())
    finally:
        sim.close()


def test_mpc_model_uses_the_articulated_inertia(robot):
    from quadretarget.mpc import HKDMPC, load_mpc_settings

    ref = make_gait(robot, "trot", speed=0.3, duration=1.0)
    mpc = HKDMPC(robot, ref)
    assert np.allclose(mpc.model_robot.lumped_inertia, articulated_inertia(robot))
    assert mpc.model_robot.total_mass == robot.total_mass
    assert np.allclose(mpc.model_robot.com_offset, robot.com_offset)
    composite = dataclasses.replace(load_mpc_settings(), body_inertia="composite")
    assert HKDMPC(robot, ref, composite).model_robot is robot


def test_leg_mass_is_the_joint_block_of_the_mass_matrix(robot):
    """Per leg: symmetric positive definite, and qd^T M qd equals twice the kinetic energy
    of that leg alone moving, base at rest (Pinocchio's full mass matrix + armature)."""
    import pinocchio as pin

    body = WholeBody(robot)
    q = np.asarray(robot.nominal_q, dtype=float) + 0.1
    mass = body.leg_mass(q)
    full = pin.crba(body.model, body.data, body.configuration(np.eye(3), q))
    full = np.triu(full) + np.triu(full, 1).T
    rng = np.random.default_rng(0)
    for leg in range(4):
        m = mass[leg]
        assert np.allclose(m, m.T) and np.all(np.linalg.eigvalsh(m) > 0)
        qd = np.zeros(12)
        qd[3 * leg : 3 * leg + 3] = rng.normal(size=3)
        v = np.zeros(body.model.nv)
        v[body.iv] = body.sign * qd
        e_full = v @ full @ v + qd @ (np.asarray(robot.armature) * qd)
        e_leg = qd[3 * leg : 3 * leg + 3] @ m @ qd[3 * leg : 3 * leg + 3]
        assert e_leg == pytest.approx(e_full, rel=1e-9)
