"""Target simulators (MuJoCo default, PyBullet) behind one interface, see :mod:`.base`.

``make_simulator(kind, robot, control_dt=0.002, physics_dt=None, payload=0.0,
friction=None) -> Simulator``
(:mod:`.factory`); the physics back ends are imported only when a simulator of their kind
is made (MuJoCo's also chooses ``MUJOCO_GL`` then, :mod:`._gl`). Importing this package
imports no physics engine and changes no environment variable.
"""

from quadretarget.sim.base import SIM_KINDS, SimState, SimulationError, Simulator
from quadretarget.sim.factory import make_simulator

__all__ = ["SIM_KINDS", "SimState", "SimulationError", "Simulator", "make_simulator"]
