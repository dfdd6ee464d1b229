"""The MPC's force reference: a static vertical force distribution over the stance feet,
and (preset ``force_reference: accelerating``) the horizontal force the reference's own
acceleration needs.

The paper-era controller regularized every stance force toward ``m g / n_stance``. For a
robot whose CoM is not at the centre of its footprint (the Mini Cheetah's URDF CoM sits
1.3 cm to the left of its base centre) equal forces make a moment about the CoM, so the
regularization fights the moment balance and the body rolls. Here the reference is the
vertical force split closest to equal that carries the weight and balances the moments
about the CoM, with three or four stance feet. With one or two (a support line that
cannot balance the moments statically; the gait balances them over its cycle) it is the
equal split.

Horizontally the paper-era reference is zero, so every change of the reference's CoM
velocity costs force regularization: a learned motion's speed changes and body sway, which
the source robot made with its own feet, were tracked at a third of their size (A1 left
turn: lateral sway at 1.6 Hz with gain 0.33). :func:`acceleration_forces` is the
feedforward ``m a_xy`` of the reference, split equally over the stance feet.
"""

from __future__ import annotations

import numpy as np

from quadretarget.constants import GRAVITY
from quadretarget.core.jit import njit

_EQUAL_PULL = 1e-5  # m^2: weight of "stay close to the equal split" against moment balance
_SWING_LOCK = 1e6  # pins swing-leg forces to zero in the KKT system


def static_vertical_forces(feet_rel: np.ndarray, contact: np.ndarray, mass: float) -> np.ndarray:
    """Vertical stance forces [K,4], N, that carry ``mass`` with balanced moments.

    feet_rel: [K,4,3] foot position minus CoM, world axes, m (only x, y are used);
    contact: [K,4] stance flags. Rows without stance give zeros. Forces are >= 0 and sum
    to ``mass * g`` on every row with stance.
    """
    c = np.asarray(contact, dtype=float)
    r = np.asarray(feet_rel, dtype=float)
    k = len(c)
    n = c.sum(axis=1)
    weight = mass * GRAVITY
    equal = c * (weight / np.maximum(n, 1.0))[:, None]
    moment_rows = np.stack([c * r[:, :, 0], c * r[:, :, 1]], axis=1)  # [K,2,4]
    hess = np.einsum("kai,kaj->kij", moment_rows, moment_rows)
    hess += _EQUAL_PULL * np.eye(4) + _SWING_LOCK * (1.0 - c)[:, :, None] * np.eye(4)
    kkt = np.zeros((k, 5, 5))
    kkt[:, :4, :4] = hess
    kkt[:, :4, 4] = c
    kkt[:, 4, :4] = c
    kkt[:, 4, 4] = np.where(n > 0, 0.0, 1.0)  # keeps rows without stance solvable
    rhs = np.zeros((k, 5))
    rhs[:, :4] = _EQUAL_PULL * equal
    rhs[:, 4] = np.where(n > 0, weight, 0.0)
    f = np.linalg.solve(kkt, rhs[:, :, None])[:, :4, 0]
    f = np.where(c > 0, np.maximum(f, 0.0), 0.0)
    f = np.where((n >= 3)[:, None], f, equal)  # along a support line: the equal split
    total = f.sum(axis=1)
    scale = np.where(total > 0, weight / np.where(total > 0, total, 1.0), 0.0)
    return f * scale[:, None]


def acceleration_forces(vel: np.ndarray, dt: float, contact: np.ndarray, mass: float) -> np.ndarray:
    """Horizontal stance forces [K,4,2], N, world x y: ``mass`` times the acceleration of
    the reference CoM velocity ``vel`` [K,3] (m/s, nodes ``dt`` s apart; forward
    differences, the last node repeats the one before), split equally over the stance
    feet of ``contact`` [K,4]; zero on rows without stance."""
    c = np.ascontiguousarray(contact, dtype=np.bool_)
    out = np.empty((len(c), 4, 2))
    _acceleration_forces(np.ascontiguousarray(vel, dtype=float), float(dt), c, float(mass), out)
    return out


def equal_vertical_forces(contact: np.ndarray, mass: float) -> np.ndarray:
    """Vertical stance forces [K,4], N: ``mass * g`` split equally over each row's stance
    feet of ``contact`` [K,4] (zero on rows without stance), with the same operations and
    numbers as :func:`static_vertical_forces` on rows with fewer than three stance feet."""
    c = np.ascontiguousarray(contact, dtype=np.bool_)
    out = np.empty((len(c), 4))
    _equal_vertical_forces(c, float(mass) * GRAVITY, out)
    return out


@njit
def _acceleration_forces(vel, dt, c, mass, out):
    k = c.shape[0]
    for i in range(k):
        if i + 1 < k:
            j = i
        else:
            j = i - 1  # the last node repeats the one before
        ax = 0.0
        ay = 0.0
        if j >= 0:
            ax = (vel[j + 1, 0] - vel[j, 0]) / dt
            ay = (vel[j + 1, 1] - vel[j, 1]) / dt
        n = 0.0
        for leg in range(4):
            n += 1.0 if c[i, leg] else 0.0
        n = max(n, 1.0)
        fx = mass * ax
        fy = mass * ay
        for leg in range(4):
            share = (1.0 if c[i, leg] else 0.0) / n
            out[i, leg, 0] = share * fx
            out[i, leg, 1] = share * fy


@njit
def _equal_vertical_forces(c, weight, out):
    for i in range(c.shape[0]):
        n = 0.0
        for leg in range(4):
            n += 1.0 if c[i, leg] else 0.0
        q = weight / max(n, 1.0)
        total = 0.0
        for leg in range(4):
            out[i, leg] = (1.0 if c[i, leg] else 0.0) * q
            total += out[i, leg]
        scale = weight / total if total > 0 else 0.0
        for leg in range(4):
            out[i, leg] = out[i, leg] * scale
