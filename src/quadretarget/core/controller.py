"""What the closed loop needs of an MPC: the :class:`Controller` protocol.

:class:`quadretarget.mpc.HKDMPC` satisfies it; the closed loop types its ``mpc`` with it.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from quadretarget.core.plan import Plan
from quadretarget.core.reference import Reference

__all__ = ["Controller"]


@runtime_checkable
class Controller(Protocol):
    """A receding-horizon controller over a :class:`~quadretarget.core.reference.Reference`.

    reference: the reference it tracks (its schedule gives the contact timing).
    contact_at(t): (4,) bool stance flags (FR, FL, HR, HL) the controller expects at time
      ``t`` (s): the legs a measured state at ``t`` must give as feet.
    solve(t, x): the :class:`~quadretarget.core.plan.Plan` from the measured HKD state
      ``x`` (24,) (:mod:`quadretarget.core.state`, see
      :func:`quadretarget.core.measure.measured_state`) at time ``t`` (s).
    """

    @property
    def reference(self) -> Reference: ...

    def contact_at(self, t: float) -> np.ndarray: ...

    def solve(self, t: float, x: np.ndarray) -> Plan: ...

    def set_velocity_bias(self, bias: np.ndarray) -> None:
        """Track the reference velocity plus ``bias`` (2,) m/s, forward and left in the
        reference's heading, from the next solve on."""
        ...

    def set_attitude_bias(self, bias: np.ndarray) -> None:
        """Track the reference pitch and roll plus ``bias`` (2,) rad (pitch, roll), from
        the next solve on."""
        ...

    def set_measured_feet(self, feet: np.ndarray | None) -> None:
        """The measured feet (4, 3) world m, for the next solves (where a leg that lifted
        off stands: the legs' distance constraint)."""
        ...
