"""The MPC's output (:class:`Plan`) and the measured-state helper."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.robots.kinematics import foot_positions
from quadretarget.robots.model import Robot

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.reference import ContactSchedule


@dataclasses.dataclass(frozen=True)
class Plan:
    """One MPC solution, time-stamped: entry k covers ``[t0 + k dt, t0 + (k+1) dt)``.

    Attributes:
      t0: time of the request (the measured state's time), s.
      dt: node step, s.
      states: (N+1, 24) planned HKD states (layout :mod:`quadretarget.hkd.layout`); entry
        k is the state at the start of node k after any reset map, i.e. leg qd is the
        world foot-sphere centre (m) if ``contacts[k]`` says stance, else joint angles.
        The last row is the terminal state (meaning of ``contacts[N-1]``).
      forces: (N, 4, 3) world-frame ground-reaction force per leg, N (zero in swing).
      contacts: (N, 4) bool planned stance flags per node (FR, FL, HR, HL).
      footholds: (4, 3) world foot-sphere centre, m, where each leg touches down next
        within the horizon; where none does: the current foothold (stance) or the
        terminal swing foot projected to the ground.
      status: solver status name (``quadretarget.solver.SolveStatus`` value).
      solve_ms: wall time of the solve, ms.
      schedule: the contact schedule the MPC planned on (its ``contacts`` are this
        schedule at each node's middle); the low level and the closed loop take their
        contact timing (swing windows, scheduled stance) from it.
    """

    t0: float
    dt: float
    states: np.ndarray
    forces: np.ndarray
    contacts: np.ndarray
    footholds: np.ndarray
    status: str
    solve_ms: float
    schedule: ContactSchedule

    @property
    def nodes(self) -> int:
        return len(self.forces)

    @property
    def times(self) -> np.ndarray:
        """(N,) start time of each entry, s."""
        return self.t0 + self.dt * np.arange(self.nodes)

    def at(self, t: float) -> int:
        """Index k of the entry with t_k <= t < t_(k+1), clamped to [0, N-1]."""
        k = int(np.floor((t - self.t0) / self.dt + 1e-9))
        return min(max(k, 0), self.nodes - 1)


def measured_state(
    robot: Robot,
    com_pos: np.ndarray,
    eul: np.ndarray,
    omega_body: np.ndarray,
    vel_world: np.ndarray,
    q: np.ndarray,
    feet_world: np.ndarray | None,
    contact: np.ndarray,
) -> np.ndarray:
    """HKD state (24,) from measurements.

    com_pos (3,) CoM world, m; eul (3,) [yaw, pitch, roll]; omega_body (3,) rad/s;
    vel_world (3,) CoM velocity, m/s; q (12,) canonical joint angles; feet_world (4,3)
    world foot-sphere centres (None: computed by FK from q and the pose); contact (4,)
    bool: the stance flags the MPC expects at this time (``HKDMPC.contact_at(t)``) -
    stance legs get their full-FK foot position (z not zeroed), swing legs their joints.
    """
    arrs = [np.asarray(a, dtype=float) for a in (com_pos, eul, omega_body, vel_world, q)]
    shapes = [(3,), (3,), (3,), (3,), (12,)]
    for a, s in zip(arrs, shapes, strict=True):
        if a.shape != s or not np.all(np.isfinite(a)):
            raise QuadretargetError(f"measured state part has shape {a.shape} (need {s}) or NaN")
    p, e, w, v, qj = arrs
    if feet_world is None:
        from quadretarget.spatial import rot_zyx

        R = rot_zyx(e)
        feet_world = p + (foot_positions(robot, qj) - robot.com_offset) @ R.T
    feet = np.asarray(feet_world, dtype=float).reshape(4, 3)
    c = np.asarray(contact, dtype=bool).reshape(4)
    qd = np.where(c[:, None], feet, qj.reshape(4, 3)).ravel()
    return np.concatenate([e, p, w, v, qd])
