"""Argument checks and JSON clean-up shared by the evaluation commands."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from quadretarget.errors import QuadretargetError


def check_out_dir(out: str | Path) -> Path:
    """``--out``: may exist as a directory; its parent must exist."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise QuadretargetError(f"--out {p} exists and is not a directory")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise QuadretargetError(f"--out {p}: parent directory {parent} does not exist")
    return p


def check_duration(duration: float | None, max_s: float | None = None) -> float | None:
    """``--duration``: None (the reference's length) or positive seconds, at most ``max_s``."""
    if duration is None:
        return None
    d = float(duration)
    if not (math.isfinite(d) and d > 0):
        raise QuadretargetError(f"--duration must be a positive number of seconds, got {duration}")
    if max_s is not None and d > max_s:
        raise QuadretargetError(f"--duration {d} s is too long (at most {max_s:g} s)")
    return d


def check_latency(latency: float | None) -> float | None:
    """``--latency``: None (measured solve times) or a finite number of seconds >= 0."""
    if latency is None:
        return None
    v = float(latency)
    if not (math.isfinite(v) and v >= 0):
        raise QuadretargetError(f"--latency must be a number of seconds >= 0, got {latency}")
    return v


def json_safe(v: Any) -> Any:
    """Plain JSON values: numpy scalars to Python numbers, NaN/inf to null, recursively."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
