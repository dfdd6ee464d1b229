"""Result of a DDP solve: a dataclass with a status enum (never NaN)."""

from __future__ import annotations

import dataclasses

import numpy as np

from quadretarget.core.status import SolveStatus

__all__ = ["SolveResult", "SolveStatus"]


@dataclasses.dataclass(frozen=True)
class SolveResult:
    """Solution of one multi-phase problem (N nodes, nx states, nu controls).

    Attributes:
      status: how the solve ended (see :class:`SolveStatus`).
      xs: (N+1, nx) states before each node's reset map ("minus" states).
      xs_plus: (N+1, nx) states after the reset map (equal to ``xs`` where no reset).
      us: (N, nu) controls.
      K: (N, nu, nx) feedback gains on ``xs_plus``; kff: (N, nu) feed-forward steps.
      cost: total cost of the returned trajectory (with the final penalty parameters).
      iterations: accepted DDP sweeps; outer: outer (penalty update) iterations run.
      dv: predicted decrease of the last backward pass (<= 0).
      finite: always True for a returned trajectory (checked); kept explicit for users.
    """

    status: SolveStatus
    xs: np.ndarray
    xs_plus: np.ndarray
    us: np.ndarray
    K: np.ndarray
    kff: np.ndarray
    cost: float
    iterations: int
    outer: int
    dv: float

    @property
    def finite(self) -> bool:
        return bool(
            np.isfinite(self.xs).all() and np.isfinite(self.us).all() and np.isfinite(self.K).all()
        )
