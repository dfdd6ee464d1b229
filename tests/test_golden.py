"""Behaviour kept across refactors: two 4 s closed-loop runs match the logs recorded
before the architecture redesign (``golden/*.npz``, written by ``golden/record.py``) to
1e-9 in every field that does not depend on the wall clock.

Recorded at a9522aa; the redesign kept them to 1e-9. The A1 trot roll-out's log was
recorded again when the MPC's horizontal tracking moved to the heading frame (hkd-6: a
change of the model, its yaw is not zero; the built-in trot, at yaw 0, re-recorded
bit-identical). Later features that change behaviour are pinned off in
``golden_cases.py`` rather than re-recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from golden_cases import run_case

GOLDEN = Path(__file__).resolve().parent / "golden"


def _compare(name: str, shared: Path) -> None:
    with np.load(GOLDEN / f"{name}.npz") as g:
        want = {k: g[k] for k in g.files}
    got = run_case(name, shared)
    assert set(got) == set(want)
    for key, w in want.items():
        a = np.asarray(got[key])
        assert a.shape == w.shape, f"{name}.{key}: shape {a.shape} != {w.shape}"
        if w.dtype == bool:
            assert np.array_equal(a, w), f"{name}.{key} differs"
        else:
            np.testing.assert_allclose(a, w, rtol=0, atol=1e-9, err_msg=f"{name}.{key}")


@pytest.mark.slow
def test_golden_builtin_trot():
    _compare("builtin_trot", Path("."))


@pytest.mark.slow
def test_golden_a1_trot_rollout(shared_dir):
    _compare("a1_trot_rollout", shared_dir)


def _compare_defaults(name: str, shared: Path) -> None:
    """``--self-collision off`` (what the closed-loop commands do with it) reproduces the
    defaults' golden run bit for bit."""
    from golden_cases import run_default_case
    from quadretarget.eval.commands import settings_with_self_collision

    with np.load(GOLDEN / f"{name}.npz") as g:
        want = {k: g[k] for k in g.files}
    got = run_default_case(name, shared,
                           adjust=lambda s: settings_with_self_collision(s, "off"))
    assert set(got) == set(want)
    for key, w in want.items():
        a = np.asarray(got[key])
        assert a.shape == w.shape, f"{name}.{key}: shape {a.shape} != {w.shape}"
        assert np.array_equal(a, w), f"{name}.{key} differs (max {np.max(np.abs(a - w))})"


@pytest.mark.slow
def test_golden_defaults_builtin_trot():
    _compare_defaults("defaults_builtin_trot", Path("."))


@pytest.mark.slow
def test_golden_defaults_a1_left_turn(shared_dir):
    _compare_defaults("defaults_a1_left_turn", shared_dir)
