"""The paper's baseline: the A1 trot policy run directly on the Mini Cheetah falls."""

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
    d = shared_dir / "data"
    r = run_baseline(d / "policies/A1/trot02.zip", d / "motions/A1/trot.txt", duration=3.0)
    assert r.fell and 0.0 < r.survived_s < 3.0
    assert r.time.shape == r.base_height.shape and r.rpy.shape == (len(r.time), 3)
    assert r.duration_s == pytest.approx(3.0, abs=0.04)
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
