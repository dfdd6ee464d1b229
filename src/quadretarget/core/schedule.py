"""The contact schedule: phases of constant stance flags, contiguous in time.

Legs FR, FL, HR, HL (index 0..3); times in s on the reference's clock. Stored inside a
reference file (``phase_contacts``, ``phase_start``, ``phase_end``, see
:mod:`quadretarget.core.reference`) and in the original CSV format's ``contact_post.csv``
(:mod:`quadretarget.core.csv_format`).
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from quadretarget.config import preset_path, read_yaml
from quadretarget.errors import QuadretargetError

MPC_PRESET = "mpc_default"  # the MPC preset whose node grid references are built on


def true_runs(x: np.ndarray) -> list[tuple[int, int]]:
    """[i0, i1) of every run of True in a 1-D bool array (e.g. one leg's stance flags)."""
    d = np.diff(np.concatenate([[0], np.asarray(x).astype(int), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


@dataclass(frozen=True)
class NodeTiming:
    """The MPC's node grid, as a reference built for it needs it.

    dt: s, the node step (a reference's sample step); min_phase_nodes: the shortest
    contact phase, in nodes, that a reference should hand the MPC (its schedule clean-up
    merges shorter ones). Read from the MPC preset (``dt``, ``min_phase_nodes``), the one
    place they are written, without importing the MPC.
    """

    dt: float
    min_phase_nodes: int

    @property
    def min_phase(self) -> float:
        """s, the shortest phase: ``min_phase_nodes`` node steps."""
        return self.min_phase_nodes * self.dt


def node_timing(mpc_preset: str = MPC_PRESET) -> NodeTiming:
    """:class:`NodeTiming` of the MPC preset ``mpc_preset`` (name or YAML path)."""
    path = preset_path(mpc_preset)
    data = read_yaml(path)
    try:
        dt, n = float(data["dt"]), data["min_phase_nodes"]
    except (KeyError, TypeError, ValueError):
        raise QuadretargetError(f"{path.name}: needs a number dt and an integer min_phase_nodes") from None
    if not (np.isfinite(dt) and dt > 0) or isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise QuadretargetError(f"{path.name}: dt must be > 0 and min_phase_nodes an integer >= 1")
    return NodeTiming(dt, n)


@dataclass(frozen=True)
class ContactSchedule:
    """Phases of constant contact, contiguous in time.

    contacts: [P,4] bool stance flags (FR, FL, HR, HL); start, end: [P] s, end[i] == start[i+1].
    """

    contacts: np.ndarray
    start: np.ndarray
    end: np.ndarray
    # ``end`` as Python floats, set from it (see __post_init__)
    _end_list: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.contacts, dtype=bool)
        s = np.asarray(self.start, dtype=float)
        e = np.asarray(self.end, dtype=float)
        if c.ndim != 2 or c.shape[1] != 4 or s.shape != (len(c),) or e.shape != (len(c),):
            raise QuadretargetError(
                f"contact schedule needs contacts [P,4], start [P], end [P]; got "
                f"{c.shape}, {s.shape}, {e.shape}"
            )
        if len(c) == 0:
            raise QuadretargetError("contact schedule has no phases")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(e))):
            raise QuadretargetError("contact schedule has non-finite phase times")
        if np.any(e <= s) or np.any(np.abs(s[1:] - e[:-1]) > 1e-9):
            raise QuadretargetError("contact schedule phases must be contiguous and of positive length")
        if not c.any():
            raise QuadretargetError("contact schedule has no stance at all: nothing can support the robot")
        object.__setattr__(self, "contacts", c)
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "end", e)
        # the phase ends as Python floats: a single time's phase by bisect, ~10x faster
        # than numpy's searchsorted and clip on a scalar (the closed loop asks every tick)
        object.__setattr__(self, "_end_list", e.tolist())

    @property
    def n_phases(self) -> int:
        return len(self.contacts)

    def phase_index(self, t: np.ndarray | float) -> np.ndarray:
        """Index of the phase holding time(s) ``t`` (clamped to the first/last phase)."""
        idx = np.searchsorted(self.end, np.asarray(t, dtype=float), side="right")
        return np.clip(idx, 0, self.n_phases - 1)

    def _scalar_index(self, t: float) -> int:
        """:meth:`phase_index` of one time, by bisect on the phase ends (a NaN, like
        searchsorted's, falls after every end: the last phase)."""
        ends = self._end_list
        return min(bisect_right(ends, t), len(ends) - 1)

    def contact_at(self, t: np.ndarray | float) -> np.ndarray:
        """Stance flags [..., 4] at time(s) ``t``."""
        if type(t) is float:  # one time (the closed loop, every tick): its row
            row: np.ndarray = self.contacts[self._scalar_index(t)]
            return row
        flags: np.ndarray = self.contacts[self.phase_index(t)]
        return flags

    @classmethod
    def from_samples(cls, time: np.ndarray, contact: np.ndarray) -> ContactSchedule:
        """Phases from per-sample contact flags [T,4] at uniform times [T]."""
        time = np.asarray(time, dtype=float)
        contact = np.asarray(contact, dtype=bool)
        if len(time) < 2:
            raise QuadretargetError("need at least two samples to build a contact schedule")
        dt = time[1] - time[0]
        change = np.flatnonzero(np.any(contact[1:] != contact[:-1], axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(time)]])
        return cls(contacts=contact[starts], start=time[starts], end=time[0] + ends * dt)
