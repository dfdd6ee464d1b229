"""Shared fixtures. Data from ``../shared`` (next to the repository) is never copied here.

A test that needs it takes the ``shared_dir`` fixture: it skips with a clear reason in a
user's fresh clone without ``../shared``, and fails instead when
``QUADRETARGET_REQUIRE_SHARED=1`` (set by ``.ci/run``).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from quadretarget.sim._gl import choose_gl_backend

# MUJOCO_GL is read when mujoco is first imported, and some test modules import mujoco
# themselves: choose the headless back end before any of them is collected.
choose_gl_backend()

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(os.environ.get("QUADRETARGET_SHARED", REPO_ROOT.parent / "shared"))


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if (SHARED_DIR / "data").is_dir():
        return SHARED_DIR
    reason = f"needs the shared data folder {SHARED_DIR} (policies, oracle roll-outs)"
    if os.environ.get("QUADRETARGET_REQUIRE_SHARED") == "1":
        pytest.fail(f"QUADRETARGET_REQUIRE_SHARED=1 but missing: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def trot_npz(tmp_path_factory) -> Path:
    """A 2 s built-in Mini Cheetah trot (0.5 m/s) saved as a reference .npz."""
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=2.0)
    path = tmp_path_factory.mktemp("ref") / "trot.npz"
    ref.save_npz(path)
    return path
