"""The balanced lead-in (reference.balance): a gait started from a stand gets the sway its
supports need (the cart-table ZMP on each phase's support), and joins the reference after."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.constants import GRAVITY
from quadretarget.reference.balance import WEIGHT_SHIFT, balance_lead_in, project_support
from quadretarget.reference.gait import make_gait
from quadretarget.reference.leadout import add_lead_in, starts_in_stand
from quadretarget.robots import get_robot


@pytest.fixture(scope="module")
def robot():
    return get_robot("mini_cheetah")


def _zmp_outside(ref, k1: int) -> np.ndarray:
    """Per node 1..k1-2 the distance (m) of the cart-table ZMP from its support (0 inside;
    flights and nodes without stance skipped: nan)."""
    dt = ref.dt
    c = ref.pos[:k1, :2]
    acc = (c[2:] - 2 * c[1:-1] + c[:-2]) / dt**2
    p = c[1:-1] - (ref.pos[1 : k1 - 1, 2:3] / GRAVITY) * acc
    out = np.full(len(p), np.nan)
    for i, k in enumerate(range(1, k1 - 1)):
        legs = np.flatnonzero(ref.contact[k])
        if len(legs):
            feet = (ref.pos[k] + ref.foot_rel[k, legs])[:, :2]
            out[i] = np.linalg.norm(project_support(p[i], feet) - p[i])
    return out


def test_project_support_onto_points_lines_and_polygons() -> None:
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    np.testing.assert_allclose(project_support(np.array([0.5, 0.5]), sq), [0.5, 0.5])
    np.testing.assert_allclose(project_support(np.array([2.0, 0.5]), sq), [1.0, 0.5])
    line = np.array([[0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(project_support(np.array([1.0, 0.0]), line), [0.5, 0.5])
    np.testing.assert_allclose(project_support(np.array([3.0, 3.0]), line), [1.0, 1.0])
    np.testing.assert_allclose(project_support(np.array([3.0, 3.0]), sq[:1]), [0.0, 0.0])


def test_a_pace_lead_in_gets_the_sway_its_supports_need(robot) -> None:
    """A pace with no sway (the built-in one, started moving): blended in from a stand its
    ZMP leaves the one-side support lines by the half track; balanced, the body shifts its
    weight on four feet first and its ZMP stays on them, and the reference after the
    window is the reference's own."""
    gait = make_gait(robot, "pace", speed=0.5, duration=4.0, stand_time=0.0, sway=False)
    out = add_lead_in(gait, robot, stand_time=0.5, blend_time=0.75, balance_time=0.3)
    # the same lead-in unbalanced: a still stand as long as the stand and the shift
    plain = add_lead_in(gait, robot, stand_time=0.5 + WEIGHT_SHIFT, blend_time=0.75)
    assert len(out.time) == len(plain.time)
    np.testing.assert_array_equal(out.contact, plain.contact)
    n_s = int(round((0.5 + WEIGHT_SHIFT) / out.dt))  # the weight shift's end
    k1 = n_s + int(round((0.75 + 0.3) / out.dt))
    kb = n_s + int(round(0.75 / out.dt))  # the blend's end: the settle part joins the pace
    before, after = _zmp_outside(plain, kb), _zmp_outside(out, kb)
    assert np.nanmax(before) > 0.1  # the feet's half track
    assert np.nanmax(after) < 0.012 and np.nanmean(after) < 0.003
    assert np.abs(out.vel[:k1, 1]).max() > 0.1 and np.abs(plain.vel[:k1, 1]).max() < 1e-9
    # the stand still (a lead-in as it is: loading it again adds none), the reference's own
    # past the window
    assert starts_in_stand(out, 0.5) and add_lead_in(out, robot, 0.5, 0.75, 0.3) is out
    n_still = int(round(0.5 / out.dt))
    np.testing.assert_array_equal(out.pos[: n_still + 1], plain.pos[: n_still + 1])
    np.testing.assert_array_equal(out.pos[k1:], plain.pos[k1:])
    np.testing.assert_array_equal(out.vel[k1:], plain.vel[k1:])
    # stance feet stay where the reference put them, in the world
    np.testing.assert_allclose((out.pos[:, None] + out.foot_rel)[out.contact],
                               (plain.pos[:, None] + plain.foot_rel)[plain.contact], atol=1e-12)
    # the velocity changes by the position's change's derivative; forward, nothing changes
    shift = out.pos[:, :2] - plain.pos[:, :2]
    mid = (shift[n_still + 2 : k1] - shift[n_still : k1 - 2]) / (2 * out.dt)
    np.testing.assert_allclose(out.vel[n_still + 1 : k1 - 1, :2] - plain.vel[n_still + 1 : k1 - 1, :2],
                               mid, atol=1e-12)
    np.testing.assert_array_equal(out.pos[:, 0], plain.pos[:, 0])


def test_a_trot_lead_in_barely_moves(robot) -> None:
    """A trot's diagonal supports pass under the CoM: balancing changes it by millimetres."""
    gait = make_gait(robot, "trot", speed=0.5, duration=4.0, stand_time=0.0)
    plain = add_lead_in(gait, robot, stand_time=0.5, blend_time=0.75)
    out = balance_lead_in(plain, robot, 0.5, 1.25, 0.3)
    assert np.abs(out.pos[:, :2] - plain.pos[:, :2]).max() < 0.01


def test_balance_refuses_another_robot(robot) -> None:
    gait = make_gait(robot, "trot", speed=0.5, duration=3.0)
    with pytest.raises(ValueError, match="balance"):
        balance_lead_in(gait, get_robot("a1"), 0.5, 1.0)


def test_without_flights_keeps_the_lifting_feet_down(robot) -> None:
    """A trot with flights between its pairs: filled, every flight node carries the stance
    before it, those feet where they stood; a reference without flights: None."""
    from quadretarget.core.reference import Reference
    from quadretarget.core.schedule import ContactSchedule
    from quadretarget.reference.balance import without_flights

    gait = make_gait(robot, "trot", speed=0.5, duration=3.0)
    assert without_flights(gait) is None
    contact = gait.contact.copy()
    lifts = np.flatnonzero(np.any(contact[:-1] & ~contact[1:], axis=1)) + 1
    lifts = lifts[lifts > 60][:4]
    for k in lifts:  # the pair in stance lifts 3 nodes early: a flight before the next lands
        contact[k - 3 : k] = False
    run = Reference(robot=gait.robot, time=gait.time, eul=gait.eul, pos=gait.pos,
                    omega=gait.omega, vel=gait.vel, joint=gait.joint, foot_rel=gait.foot_rel,
                    contact=contact, schedule=ContactSchedule.from_samples(gait.time, contact),
                    source="run")
    out = without_flights(run)
    assert out is not None and out.contact[1:].any(axis=1).all()
    np.testing.assert_array_equal(out.contact, np.where(contact.any(axis=1)[:, None], contact,
                                                        out.contact))
    feet = out.pos[:, None] + out.foot_rel
    for k in lifts:
        np.testing.assert_array_equal(out.contact[k - 3 : k], np.tile(contact[k - 4], (3, 1)))
        legs = contact[k - 4]
        np.testing.assert_allclose(feet[k - 3 : k, legs], np.tile(feet[k - 4, legs], (3, 1, 1)),
                                   atol=1e-12)
