"""Argument checks and JSON clean-up shared by the evaluation commands.

The checks are :mod:`quadretarget.checks`' with the evaluation's ranges (the command
line applies the same through argparse types); library callers of ``execute`` and
``reproduce`` get them here.

Limits: ``--latency`` in [0, :data:`LATENCY_MAX_S`] s; ``--duration`` in (0,
:data:`RUN_MAX_S`] s; a reference longer than :data:`LONG_RUN_S` (10 min) is tracked in
full only with ``--allow-long`` (or a part of it with ``--duration``), the message giving
the memory the run's log would need (:func:`run_memory_mb`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from quadretarget.checks import check_number, check_out_path
from quadretarget.errors import QuadretargetError

LATENCY_MAX_S = 1.0  # s; two MPC horizons (0.46 s each)
RUN_MAX_S = 3600.0  # s, the longest --duration of one closed-loop run
LONG_RUN_S = 600.0  # s, longer references need --allow-long or --duration
# peak memory of a retarget run (run_memory_mb), measured: peak RSS of `retarget
# --latency 0.003` along the built-in trot, 359 MB for 10 s and 403 MB for 60 s
MB_PER_RUN_S = 0.87  # MB per tracked second (the log, 500 samples/s, and its copies)
MB_BASE = 350.0  # MB, the process itself (simulator, MPC, plotting loaded)


def check_out_dir(out: str | Path) -> Path:
    """``--out``: a folder that can be created or written (:func:`checks.check_out_path`)."""
    return check_out_path(out, "--out", directory=True)


def check_duration(duration: float | None, max_s: float | None = RUN_MAX_S) -> float | None:
    """``--duration``: None (the reference's length) or positive seconds, at most ``max_s``."""
    if duration is None:
        return None
    return float(check_number(duration, "--duration", 0, max_s, lo_open=True, unit="s"))


def check_latency(latency: float | None) -> float | None:
    """``--latency``: None (measured solve times) or finite seconds in [0, LATENCY_MAX_S]."""
    if latency is None:
        return None
    return float(check_number(latency, "--latency", 0, LATENCY_MAX_S, unit="s"))


def run_memory_mb(seconds: float) -> float:
    """Estimated peak memory, MB, of a closed-loop run tracking ``seconds`` s."""
    return MB_BASE + MB_PER_RUN_S * float(seconds)


def check_run_length(ref_duration: float, duration: float | None, allow_long: bool,
                     where: str = "reference") -> None:
    """Refuse to track more than :data:`LONG_RUN_S` of a reference unless ``duration``
    (an explicit --duration) or ``allow_long`` (--allow-long) asks for it."""
    if duration is not None or allow_long or ref_duration <= LONG_RUN_S:
        return
    raise QuadretargetError(
        f"{where} is {ref_duration / 60:.1f} min long, over the limit of {LONG_RUN_S / 60:g}"
        f" min for one run (estimated memory {run_memory_mb(ref_duration) / 1024:.1f} GB);"
        " track part of it with --duration S or all of it with --allow-long")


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
