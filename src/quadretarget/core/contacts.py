"""Foot contact flags of a record: the paper's debounce and the gait they show; the pairs
of legs that can touch each other (:data:`LEG_PAIRS`, the simulators' self-collision).

Flags are bool arrays (T, L): T samples, legs FR, FL, HR, HL (any number L for the
debounce). Used by the roll-out record (:mod:`quadretarget.core.rollout`), the roll-out ->
reference conversion and the source stage's contact analysis (:mod:`quadretarget.source.contacts`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quadretarget.errors import QuadretargetError

__all__ = ["LEG_PAIRS", "LEG_PAIR_NAMES", "PAIRS", "DebounceConfig", "classify_gait", "debounce",
           "leg_pair_index", "stride_period"]

# The pairs of different legs (FR, FL, HR, HL = 0..3), in this order, with their names:
# the columns of a closed-loop log's ``leg_contact`` and the keys of ``leg_contact_ticks``.
LEG_PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
LEG_PAIR_NAMES: tuple[str, ...] = ("FR-FL", "FR-HR", "FR-HL", "FL-HR", "FL-HL", "HR-HL")


def leg_pair_index() -> np.ndarray:
    """(4, 4) int: the :data:`LEG_PAIRS` index of legs (i, j), either order; -1 on the
    diagonal."""
    out = np.full((4, 4), -1, dtype=np.int64)
    for k, (i, j) in enumerate(LEG_PAIRS):
        out[i, j] = out[j, i] = k
    return out


@dataclass(frozen=True)
class DebounceConfig:
    """``window`` samples looked ahead; ``threshold`` on their mean (0..1)."""

    window: int = 5
    threshold: float = 0.5

    def __post_init__(self) -> None:
        if int(self.window) != self.window or self.window < 1:
            raise QuadretargetError(f"debounce window must be a positive integer, got {self.window}")
        if not 0.0 <= self.threshold < 1.0:
            raise QuadretargetError(f"debounce threshold must be in [0, 1), got {self.threshold}")


def debounce(raw: np.ndarray, window: int = 5, threshold: float = 0.5) -> np.ndarray:
    """Debounced stance flags (T, L) from raw flags (T, L) (any number of legs L).

    A leg in swing enters stance at sample ``t`` when a contact is detected there
    (``raw[t]``) and the mean of ``raw[t : t + window]`` exceeds ``threshold``; a leg in
    stance returns to swing at ``t`` when the contact is lost (``not raw[t]``) and the mean
    of ``raw[t : t + window]`` is at most ``threshold`` (the same test for the release, so
    a short gap inside a stance and a short touch inside a swing are both ignored). The
    window is cut at the end of the record. Legs start in swing."""
    DebounceConfig(window, threshold)
    r = np.asarray(raw, dtype=bool)
    if r.ndim != 2:
        raise QuadretargetError(f"raw contacts must be (T, legs), got shape {r.shape}")
    n = r.shape[0]
    c = np.concatenate([np.zeros((1, r.shape[1])), np.cumsum(r, axis=0, dtype=float)])
    end = np.minimum(np.arange(n) + window, n)
    mean = (c[end] - c[:n]) / (end - np.arange(n))[:, None]
    above = mean > threshold
    out = np.zeros_like(r)
    state = np.zeros(r.shape[1], dtype=bool)
    for t in range(n):
        start = ~state & r[t] & above[t]
        stop = state & ~r[t] & ~above[t]
        state = (state | start) & ~stop
        out[t] = state
    return out


PAIRS = {
    "trot": ((0, 3), (1, 2)),  # diagonal pairs FR-HL, FL-HR
    "pace": ((0, 2), (1, 3)),  # lateral pairs FR-HR, FL-HL
    "bound": ((0, 1), (2, 3)),  # front pair, hind pair
}


def classify_gait(contact: np.ndarray) -> dict[str, Any]:
    """Gait of debounced flags (T, 4): for each pairing the fraction of samples where both
    legs of each pair agree; the gait is the best-agreeing pairing (``stand`` when all feet
    stay down, ``none`` without contacts). Returns {"gait", "pair_agreement"}."""
    c = np.asarray(contact, dtype=bool)
    agreement = {
        name: float(np.mean([np.mean(c[:, a] == c[:, b]) for a, b in pairs])) for name, pairs in PAIRS.items()
    }
    if not c.any():
        gait = "none"
    elif c.all(axis=1).mean() > 0.9:
        gait = "stand"
    else:
        gait = max(agreement, key=agreement.__getitem__)
    return {"gait": gait, "pair_agreement": agreement}


def stride_period(time: np.ndarray, contact: np.ndarray) -> float:
    """Median time between successive touchdowns of the same leg, s (NaN if too few)."""
    gaps = []
    for leg in range(contact.shape[1]):
        x = np.asarray(contact[:, leg], dtype=int)
        td = np.flatnonzero(np.diff(x) == 1) + 1
        gaps.extend(np.diff(np.asarray(time)[td]).tolist())
    return float(np.median(gaps)) if gaps else float("nan")
