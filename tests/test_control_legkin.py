"""The fast four-leg kernel agrees with quadretarget.robots.kinematics (the plain version)."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.control.legkin import LegKinematics
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_jacobian, foot_position


@pytest.mark.parametrize("name", ["mini_cheetah", "a1", "laikago", "aliengo"])
def test_fast_kinematics_match_the_reference_implementation(name):
    robot = get_robot(name)
    kin = LegKinematics(robot)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = robot.nominal_q + rng.uniform(-0.8, 0.8, 12)
        pos, jac = kin.fk_jac(q)
        for leg in range(4):
            q3 = q[3 * leg : 3 * leg + 3]
            assert np.allclose(pos[leg], foot_position(robot, leg, q3), atol=1e-12)
            assert np.allclose(jac[leg], foot_jacobian(robot, leg, q3), atol=1e-12)
