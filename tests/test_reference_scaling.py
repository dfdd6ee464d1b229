"""Automatic size adaptation (quadretarget.reference.scaling): bounds over every registry
pair, identity, the reach caps, monotonicity in the target's size, and the paper's hand-set
Laikago pace numbers (x0.5, 0.28 m) against statistics measured from the oracle roll-outs."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from quadretarget.reference.scaling import (
    HEIGHT_BOUNDS,
    SCALE_BOUNDS,
    MotionStats,
    SizeAdaptation,
    _max_extension,
    adapt_size,
    leg_length,
    motion_stats,
)
from quadretarget.robots import get_robot, robot_names
from quadretarget.robots.kinematics import nominal_com_height
from quadretarget.robots.model import LegChain

ROBOTS = ("a1", "laikago", "mini_cheetah", "aliengo")
NUMBERS = ("velocity_scale", "yaw_rate_scale", "height_scale", "max_height", "com_height",
           "froude_number", "froude_number_target", "similarity_velocity_scale",
           "similarity_yaw_rate_scale", "reach_velocity_scale", "reach_yaw_rate_scale",
           "geometric_com_height", "knee_max_height", "stride_target", "max_stride")


def _typical(robot: str) -> MotionStats:
    """A walk the source could do: 1 m/s, 0.25 s stances, 0.5 rad/s, at 0.95 x nominal."""
    return MotionStats(1.0, 0.95 * nominal_com_height(get_robot(robot)), 0.25, 0.5)


def _scaled(name: str, k: float):
    """The registry robot ``name`` with every length times ``k`` (angles, limits kept)."""
    r = get_robot(name)
    legs = tuple(LegChain(rot=c.rot, trans=k * c.trans, axis=c.axis, foot=k * c.foot) for c in r.legs)
    return dataclasses.replace(
        r, name=f"{name}x{k:g}", legs=legs, hip_positions=k * r.hip_positions,
        link_lengths={key: k * v for key, v in r.link_lengths.items()},
        nominal_height=k * r.nominal_height, com_offset=k * r.com_offset,
        base_com=k * r.base_com, foot_radius=k * r.foot_radius,
    )


def _check_bounds(a: SizeAdaptation) -> None:
    for name in NUMBERS:
        assert np.isfinite(getattr(a, name)), name
    z_nom = nominal_com_height(get_robot(a.target))
    assert SCALE_BOUNDS[0] <= a.velocity_scale <= SCALE_BOUNDS[1]
    assert SCALE_BOUNDS[0] <= a.yaw_rate_scale <= SCALE_BOUNDS[1]
    for z in (a.com_height, a.max_height):
        assert HEIGHT_BOUNDS[0] * z_nom - 1e-12 <= z <= HEIGHT_BOUNDS[1] * z_nom + 1e-12
    assert a.com_height <= a.max_height + 1e-12
    assert a.height_scale > 0
    assert isinstance(a.explanation, str) and "\n" not in a.explanation and a.explanation


def test_registry_has_the_four_robots():
    assert set(ROBOTS) <= set(robot_names())


@pytest.mark.parametrize("source,target", list(itertools.product(ROBOTS, ROBOTS)))
def test_every_pair_is_finite_and_within_bounds(source, target):
    _check_bounds(adapt_size(source, target, _typical(source)))


@pytest.mark.parametrize("source,target", [("laikago", "mini_cheetah"), ("mini_cheetah", "aliengo"),
                                           ("a1", "laikago")])
@pytest.mark.parametrize("stats", [MotionStats(6.0, 0.9, 0.6, 9.0), MotionStats(0.0, 0.05, 0.0, 0.0),
                                   MotionStats(-1.0, 0.3, 0.2, -2.0)], ids=["extreme", "still", "negative"])
def test_extreme_statistics_are_clipped_and_said(source, target, stats):
    a = adapt_size(source, target, stats)
    _check_bounds(a)
    if stats.forward_speed == 6.0:
        assert "reach" in a.limits and "clip velocity" in a.limits
        assert a.velocity_scale == SCALE_BOUNDS[0] and "clipped" in a.explanation
    if stats.com_height == 0.05:
        assert "clip height" in a.limits and "clipped up" in a.explanation


@pytest.mark.parametrize("robot", ROBOTS)
def test_identity_gives_one_and_no_cap_below_the_source(robot):
    typical = _typical(robot)
    for stats in (typical, dataclasses.replace(typical, com_height=0.85 * typical.com_height)):
        a = adapt_size(robot, robot, stats)
        assert a.velocity_scale == pytest.approx(1.0, abs=1e-12)
        assert a.yaw_rate_scale == pytest.approx(1.0, abs=1e-12)
        assert a.height_scale == pytest.approx(1.0, abs=1e-6)
        assert a.max_height >= stats.com_height
        assert a.limits == ()
        assert a.froude_number_target == pytest.approx(a.froude_number)


def test_identity_above_the_height_bound_is_capped_and_said():
    # A1's own trot holds its CoM at 0.292 m, 1.17 x the registry's nominal 0.249 m (the A1
    # nominal pose is crouched): above the documented 1.1 bound, so even A1 -> A1 caps it.
    a = adapt_size("a1", "a1", MotionStats(1.23, 0.292, 0.147, 0.10))
    assert a.velocity_scale == pytest.approx(1.0)
    assert "height cap" in a.limits and "capped" in a.explanation
    assert a.max_height == pytest.approx(1.1 * nominal_com_height(get_robot("a1")), rel=1e-6)


def test_reach_cap_binds_for_a_fast_source_and_the_stride_then_fits():
    slow = adapt_size("laikago", "mini_cheetah", MotionStats(1.0, 0.40, 0.33))
    fast = adapt_size("laikago", "mini_cheetah", MotionStats(3.0, 0.40, 0.33))
    assert "reach" not in slow.limits
    assert "reach" in fast.limits and "capped by reach" in fast.explanation
    assert fast.velocity_scale == pytest.approx(fast.reach_velocity_scale)
    assert fast.velocity_scale < fast.similarity_velocity_scale == slow.similarity_velocity_scale
    # the capped stride is reach_margin (0.8) of the largest that fits at the chosen height
    assert fast.stride_target == pytest.approx(0.8 * fast.max_stride, rel=1e-9)
    mc = get_robot("mini_cheetah")
    assert _max_extension(mc, fast.com_height, 0.5 * fast.max_stride) <= 0.95 + 1e-9
    assert _max_extension(mc, fast.com_height, 0.5 * fast.max_stride + 1e-3) > 0.95


def test_yaw_reach_cap_binds_for_a_fast_turn():
    a = adapt_size("laikago", "mini_cheetah", MotionStats(0.0, 0.40, 0.35, 8.0))
    assert "yaw reach" in a.limits and a.yaw_rate_scale == pytest.approx(a.reach_yaw_rate_scale)
    ratio = leg_length(get_robot("laikago")) / leg_length(get_robot("mini_cheetah"))
    assert a.yaw_rate_scale < a.velocity_scale * ratio
    turn = 0.5 * a.yaw_rate_scale * 8.0 * 0.35 / 0.8  # half-stance turn before the margin
    assert _max_extension(get_robot("mini_cheetah"), a.com_height, 0.0, turn) <= 0.95 + 1e-6


@pytest.mark.slow
def test_yaw_rate_scale_follows_the_froude_time_scale():
    a = adapt_size("laikago", "mini_cheetah", MotionStats(1.0, 0.40, 0.33, 0.3))
    ls, lt = leg_length(get_robot("laikago")), leg_length(get_robot("mini_cheetah"))
    assert a.similarity_velocity_scale == pytest.approx(np.sqrt(lt / ls))
    assert a.yaw_rate_scale == pytest.approx(np.sqrt(ls / lt))  # v / L
    g = adapt_size("laikago", "mini_cheetah", MotionStats(1.0, 0.40, 0.33, 0.3), law="geometric")
    assert g.velocity_scale == pytest.approx(lt / ls) and g.yaw_rate_scale == pytest.approx(1.0)


@pytest.mark.slow
def test_a_uniformly_scaled_copy_gets_the_similarity_numbers_exactly():
    stats = MotionStats(1.0, 0.95 * nominal_com_height(get_robot("mini_cheetah")), 0.2, 0.4)
    for k in (0.8, 1.25):
        a = adapt_size("mini_cheetah", _scaled("mini_cheetah", k), stats)
        assert a.velocity_scale == pytest.approx(np.sqrt(k), rel=1e-9)
        assert a.yaw_rate_scale == pytest.approx(1 / np.sqrt(k), rel=1e-9)
        assert a.height_scale == pytest.approx(k, rel=1e-5)
        assert a.froude_number_target == pytest.approx(a.froude_number, rel=1e-9)


@pytest.mark.parametrize("speed", [1.06, 3.0], ids=["pace", "fast"])
@pytest.mark.slow
def test_monotonic_in_the_target_leg_length(speed):
    stats = MotionStats(speed, 0.40, 0.34, 0.3)
    runs = [adapt_size("laikago", _scaled("mini_cheetah", k), stats) for k in (0.7, 0.85, 1.0, 1.2, 1.4)]
    for name in ("velocity_scale", "similarity_velocity_scale", "reach_velocity_scale", "max_height",
                 "com_height", "max_stride"):
        values = [getattr(a, name) for a in runs]
        assert all(b >= a - 1e-9 for a, b in zip(values, values[1:])), (name, values)
    assert [a.leg_length_target for a in runs] == sorted(a.leg_length_target for a in runs)
    if speed == 3.0:
        assert all("reach" in a.limits for a in runs)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="finite"):
        MotionStats(float("nan"), 0.3, 0.2)
    with pytest.raises(ValueError, match="com_height"):
        MotionStats(1.0, 0.0, 0.2)
    with pytest.raises(ValueError, match="law"):
        adapt_size("a1", "mini_cheetah", _typical("a1"), law="isometric")
    with pytest.raises(ValueError, match="reach_margin"):
        adapt_size("a1", "mini_cheetah", _typical("a1"), reach_margin=1.5)


@pytest.mark.slow
def test_pure_and_deterministic():
    stats = _typical("laikago")
    a, b = adapt_size("laikago", "mini_cheetah", stats), adapt_size("laikago", "mini_cheetah", stats)
    assert a == b
    assert a.as_options() == {"velocity_scale": a.velocity_scale, "height_scale": a.height_scale,
                              "max_height": a.max_height}
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.velocity_scale = 0.5  # type: ignore[misc]


def test_motion_stats_of_a_synthetic_walk():
    t = np.arange(301) * 0.01
    yaw = 0.2 * t
    com = np.zeros((301, 3))
    com[:, 2] = 0.3 + 0.01 * np.sin(20 * t)
    vel = np.zeros((301, 3))
    vel[:, 0], vel[:, 1] = 0.8 * np.cos(yaw), 0.8 * np.sin(yaw)
    contacts = np.zeros((301, 4), bool)
    for k0 in range(5, 290, 40):  # 20-sample (0.2 s) stances, the first and last whole
        contacts[k0 : k0 + 20] = True
    contacts[:3, 0] = True  # a stance cut by the start: not counted
    s = motion_stats(t, com, yaw, contacts, vel)
    assert s.forward_speed == pytest.approx(0.8)
    assert s.yaw_rate == pytest.approx(0.2)
    assert s.stance_duration == pytest.approx(0.2)
    assert s.com_height == pytest.approx(com[:, 2].mean())
    with pytest.raises(ValueError, match="contacts"):
        motion_stats(t, com, yaw, contacts[:, :3])


# -- the paper's numbers, with statistics measured from the oracle roll-outs ------------------------


def _oracle_stats(shared_dir, case: str, robot: str) -> MotionStats:
    """Statistics of an oracle roll-out after the 0.25 s warm-up: forward speed along the
    heading from the world velocity, CoM height = base height + the registry's CoM offset
    (body level), stance from the 30 Hz toe contacts debounced as in the paper (window 5,
    threshold 0.5), yaw rate from the heading's net change."""
    d = np.load(shared_dir / "data" / "oracle" / f"{case}.npz")
    t = d["time"]
    i0 = int(np.searchsorted(t, 0.25 - 1e-9))
    com = d["base_pos"][i0:].copy()
    com[:, 2] += get_robot(robot).com_offset[2]
    raw = d["contacts"][i0:].astype(float)
    deb = np.array([raw[k : k + 5].mean(axis=0) > 0.5 for k in range(len(raw))])
    return motion_stats(t[i0:], com, d["rpy"][i0:, 2], deb, d["lin_vel_world"][i0:])


@pytest.mark.shared
@pytest.mark.slow
def test_laikago_pace_to_mini_cheetah_against_the_paper(shared_dir):
    stats = _oracle_stats(shared_dir, "laikago_dog_pace", "laikago")
    # what the roll-out is (facts: 1.07 m/s, base 0.444 m, pace period 0.63 s)
    assert stats.forward_speed == pytest.approx(1.06, abs=0.02)
    assert stats.com_height == pytest.approx(0.402, abs=0.005)
    assert stats.stance_duration == pytest.approx(0.34, abs=0.03)
    a = adapt_size("laikago", "mini_cheetah", stats)
    print(a.explanation)
    # height: the paper truncates at 0.28 m; the leg-extension similarity and the cap land there
    assert a.max_height == pytest.approx(0.28, abs=0.005)
    assert a.com_height == pytest.approx(0.28, abs=0.005)
    # velocity: the paper's x0.5 is below dynamic similarity (x0.88), which the Mini
    # Cheetah's reach allows (up to ~x0.93 at the 0.8 margin)
    assert a.velocity_scale == pytest.approx(np.sqrt(0.389 / 0.50405), abs=0.01)
    assert "reach" not in a.limits and 0.5 < a.velocity_scale < a.reach_velocity_scale < 1.0
    g = adapt_size("laikago", "mini_cheetah", stats, law="geometric")
    assert 0.5 < g.velocity_scale == pytest.approx(0.77, abs=0.01)


@pytest.mark.shared
@pytest.mark.parametrize("case", ["a1_trot02", "a1_left_turn_01"])
def test_a1_to_mini_cheetah_is_near_one(shared_dir, case):
    stats = _oracle_stats(shared_dir, case, "a1")
    a = adapt_size("a1", "mini_cheetah", stats)
    print(case, a.explanation)
    assert a.velocity_scale == pytest.approx(1.0, abs=0.03)  # the paper: 1
    assert a.yaw_rate_scale == pytest.approx(1.0, abs=0.03)
    assert a.limits == ()
    assert 0.25 < a.com_height <= a.max_height


@pytest.mark.shared
def test_mini_cheetah_trot_identity_from_the_oracle(shared_dir):
    stats = _oracle_stats(shared_dir, "mc_trot_02", "mini_cheetah")
    a = adapt_size("mini_cheetah", "mini_cheetah", stats)
    assert a.velocity_scale == pytest.approx(1.0) and a.height_scale == pytest.approx(1.0, abs=1e-6)
    assert a.max_height >= stats.com_height and a.limits == ()
