"""Compatibility names: :class:`Reference` and :class:`ContactSchedule` live in
:mod:`quadretarget.core.reference` and :mod:`quadretarget.core.schedule`."""

from quadretarget.core.reference import STATE_DIM, Reference
from quadretarget.core.schedule import ContactSchedule

__all__ = ["STATE_DIM", "ContactSchedule", "Reference"]
