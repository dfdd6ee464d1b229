"""Metrics math: heading-frame velocities, wrapped yaw, RMS; the tracking plot is written."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.core.log import ClosedLoopLog
from quadretarget.core.metrics import Metrics, heading_velocity
from quadretarget.eval.plots import plot_tracking


def _log(k=200, **over):
    t = np.arange(k) * 0.002
    ref = np.zeros((k, 24))
    ref[:, 5] = 0.25
    base = dict(
        time=t, com=np.zeros((k, 3)) + [0, 0, 0.25], com_vel=np.zeros((k, 3)),
        eul=np.zeros((k, 3)), omega=np.zeros((k, 3)), base_pos=np.zeros((k, 3)),
        q=np.zeros((k, 12)), qd=np.zeros((k, 12)), tau=np.zeros((k, 12)),
        foot_contact=np.ones((k, 4), bool), stance=np.ones((k, 4), bool), ref_state=ref,
        plan_age=np.zeros(k), replan_time=np.array([0.0, 0.022, 0.044]),
        solve_ms=np.array([40.0, 2.0, 4.0]), solve_ok=np.ones(3, bool), fell=False,
        fall_reason="", survived_s=k * 0.002, duration_s=k * 0.002, wall_s=0.2, sim_s=1.7,
    )
    base.update(over)
    return ClosedLoopLog(**base)


def test_heading_velocity():
    v = heading_velocity(np.array([[0.0, 1.0, 0.3]]), np.array([np.pi / 2]))
    assert np.allclose(v, [[1.0, 0.0]])


def test_rms_in_the_heading_frame_and_wrapped_yaw():
    k = 200
    log = _log(k)
    yaw = np.full(k, np.pi - 0.01)
    ref = log.ref_state.copy()
    ref[:, 0] = -np.pi + 0.01  # 0.02 rad apart across the wrap
    ref[:, 9:12] = [-0.5, 0.0, 0.0]  # 0.5 m/s forward along the reference's heading
    eul = np.zeros((k, 3))
    eul[:, 0] = yaw
    vel = np.zeros((k, 3))
    vel[:, 0] = -0.4  # 0.4 m/s forward along the measured heading
    log = dataclasses.replace(log, eul=eul, ref_state=ref, com_vel=vel)
    m = Metrics.from_log(log)
    assert m.rms.yaw == pytest.approx(0.02, abs=1e-9)
    assert m.rms.vx == pytest.approx(0.1, abs=2e-3)
    assert m.rms.z == pytest.approx(0.0)
    assert m.solve_ms.median == pytest.approx(3.0)  # the initial solve reported apart
    assert m.solve_ms.initial == 40.0 and m.solve_ms.max == 4.0
    assert m.realtime_factor == pytest.approx(8.5)


def test_tracking_plot(tmp_path):
    path = tmp_path / "tracking.png"
    plot_tracking(_log(), path, title="test")
    assert path.stat().st_size > 10_000


def test_log_round_trip(tmp_path):
    log = _log(50)
    log.save_npz(str(tmp_path / "log.npz"))
    with np.load(tmp_path / "log.npz") as d:
        assert d["tau"].shape == (50, 12) and bool(d["fell"]) is False
        assert str(d["fall_reason"]) == ""


def test_cost_of_transport_by_hand():
    """|tau qd| = 2 N m x 3 rad/s = 6 W on one joint for 101 ticks of 2 ms (1.212 J); the
    CoM moves 0.5 m/s forward (0.1 m over the 100 intervals); mass 10 kg:
    CoT = 1.212 / (10 x 9.81 x 0.1). A torque above the limit counts as applied (clipped)."""
    from quadretarget.constants import GRAVITY
    from quadretarget.core.metrics import cost_of_transport, joint_work, path_length

    k = 101
    tau = np.zeros((k, 12))
    qd = np.zeros((k, 12))
    tau[:, 4], qd[:, 4] = -2.0, 3.0  # sign does not matter: |tau qd|
    tau[:, 7], qd[:, 7] = 50.0, 0.0  # no velocity, no work
    com = np.zeros((k, 3)) + [0, 0, 0.25]
    com[:, 0] = 0.5 * np.arange(k) * 0.002
    assert joint_work(tau, qd, 0.002) == pytest.approx(1.212)
    assert path_length(com) == pytest.approx(0.1)
    want = 1.212 / (10.0 * GRAVITY * 0.1)
    assert cost_of_transport(1.212, 0.1, 10.0) == pytest.approx(want)
    log = _log(k, tau=tau, qd=qd, com=com, mass_kg=10.0)
    m = Metrics.from_log(log)
    assert m.cot == pytest.approx(want, rel=1e-12)
    assert m.to_json()["cot"] == pytest.approx(want, rel=1e-12)
    # clipped to the simulator's limits: 2 N m above a 1.5 N m limit does 3/4 of the work
    clipped = dataclasses.replace(log, torque_limits=np.full(12, 1.5))
    assert Metrics.from_log(clipped).cot == pytest.approx(0.75 * want, rel=1e-12)
    # standing still or no mass known: not defined
    assert Metrics.from_log(_log(k, tau=tau, qd=qd, mass_kg=10.0)).cot is None
    assert Metrics.from_log(_log(k, tau=tau, qd=qd, com=com)).cot is None
    assert cost_of_transport(1.0, 0.0, 10.0) is None
