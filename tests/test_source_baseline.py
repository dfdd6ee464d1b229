"""Direct transfer: a source policy run directly on another body (the paper's baseline: the
A1 trot policy on the Mini Cheetah falls); its joint map through the canonical convention,
any source onto any target."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.robots import get_robot
from quadretarget.source.baseline import baseline_env, run_baseline


def test_joint_mapping_through_canonical(shared_dir):
    env = baseline_env(shared_dir / "data/motions/A1/trot.txt")
    try:
        a1, mc = get_robot("a1"), get_robot("mini_cheetah")
        q_mc = np.random.default_rng(0).uniform(-1, 1, 12)
        np.testing.assert_allclose(env.to_motor(q_mc), a1.to_urdf(mc.to_project(q_mc)), atol=1e-12)
        np.testing.assert_allclose(env.to_urdf(env.to_motor(q_mc)), q_mc, atol=1e-12)
        obs = env.reset()
        # the A1 start pose, seen as A1 motor angles
        np.testing.assert_allclose(obs[48:60], np.tile([0.0, 0.9, -1.8], 4), atol=1e-9)
    finally:
        env.close()


def test_a1_trot_on_mini_cheetah_falls(shared_dir):
    # with the warm-up frames in the A1's own joint convention it falls at 3.3 s (before,
    # they carried the Mini Cheetah's URDF angles and it fell at 0.63 s)
    d = shared_dir / "data"
    r = run_baseline(d / "policies/A1/trot02.zip", d / "motions/A1/trot.txt", duration=5.0)
    assert r.fell and 0.0 < r.survived_s < 5.0
    assert r.time.shape == r.base_height.shape and r.rpy.shape == (len(r.time), 3)
    assert r.duration_s == pytest.approx(5.0, abs=0.04)
    # joint angles in the project convention: the A1 start pose at t = 0, then moving
    assert r.joint.shape == (len(r.time), 12) and np.all(np.isfinite(r.joint))
    np.testing.assert_allclose(r.joint[0], np.tile([0.0, -0.9, 1.8], 4), atol=1e-6)
    assert np.abs(r.joint[10] - r.joint[0]).max() > 0.05
    # after the fall the body is down or tipped over
    k = np.searchsorted(r.time, r.survived_s)
    late = slice(k + 15, None)
    down = (r.base_height[late] < 0.5 * get_robot("mini_cheetah").nominal_height) | (
        np.abs(r.rpy[late, :2]).max(axis=1) > np.radians(40)
    )
    assert down.mean() > 0.8
    with pytest.raises(QuadretargetError):
        run_baseline(d / "policies/A1/trot02.zip", d / "motions/A1/trot.txt", duration=-1.0)


def test_joint_map_any_pair(shared_dir):
    """The Mini Cheetah's policy on the A1's joints: its motor angles (motor order FL, RL,
    FR, RR) are its URDF angles of the same canonical pose; the Laikago's (offsets and a
    y-up URDF) the same through its motor convention."""
    from quadretarget.source.env import env_config

    q_tgt = np.random.default_rng(1).uniform(-1, 1, 12)
    for source, motion, target in (("mini_cheetah", "MC/trot.txt", "a1"),
                                   ("laikago", "Laikago/dog_pace.txt", "mini_cheetah")):
        env = baseline_env(shared_dir / "data/motions" / motion, target, source)
        try:
            src, tgt, cfg = get_robot(source), get_robot(target), env_config(source)
            q_src_urdf = src.to_urdf(tgt.to_project(q_tgt))[cfg.motor_index]
            want = (q_src_urdf - cfg.per_joint(cfg.motor_offset)) * np.asarray(cfg.motor_direction)
            np.testing.assert_allclose(env.to_motor(q_tgt[cfg.motor_index]), want, atol=1e-12)
        finally:
            env.close()


def test_self_pair_is_the_source_environment(shared_dir):
    """The Mini Cheetah's policy "transferred" onto the Mini Cheetah is its own environment:
    the same observation after the reset's settling."""
    from quadretarget.source.env import SourceEnv, env_config
    from quadretarget.source.motion import load_motion

    motion = shared_dir / "data/motions/MC/trot.txt"
    env = baseline_env(motion, "mini_cheetah", "mini_cheetah")
    own = SourceEnv(env_config("mini_cheetah"), load_motion(motion))
    try:
        np.testing.assert_allclose(env.reset(), own.reset(), atol=1e-12)
    finally:
        env.close()
        own.close()


def test_mini_cheetah_policy_on_the_a1(shared_dir):
    d = shared_dir / "data"
    r = run_baseline(d / "policies/MC/trot_02.zip", d / "motions/MC/trot.txt", duration=1.0,
                     target="a1", source="mini_cheetah")
    assert r.joint.shape == (len(r.time), 12) and np.all(np.isfinite(r.joint))
    # t = 0 after the settling: near the Mini Cheetah's start pose, canonical
    np.testing.assert_allclose(r.joint[0], np.tile([0.0, -0.8, 1.6], 4), atol=0.1)
    assert 0.9 < r.duration_s < 1.1 and (r.fell or r.survived_s == r.duration_s)
