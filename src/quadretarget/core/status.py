"""How a DDP solve ended: :class:`SolveStatus`, shared by the solver's result and the MPC's plan."""

from __future__ import annotations

import enum


class SolveStatus(str, enum.Enum):
    """How a solve ended.

    CONVERGED: the predicted decrease fell below tolerance and the constraints held.
    ITERATION_LIMIT: the iteration budget was used up (the normal case in MPC, 3 x 1).
    LINE_SEARCH_FAILED: no step gave enough decrease; the last accepted iterate is returned.
    REGULARIZATION_FAILED: Q_uu stayed indefinite up to the largest regularization.
    NONFINITE: a roll-out or derivative became NaN/inf; the warm start is returned.

    A ``str`` enum: a member equals its value (``SolveStatus.NONFINITE == "nonfinite"``) and
    ``str()`` gives the value, so code and files that used the status names keep working.
    """

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration_limit"
    LINE_SEARCH_FAILED = "line_search_failed"
    REGULARIZATION_FAILED = "regularization_failed"
    NONFINITE = "nonfinite"

    def __str__(self) -> str:
        return self.value

    @property
    def usable(self) -> bool:
        """True when the returned trajectory comes from at least one accepted iterate."""
        return self in (SolveStatus.CONVERGED, SolveStatus.ITERATION_LIMIT)
