"""Motion clips: loading, interpolation, wrap with cycle offsets."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadretarget import quat
from quadretarget.errors import QuadretargetError
from quadretarget.source.motion import load_motion


def _clip_file(tmp_path, frames, rot_offset=True, pos_offset=True, dt=0.1):
    f = tmp_path / "clip.txt"
    f.write_text(json.dumps({
        "LoopMode": "Wrap", "FrameDuration": dt, "EnableCycleOffsetPosition": pos_offset,
        "EnableCycleOffsetRotation": rot_offset, "Frames": frames,
    }))
    return f


def _frame(x, y, z, yaw, j=0.0):
    return [x, y, z, *quat.about_z(yaw).tolist(), *([j] * 12)]


def test_load_zeroes_first_xy_and_normalises(tmp_path):
    frames = [_frame(1.0, 2.0, 0.3, 0.0), _frame(1.5, 2.0, 0.3, 0.2)]
    frames[1][3:7] = (np.array(frames[1][3:7]) * -3).tolist()  # unnormalised, w < 0
    clip = load_motion(_clip_file(tmp_path, frames))
    np.testing.assert_allclose(clip.frames[:, :2], [[0, 0], [0.5, 0]])
    np.testing.assert_allclose(np.linalg.norm(clip.frames[:, 3:7], axis=1), 1.0)
    assert clip.frames[1, 6] > 0


def test_interpolation_and_wrap(tmp_path):
    frames = [_frame(0, 0, 0.3, 0.0, 0.0), _frame(0.1, 0, 0.32, 0.2, 1.0),
              _frame(0.2, 0.05, 0.3, 0.4, 0.0)]
    clip = load_motion(_clip_file(tmp_path, frames))
    assert math.isclose(clip.duration, 0.2)
    f = clip.frame(0.05)
    np.testing.assert_allclose(f[:3], [0.05, 0, 0.31])
    np.testing.assert_allclose(f[7:], 0.5)
    assert math.isclose(quat.heading(f[3:7]), 0.1, abs_tol=1e-12)  # slerp half-way
    # wrap: one cycle later, the frame is turned by the cycle's heading change (0.4) and
    # shifted by its displacement (0.2, 0.05)
    g = clip.frame(0.05 + 0.2)
    r = quat.about_z(0.4)
    np.testing.assert_allclose(g[:3], quat.rotate(r, f[:3]) + [0.2, 0.05, 0], atol=1e-12)
    assert math.isclose(quat.heading(g[3:7]), 0.5, abs_tol=1e-12)
    np.testing.assert_allclose(g[7:], f[7:])
    # two cycles: the second displacement is rotated by the first heading change
    h = clip.frame(0.05 + 0.4)
    d = np.array([0.2, 0.05, 0.0])
    np.testing.assert_allclose(h[:3], quat.rotate(quat.about_z(0.8), f[:3]) + d
                               + quat.rotate(r, d), atol=1e-12)


def test_no_offsets(tmp_path):
    frames = [_frame(0, 0, 0.3, 0.0), _frame(0.2, 0, 0.3, 0.3)]
    clip = load_motion(_clip_file(tmp_path, frames, rot_offset=False, pos_offset=False))
    np.testing.assert_allclose(clip.frame(0.05), clip.frame(0.05 + clip.duration), atol=1e-12)


def test_shared_clips_load(shared_dir):
    for name in ("A1/trot.txt", "A1/left_turn0.txt", "Laikago/dog_pace.txt"):
        clip = load_motion(shared_dir / "data/motions" / name)
        assert clip.frames.shape[1] == 19 and clip.wrap
        assert math.isclose(clip.frame_duration, 0.01667)
        np.testing.assert_allclose(clip.frame(3 * clip.frame_duration), clip.frames[3], atol=1e-12)


def test_bad_motion_files(tmp_path):
    with pytest.raises(QuadretargetError, match="not found"):
        load_motion(tmp_path / "none.txt")
    f = tmp_path / "bad.txt"
    f.write_text("{not json")
    with pytest.raises(QuadretargetError, match="not valid JSON"):
        load_motion(f)
    f.write_text(json.dumps({"Frames": [[0.0] * 18, [0.0] * 18], "FrameDuration": 0.1}))
    with pytest.raises(QuadretargetError, match="N x 19"):
        load_motion(f)
    f.write_text(json.dumps({"Frames": [_frame(0, 0, 0.3, 0)] * 2, "FrameDuration": -1}))
    with pytest.raises(QuadretargetError, match="FrameDuration"):
        load_motion(f)
    f.write_text(json.dumps({"FrameDuration": 0.1}))
    with pytest.raises(QuadretargetError, match="no 'Frames'"):
        load_motion(f)
