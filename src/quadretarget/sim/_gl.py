"""Choose MuJoCo's headless OpenGL back end before mujoco is imported anywhere.

``MUJOCO_GL`` is read once, when mujoco is first imported; the package's ``__init__``
imports this module before anything else, so it runs before any module of the package
imports mujoco (importing ``quadretarget.sim.mjcf`` first runs the package's ``__init__``). When
it is unset and there is no display, it becomes ``egl`` if an EGL library is found, else
``osmesa``.
"""

from __future__ import annotations

import ctypes.util
import os


def choose_gl_backend() -> None:
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl" if ctypes.util.find_library("EGL") else "osmesa"


choose_gl_backend()
