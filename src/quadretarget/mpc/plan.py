"""Compatibility names: the MPC's :class:`Plan` lives in :mod:`quadretarget.core.plan`, the
measured-state helper :func:`measured_state` in :mod:`quadretarget.core.measure`."""

from quadretarget.core.measure import measured_state
from quadretarget.core.plan import Plan

__all__ = ["Plan", "measured_state"]
