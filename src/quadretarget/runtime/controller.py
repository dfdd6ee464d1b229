"""What the closed loop needs of a receding-horizon controller (``quadretarget.mpc.HKDMPC``).

(Defined here until ``quadretarget.core.controller`` provides the same Protocol.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.mpc.plan import Plan


class Controller(Protocol):
    """A planner the runner asks for a :class:`~quadretarget.mpc.plan.Plan` every replan."""

    def contact_at(self, t: float) -> np.ndarray:
        """(4,) bool stance flags the controller assumes for the state measured at ``t``."""
        ...

    def solve(self, t: float, x: np.ndarray) -> Plan:
        """A plan from the measured HKD state ``x`` (24,) at reference time ``t``, s."""
        ...
