"""Swing curve math, the schedule's swing windows, the fall detector, the control preset."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from quadretarget.config import preset_path, read_yaml
from quadretarget.control.settings import load_control_settings
from quadretarget.control.swing import swing_point, swing_state
from quadretarget.errors import QuadretargetError

P0 = np.array([0.1, -0.1, 0.015])
P1 = np.array([0.25, -0.05, 0.015])


def test_swing_endpoints_and_apex():
    T, h = 0.2, 0.07
    p, v = swing_point(P0, P1, h, T, 0.0)
    assert np.allclose(p, P0) and np.allclose(v, 0.0)
    p, v = swing_point(P0, P1, h, T, T)
    assert np.allclose(p, P1) and np.allclose(v, 0.0)
    p, v = swing_point(P0, P1, h, T, T / 2)
    assert p[2] == pytest.approx(P0[2] + h)
    assert v[2] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(p[:2], (P0[:2] + P1[:2]) / 2)  # the cubic is symmetric about s = 1/2


def test_swing_velocity_is_the_derivative():
    T, h, eps = 0.25, 0.06, 1e-6
    for t in np.linspace(0.01, T - 0.01, 17):
        p_plus, _ = swing_point(P0, P1, h, T, t + eps)
        p_minus, _ = swing_point(P0, P1, h, T, t - eps)
        _, v = swing_point(P0, P1, h, T, t)
        assert np.allclose((p_plus - p_minus) / (2 * eps), v, atol=1e-6)


def test_swing_acceleration_is_the_derivative_of_velocity():
    T, h, eps = 0.2, 0.07, 1e-6
    for t in np.linspace(0.005, T - 0.005, 23):
        if abs(t - T / 2) < 2 * eps:
            continue
        _, v_plus, _ = swing_state(P0, P1, h, T, t + eps)
        _, v_minus, _ = swing_state(P0, P1, h, T, t - eps)
        _, _, a = swing_state(P0, P1, h, T, t)
        assert np.allclose((v_plus - v_minus) / (2 * eps), a, atol=1e-4)
    assert np.allclose(swing_state(P0, P1, h, T, T + 0.1)[2], 0.0)


def test_swing_clips_outside_the_window():
    p, v = swing_point(P0, P1, 0.07, 0.2, 0.5)
    assert np.allclose(p, P1) and np.allclose(v, 0.0)
    with pytest.raises(ValueError):
        swing_point(P0, P1, 0.07, 0.0, 0.1)


def test_default_preset_matches_the_facts():
    s = load_control_settings("control_default")
    # frozen and compared by value: a second load is equal, a changed field is not
    assert load_control_settings("control_default") == s
    assert dataclasses.replace(s, control_dt=0.001) != s
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.control_dt = 0.001
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.swing.height = 0.1
    assert s.control_dt == 0.002 and s.replan_ticks == 11
    # x, y stiffness as in the facts; z 100 -> 400 N/m (feet landed 24 ms late)
    assert s.swing.kp[:2] == (700.0, 700.0) and s.swing.kd == (7.0, 7.0, 7.0)
    assert s.stand.kp == (100.0, 50.0, 50.0)
    # departures from the facts, each measured on the three retargeted policies (issue 6):
    # a lower swing (facts 0.06-0.08 m), no foothold averaging (facts 40 ms), a stiffer
    # stance damping (facts 7 N s/m); with the facts' values the A1 left turn's lateral
    # velocity RMS was 0.17 m/s, with these 0.14
    assert s.swing.height == 0.04 and s.swing.foothold_window == 0.002
    assert s.stance.kd == (15.0, 15.0, 15.0)


def test_preset_rejects_unknown_and_bad_values(tmp_path):
    data = read_yaml(preset_path("control_default"))
    bad = tmp_path / "control_bad.yaml"
    data["swing"]["hieght"] = 0.07
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(QuadretargetError, match="hieght"):
        load_control_settings(str(bad))
    del data["swing"]["hieght"]
    data["swing"]["kp"] = [1, 2]
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(QuadretargetError, match="3 numbers"):
        load_control_settings(str(bad))
