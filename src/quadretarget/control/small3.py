"""3-vector and 3x3 arithmetic for the numba kernels of the 500 Hz loop, written out
(no temporaries, no BLAS call per 3x3 product)."""

from __future__ import annotations

import numpy as np

from quadretarget.core.jit import njit


@njit(fastmath=False)
def axis_rotation(a, ang, out):  # pragma: no cover
    """``out`` (3,3): rotation by ``ang`` rad about the unit axis ``a`` (3,)."""
    c, s = np.cos(ang), np.sin(ang)
    t = 1.0 - c
    x, y, z = a[0], a[1], a[2]
    out[0, 0] = c + x * x * t
    out[0, 1] = x * y * t - z * s
    out[0, 2] = x * z * t + y * s
    out[1, 0] = y * x * t + z * s
    out[1, 1] = c + y * y * t
    out[1, 2] = y * z * t - x * s
    out[2, 0] = z * x * t - y * s
    out[2, 1] = z * y * t + x * s
    out[2, 2] = c + z * z * t


@njit(fastmath=False)
def mm(A, B, out):  # pragma: no cover
    """``out = A B`` (3,3)."""
    for i in range(3):
        for k in range(3):
            out[i, k] = A[i, 0] * B[0, k] + A[i, 1] * B[1, k] + A[i, 2] * B[2, k]


@njit(fastmath=False)
def mv(A, v, out):  # pragma: no cover
    """``out = A v`` (3,)."""
    for i in range(3):
        out[i] = A[i, 0] * v[0] + A[i, 1] * v[1] + A[i, 2] * v[2]


@njit(fastmath=False)
def leg_chain(rot, trans, axis, sign, zero, q, leg, orig, axes, frames):  # pragma: no cover
    """Leg ``leg``'s three joints (URDF placements ``rot``, ``trans``, axes ``axis``, each
    (4, 3, ...); URDF angles ``sign * q + zero``, (12,)) in the base frame: per joint i its
    origin ``orig[i]``, axis ``axes[i]`` and the rotation ``frames[i]`` (3, 3) of its frame
    once turned (the frame of the link it carries)."""
    A = np.empty((3, 3))
    Ri = np.empty((3, 3))
    v = np.empty(3)
    for i in range(3):
        if i == 0:
            for r in range(3):
                orig[0, r] = trans[leg, 0, r]
                for k in range(3):
                    A[r, k] = rot[leg, 0, r, k]
        else:
            R = frames[i - 1]
            mv(R, trans[leg, i], v)
            for r in range(3):
                orig[i, r] = orig[i - 1, r] + v[r]
            mm(R, rot[leg, i], A)
        mv(A, axis[leg, i], axes[i])
        j = 3 * leg + i
        axis_rotation(axis[leg, i], sign[j] * q[j] + zero[j], Ri)
        mm(A, Ri, frames[i])
