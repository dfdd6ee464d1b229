"""The static force reference: weight carried, moments balanced, closest to equal."""

import numpy as np
import pytest

from quadretarget.mpc.forces import GRAVITY, static_vertical_forces

FEET = np.array([[0.18, -0.12, -0.25], [0.18, 0.10, -0.25], [-0.20, -0.12, -0.25],
                 [-0.20, 0.10, -0.25]])


def test_four_feet_balance_moments_about_the_com():
    f = static_vertical_forces(FEET[None], np.ones((1, 4), bool), 9.0)[0]
    assert f.sum() == pytest.approx(9.0 * GRAVITY)
    np.testing.assert_allclose(FEET[:, :2].T @ f, 0.0, atol=1e-3)
    assert np.all(f > 0)
    # the CoM nearer the left feet: they carry more
    assert f[1] > f[0] and f[3] > f[2]


def test_symmetric_footprint_gives_equal_split():
    feet = FEET.copy()
    feet[:, 1] = [-0.11, 0.11, -0.11, 0.11]
    feet[:, 0] = [0.19, 0.19, -0.19, -0.19]
    f = static_vertical_forces(feet[None], np.ones((1, 4), bool), 8.0)[0]
    np.testing.assert_allclose(f, 8.0 * GRAVITY / 4)


def test_two_feet_and_swing_legs_and_no_stance():
    contact = np.array([[1, 0, 0, 1], [0, 0, 0, 0]], bool)
    f = static_vertical_forces(np.stack([FEET, FEET]), contact, 9.0)
    assert f[0, 1] == 0 and f[0, 2] == 0
    np.testing.assert_allclose(f[0], [9.0 * GRAVITY / 2, 0, 0, 9.0 * GRAVITY / 2])
    np.testing.assert_array_equal(f[1], 0.0)
    # a single foot carries all
    one = static_vertical_forces(FEET[None], np.array([[0, 1, 0, 0]], bool), 9.0)[0]
    np.testing.assert_allclose(one, [0, 9.0 * GRAVITY, 0, 0])


def test_acceleration_forces_carry_the_reference_acceleration_on_the_stance_feet():
    """m a_xy of the reference velocity (forward differences, last node repeated), split
    equally over the stance feet; swing feet and rows without stance carry nothing."""
    from quadretarget.mpc.forces import acceleration_forces

    dt = 0.011
    t = np.arange(6) * dt
    vel = np.stack([0.5 + 2.0 * t, np.sin(t), 0.3 * t], axis=1)
    contact = np.array([[1, 1, 1, 1], [1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 0, 0],
                        [1, 1, 1, 0], [1, 1, 1, 0]], bool)
    f = acceleration_forces(vel, dt, contact, 9.0)
    assert f.shape == (6, 4, 2)
    acc = np.diff(vel[:, :2], axis=0) / dt
    acc = np.vstack([acc, acc[-1]])
    want = np.where(contact.any(axis=1)[:, None], 9.0 * acc, 0.0)
    np.testing.assert_allclose(f.sum(axis=1), want, rtol=1e-12, atol=1e-12)
    assert np.all(f[~contact] == 0.0)
    np.testing.assert_allclose(f[1, 0], f[1, 3])  # equal split
