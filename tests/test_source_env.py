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
}


@pytest.mark.parametrize("oracle", sorted(CASES))
def test_observation_and_physics_match_oracle(shared_dir, oracle):
    """Replaying the original's actions: the observation matches to 1e-6 at every one of
    the first 60 steps and the base position stays within 1e-9 (the physics agrees)."""
    robot, motion = CASES[oracle]
    d = np.load(shared_dir / "data/oracle" / f"{oracle}.npz")
    env = SourceEnv(env_config(robot), load_motion(shared_dir / "data/motions" / motion))
    try:
        obs = env.reset()
        np.testing.assert_allclose(obs, d["obs"][0], atol=1e-12)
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


def test_bad_inputs(shared_dir):
    with pytest.raises(QuadretargetError, match="no motion-imitation environment"):
        env_config("mini_cheetah")
    env = SourceEnv(env_config("a1"), load_motion(shared_dir / "data/motions/A1/trot.txt"))
    try:
        env.reset()
        with pytest.raises(QuadretargetError, match="12 finite numbers"):
            env.step(np.zeros(11))
        with pytest.raises(QuadretargetError, match="12 finite numbers"):
            env.step(np.full(12, np.nan))
    finally:
        env.close()
