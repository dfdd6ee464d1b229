"""One closed-loop run from presets: the HKD-MPC and the simulator built, the loop run, the
simulator closed. ``retarget``, ``demo`` and each ``reproduce`` case are this run plus
observers (progress, video, snapshots) and the files they write."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from quadretarget.runtime.loop import run_closed_loop

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.control.settings import ControlSettings
    from quadretarget.core.log import ClosedLoopLog
    from quadretarget.core.perturb import Perturbations
    from quadretarget.mpc.settings import MPCSettings
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot
    from quadretarget.runtime.observers import Observer


def mpc_settings(settings: ControlSettings) -> MPCSettings:
    """The MPC settings of a closed loop: the preset ``settings.mpc_preset``, without the
    legs' distance constraint where ``settings.leg_avoidance`` is off."""
    import dataclasses

    from quadretarget.mpc import load_mpc_settings

    mpc = load_mpc_settings(settings.mpc_preset)
    if settings.leg_avoidance.enabled or not mpc.constraints.leg_gap.enabled:
        return mpc
    off = dataclasses.replace(mpc.constraints.leg_gap, enabled=False)
    return dataclasses.replace(mpc, constraints=dataclasses.replace(mpc.constraints, leg_gap=off))


def run(
    robot: Robot,
    reference: Reference,
    settings: ControlSettings,
    sim_kind: str = "mujoco",
    duration: float | None = None,
    latency: float | None = None,
    observers: Sequence[Observer] = (),
    payload: float | None = None,
    friction: float | None = None,
    perturbations: Perturbations | None = None,
) -> ClosedLoopLog:
    """HKD-MPC (preset ``settings.mpc_preset``) + the low level on ``robot`` in ``sim_kind``
    along ``reference`` for ``duration`` s (default: all of it); ``latency``: fixed policy
    lag, s (None: each solve's measured time). ``payload``: kg added to the simulated
    trunk at its CoM (None or 0: none); ``friction``: ground-foot friction coefficient of
    the simulator (None: the robot preset's). Both perturb the simulated robot only: the
    MPC and the low level keep the nominal robot model. ``perturbations``: all the others
    (:class:`~quadretarget.core.perturb.Perturbations`; its payload and friction, when
    given, replace ``payload`` and ``friction``). See
    :func:`~quadretarget.runtime.loop.run_closed_loop` and
    :func:`~quadretarget.sim.factory.make_simulator`."""
    from quadretarget.mpc import HKDMPC
    from quadretarget.runtime import warmup
    from quadretarget.sim import make_simulator
    from quadretarget.sim.params import check_friction, check_payload

    # before the MPC is built: a bad value costs nothing
    if perturbations is not None:
        payload = payload if perturbations.payload_kg is None else perturbations.payload_kg
        friction = friction if perturbations.friction is None else perturbations.friction
    payload = check_payload(payload, robot.total_mass)
    friction = check_friction(friction)
    warmup.wait()  # the kernels and libraries a command began compiling ahead
    mpc = HKDMPC(robot, reference, mpc_settings(settings))
    sim = make_simulator(sim_kind, robot, control_dt=settings.control_dt, payload=payload,
                         friction=friction, perturbations=perturbations,
                         self_collision=settings.self_collision)
    try:
        return run_closed_loop(robot, reference, sim, mpc, settings, duration=duration,
                               latency=latency, observers=observers,
                               perturbations=perturbations)
    finally:
        sim.close()
