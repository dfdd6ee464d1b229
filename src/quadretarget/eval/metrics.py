"""Tracking metrics of a closed-loop run (``metrics.json``).

Velocities are compared in the heading frame: the measured CoM velocity rotated by the
measured yaw, the reference's by the reference's yaw (vx forward, vy left). Angles are
compared with the yaw difference wrapped to (-pi, pi]. RMS over the ticks tracked.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadretarget.eval.closed_loop import ClosedLoopLog

RMS_KEYS = ("vx", "vy", "z", "roll", "pitch", "yaw")


def heading_velocity(vel: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(K, 2) [forward, left] velocity from world ``vel`` (K, 3) and heading ``yaw`` (K,)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]], axis=1)


def tracked_series(log: ClosedLoopLog) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per RMS key the (measured, reference) series (K,) each, units m/s, m, rad."""
    ref = log.ref_state
    v_meas = heading_velocity(log.com_vel, log.eul[:, 0])
    v_ref = heading_velocity(ref[:, 9:12], ref[:, 0])
    yaw_ref = ref[:, 0]
    yaw_meas = yaw_ref + np.angle(np.exp(1j * (log.eul[:, 0] - yaw_ref)))
    return {
        "vx": (v_meas[:, 0], v_ref[:, 0]),
        "vy": (v_meas[:, 1], v_ref[:, 1]),
        "z": (log.com[:, 2], ref[:, 5]),
        "roll": (log.eul[:, 2], ref[:, 2]),
        "pitch": (log.eul[:, 1], ref[:, 1]),
        "yaw": (yaw_meas, yaw_ref),
    }


def _pct(a: np.ndarray, p: float) -> float:
    return float(np.percentile(a, p)) if len(a) else float("nan")


def compute_metrics(log: ClosedLoopLog) -> dict[str, Any]:
    """The ``metrics.json`` dictionary of a run."""
    rms: dict[str, float | None] = {}
    for key, (meas, ref) in tracked_series(log).items():
        rms[key] = float(np.sqrt(np.mean((meas - ref) ** 2))) if len(meas) else None
    ms = np.asarray(log.solve_ms, dtype=float)
    running = ms[1:] if len(ms) > 1 else ms  # the first, initial solve is reported apart
    return {
        "fell": bool(log.fell),
        "fall_reason": str(log.fall_reason),
        "survived_s": round(float(log.survived_s), 4),
        "duration_s": round(float(log.duration_s), 4),
        "rms": rms,
        "solve_ms": {
            "median": _pct(running, 50),
            "p90": _pct(running, 90),
            "max": float(running.max()) if len(running) else float("nan"),
            "mean": float(running.mean()) if len(running) else float("nan"),
            "initial": float(ms[0]) if len(ms) else float("nan"),
            "count": int(len(ms)),
            "failed": int(np.count_nonzero(~np.asarray(log.solve_ok, dtype=bool))),
        },
        "realtime_factor": float(log.sim_s / log.wall_s) if log.wall_s > 0 else math.inf,
        "sim_s": round(float(log.sim_s), 4),
        "wall_s": float(log.wall_s),
    }
