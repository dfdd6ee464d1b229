"""``make_simulator``: the one place that knows every physics back end.

The back ends are imported only when a simulator of their kind is made; importing this
module imports neither physics engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from quadretarget.errors import QuadretargetError
from quadretarget.sim.base import SIM_KINDS, Simulator

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot

__all__ = ["make_simulator"]


def make_simulator(
    kind: str,
    robot: Robot,
    control_dt: float = 0.002,
    physics_dt: float | None = None,
    payload: float = 0.0,
    friction: float | None = None,
) -> Simulator:
    """Build a simulator of ``robot`` on flat ground.

    Args:
      kind: "mujoco" (default target simulator) or "pybullet".
      robot: a :class:`quadretarget.robots.Robot` from ``get_robot``.
      control_dt: seconds one ``step`` holds its torque (0.002 = 500 Hz).
      physics_dt: engine step, s; None takes the robot's preset (``robot_<name>.yaml``:
        ``mujoco_dt`` / ``pybullet_dt``, 0.001 for all four robots). ``control_dt`` must
        be an integer multiple of it.
      payload: kg added rigidly to the base at its centre of mass (>= 0, at most twice
        the robot's mass; 0: none). Only the simulated robot carries it.
      friction: robot-floor Coulomb friction coefficient (0 < mu <= 3); None keeps the
        robot preset's ``foot_friction``.
    """
    # checked here too, so that a bad value fails before either engine is imported
    from quadretarget.sim.params import check_friction, check_payload

    check_payload(payload, robot.total_mass)
    check_friction(friction)
    if kind == "mujoco":
        from quadretarget.sim.mujoco_sim import MujocoSimulator

        return MujocoSimulator(robot, control_dt=control_dt, physics_dt=physics_dt,
                               payload=payload, friction=friction)
    if kind == "pybullet":
        from quadretarget.sim.pybullet_sim import PybulletSimulator

        return PybulletSimulator(robot, control_dt=control_dt, physics_dt=physics_dt,
                                 payload=payload, friction=friction)
    raise QuadretargetError(f"unknown simulator {kind!r} (known: {', '.join(SIM_KINDS)})")
