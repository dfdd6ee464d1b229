"""The controller keeps the legs apart: the swing shank's clearance (control.swing), the
MPC's landing and lifting legs (mpc._horizon.fill_leg_gap), the reference's legs kept
apart (reference.apart) and its stance-foot slips (reference.slip), the switches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.control.settings import load_control_settings
from quadretarget.control.swing import keep_clear, segment_distance
from quadretarget.core.state import LEGS_0
from quadretarget.hkd import layout as L
from quadretarget.mpc._horizon import fill_leg_gap
from quadretarget.reference.slip import detect_slips, limit_slip_yaw, slipping, turn_velocity


def _brute_distance(p1, q1, p2, q2, n=401):
    s = np.linspace(0, 1, n)
    a = p1 + s[:, None] * (q1 - p1)
    b = p2 + s[:, None] * (q2 - p2)
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=2)))


def test_segment_distance_matches_sampling():
    rng = np.random.default_rng(0)
    for _ in range(40):
        p1, q1, p2, q2 = rng.normal(0, 0.1, (4, 3))
        got = segment_distance(p1, q1, p2, q2)
        assert got == pytest.approx(_brute_distance(p1, q1, p2, q2), abs=2e-3)
        assert got <= _brute_distance(p1, q1, p2, q2) + 1e-12
    # parallel and degenerate segments
    a, b = np.zeros(3), np.array([0.1, 0.0, 0.0])
    assert segment_distance(a, b, a + [0, 0.05, 0], b + [0, 0.05, 0]) == pytest.approx(0.05)
    assert segment_distance(a, a, b, b) == pytest.approx(0.1)


def _shank(x, y, z_foot=0.015):
    """A front shank: knee 0.13 m behind and 0.125 m above the foot at (x, y)."""
    return np.array([x - 0.13, y, z_foot + 0.125]), np.array([x, y, z_foot])


def test_keep_clear_pushes_a_swing_foot_out_of_the_other_shank():
    clearance = 0.044
    other_knee, other_foot = _shank(0.2, -0.02)
    own_knee = np.array([0.05, 0.11, 0.14])
    out = np.array([0.0, 1.0, 0.0])  # a left leg goes left
    pos = np.array([0.15, -0.01, 0.04])  # beside the other shank, across its line
    vel, acc = np.array([0.5, -0.3, 0.0]), np.array([0.0, -2.0, 0.0])
    before = segment_distance(own_knee, pos, other_knee, other_foot)
    assert before < clearance
    push = keep_clear(out, own_knee, other_knee, other_foot, clearance, 1.0, pos, vel, acc)
    assert push > 0
    assert segment_distance(own_knee, pos, other_knee, other_foot) == pytest.approx(clearance, abs=1e-4)
    assert vel[1] == 0.0 and acc[1] == 0.0 and vel[0] == 0.5  # inward parts dropped
    # clear already: nothing moves; at lift-off (phase 0) the push has not come in yet
    far = np.array([0.15, 0.2, 0.04])
    assert keep_clear(out, own_knee, other_knee, other_foot, clearance, 1.0, far.copy(),
                      vel, acc) == 0.0
    start = np.array([0.15, -0.01, 0.04])
    assert keep_clear(out, own_knee, other_knee, other_foot, clearance, 0.0, start, vel, acc) == 0.0
    assert start[1] == -0.01


def test_keep_clear_lets_a_foot_pass_well_ahead():
    """A foot 0.2 m ahead of the other leg's foot, its shank parallel above, passes."""
    other_knee, other_foot = _shank(0.0, 0.0)
    own_knee, own_foot = _shank(0.2, -0.005)
    out = np.array([0.0, 1.0, 0.0])
    assert keep_clear(out, own_knee, other_knee, other_foot, 0.044, 1.0, own_foot,
                      np.zeros(3), np.zeros(3)) == 0.0


def _horizon(flags: list[tuple[int, ...]]):
    from quadretarget.core.schedule import ContactSchedule

    n = len(flags) - 1
    dt = 0.011
    t = np.arange(len(flags)) * dt + 0.5 * dt
    sched = ContactSchedule.from_samples(t - 0.5 * dt, np.array(flags, dtype=bool))
    return n, dt, sched


def test_fill_leg_gap_marks_landings_and_lifting_legs():
    # FR stands, lifts at node 2 and lands at node 8; FL swings and lands at node 4
    flags = ([(1, 0, 1, 1)] * 2 + [(0, 0, 1, 1)] * 2 + [(0, 1, 1, 1)] * 4 + [(1, 1, 1, 1)] * 5)
    n, dt, sched = _horizon(flags)
    cflags = np.array(flags, dtype=bool)
    par = np.zeros((n + 1, L.NP))
    x0 = np.zeros(24)
    x0[LEGS_0:LEGS_0 + 3] = (0.2, -0.1, 0.015)  # FR's foothold
    feet = np.full((4, 3), 9.0)  # measured feet: not used for a leg standing at node 0
    xr = np.zeros((n + 1, 24))
    end = np.ascontiguousarray(sched.end, dtype=float)
    contacts = np.ascontiguousarray(sched.contacts, dtype=np.bool_)
    fill_leg_gap(0.0, dt, end, contacts, cflags, x0, feet, xr, 0.45, par)
    td = par[:, L.P_TD] > 0.5
    assert np.flatnonzero(td[:, 1]).tolist() == [4]  # FL lands at node 4
    assert np.flatnonzero(td[:, 0]).tolist() == [8]  # FR lands at node 8
    assert not td[:, 2:].any()
    on = par[:, L.P_LIFT_ON] > 0.5
    # FR lifts at node 2 for 6 nodes: over the first 45 % of its swing its last foothold
    # stands in for it
    assert np.flatnonzero(on[:, 0]).tolist() == [2, 3, 4]
    np.testing.assert_allclose(par[2, L.P_LIFT][:2], (0.2, -0.1))
    assert not on[:, 1:].any()  # FL swings from before the horizon... from the schedule's start


def test_leg_avoidance_switch_turns_the_mpc_constraint_off():
    from quadretarget.eval.commands import settings_with_self_collision
    from quadretarget.runtime.experiment import mpc_settings

    base = load_control_settings()
    assert base.self_collision and base.leg_avoidance.enabled
    assert mpc_settings(base).constraints.leg_gap.enabled
    off = settings_with_self_collision(base, "off")
    assert not off.self_collision and not off.leg_avoidance.enabled
    assert not mpc_settings(off).constraints.leg_gap.enabled
    on = settings_with_self_collision(off, "on")
    assert on.self_collision and on.leg_avoidance.enabled
    assert settings_with_self_collision(base, None) is base
    sim_only = dataclasses.replace(base, leg_avoidance=dataclasses.replace(
        base.leg_avoidance, enabled=False))
    assert sim_only.self_collision and not mpc_settings(sim_only).constraints.leg_gap.enabled


def test_reference_options_follow_the_switch():
    from quadretarget.eval.commands import reference_options_for, settings_with_self_collision
    from quadretarget.reference.from_rollout import reference_options

    opts = reference_options()
    assert opts.leg_gap is not None and opts.slip_speed is not None
    on = reference_options_for(load_control_settings(), opts)
    assert on is opts
    off = reference_options_for(settings_with_self_collision(load_control_settings(), "off"),
                                opts)
    assert off.leg_gap is None and off.slip_yaw_rate is None and off.slip_speed == opts.slip_speed


def test_detect_slips_finds_a_sliding_stance_foot():
    dt = 1 / 30
    t = np.arange(60) * dt
    toe = np.zeros((60, 4, 3))
    contact = np.ones((60, 4), dtype=bool)
    contact[20:25, 1] = False  # FL's swing: its toe moves, no slip
    toe[20:25, 1, 0] = np.linspace(0, 0.1, 5)
    toe[25:, 1, 0] = 0.1
    # HR slides 0.6 m/s for 6 steps in stance
    toe[30:36, 2, 1] = 0.6 * dt * np.arange(1, 7)
    toe[36:, 2, 1] = 0.6 * dt * 6
    slips = detect_slips(t, toe, contact, 0.4)
    assert [s.leg for s in slips] == [2]
    s = slips[0]
    assert s.start == pytest.approx(t[30] - dt / 2) and s.end == pytest.approx(t[34] + dt / 2)
    assert s.peak_speed == pytest.approx(0.6, rel=0.1)
    assert s.distance == pytest.approx(0.6 * dt * 6, rel=0.25)
    assert s.to_json()["leg"] == "HR"
    assert detect_slips(t, toe, contact, 1.0) == []
    assert slipping(slips, np.array([t[32], t[50]])).tolist() == [True, False]


def test_limit_slip_yaw_holds_the_rate_and_makes_it_up():
    dt = 0.011
    n = 400
    rate = np.where((np.arange(n) > 50) & (np.arange(n) < 90), -2.0, 0.0)
    yaw = np.concatenate([[0.0], np.cumsum(rate[:-1] * dt)])
    slip = np.zeros(n, dtype=bool)
    slip[50:95] = True
    out = limit_slip_yaw(yaw, slip, dt, 1.0)
    r = np.diff(out) / dt
    assert np.all(np.abs(r) <= 1.0 + 1e-9)
    assert out[-1] == pytest.approx(yaw[-1], abs=1e-9)  # the whole turn is made up
    assert np.array_equal(out[:50], yaw[:50])
    assert np.array_equal(limit_slip_yaw(yaw, np.zeros(n, dtype=bool), dt, 1.0), yaw)
    v = np.tile([1.0, 0.0, 0.2], (n, 1))
    turned = turn_velocity(v, yaw, out)
    np.testing.assert_allclose(np.linalg.norm(turned[:, :2], axis=1), 1.0)
    np.testing.assert_allclose(turned[:, 2], 0.2)


def test_pace_sways_over_its_support_line():
    """The built-in pace's CoM swings toward the side whose feet stand, back to the middle
    at each switch (an inverted pendulum on that support line); the trot has no sway; with
    sway=False the pace goes straight (--self-collision off)."""
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    robot = get_robot("mini_cheetah")
    pace = make_gait(robot, "pace", speed=0.5, duration=4.0)
    straight = make_gait(robot, "pace", speed=0.5, duration=4.0, sway=False)
    trot = make_gait(robot, "trot", speed=0.5, duration=4.0)
    assert np.abs(straight.vel[:, 1]).max() < 1e-12 and np.abs(trot.vel[:, 1]).max() < 1e-12
    late = pace.time > 2.0  # after the speed ramp
    dy = pace.pos[late, 1] - straight.pos[late, 1]
    right = pace.contact[late, 0] & pace.contact[late, 2] & ~pace.contact[late, 1]
    left = pace.contact[late, 1] & pace.contact[late, 3] & ~pace.contact[late, 0]
    assert dy[right].max() <= 1e-12 < -dy[right].min()  # towards the right feet
    assert dy[left].min() >= -1e-12 and dy[left].max() > 0.01
    assert np.abs(dy).max() < 0.03  # centimetres: the feet stay where they stand
    np.testing.assert_allclose(np.gradient(pace.pos[:, 1], pace.dt)[late],
                               pace.vel[late, 1], atol=0.05)
