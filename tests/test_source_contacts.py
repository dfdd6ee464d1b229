"""The paper's contact debounce, phases, footholds and gait classification."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.source.contacts import (
    classify_gait,
    contact_phases,
    debounce,
    footholds,
    stances,
    stride_period,
)


def _col(s: str) -> np.ndarray:
    return np.array([c == "1" for c in s])[:, None]


def test_double_tap_is_bridged_and_lift_off_kept():
    raw = _col("0001100111111100000")
    out = debounce(raw)[:, 0]
    assert "".join("1" if x else "0" for x in out) == "0001111111111100000"


def test_short_touch_in_swing_ignored():
    raw = _col("000010000000111111")
    out = debounce(raw)[:, 0]
    assert "".join("1" if x else "0" for x in out) == "000000000000111111"


def test_window_and_threshold_configurable():
    raw = _col("0110000")
    assert not debounce(raw, window=5, threshold=0.5).any()  # 2/5 is not > 0.5
    assert debounce(raw, window=3, threshold=0.5)[1:3, 0].all()  # 2/3 is
    assert debounce(raw, window=5, threshold=0.3)[1:3, 0].all()  # 2/5 > 0.3
    with pytest.raises(QuadretargetError):
        debounce(raw, window=0)
    with pytest.raises(QuadretargetError):
        debounce(raw, threshold=1.5)


def test_all_legs_and_phases():
    raw = np.zeros((20, 4), dtype=bool)
    raw[0:10, [0, 3]] = True
    raw[10:20, [1, 2]] = True
    c = debounce(raw)
    np.testing.assert_array_equal(c, raw)
    t = np.arange(20) * 0.033
    sch = contact_phases(t, c)
    assert sch.n_phases == 2
    np.testing.assert_allclose(sch.start, [0, 0.33])
    np.testing.assert_allclose(sch.end, [0.33, 0.66])
    assert classify_gait(c)["gait"] == "trot"
    raw2 = raw[:, [0, 1, 3, 2]]  # FR with HR: lateral pairs
    assert classify_gait(raw2)["gait"] == "pace"


def test_footholds_and_period():
    t = np.arange(12) * 0.1
    c = np.zeros((12, 4), dtype=bool)
    c[2:5, 0] = True
    c[8:11, 0] = True
    toe = np.zeros((12, 4, 3))
    toe[:, 0, 0] = np.arange(12) * 0.01
    st = [s for s in stances(t, c, toe) if s.leg == 0]
    assert [(s.i0, s.i1) for s in st] == [(2, 5), (8, 11)]
    np.testing.assert_allclose(st[0].foothold, [0.03, 0, 0])
    f = footholds(t, c, toe)
    assert np.all(np.isnan(f[0, 0])) and np.allclose(f[2:5, 0, 0], 0.03)
    assert stride_period(t, c) == pytest.approx(0.6)
