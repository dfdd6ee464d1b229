"""The log of one closed-loop run (:class:`ClosedLoopLog`), its per-tick recorder
(:class:`LogWriter`) and its ``log.npz`` writer.

A run's per-tick arrays (:data:`TICK_FIELDS`, float64 and bool) take 630 bytes a tick,
315 kB per simulated second at 500 Hz (189 MB for 10 minutes). :class:`LogWriter` keeps
them in memory, pre-sized, for a short run; for a long one it holds one chunk of ticks at
a time and streams each full chunk to a temporary file per field, and the log's arrays
are then read-only memory maps of those files (the files are unnamed: they go when the
last array using them does). Memory stays flat however long the run; the arrays, the log
and its ``log.npz`` are the same either way (``tests/test_log_writer.py``).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from typing import IO, Any

import numpy as np

from quadretarget.core.contacts import LEG_PAIR_NAMES
from quadretarget.core.state import NX

# per-tick fields of the log: name -> (shape of one tick's entry, dtype)
TICK_FIELDS: dict[str, tuple[tuple[int, ...], type]] = {
    "time": ((), float), "com": ((3,), float), "com_vel": ((3,), float),
    "eul": ((3,), float), "omega": ((3,), float), "base_pos": ((3,), float),
    "q": ((12,), float), "qd": ((12,), float), "tau": ((12,), float),
    "foot_contact": ((4,), bool), "stance": ((4,), bool),
    "ref_state": ((NX,), float), "plan_age": ((), float),
    "leg_contact": ((6,), bool),
}


def leg_contact_ticks(leg_contact: np.ndarray) -> dict[str, int]:
    """Ticks of leg-leg contact of per-tick flags ``leg_contact`` (K, 6) (columns
    :data:`LEG_PAIR_NAMES`): ``total``, the ticks with any pair in contact, then per pair
    (``{"total": 14, "FR-FL": 12, ...}``)."""
    c = np.asarray(leg_contact, dtype=bool).reshape(-1, len(LEG_PAIR_NAMES))
    out = {"total": int(np.count_nonzero(c.any(axis=1)))}
    out.update({name: int(n) for name, n in zip(LEG_PAIR_NAMES, c.sum(axis=0), strict=True)})
    return out


class LogWriter:
    """The per-tick arrays of a run of at most ``n`` ticks (:data:`TICK_FIELDS`).

    ``chunk`` None: all in memory, pre-sized to ``n`` ticks. Else ticks are gathered
    ``chunk`` at a time and each full chunk is appended to a temporary file per field (in
    ``spill_dir``, default the system's temporary folder); :meth:`arrays` gives read-only
    memory maps of those files. :meth:`add` takes one tick's values by field name.
    """

    def __init__(self, n: int, chunk: int | None = None,
                 spill_dir: str | None = None) -> None:
        if chunk is not None and chunk < 1:
            raise ValueError("chunk must be at least one tick")
        self.n = 0  # ticks added
        self.capacity = int(n)
        rows = self.capacity if chunk is None else min(int(chunk), self.capacity)
        self._i = 0  # rows of the buffer in use
        self._buf: dict[str, np.ndarray] = {
            k: np.zeros((rows, *shape), dtype) for k, (shape, dtype) in TICK_FIELDS.items()}
        self._rows = list(self._buf.values())  # the buffers in TICK_FIELDS' order
        self._files: dict[str, IO[bytes]] | None = None
        if chunk is not None:
            self._files = {k: tempfile.TemporaryFile(prefix=f"quadretarget-log-{k}-",
                                                     dir=spill_dir) for k in TICK_FIELDS}

    @property
    def streamed(self) -> bool:
        """Whether the ticks go to temporary files (``chunk`` given)."""
        return self._files is not None

    def add(self, **values: Any) -> None:
        """One tick: a value for every field (broadcast into its row)."""
        i = self._i
        for k, v in values.items():
            self._buf[k][i] = v
        self._next()

    def add_row(self, *values: Any) -> None:
        """One tick: a value for every field, in :data:`TICK_FIELDS`' order (the closed
        loop's per-tick call: :meth:`add` without the keywords)."""
        i = self._i
        for buf, v in zip(self._rows, values, strict=True):
            buf[i] = v
        self._next()

    def _next(self) -> None:
        self._i += 1
        self.n += 1
        if self._files is not None and self._i == len(self._rows[0]):
            self._flush()

    def _flush(self) -> None:
        assert self._files is not None
        i = self._i
        for k, fh in self._files.items():
            fh.write(self._buf[k][:i].data.cast("B"))
        self._i = 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The ticks recorded. In memory: the arrays themselves when the run filled them
        (no copy of a long run's log), else copies of their first ``n`` rows. Streamed:
        read-only arrays mapped from the files (the buffer is released)."""
        if self._files is None:
            if self.n == self.capacity:
                return dict(self._buf)
            return {k: v[: self.n].copy() for k, v in self._buf.items()}
        if self._i:
            self._flush()
        out: dict[str, np.ndarray] = {}
        for k, (shape, dtype) in TICK_FIELDS.items():
            fh = self._files[k]
            fh.flush()
            if self.n == 0:
                out[k] = np.zeros((0, *shape), dtype)
            else:
                mm = np.memmap(fh, dtype=dtype, mode="r", shape=(self.n, *shape))
                out[k] = mm.view(np.ndarray)  # a plain array; the map keeps the file
            fh.close()
        self._buf = {k: v[:0] for k, v in self._buf.items()}
        self._rows = list(self._buf.values())
        return out


@dataclasses.dataclass(frozen=True)
class ClosedLoopLog:
    """Per control tick (K ticks of the tracking part, reference time >= 0) and per replan.

    The per-tick arrays come from :class:`LogWriter`: for a long run read-only memory maps
    of temporary files (copy one to change it), else ordinary arrays.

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
      leg_contact: (K, 6) bool, two legs touch each other in the simulator, per pair
        (:data:`LEG_PAIR_NAMES`; all False without self-collision); counted in
        :attr:`leg_contact_ticks`.
      replan_time: (M,) reference time of each request, s.
      solve_ms: (M,) wall time of each solve, ms.  solve_ok: (M,) bool, plan accepted.
      fell: whether the fall detector fired.  fall_reason: why ("" if not).
      survived_s: reference time reached, s.  duration_s: requested duration, s.
      wall_s: wall time of the loop (stand-up included), s.  sim_s: simulated time, s.
      compile_s: wall time of the loop spent compiling numba kernels, s (0 but on a
        machine's first run, when numba's cache is empty; see
        :class:`~quadretarget.core.jit.CompileClock`).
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
    compile_s: float = 0.0
    mass_kg: float = math.nan
    torque_limits: np.ndarray = dataclasses.field(
        default_factory=lambda: np.full(12, np.inf))
    leg_contact: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((0, 6), dtype=bool))

    @property
    def leg_contact_ticks(self) -> dict[str, int]:
        """Ticks with two legs in contact: ``total`` and per pair (:func:`leg_contact_ticks`)."""
        return leg_contact_ticks(self.leg_contact)

    @property
    def applied_tau(self) -> np.ndarray:
        """(K, 12) N m: ``tau`` as the simulator applied it (clipped to ``torque_limits``)."""
        lim = np.asarray(self.torque_limits, dtype=float)
        return np.asarray(np.clip(self.tau, -lim, lim), dtype=float)

    def save_npz(self, path: str) -> None:
        """Write every field to ``path`` (.npz; strings and scalars as 0-d arrays), and
        ``leg_contact_ticks`` (7,) int with its names ``leg_contact_names`` (7,) (``total``,
        then :data:`LEG_PAIR_NAMES`)."""
        data = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        ticks = self.leg_contact_ticks
        data["leg_contact_ticks"] = np.array(list(ticks.values()), dtype=np.int64)
        data["leg_contact_names"] = np.array(list(ticks))
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **data)  # type: ignore[arg-type]
