"""``make_simulator``: the one place that knows every physics back end.

The back ends are imported only when a simulator of their kind is made; importing this
module imports neither physics engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from quadretarget.errors import QuadretargetError
from quadretarget.sim.base import SIM_KINDS, Simulator

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.perturb import Perturbations
    from quadretarget.robots import Robot

__all__ = ["make_simulator"]


def make_simulator(
    kind: str,
    robot: Robot,
    control_dt: float = 0.002,
    physics_dt: float | None = None,
    payload: float = 0.0,
    friction: float | None = None,
    perturbations: Perturbations | None = None,
    self_collision: bool = True,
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
      perturbations: the simulator's part of a
        :class:`~quadretarget.core.perturb.Perturbations` (its payload and friction, when
        given, replace ``payload`` and ``friction``): payload offset and terrain (MuJoCo
        only), motor strength, extra joint damping.
      self_collision: the legs collide with each other, as on hardware (each leg against
        the other legs; not a leg against itself or the trunk): the default. False: the
        paper's simulation, the robot's links touch the floor only. Leg-leg contacts are
        reported per pair in ``SimState.leg_contact`` and are not a fall.
    """
    # checked here too, so that a bad value fails before either engine is imported
    from quadretarget.sim.params import check_friction, check_payload

    p = perturbations
    if p is not None:
        payload = payload if p.payload_kg is None else p.payload_kg
        friction = friction if p.friction is None else p.friction
    check_payload(payload, robot.total_mass)
    check_friction(friction)
    sim: Simulator
    if kind == "mujoco":
        from quadretarget.sim.mujoco_sim import MujocoSimulator

        terrain = None
        if p is not None and p.terrain_rms > 0:
            from quadretarget.sim.terrain import make_terrain

            terrain = make_terrain(p.terrain_rms, p.terrain_seed)
        offset = (0.0, 0.0, 0.0) if p is None else p.payload_offset
        sim = MujocoSimulator(robot, control_dt=control_dt, physics_dt=physics_dt,
                              payload=payload, friction=friction, payload_offset=offset,
                              terrain=terrain, self_collision=self_collision)
    elif kind == "pybullet":
        from quadretarget.sim.pybullet_sim import PybulletSimulator

        if p is not None and (p.terrain_rms > 0 or any(p.payload_offset)):
            raise QuadretargetError("uneven terrain and an off-centre payload need --sim mujoco")
        sim = PybulletSimulator(robot, control_dt=control_dt, physics_dt=physics_dt,
                                payload=payload, friction=friction,
                                self_collision=self_collision)
    else:
        raise QuadretargetError(f"unknown simulator {kind!r} (known: {', '.join(SIM_KINDS)})")
    if p is not None:
        if p.motor_strength != 1.0:
            sim.set_motor_strength(p.motor_strength)
        if p.joint_damping > 0:
            sim.add_joint_damping(p.joint_damping)
    return sim
