"""Hybrid kinodynamic (HKD) model: 24 states / 24 controls, costs, constraints, reset maps.

Symbolic in CasADi (:mod:`.symbolic`), generated C compiled once per robot and cached on
disk (:mod:`.codegen`), exposed to the DDP solver as :class:`.problem.HKDModel` (immutable)
with its :class:`.problem.HKDData` (buffers), bound together in :class:`.problem.HKDProblem`.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

from quadretarget.hkd.problem import HKDData, HKDLibrary, HKDModel, HKDProblem, PenaltyRules

if TYPE_CHECKING:
    from quadretarget.robots.model import Robot

__all__ = ["HKDData", "HKDLibrary", "HKDModel", "HKDProblem", "PenaltyRules", "load_library"]


def load_library(robot: Robot, leg_gap: bool = False) -> HKDLibrary:
    """The compiled HKD library of ``robot`` (built on first use, cached on disk);
    ``leg_gap``: the model with the legs' distance constraint.

    The disk cache names each library by the robot and the hash of every number the model
    reads (:func:`quadretarget.hkd.codegen.build_library`); the loaded handle is cached per
    such path (:func:`_open`), so robots with the same model share one handle.
    """
    from quadretarget.hkd.codegen import build_library

    return _open(build_library(robot, leg_gap))


@functools.lru_cache(maxsize=16)
def _open(path: Path) -> HKDLibrary:
    """One loaded handle per compiled library file (the path is immutable and names the
    model exactly; the handle holds no per-problem state)."""
    return HKDLibrary(path)
