"""Foot contacts of a roll-out: raw toe/ground collisions, the paper's debounce, phases.

Raw contacts come from the simulator's collision test of each toe link with the ground
(:class:`quadretarget.source.env.SourceEnv` records them after every 1 kHz sub-step and at
every policy step). Feet sometimes double-tap at touchdown or graze the ground in swing;
:func:`debounce` removes that (paper: once a contact is detected it is averaged over the
next five steps and is active if the average exceeds 0.5; it and the gait classification
live in :mod:`quadretarget.core.contacts`, re-exported here). :func:`contact_phases` turns
the debounced flags into a :class:`quadretarget.core.schedule.ContactSchedule` and
:func:`footholds` gives each stance its foothold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadretarget.core.contacts import PAIRS, DebounceConfig, classify_gait, debounce, stride_period
from quadretarget.core.schedule import ContactSchedule
from quadretarget.errors import QuadretargetError

__all__ = [
    "PAIRS", "DebounceConfig", "Stance", "classify_gait", "contact_phases", "debounce",
    "footholds", "stances", "stride_period",
]


def contact_phases(time: np.ndarray, contact: np.ndarray) -> ContactSchedule:
    """The :class:`~quadretarget.core.schedule.ContactSchedule` of flags (T, 4) at uniform
    times (T,): one phase per run of constant flags."""
    return ContactSchedule.from_samples(time, contact)


@dataclass(frozen=True)
class Stance:
    """One stance of one leg: samples ``[i0, i1)``, times s, foothold (3,) world, m (the
    mean toe-sphere centre over the stance)."""

    leg: int
    i0: int
    i1: int
    t0: float
    t1: float
    foothold: np.ndarray


def stances(time: np.ndarray, contact: np.ndarray, toe_pos: np.ndarray) -> list[Stance]:
    """Every stance interval of every leg, in time order, with its foothold.

    time (T,) s; contact (T, 4) debounced flags; toe_pos (T, 4, 3) world toe centres."""
    time = np.asarray(time, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    toe_pos = np.asarray(toe_pos, dtype=float)
    if contact.shape != (len(time), 4) or toe_pos.shape != (len(time), 4, 3):
        raise QuadretargetError("stances need time (T,), contact (T,4) and toe_pos (T,4,3)")
    dt = time[1] - time[0] if len(time) > 1 else 0.0
    out = []
    for leg in range(4):
        x = np.concatenate([[False], contact[:, leg], [False]]).astype(int)
        edges = np.flatnonzero(np.diff(x))
        for i0, i1 in zip(edges[::2], edges[1::2], strict=True):
            out.append(
                Stance(
                    leg,
                    int(i0),
                    int(i1),
                    float(time[i0]),
                    float(time[i1 - 1] + dt),
                    toe_pos[i0:i1, leg].mean(axis=0),
                )
            )
    out.sort(key=lambda s: (s.t0, s.leg))
    return out


def footholds(time: np.ndarray, contact: np.ndarray, toe_pos: np.ndarray) -> np.ndarray:
    """Per-sample foothold (T, 4, 3) world: during a stance its foothold (held fixed),
    NaN in swing."""
    out = np.full((len(time), 4, 3), np.nan)
    for s in stances(time, contact, toe_pos):
        out[s.i0 : s.i1, s.leg] = s.foothold
    return out
