"""The one named view of the hybrid kinodynamic (HKD) state and control vectors.

State ``x`` [24] (shape ``[..., 24]`` for a batch):

====== ========= ==========================================================================
name   indices   meaning
====== ========= ==========================================================================
eul    0:3       ZYX Euler angles [yaw, pitch, roll], rad (body -> world R = Rz Ry Rx)
pos    3:6       CoM position, world, m
omega  6:9       body angular velocity, body frame, rad/s
vel    9:12      CoM velocity, world, m/s
legs   12:24     per leg l = 0..3 (FR, FL, HR, HL), 3 numbers ``leg(l)``: the canonical
                 joint angles (abad, hip, knee; rad) while the leg swings, the world
                 foot-sphere centre (m; on the ground its z is ``robot.foot_radius``)
                 while it stands. Which one a leg holds is given by the stance flags the
                 state is meant for; the array itself does not say.
====== ========= ==========================================================================

Control ``u`` [24]: ``forces`` 0:12, world ground-reaction force per leg (N, ``force(l)``);
``qdot`` 12:24, joint velocities (rad/s, ``leg(l)``: used only while the leg swings).

Every module that packs or reads these vectors uses the names here (or, in numba
kernels, the integer offsets ``*_0``); nowhere else are the index ranges written out.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

NX = 24
NU = 24
N_LEGS = 4

EUL_0, POS_0, OMEGA_0, VEL_0, LEGS_0 = 0, 3, 6, 9, 12  # offsets, for numba kernels
YAW, PITCH, ROLL = 0, 1, 2  # indices into eul
EUL = slice(EUL_0, EUL_0 + 3)
POS = slice(POS_0, POS_0 + 3)
OMEGA = slice(OMEGA_0, OMEGA_0 + 3)
VEL = slice(VEL_0, VEL_0 + 3)
BODY = slice(0, LEGS_0)  # eul, pos, omega, vel
LEGS = slice(LEGS_0, NX)

FORCES = slice(0, 3 * N_LEGS)
QDOT = slice(3 * N_LEGS, NU)


def leg(i: int) -> slice:
    """Indices of leg ``i``'s three numbers in a state (joints or foot) or in ``u``'s qdot."""
    return slice(LEGS_0 + 3 * i, LEGS_0 + 3 * i + 3)


def force(i: int) -> slice:
    """Indices of leg ``i``'s ground-reaction force in a control vector."""
    return slice(3 * i, 3 * i + 3)


def leg_coordinates(
    contact: npt.ArrayLike, feet: npt.ArrayLike, joints: npt.ArrayLike
) -> np.ndarray:
    """The 12 leg numbers ``[..., 12]``: ``feet`` [..., 4, 3] where ``contact`` [..., 4]
    says stance, else ``joints`` ([..., 4, 3] or [..., 12])."""
    c = np.asarray(contact, dtype=bool)
    f = np.asarray(feet, dtype=float)
    j = np.asarray(joints, dtype=float).reshape(f.shape)
    return np.where(c[..., :, None], f, j).reshape(f.shape[:-2] + (3 * N_LEGS,))


def pack(
    eul: npt.ArrayLike, pos: npt.ArrayLike, omega: npt.ArrayLike, vel: npt.ArrayLike,
    legs: npt.ArrayLike,
) -> np.ndarray:
    """State(s) ``[..., 24]`` from its parts (each ``[..., 3]``, legs ``[..., 12]`` or
    ``[..., 4, 3]``)."""
    e = np.asarray(eul, dtype=float)
    lg = np.asarray(legs, dtype=float).reshape(e.shape[:-1] + (3 * N_LEGS,))
    return np.concatenate([e, np.asarray(pos, float), np.asarray(omega, float),
                           np.asarray(vel, float), lg], axis=-1)


def pack_body(
    eul: npt.ArrayLike, pos: npt.ArrayLike, omega: npt.ArrayLike, vel: npt.ArrayLike
) -> np.ndarray:
    """The body part ``[..., 12]`` (``x[BODY]``) from its parts (each ``[..., 3]``)."""
    return np.concatenate([np.asarray(eul, float), np.asarray(pos, float),
                           np.asarray(omega, float), np.asarray(vel, float)], axis=-1)


class StateView:
    """Named read access to state(s) ``x`` [..., 24] (no copy: the fields are views)."""

    __slots__ = ("x",)

    def __init__(self, x: np.ndarray) -> None:
        self.x = np.asarray(x)
        if self.x.shape[-1] != NX:
            raise ValueError(f"an HKD state has {NX} entries, got shape {self.x.shape}")

    @property
    def eul(self) -> np.ndarray:
        return self.x[..., EUL]

    @property
    def yaw(self) -> np.ndarray:
        return self.x[..., EUL_0 + YAW]

    @property
    def pitch(self) -> np.ndarray:
        return self.x[..., EUL_0 + PITCH]

    @property
    def roll(self) -> np.ndarray:
        return self.x[..., EUL_0 + ROLL]

    @property
    def pos(self) -> np.ndarray:
        return self.x[..., POS]

    @property
    def omega(self) -> np.ndarray:
        return self.x[..., OMEGA]

    @property
    def vel(self) -> np.ndarray:
        return self.x[..., VEL]

    @property
    def legs(self) -> np.ndarray:
        """[..., 4, 3] the per-leg numbers (joints or foot, see the module docstring)."""
        return self.x[..., LEGS].reshape(self.x.shape[:-1] + (N_LEGS, 3))

    def leg(self, i: int) -> np.ndarray:
        return self.x[..., leg(i)]
