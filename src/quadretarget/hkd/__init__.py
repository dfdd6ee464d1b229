"""Hybrid kinodynamic (HKD) model: 24 states / 24 controls, costs, constraints, reset maps.

Symbolic in CasADi (:mod:`.symbolic`), generated C compiled once per robot and cached
(:mod:`.codegen`), exposed to the DDP solver as :class:`.problem.HKDProblem`.
"""

from quadretarget.hkd.problem import HKDLibrary, HKDProblem, PenaltyRules

__all__ = ["HKDLibrary", "HKDProblem", "PenaltyRules", "load_library"]


def load_library(robot) -> HKDLibrary:
    """The compiled HKD library of ``robot`` (built on first use, cached on disk)."""
    from quadretarget.hkd.codegen import build_library

    key = robot.name
    lib = _LOADED.get(key)
    if lib is None or lib.robot is not robot:
        lib = HKDLibrary(build_library(robot))
        lib.robot = robot
        _LOADED[key] = lib
    return lib


_LOADED: dict = {}
