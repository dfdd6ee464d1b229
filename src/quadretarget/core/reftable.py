"""The reference as one table for numba kernels, and its per-time lookups.

A :class:`~quadretarget.core.reference.Reference` of T uniform samples is, for the kernels,
``(time0, dt, table, end, contacts)``: ``table`` (T, TABLE_COLS) rows [eul, pos, omega,
vel, joint (12), foot_rel (12)] (the body part in the state layout of
:mod:`quadretarget.core.state`), the schedule's phase ends (P,) and flags (P, 4). A time
is sampled by index, ``(1 - w) table[i0] + w table[i0 + 1]`` with ``i0``, ``w`` from
``(t - time0) / dt`` (clamped), the arithmetic of :meth:`Reference.interp`; its phase is
``searchsorted(end, t, 'right')`` clamped, as ``ContactSchedule.phase_index``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import quadretarget.core.jit  # noqa: F401 - before the first kernel loads: see its docstring
from quadretarget.core.jit import njit
from quadretarget.core.state import LEGS_0, N_LEGS, POS_0, pack

TABLE_JOINT0 = LEGS_0
TABLE_FOOT0 = LEGS_0 + 3 * N_LEGS
TABLE_COLS = TABLE_FOOT0 + 3 * N_LEGS


def reference_table(ref: Any) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray]:
    """``(time0, dt, table, end, contacts)`` of the reference ``ref`` (module docstring;
    not imported here: the reference module imports this one)."""
    n = len(ref.time)
    table = np.ascontiguousarray(np.concatenate(
        [pack(ref.eul, ref.pos, ref.omega, ref.vel, ref.joint), ref.foot_rel.reshape(n, 12)],
        axis=1), dtype=float)
    table.flags.writeable = False
    return (float(ref.time[0]), float(ref.dt), table,
            np.ascontiguousarray(ref.schedule.end, dtype=float),
            np.ascontiguousarray(ref.schedule.contacts, dtype=np.bool_))


@njit
def phase(end: np.ndarray, t: float) -> int:  # pragma: no cover
    """Index of the phase holding t (``searchsorted(end, t, 'right')`` clamped)."""
    i = int(np.searchsorted(end, t, side="right"))
    if i > len(end) - 1:
        i = len(end) - 1
    return i


@njit
def interp_row(t: float, time0: float, rdt: float, table: np.ndarray,
               out: np.ndarray) -> None:  # pragma: no cover
    """out = reference row at t: (1 - w) table[i0] + w table[i0 + 1], clamped."""
    nt = table.shape[0]
    s = (t - time0) / rdt
    if s < 0.0:
        s = 0.0
    elif s > nt - 1.0:
        s = nt - 1.0
    i0 = int(np.floor(s))
    if i0 > nt - 2:
        i0 = nt - 2
    w = s - i0
    r0 = table[i0]
    r1 = table[i0 + 1]
    for i in range(table.shape[1]):
        out[i] = (1 - w) * r0[i] + w * r1[i]


@njit
def state24(t: float, time0: float, rdt: float, table: np.ndarray, end: np.ndarray,
            contacts: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """out (24,) = the reference state at t: a stance leg (its phase's flags at t) holds its
    world foot position pos + foot_rel, a swinging leg its joint angles."""
    r = np.empty(table.shape[1])
    interp_row(t, time0, rdt, table, r)
    ph = phase(end, t)
    for i in range(LEGS_0):
        out[i] = r[i]
    for leg in range(N_LEGS):
        st = contacts[ph, leg]
        for a in range(3):
            i = 3 * leg + a
            out[LEGS_0 + i] = r[POS_0 + a] + r[TABLE_FOOT0 + i] if st else r[TABLE_JOINT0 + i]
