"""The legs' self-collision in both simulators: crossed legs touch, the nominal stance does
not, leg-leg contact is reported per pair and is no fall, and without self-collision (the
paper's simulation) the legs pass through each other."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.core.contacts import LEG_PAIR_NAMES, LEG_PAIRS, leg_pair_index
from quadretarget.robots import get_robot
from quadretarget.sim import make_simulator

SIMS = ("mujoco", "pybullet")


def _crossed(robot, legs: tuple[int, int]) -> np.ndarray:
    """The nominal joints with the two legs' abduction turned 0.6 rad towards each other."""
    q = np.asarray(robot.nominal_q, dtype=float).reshape(12).copy()
    right, left = legs  # FR/HR (right, even index) and FL/HL (left)
    q[3 * right] += 0.6
    q[3 * left] -= 0.6
    return q


def _pose(kind: str, robot, q: np.ndarray, self_collision: bool = True, lift: float = 0.1):
    """The state of ``robot`` placed ``lift`` m above its nominal height with joints ``q``."""
    sim = make_simulator(kind, robot, self_collision=self_collision)
    try:
        sim.reset(np.array([0.0, 0.0, robot.nominal_height + lift]), np.zeros(3), q)
        return sim.state()
    finally:
        sim.close()


def test_leg_pairs_index():
    idx = leg_pair_index()
    assert [idx[i, j] for i, j in LEG_PAIRS] == list(range(6))
    assert np.array_equal(idx, idx.T) and np.all(np.diag(idx) == -1)
    assert LEG_PAIR_NAMES[idx[0, 1]] == "FR-FL" and LEG_PAIR_NAMES[idx[2, 3]] == "HR-HL"


@pytest.mark.parametrize("kind", SIMS)
@pytest.mark.parametrize("name", ["mini_cheetah", "a1"])
def test_crossed_legs_touch_nominal_stance_does_not(kind, name):
    robot = get_robot(name)
    nominal = np.asarray(robot.nominal_q, dtype=float).reshape(12)
    standing = _pose(kind, robot, nominal, lift=0.0)
    assert not standing.leg_contact.any()
    assert not standing.body_contact
    crouched = _pose(kind, robot, np.tile([0.0, -1.3, 2.6], 4))  # the stand-up's start
    assert not crouched.leg_contact.any()
    for legs, pair in (((0, 1), "FR-FL"), ((2, 3), "HR-HL")):
        st = _pose(kind, robot, _crossed(robot, legs))
        touching = {LEG_PAIR_NAMES[k] for k in np.flatnonzero(st.leg_contact)}
        assert touching == {pair}, (kind, name, touching)
        assert not st.body_contact  # in the air: no ground contact, and leg-leg is no fall
        assert not st.foot_contact.any()


@pytest.mark.parametrize("kind", SIMS)
def test_without_self_collision_the_legs_pass_through(kind):
    robot = get_robot("mini_cheetah")
    st = _pose(kind, robot, _crossed(robot, (0, 1)), self_collision=False)
    assert not st.leg_contact.any()


@pytest.mark.parametrize("kind", SIMS)
def test_no_pair_excluded_for_the_registry_robots(kind):
    """No pair of different legs touches in the nominal stance of a registry robot, so none
    is left out of the self-collision."""
    for name in ("mini_cheetah", "a1", "laikago", "aliengo"):
        sim = make_simulator(kind, get_robot(name))
        try:
            excluded = sim.info.excluded if kind == "mujoco" else sim.excluded
            assert excluded == (), (name, excluded)
            assert sim.self_collision
        finally:
            sim.close()


def test_mujoco_model_without_self_collision_is_the_papers():
    """Without self-collision every robot geom has contype 1, conaffinity 0 (floor only);
    with it each leg's geoms carry their leg's bit and collide with the other legs'."""
    import mujoco

    from quadretarget.sim.mjcf import build_mujoco_model, model_key
    from quadretarget.sim.params import sim_params

    robot = get_robot("mini_cheetah")
    params = sim_params(robot)
    off, info_off = build_mujoco_model(robot, 0.001, params)
    on, info_on = build_mujoco_model(robot, 0.001, params, self_collision=True)
    floor = info_off.floor_geom
    robot_geoms = [g for g in range(off.ngeom) if g != floor]
    assert all(off.geom_contype[g] == 1 and off.geom_conaffinity[g] == 0 for g in robot_geoms)
    legs = info_on.geom_leg
    for g in robot_geoms:
        if legs[g] < 0:  # the trunk
            assert (on.geom_contype[g], on.geom_conaffinity[g]) == (1, 0)
            continue
        for h in robot_geoms:
            if legs[h] < 0:
                continue
            collide = bool(on.geom_contype[g] & on.geom_conaffinity[h]
                           or on.geom_contype[h] & on.geom_conaffinity[g])
            assert collide == (legs[g] != legs[h])
    assert sorted(set(legs[robot_geoms]) - {-1}) == [0, 1, 2, 3]
    assert mujoco.mj_name2id(on, mujoco.mjtObj.mjOBJ_GEOM, "floor") == floor
    args = (robot, 0.001, params, 0.0, (0.0, 0.0, 0.0))
    assert model_key(*args) == model_key(*args, self_collision=False) != model_key(
        *args, self_collision=True)
