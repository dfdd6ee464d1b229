"""The whole-body kernels (numba, per tick) equal Pinocchio's own algorithms to 1e-12 on
random configurations: the CoM and its velocity (``centerOfMass``), the legs' gravity
torques (``computeGeneralizedGravity``) and the legs' mass blocks (``crba``)."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.control.wholebody import WholeBody
from quadretarget.robots import get_robot
from quadretarget.spatial import rot_from_quat

ROBOTS = ["mini_cheetah", "a1", "laikago", "aliengo"]


def _random(robot, rng):
    quat = rng.normal(size=4)
    R = rot_from_quat(quat / np.linalg.norm(quat))
    q = robot.nominal_q + rng.uniform(-0.8, 0.8, 12)
    return R, q, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), rng.normal(size=12)


@pytest.mark.parametrize("name", ROBOTS)
def test_kernels_match_pinocchio(name):
    robot = get_robot(name)
    body = WholeBody(robot)
    pin = body._pin
    m, d = body.model, body.data
    rng = np.random.default_rng(11)
    for _ in range(20):
        R, q12, base, vel, omega, qd12 = _random(robot, rng)
        q = body.configuration(R, q12, base)
        # CoM and its velocity, world
        v = np.zeros(m.nv)
        v[0:3] = R.T @ vel
        v[3:6] = omega
        v[body.iv] = body.sign * qd12
        pin.centerOfMass(m, d, q, v)
        com, vcom = body.com(base, R, vel, omega, q12, qd12)
        assert np.allclose(com, d.com[0], rtol=0, atol=1e-12)
        assert np.allclose(vcom, d.vcom[0], rtol=0, atol=1e-12)
        # the legs' gravity torques, project convention
        g = pin.computeGeneralizedGravity(m, d, q)
        assert np.allclose(body.leg_gravity(R, q12), body.sign * g[body.iv], rtol=0, atol=1e-12)
        # the legs' mass blocks, project convention, armature on the diagonal
        full = pin.crba(m, d, q)
        full = np.triu(full) + np.triu(full, 1).T
        mass = body.leg_mass(q12)
        for leg in range(4):
            iv = body.iv[3 * leg : 3 * leg + 3]
            sg = body.sign[3 * leg : 3 * leg + 3]
            want = sg[:, None] * full[np.ix_(iv, iv)] * sg[None, :] + np.diag(
                body.armature[3 * leg : 3 * leg + 3])
            assert np.allclose(mass[leg], want, rtol=0, atol=1e-12)
