"""What both target back ends share without importing either physics engine: the foot
contact zone, the leg pairs' index of the legs' self-collision
(:data:`quadretarget.core.contacts.LEG_PAIRS`: each leg's links against the other
legs'), the URDF inertia fix-up
(:mod:`.mjcf` for MuJoCo, :mod:`.pybullet_sim`) and the trunk payload's inertia."""

from __future__ import annotations

import numpy as np

from quadretarget.core.contacts import leg_pair_index
from quadretarget.errors import QuadretargetError

__all__ = ["FOOT_ZONE", "PAYLOAD_RADIUS", "leg_pair_index", "payload_inertia", "physical_inertia",
           "valid_inertia"]

# a calf contact within this many foot radii of the foot centre is the foot's contact
FOOT_ZONE = 2.0


# the trunk payload is a uniform solid sphere of this radius centred on the base's CoM
PAYLOAD_RADIUS = 0.05  # m


def payload_inertia(mass: float) -> float:
    """Principal moment (kg m^2) of the payload about its centre, the same about every
    axis: a uniform solid sphere of ``mass`` kg and radius :data:`PAYLOAD_RADIUS`
    (2/5 m r^2). Isotropic, so it adds to a body's inertia diagonal in any frame centred
    on the body's CoM, and leaves the principal axes and the triangle inequality intact."""
    return 0.4 * float(mass) * PAYLOAD_RADIUS**2


def valid_inertia(full: np.ndarray) -> bool:
    """Whether a symmetric inertia (ixx iyy izz ixy ixz iyz) is positive with principal
    moments satisfying the triangle inequality (tolerance 1e-12 kg m^2)."""
    inertia = _full_matrix(full)
    w = np.linalg.eigvalsh(inertia)
    return bool(w[0] > 0 and w[0] + w[1] >= w[2] - 1e-12)


def physical_inertia(full: np.ndarray) -> np.ndarray:
    """The URDF tensor (ixx iyy izz ixy ixz iyz) when valid, else its diagonal (products
    dropped) when that is valid; raises otherwise."""
    full = np.asarray(full, dtype=float)
    if valid_inertia(full):
        return full
    diag = np.concatenate([full[:3], np.zeros(3)])
    if not valid_inertia(diag):
        raise QuadretargetError(f"URDF inertia {full.tolist()} cannot be made physically valid")
    return diag


def _full_matrix(full: np.ndarray) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = np.asarray(full, dtype=float)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
