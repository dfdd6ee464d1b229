"""The log of one closed-loop run (:class:`ClosedLoopLog`) and its ``log.npz`` writer."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class ClosedLoopLog:
    """Per control tick (K ticks of the tracking part, reference time >= 0) and per replan.

    Attributes:
      time: (K,) reference time, s.
      com: (K, 3) CoM position, world, m.  com_vel: (K, 3) CoM velocity, world, m/s.
      eul: (K, 3) [yaw, pitch, roll], rad.  omega: (K, 3) body angular velocity, rad/s.
      base_pos: (K, 3) base-link origin, world, m.
      q, qd: (K, 12) joint angles rad / velocities rad/s, project convention.
      tau: (K, 12) commanded torque, N m (before the simulator's clipping).
      foot_contact: (K, 4) bool, feet touching the ground in the simulator.
      stance: (K, 4) bool, scheduled stance in the plan in use
        (its ``schedule``).
      ref_state: (K, 24) reference HKD state (:mod:`quadretarget.core.state`) at
        ``time``.
      plan_age: (K,) s since the plan in use was requested.
      replan_time: (M,) reference time of each request, s.
      solve_ms: (M,) wall time of each solve, ms.  solve_ok: (M,) bool, plan accepted.
      fell: whether the fall detector fired.  fall_reason: why ("" if not).
      survived_s: reference time reached, s.  duration_s: requested duration, s.
      wall_s: wall time of the loop (stand-up included), s.  sim_s: simulated time, s.
      mass_kg: the target model's total mass, kg (NaN: not known, no cost of transport).
      torque_limits: (12,) N m, the simulator's symmetric clip of ``tau`` (inf: none).
    """

    time: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    eul: np.ndarray
    omega: np.ndarray
    base_pos: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    foot_contact: np.ndarray
    stance: np.ndarray
    ref_state: np.ndarray
    plan_age: np.ndarray
    replan_time: np.ndarray
    solve_ms: np.ndarray
    solve_ok: np.ndarray
    fell: bool
    fall_reason: str
    survived_s: float
    duration_s: float
    wall_s: float
    sim_s: float
    mass_kg: float = math.nan
    torque_limits: np.ndarray = dataclasses.field(
        default_factory=lambda: np.full(12, np.inf))

    @property
    def applied_tau(self) -> np.ndarray:
        """(K, 12) N m: ``tau`` as the simulator applied it (clipped to ``torque_limits``)."""
        lim = np.asarray(self.torque_limits, dtype=float)
        return np.asarray(np.clip(self.tau, -lim, lim), dtype=float)

    def save_npz(self, path: str) -> None:
        """Write every field to ``path`` (.npz; strings and scalars as 0-d arrays)."""
        data = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **data)  # type: ignore[arg-type]
