"""Sliding stance feet in a roll-out: found, reported, and a yaw the target can follow.

Detection (:func:`detect_slips`). A stance foot slips where its toe centre moves faster
than ``slip_speed`` (m/s, horizontal, the reference preset's): the central difference of
the roll-out's toe positions over the policy steps before and after a sample, at samples
where the raw contact holds at the step before, the step itself and the step after (the
inside of a stance, so touchdown and lift-off are not taken for slips; a rolling foot
sphere moves its centre about 0.1 m/s, well under the threshold). Consecutive slipping
samples of a leg form one :class:`Slip`: when (roll-out time), how fast, how far.

What the reference does with them. Every slide is reported (``reference`` prints them per
leg and writes them into its JSON as ``slips``). The HKD-MPC holds every stance foot where
it landed; it has no sliding contact: the target makes a slide's body motion on a foot
that stays put, its legs turning under the body instead of the foot turning with it. What
that asks of the legs is the reference's footholds and swing feet of a pair kept apart
(:mod:`quadretarget.reference.apart`), which the slides of a fast turn need most: a
standing front foot swept under the body, into the other front leg's way. The reference
preset's ``slip_yaw_rate`` can also hold the yaw rate where a foot slips
(:func:`limit_slip_yaw`, off by default: measured on the A1 left turn it did worse, see the
preset).

The yaw held (:func:`limit_slip_yaw`). The A1 left turn's fast yaw change (1.8 rad/s
near 1 s) is made by the source's front feet sliding (up to 1.3 m/s): the body turns with
its feet. A target that turns its body that fast over feet that stay put sweeps a standing
front foot under the body into the other front leg (the turn that could not be retargeted
on the Mini Cheetah's hardware). So where any stance foot of the source slips, the
reference's yaw rate is limited to ``slip_yaw_rate`` (rad/s, the magnitude, as the target
turns on fixed feet), and the yaw the source turned beyond it (the deficit) is made up
afterwards: the rate is then the source's plus the deficit over ``SLIP_CATCH_UP`` s (at
least ``SLIP_CATCH_UP_MIN``), within the same limit, until the deficit is gone. The yaw
rate ``omega`` (body z) follows, and
the horizontal velocity keeps its heading-frame components (it turns with the yaw: the
path bends later by the deficit, with the source's forward and lateral speeds), the
position integrated again from it. Footholds are made from this body motion as for any
reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadretarget.core.schedule import true_runs
from quadretarget.robots.model import LEG_NAMES

SLIP_CATCH_UP = 0.5  # s, the yaw deficit of a slip made up over this (within the rate limit)
SLIP_CATCH_UP_MIN = 0.1  # rad/s, the slowest it is made up at (so that it ends)


@dataclass(frozen=True)
class Slip:
    """One slide of a stance foot: ``leg`` (0..3, FR FL HR HL), roll-out times ``start`` and
    ``end`` s (the first and last slipping sample, half a policy step either side),
    ``peak_speed`` m/s and ``distance`` m (horizontal, of the toe centre)."""

    leg: int
    start: float
    end: float
    peak_speed: float
    distance: float

    def to_json(self) -> dict:
        return {"leg": LEG_NAMES[self.leg], "start_s": round(self.start, 4),
                "end_s": round(self.end, 4), "peak_speed_mps": round(self.peak_speed, 4),
                "distance_m": round(self.distance, 4)}


def detect_slips(time: np.ndarray, toe: np.ndarray, raw_contact: np.ndarray,
                 speed: float) -> list[Slip]:
    """The slides (module docstring) of roll-out samples at ``time`` (T,) s: toe centres
    ``toe`` (T, 4, 3) world m, raw contact ``raw_contact`` (T, 4) bool; ``speed`` m/s the
    threshold. In time order."""
    t = np.asarray(time, dtype=float)
    if len(t) < 3:
        return []
    dt = float(np.median(np.diff(t)))
    raw = np.asarray(raw_contact, dtype=bool)
    inside = np.zeros_like(raw)
    inside[1:-1] = raw[:-2] & raw[1:-1] & raw[2:]
    v = np.zeros(raw.shape)
    v[1:-1] = np.linalg.norm((toe[2:, :, :2] - toe[:-2, :, :2]), axis=2) / (t[2:] - t[:-2])[:, None]
    out = []
    for leg in range(4):
        for i0, i1 in true_runs(inside[:, leg] & (v[:, leg] > speed)):
            dist = float(np.linalg.norm(toe[min(i1, len(t) - 1), leg, :2] - toe[max(i0 - 1, 0), leg, :2]))
            out.append(Slip(leg, float(t[i0] - 0.5 * dt), float(t[i1 - 1] + 0.5 * dt),
                            float(v[i0:i1, leg].max()), dist))
    return sorted(out, key=lambda s: (s.start, s.leg))


def slipping(slips: list[Slip], tau: np.ndarray) -> np.ndarray:
    """(n,) bool: the roll-out times ``tau`` (n,) inside any of ``slips``."""
    out = np.zeros(len(tau), dtype=bool)
    for s in slips:
        out |= (tau >= s.start) & (tau <= s.end)
    return out


def limit_slip_yaw(yaw: np.ndarray, slip: np.ndarray, dt: float, rate: float
                   ) -> np.ndarray:
    """The reference's yaw (n,) rad at nodes ``dt`` s apart with its rate limited to
    ``rate`` rad/s where ``slip`` (n,) bool holds, the deficit made up after it (module
    docstring). Returns the new yaw; it equals ``yaw`` where nothing slipped."""
    yaw = np.asarray(yaw, dtype=float)
    out = yaw.copy()
    if not slip.any():
        return out
    src_rate = np.diff(yaw) / dt
    for k in range(len(src_rate)):
        deficit = yaw[k] - out[k]
        r = src_rate[k]
        if not (slip[k] or slip[k + 1]) and deficit != 0.0:
            # made up over SLIP_CATCH_UP s, at least SLIP_CATCH_UP_MIN rad/s, never beyond
            # the deficit: the source's yaw is reached, not overshot
            extra = max(abs(deficit) / SLIP_CATCH_UP, SLIP_CATCH_UP_MIN)
            r = r + np.sign(deficit) * min(extra, abs(deficit) / dt)
        out[k + 1] = out[k] + dt * min(max(r, -rate), rate)
        if abs(yaw[k + 1] - out[k + 1]) < 1e-12:
            out[k + 1] = yaw[k + 1]
    return out


def turn_velocity(vel: np.ndarray, yaw_old: np.ndarray, yaw_new: np.ndarray) -> np.ndarray:
    """(n, 3) world velocity ``vel`` with its horizontal part turned by ``yaw_new - yaw_old``
    (its heading-frame components kept)."""
    d = yaw_new - yaw_old
    c, s = np.cos(d), np.sin(d)
    out = np.array(vel, dtype=float)
    out[:, 0] = c * vel[:, 0] - s * vel[:, 1]
    out[:, 1] = s * vel[:, 0] + c * vel[:, 1]
    return out
