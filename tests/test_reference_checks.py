"""The reference checks (quadretarget.reference.checks): the support-polygon geometry, and
what they find on a roll-out reference, on the authors' CSV and on a broken reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.reference.checks import check_reference, leg_extension, outside_distance
from quadretarget.robots import get_robot


def test_outside_distance_of_the_origin():
    square = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    assert outside_distance(square) == 0.0
    assert outside_distance(square + [2.0, 0.0]) == pytest.approx(1.0)  # edge x = 1
    assert outside_distance(square + [2.0, 2.0]) == pytest.approx(np.sqrt(2.0))  # a corner
    tri = np.array([[0.5, 0.0], [2.0, 1.0], [2.0, -1.0]])
    assert outside_distance(tri) == pytest.approx(0.5)
    assert outside_distance(np.array([[0.5, 0.5], [0.1, 0.1], [-0.3, -0.3]])) == pytest.approx(0.0)
    assert outside_distance(np.array([[1.0, 1.0], [1.0, 2.0], [1.0, 3.0]])) == pytest.approx(np.sqrt(2.0))


def test_leg_extension_at_the_nominal_pose_and_out_of_reach():
    from quadretarget.robots.kinematics import foot_position

    mc = get_robot("mini_cheetah")
    q = mc.nominal_q[:3]
    e = leg_extension(mc, 0, foot_position(mc, 0, q))
    l1, l2 = mc.link_lengths["thigh"], mc.link_lengths["calf"]
    want = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(q[2])) / (l1 + l2)
    assert e == pytest.approx(want, abs=1e-9) and 0.3 < e < 1.0
    assert leg_extension(mc, 0, np.array([0.0, 0.0, -2.0])) is None  # 2 m below the hip


def test_checks_on_references(shared_dir, trot_npz):
    from quadretarget.reference.loading import load_reference

    mc = get_robot("mini_cheetah")
    csv = load_reference(shared_dir / "data/references/hkd_csv/trot_a1")
    c = check_reference(csv, mc, 0.022)
    assert c.ok and c.phases_below_min == 0 and c.out_of_reach == 0
    assert c.support_nodes > 0 and c.outside_support == 0  # its stands are statically stable
    assert 0.5 < c.max_extension <= 1.0
    assert all(s is not None and s >= 0.022 for s in c.shortest_swing_s)
    d = c.as_dict()
    assert d["ok"] is True and len(d["shortest_swing_s"]) == 4
    # a reference that asks the impossible is flagged: feet 1 m out, a phase of one node
    bad = load_reference(trot_npz)
    foot = bad.foot_rel.copy()
    foot[:, 0, 0] += 1.0
    b = check_reference(dataclasses.replace(bad, foot_rel=foot), mc, 0.022)
    assert b.out_of_reach > 0 and not b.ok
    assert check_reference(bad, mc, 10 * 0.5).phases_below_min > 0  # a 5 s minimum phase
    with pytest.raises(QuadretargetError, match="reference is for"):
        check_reference(bad, get_robot("a1"), 0.022)
