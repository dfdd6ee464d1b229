"""``--view``: watch a closed-loop run live in MuJoCo's passive viewer.

:func:`check_view` refuses ``--view`` before anything runs where it cannot work (no
display: neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set; a simulator other than MuJoCo).
:class:`ViewerObserver` opens the viewer on the run's own MuJoCo model and data, paces the
loop to real time, and draws on top of the robot the reference's footholds of the next
second (small spheres: where the reference puts the stance feet) and the CoM path the MPC
planned in its latest accepted solve (a line through the horizon's nodes). Closing the
viewer window lets the run go on unwatched.
"""

from __future__ import annotations

import os
import time as _time
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.runtime.observers import Observer

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.log import ClosedLoopLog
    from quadretarget.mpc.plan import Plan
    from quadretarget.reference import Reference
    from quadretarget.sim import SimState, Simulator

VIEW_FPS = 60.0  # viewer refreshes per simulated second
FOOTHOLD_AHEAD = 1.0  # s of the reference's footholds drawn ahead of the robot
FOOTHOLD_EVERY = 0.05  # s between the reference samples the footholds are taken from
FOOTHOLD_RGBA = (1.0, 0.55, 0.0, 0.8)
PLAN_RGBA = (0.1, 0.4, 1.0, 1.0)


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_view(view: bool, sim_kind: str) -> None:
    """``--view``: refused (one line) without a display or with a simulator other than
    MuJoCo; with one, MuJoCo is told to use GLFW (the viewer's back end)."""
    if not view:
        return
    if sim_kind != "mujoco":
        raise QuadretargetError(f"--view shows the MuJoCo simulation; it needs --sim mujoco, not {sim_kind}")
    if not has_display():
        raise QuadretargetError("--view needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set);"
                                " run without --view, or with --video to write an mp4")
    os.environ.setdefault("MUJOCO_GL", "glfw")


class ViewerObserver(Observer):
    """Closed-loop observer: MuJoCo's passive viewer on the run (see the module docstring)."""

    def __init__(self, reference: Reference, control_dt: float) -> None:
        self.reference = reference
        self.dt = float(control_dt)
        self.stride = max(1, round(1.0 / (VIEW_FPS * self.dt)))
        self.viewer: Any = None
        self.plan: Plan | None = None
        self.n_stand = 0
        self.t0 = 0.0

    def on_start(self, sim: Simulator, n_stand: int, n_ticks: int) -> None:
        import mujoco.viewer

        model, data = getattr(sim, "model", None), getattr(sim, "data", None)
        if not isinstance(model, mujoco.MjModel) or not isinstance(data, mujoco.MjData):
            raise QuadretargetError("--view needs the MuJoCo simulator")
        try:
            self.viewer = mujoco.viewer.launch_passive(model, data)
        except Exception as exc:  # no GLFW window could be made
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise QuadretargetError(f"--view: cannot open the MuJoCo viewer: {msg}") from None
        self.n_stand = n_stand
        self.t0 = _time.perf_counter()

    def on_plan(self, t: float, plan: Plan, accepted: bool) -> None:
        if accepted:
            self.plan = plan

    def on_tick(self, k: int, n: int, state: SimState) -> None:
        v = self.viewer
        if v is None or k % self.stride:
            return
        if not v.is_running():  # the window was closed: go on unwatched
            self.close()
            return
        with v.lock():
            self._draw(v.user_scn, (k - self.n_stand) * self.dt)
        v.sync()
        lag = self.t0 + k * self.dt - _time.perf_counter()
        if lag > 0:  # real-time pacing
            _time.sleep(lag)

    def _draw(self, scn: Any, t: float) -> None:
        import mujoco

        from quadretarget.core.state import POS

        scn.ngeom = 0
        eye = np.eye(3).ravel()
        ref = self.reference
        radius = 0.012
        for ts in np.arange(max(t, 0.0), t + FOOTHOLD_AHEAD, FOOTHOLD_EVERY):
            i = min(int(round(ts / ref.dt)), len(ref.time) - 1)
            for leg in np.flatnonzero(ref.contact[i]):
                if scn.ngeom >= scn.maxgeom - 1:
                    return
                p = ref.pos[i] + ref.foot_rel[i, leg]
                mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                                    np.array([radius, 0.0, 0.0]), p, eye,
                                    np.array(FOOTHOLD_RGBA, dtype=np.float32))
                scn.ngeom += 1
        if self.plan is None:
            return
        com = self.plan.states[:, POS]
        for a, b in zip(com[:-1], com[1:]):
            if scn.ngeom >= scn.maxgeom:
                return
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), eye,
                                np.array(PLAN_RGBA, dtype=np.float32))
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 3.0, a, b)
            scn.ngeom += 1

    def on_end(self, log: ClosedLoopLog) -> None:
        self.close()

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None
