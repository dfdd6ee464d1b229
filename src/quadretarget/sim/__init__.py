"""Target simulators (MuJoCo default, PyBullet) behind one interface, see :mod:`.base`.

``make_simulator(kind, robot, control_dt=0.002, physics_dt=None) -> Simulator``; the
physics back ends are imported only when a simulator of their kind is made.
"""

import quadretarget.sim._gl  # noqa: F401  (MUJOCO_GL, before anything imports mujoco)
from quadretarget.sim.base import (
    SIM_KINDS,
    SimState,
    SimulationError,
    Simulator,
    make_simulator,
)

__all__ = ["SIM_KINDS", "SimState", "SimulationError", "Simulator", "make_simulator"]
