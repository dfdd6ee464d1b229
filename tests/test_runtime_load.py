"""Load estimation: the mass the stance legs carry, from the vertical momentum balance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.constants import GRAVITY
from quadretarget.control.settings import load_control_settings
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.runtime import loop
from quadretarget.runtime.experiment import run
from quadretarget.runtime.load import LoadEstimator


def _settings(**kw):
    return dataclasses.replace(load_control_settings().load, **kw)


def test_estimate_from_a_simulated_momentum_balance():
    """A body of 12 kg pushed by a commanded force: the estimate is its mass, the scale
    moves toward mass / model mass by ``gain`` per window and stays within its bounds."""
    dt, m_true, model = 0.002, 12.0, 10.0
    est = LoadEstimator(_settings(window=0.1, gain=1.0, max_scale=1.6), model, dt)
    v = 0.0
    for k in range(200):
        f = m_true * GRAVITY + 30.0 * np.sin(0.05 * k)  # N, varying: v changes
        est.update(f, v)
        v += (f / m_true - GRAVITY) * dt
    assert est.mass == pytest.approx(m_true, rel=1e-9)
    assert est.scale == pytest.approx(1.2, rel=1e-9)
    capped = LoadEstimator(_settings(window=0.1, gain=1.0, max_scale=1.1), model, dt)
    for _ in range(200):
        capped.update(m_true * GRAVITY, 0.0)
    assert capped.scale == 1.1
    slow = LoadEstimator(_settings(window=0.1, gain=0.5), model, dt)
    for _ in range(52):  # one window completed, then one tick of the next
        slow.update(m_true * GRAVITY, 0.0)
    assert slow.scale == pytest.approx(1.0 + 0.5 * 0.2)


def test_no_stance_force_gives_no_estimate():
    est = LoadEstimator(_settings(window=0.1), 10.0, 0.002)
    for _ in range(200):
        est.update(0.0, -1.0)
    assert est.scale == 1.0 and np.isnan(est.mass)


@pytest.mark.slow
def test_a_trunk_payload_is_found_and_carried():
    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", speed=0.5, duration=4.0)
    payload = 0.3 * robot.total_mass
    seen = []
    orig = loop.LoadEstimator.update

    def spy(self, f, v):
        seen.append(self)
        return orig(self, f, v)

    loop.LoadEstimator.update = spy
    try:
        log = run(robot, ref, load_control_settings(), duration=3.0, latency=0.003,
                  payload=payload)
    finally:
        loop.LoadEstimator.update = orig
    assert not log.fell, log.fall_reason
    est = seen[-1]
    assert est.mass == pytest.approx(robot.total_mass + payload, rel=0.1)
    assert est.scale == pytest.approx((robot.total_mass + payload) / robot.total_mass, rel=0.1)
