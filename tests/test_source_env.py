"""The rebuilt environment against the original's roll-outs (shared/data/oracle)."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.source.env import ActionFilter, SourceEnv, butter_lowpass, env_config, wrap_pi
from quadretarget.source.motion import load_motion

CASES = {
    "a1_trot02": ("a1", "A1/trot.txt"),
    "a1_left_turn_01": ("a1", "A1/left_turn0.txt"),
    "laikago_dog_pace": ("laikago", "Laikago/dog_pace.txt"),
    "mc_trot_02": ("mini_cheetah", "MC/trot.txt"),
}


@pytest.mark.parametrize("oracle", sorted(CASES))
def test_observation_and_physics_match_oracle(shared_dir, oracle):
    """Replaying the original's actions: the observation matches to 1e-6 at every one of
    the first 60 steps and the base position stays within 1e-9 (the physics agrees).

    The reset observation is exact for the A1 and Laikago (they start at rest); the Mini
    Cheetah's comes after its settle, and its IMU rates carry the same ~1e-9 floor as every
    later observation of all three robots."""
    robot, motion = CASES[oracle]
    d = np.load(shared_dir / "data/oracle" / f"{oracle}.npz")
    env = SourceEnv(env_config(robot), load_motion(shared_dir / "data/motions" / motion))
    try:
        obs = env.reset()
        np.testing.assert_allclose(obs, d["obs"][0], atol=1e-12 if robot != "mini_cheetah" else 1e-8)
        for k in range(60):
            np.testing.assert_allclose(obs, d["obs"][k], atol=1e-6, err_msg=f"step {k}")
            st = env.state()
            np.testing.assert_allclose(st.base_pos, d["base_pos"][k], atol=1e-9)
            np.testing.assert_allclose(st.motor_q, d["q"][k], atol=1e-9)
            np.testing.assert_array_equal(env.contacts_now, d["contacts"][k])
            obs = env.step(d["action"][k].astype(float))
            np.testing.assert_array_equal(env.sub_contacts, d["sub_contacts"][33 * k : 33 * k + 33])
        assert not env.fallen
    finally:
        env.close()


def test_butterworth_is_unit_gain_lowpass():
    b, a = butter_lowpass(2, 4.0, 1 / 0.033)
    assert abs(b.sum() / a.sum() - 1.0) < 1e-12  # DC gain 1
    f = ActionFilter(b, a, 2)
    f.init_history(np.array([0.3, -1.0]))
    for _ in range(5):
        y = f(np.array([0.3, -1.0]))
    np.testing.assert_allclose(y, [0.3, -1.0], atol=1e-12)  # starts at rest on its history
    # Butterworth: |H| = 1/sqrt(2) at the cut-off frequency
    z = np.exp(1j * 2 * np.pi * 4.0 * 0.033)
    h = np.polyval(b[::-1], 1 / z) / np.polyval(a[::-1], 1 / z)
    assert abs(abs(h) - 1 / np.sqrt(2)) < 1e-9


def test_wrap_pi():
    a = np.array([0.0, np.pi, -np.pi, 3 * np.pi / 2, -3 * np.pi / 2, 7.0])
    w = wrap_pi(a)
    assert np.all((w >= -np.pi) & (w < np.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)


def test_mini_cheetah_environment(shared_dir):
    """The Mini Cheetah's own conventions, against the oracle's record of the original env:
    the motor order (FL, RL, FR, RR), the foot and toe links, the gains, the settled start,
    and the toes' URDF <contact> parameters as PyBullet loads them."""
    import json
    import xml.etree.ElementTree as ET

    d = np.load(shared_dir / "data/oracle/mc_trot_02.npz")
    meta = json.loads(str(d["meta"]))
    cfg = env_config("mini_cheetah")
    env = SourceEnv(cfg, load_motion(shared_dir / "data/motions/MC/trot.txt"))
    try:
        env.reset()
        p, c = env.p, env.cid
        names = [p.getJointInfo(env.robot, j, physicsClientId=c)[1].decode() for j in env.motor_ids]
        assert names == meta["motor_names"]
        assert env.toe_ids == meta["toe_link_ids"]
        assert sorted(env.foot_ids) == meta["foot_link_ids"]
        np.testing.assert_array_equal(env.kp, meta["kp"])
        np.testing.assert_array_equal(env.kd, meta["kd"])
        np.testing.assert_array_equal(env.pose_offset, meta["default_pose"])
        np.testing.assert_array_equal(env.init_motor, meta["init_joint_pose"])
        assert np.float32(cfg.action_bound) == np.float32(meta["action_high"][0])
        st = env.state()  # the settle is not counted in time
        assert env.time == 0.0
        np.testing.assert_array_equal(st.base_pos, meta["init_base_pos"])
        np.testing.assert_array_equal(st.motor_q, meta["init_q"])
        np.testing.assert_array_equal(st.lin_vel, meta["init_lin_vel"])
        assert env.contacts_now.all()  # settled on its toes
        # motor order <-> URDF leg order: motor leg k is URDF leg [1, 3, 0, 2][k]
        legs = np.arange(12.0)
        np.testing.assert_array_equal(env.to_legs(env.from_legs(legs)), legs)
        np.testing.assert_array_equal(env.from_legs(legs)[::3], [3, 9, 0, 6])
        # the toe <contact> of the URDF, as the simulation uses it
        root = ET.parse(env.urdf_path).getroot()
        for link in cfg.toe_links:
            el = next(e for e in root.iter("link") if e.get("name") == link).find("contact")
            want = {k: float(el.find(k).get("value"))
                    for k in ("lateral_friction", "spinning_friction", "stiffness", "damping")}
            info = p.getDynamicsInfo(env.robot, env.toe_ids[cfg.toe_links.index(link)],
                                     physicsClientId=c)
            got = {"lateral_friction": info[1], "spinning_friction": info[7],
                   "damping": info[8], "stiffness": info[9]}
            assert got == pytest.approx(want), link
    finally:
        env.close()


def test_bad_inputs(shared_dir):
    with pytest.raises(QuadretargetError, match="no motion-imitation environment"):
        env_config("aliengo")
    env = SourceEnv(env_config("a1"), load_motion(shared_dir / "data/motions/A1/trot.txt"))
    try:
        env.reset()
        with pytest.raises(QuadretargetError, match="12 finite numbers"):
            env.step(np.zeros(11))
        with pytest.raises(QuadretargetError, match="12 finite numbers"):
            env.step(np.full(12, np.nan))
    finally:
        env.close()
