"""The MPC's output: :class:`Plan`, one time-stamped solution of the receding horizon."""

from __future__ import annotations

import dataclasses

import numpy as np

from quadretarget.core.schedule import ContactSchedule
from quadretarget.core.status import SolveStatus

__all__ = ["Plan", "SolveStatus"]


@dataclasses.dataclass(frozen=True)
class Plan:
    """One MPC solution, time-stamped: entry k covers ``[t0 + k dt, t0 + (k+1) dt)``.

    Attributes:
      t0: time of the request (the measured state's time), s.
      dt: node step, s.
      states: (N+1, 24) planned HKD states (layout :mod:`quadretarget.core.state`); entry
        k is the state at the start of node k after any reset map, i.e. a leg holds the
        world foot-sphere centre (m) if ``contacts[k]`` says stance, else joint angles.
        The last row is the terminal state (meaning of ``contacts[N-1]``).
      forces: (N, 4, 3) world-frame ground-reaction force per leg, N (zero in swing).
      contacts: (N, 4) bool planned stance flags per node (FR, FL, HR, HL).
      footholds: (4, 3) world foot-sphere centre, m, where each leg touches down next
        within the horizon; where none does: the current foothold (stance) or the
        terminal swing foot projected to the ground.
      status: how the solve ended (:class:`~quadretarget.core.status.SolveStatus`; its
        value name is accepted and converted, and the member equals that name).
      solve_ms: wall time of the solve, ms.
      schedule: the contact schedule the MPC planned on (its ``contacts`` are this
        schedule at each node's middle); the low level and the closed loop take their
        contact timing (swing windows, scheduled stance) from it, so contact timing has
        one source: the plan in use.
      gains: (N, 12, 12) or None: the solver's feedback of the stance forces (N, world, per
        leg FR FL HR HL) on the body state (:data:`~quadretarget.core.state.BODY`: eul,
        pos, omega, vel) at each node: ``f = forces[k] + gains[k] (x - states[k])``.
    """

    t0: float
    dt: float
    states: np.ndarray
    forces: np.ndarray
    contacts: np.ndarray
    footholds: np.ndarray
    status: SolveStatus
    solve_ms: float
    schedule: ContactSchedule
    gains: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", SolveStatus(self.status))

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
