"""Choose MuJoCo's headless OpenGL back end before mujoco is imported.

``MUJOCO_GL`` is read once, when mujoco is first imported. The two modules that import
mujoco (:mod:`.mjcf`, :mod:`.mujoco_sim`, imported by ``make_simulator("mujoco", ...)``)
call :func:`choose_gl_backend` first; importing :mod:`quadretarget.sim` writes nothing.
When ``MUJOCO_GL`` is unset and there is no display, it becomes ``egl`` if an EGL library
is found, else ``osmesa``.
"""

from __future__ import annotations

import ctypes.util
import os


def choose_gl_backend() -> None:
    """Set ``MUJOCO_GL`` (see the module docstring); a no-op once set or with a display."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl" if ctypes.util.find_library("EGL") else "osmesa"
