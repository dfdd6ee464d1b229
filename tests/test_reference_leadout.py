"""The lead-out: any reference ends in a four-leg stand at rest that the robot holds."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.control.settings import load_control_settings
from quadretarget.errors import QuadretargetError
from quadretarget.reference.gait import make_gait
from quadretarget.reference.leadout import (
    add_lead_in,
    add_lead_out,
    ends_in_stand,
    starts_in_stand,
)
from quadretarget.robots import get_robot
from quadretarget.runtime.experiment import run

FIELDS = ("eul", "pos", "omega", "vel", "joint", "foot_rel", "contact")


@pytest.fixture(scope="module")
def robot():
    return get_robot("mini_cheetah")


@pytest.mark.parametrize("gait,speed", [("trot", 1.0), ("pace", 0.5), ("bound", 0.8)])
def test_lead_out_ends_at_rest_on_four_feet(robot, gait, speed):
    ref = make_gait(robot, gait, speed=speed, duration=3.0)
    out = add_lead_out(ref, robot, blend_time=0.75, hold_time=1.0)
    assert not ends_in_stand(ref, 1.0) and ends_in_stand(out, 1.0)
    assert out.schedule.contacts[-1].all() and out.contact[-1].all()
    assert out.duration >= ref.duration  # the swings under way land, then 1 s of stand
    # the motion before the blend-out is the reference's own, bit for bit
    head = 100
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(out, name)[:head], getattr(ref, name)[:head])
    # stance feet stay put in the world, on the ground
    feet = out.pos[:, None, :] + out.foot_rel
    for leg in range(4):
        both = out.contact[1:, leg] & out.contact[:-1, leg]
        assert np.abs(np.diff(feet[:, leg], axis=0))[both].max() < 1e-9
    # at rest in the stand: level, at the stand's height, joints nominal
    assert np.abs(out.eul[-1, 1:]).max() < 1e-12
    np.testing.assert_allclose(out.joint[-1], robot.nominal_q, atol=1e-12)
    # and already at rest: nothing more to add
    assert add_lead_out(out, robot, 0.75, 1.0) is out


def _moving_start(robot):
    """A trot that starts at full speed (its own stand cut off)."""
    from quadretarget.core.reference import Reference
    from quadretarget.core.schedule import ContactSchedule

    ref = make_gait(robot, "trot", speed=1.0, duration=3.0)
    k = int(np.flatnonzero(~ref.contact.all(axis=1))[0]) + 30
    fields = {f: getattr(ref, f)[k:] for f in FIELDS}
    time = ref.time[: len(ref.time) - k]
    return Reference(robot=ref.robot, time=time, **fields,
                     schedule=ContactSchedule.from_samples(time, fields["contact"]),
                     source="cut")


def test_lead_in_starts_at_rest_then_blends_the_motion_in(robot):
    ref = _moving_start(robot)
    assert not starts_in_stand(ref, 0.5)
    out = add_lead_in(ref, robot, stand_time=0.5, blend_time=0.75)
    n_s = round(0.5 / ref.dt)
    assert starts_in_stand(out, 0.5) and len(out.time) == len(ref.time) + n_s
    np.testing.assert_array_equal(out.contact[n_s:], ref.contact)
    assert np.abs(out.vel[:n_s]).max() == 0 and np.abs(out.eul[:n_s, 1:]).max() == 0
    # after the blend the velocities are the reference's own
    after = out.time >= out.time[n_s] + 0.75
    np.testing.assert_allclose(out.vel[after], ref.vel[np.flatnonzero(after) - n_s], atol=1e-12)
    feet = out.pos[:, None, :] + out.foot_rel
    for leg in range(4):
        both = out.contact[1:, leg] & out.contact[:-1, leg]
        assert np.abs(np.diff(feet[:, leg], axis=0))[both].max() < 1e-9
    assert add_lead_in(out, robot, 0.5, 0.75) is out


def test_a_leg_that_never_lands_is_brought_down(robot):
    """A hop on three legs (a foot that never lands again, as the A1 pace_03's right hind):
    the lead-out still ends on four feet, the stuck leg landing after the stop node."""
    from quadretarget.core.reference import Reference
    from quadretarget.core.schedule import ContactSchedule

    ref = make_gait(robot, "trot", speed=0.5, duration=3.0)
    contact = ref.contact.copy()
    lift = int(np.flatnonzero(~contact[:, 2])[0])
    contact[lift:, 2] = False  # HR never lands again
    hop = Reference(robot=ref.robot, time=ref.time, eul=ref.eul, pos=ref.pos, omega=ref.omega,
                    vel=ref.vel, joint=ref.joint, foot_rel=ref.foot_rel, contact=contact,
                    schedule=ContactSchedule.from_samples(ref.time, contact), source="hop")
    out = add_lead_out(hop, robot, 0.75, 1.0)
    assert ends_in_stand(out, 1.0)
    k = int(np.flatnonzero(out.contact[lift:, 2])[0]) + lift  # its landing
    assert k > len(hop.time) - round((0.75 + 0.5) / hop.dt) and out.contact[k:, 2].all()


def test_lead_out_refuses_bad_times(robot):
    ref = make_gait(robot, "trot", duration=2.0)
    with pytest.raises(QuadretargetError, match="hold time"):
        add_lead_out(ref, robot, 0.5, -1.0)
    with pytest.raises(QuadretargetError, match="blend time"):
        add_lead_out(ref, robot, float("nan"), 1.0)


@pytest.mark.slow
def test_robot_still_stands_one_second_after_the_lead_out(robot):
    ref = add_lead_out(make_gait(robot, "trot", speed=1.0, duration=2.5), robot, 0.75, 1.0)
    log = run(robot, ref, load_control_settings(), duration=ref.duration + 1.0, latency=0.003)
    assert not log.fell, log.fall_reason
    assert log.survived_s == pytest.approx(ref.duration + 1.0, abs=0.003)
    last = log.time > ref.duration  # the second after the reference's end
    assert np.abs(log.com_vel[last]).max() < 0.05
    assert log.foot_contact[last].all()
