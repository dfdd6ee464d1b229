"""Result of a DDP solve: a dataclass with a status enum (never NaN)."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np


class SolveStatus(enum.Enum):
    """How a solve ended.

    CONVERGED: the predicted decrease fell below tolerance and the constraints held.
    ITERATION_LIMIT: the iteration budget was used up (the normal case in MPC, 3 x 1).
    LINE_SEARCH_FAILED: no step gave enough decrease; the last accepted iterate is returned.
    REGULARIZATION_FAILED: Q_uu stayed indefinite up to the largest regularization.
    NONFINITE: a roll-out or derivative became NaN/inf; the warm start is returned.
    """

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration_limit"
    LINE_SEARCH_FAILED = "line_search_failed"
    REGULARIZATION_FAILED = "regularization_failed"
    NONFINITE = "nonfinite"

    @property
    def usable(self) -> bool:
        """True when the returned trajectory comes from at least one accepted iterate."""
        return self in (SolveStatus.CONVERGED, SolveStatus.ITERATION_LIMIT)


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
