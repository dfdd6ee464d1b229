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
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot
    from quadretarget.runtime.observers import Observer


def run(
    robot: Robot,
    reference: Reference,
    settings: ControlSettings,
    sim_kind: str = "mujoco",
    duration: float | None = None,
    latency: float | None = None,
    observers: Sequence[Observer] = (),
) -> ClosedLoopLog:
    """HKD-MPC (preset ``settings.mpc_preset``) + the low level on ``robot`` in ``sim_kind``
    along ``reference`` for ``duration`` s (default: all of it); ``latency``: fixed policy
    lag, s (None: each solve's measured time). See :func:`~quadretarget.runtime.loop.run_closed_loop`."""
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.sim import make_simulator

    mpc = HKDMPC(robot, reference, load_mpc_settings(settings.mpc_preset))
    sim = make_simulator(sim_kind, robot, control_dt=settings.control_dt)
    try:
        return run_closed_loop(robot, reference, sim, mpc, settings, duration=duration,
                               latency=latency, observers=observers)
    finally:
        sim.close()
