"""Compatibility names for the original controller's CSV format, which lives in
:mod:`quadretarget.core.csv_format` (read and written through ``Reference.from_csv`` and
``Reference.to_csv``)."""

from __future__ import annotations

from pathlib import Path

from quadretarget.core.csv_format import CONTACT_FILE, STATE_FILE
from quadretarget.core.reference import Reference

__all__ = ["CONTACT_FILE", "STATE_FILE", "read_csv_reference", "write_csv_reference"]


def read_csv_reference(directory: str | Path, robot: str = "mini_cheetah") -> Reference:
    """Reference from the original CSV pair in ``directory``, for target ``robot``."""
    return Reference.from_csv(directory, robot)


def write_csv_reference(ref: Reference, directory: str | Path) -> Path:
    """Write ``ref`` as contact_post.csv + state_post.csv in ``directory`` (atomically)."""
    return ref.to_csv(directory)
