"""The state estimator's tick in numba kernels, for the 500 Hz loop.

The filter of :class:`quadretarget.runtime.estimator.StateEstimator` (its docstring has
the model): state [p, v, p_foot x 4] (18, world frame), measurements [p - p_foot x 4,
v x 4, p_foot z x 4] (28). Measurement matrix ``C`` and transition ``A`` are fixed and
sparse, so they are applied by index here rather than multiplied; ``S`` (28 x 28) is
factored by Cholesky, ``S = L L^T``, and the gain never formed: with ``G = L^-1 C P``,
``P C^T S^-1 (y - C x) = G^T L^-1 (y - C x)`` and ``P C^T S^-1 C P = G^T G``.
``test_estimator`` checks the kernel against the textbook dense formulas (``P C^T S^-1``)
to 1e-12.

:func:`readings` makes the simulated sensors' readings from the true state (the
arithmetic of :class:`~quadretarget.runtime.estimator.Sensors`); :func:`estimate_step`
is a whole tick in one call: readings, leg kinematics, filter step, the quaternion.
"""

from __future__ import annotations

import math

import numpy as np

from quadretarget.control.legkin import fk_jac_kernel
from quadretarget.core.jit import njit

# the kernel's parameter vector, from the preset's kalman settings (in this order)
PARAMS = ("process_position", "process_velocity", "process_foot", "sensor_foot_position",
          "sensor_foot_velocity", "sensor_foot_height", "swing_scale", "trust_time",
          "slip_gate")
N_X, N_Y = 18, 28


@njit(fastmath=False)
def _c_rows(M, out):  # pragma: no cover
    """out (28, n) = C M for M (18, n)."""
    n = M.shape[1]
    for leg in range(4):
        for i in range(3):
            for j in range(n):
                out[3 * leg + i, j] = M[i, j] - M[6 + 3 * leg + i, j]
                out[12 + 3 * leg + i, j] = M[3 + i, j]
        for j in range(n):
            out[24 + leg, j] = M[8 + 3 * leg, j]


@njit(fastmath=False)
def _forward(L, b):  # pragma: no cover
    """b (28, n) <- L^-1 b in place (L lower triangular)."""
    n, m = L.shape[0], b.shape[1]
    for i in range(n):
        inv = 1.0 / L[i, i]
        for c in range(m):
            s = b[i, c]
            for k in range(i):
                s -= L[i, k] * b[k, c]
            b[i, c] = s * inv


@njit(fastmath=False)
def _rotation(eul, R):  # pragma: no cover
    """R (3, 3) <- body -> world of ZYX ``eul`` (yaw, pitch, roll)."""
    cy, sy = np.cos(eul[0]), np.sin(eul[0])
    cp, sp = np.cos(eul[1]), np.sin(eul[1])
    cr, sr = np.cos(eul[2]), np.sin(eul[2])
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr


@njit(fastmath=False)
def _foot_velocities(R, omega, q, qd, feet_b, jac, foot_radius, rolling, out):  # pragma: no cover
    """out (4, 3) <- the base velocity (world) each foot gives if it stands still:
    -R (omega x r + J qd - roll), roll the foot sphere's centre velocity when it rolls,
    w_calf x (0, 0, radius) (abad about +x, hip and knee about -y turned by abad)."""
    rd = np.empty(3)
    for leg in range(4):
        r = feet_b[leg]
        rd[0] = omega[1] * r[2] - omega[2] * r[1]
        rd[1] = omega[2] * r[0] - omega[0] * r[2]
        rd[2] = omega[0] * r[1] - omega[1] * r[0]
        for i in range(3):
            for j in range(3):
                rd[i] += jac[leg, i, j] * qd[3 * leg + j]
        if rolling:
            c = np.cos(q[3 * leg])
            w0 = omega[0] + qd[3 * leg]
            w1 = omega[1] - c * (qd[3 * leg + 1] + qd[3 * leg + 2])
            rd[0] -= w1 * foot_radius  # (w x (0, 0, radius))_x
            rd[1] += w0 * foot_radius  # (w x (0, 0, radius))_y
        for i in range(3):
            out[leg, i] = -(R[i, 0] * rd[0] + R[i, 1] * rd[1] + R[i, 2] * rd[2])


@njit(fastmath=False)
def _trust(since, stance, vfoot, v_pred, dt, trust_time, gate, out):  # pragma: no cover
    """since (4,) advanced by a tick in stance (0 in swing, and 0 for a stance foot whose
    velocity is more than ``gate`` from ``v_pred``: slipping or off the ground); out (4,)
    <- each foot's trust, 0 to 1 over ``trust_time`` of stance."""
    for leg in range(4):
        since[leg] = since[leg] + dt if stance[leg] else 0.0
        if gate > 0.0 and stance[leg]:
            d = 0.0
            for i in range(3):
                e = vfoot[leg, i] - v_pred[i]
                d += e * e
            if d > gate * gate:
                since[leg] = 0.0
        if trust_time > 0.0:
            out[leg] = min(max(since[leg] / trust_time, 0.0), 1.0)
        else:
            out[leg] = 1.0 if since[leg] > 0.0 else 0.0


@njit(fastmath=False)
def _predict(xhat, P, a, trust, dt, params, x, Pp):  # pragma: no cover
    """x <- A xhat + B a (p += v dt, v += a dt); Pp <- A P A^T + Q. (Element loops, not
    slice assignments and copies: those cost numba seconds to compile.)"""
    for i in range(N_X):
        x[i] = xhat[i]
    for i in range(3):
        x[i] += dt * xhat[3 + i]
        x[3 + i] += dt * a[i]
    AP = np.empty((N_X, N_X))
    for i in range(N_X):
        for j in range(N_X):
            AP[i, j] = P[i, j]
    for i in range(3):
        for j in range(N_X):
            AP[i, j] += dt * P[3 + i, j]
    for i in range(N_X):
        for j in range(N_X):
            Pp[i, j] = AP[i, j]
    for i in range(N_X):
        for j in range(3):
            Pp[i, j] += dt * AP[i, 3 + j]
    for i in range(3):
        Pp[i, i] += dt / 20.0 * params[0]
        Pp[3 + i, 3 + i] += dt * 9.8 / 20.0 * params[1]
    for leg in range(4):
        dist = 1.0 + (1.0 - trust[leg]) * params[6]
        for i in range(3):
            Pp[6 + 3 * leg + i, 6 + 3 * leg + i] += dt * params[2] * dist


@njit(fastmath=False)
def _measure(xhat, R, feet_b, vfoot, trust, foot_radius, params, y, Rm):  # pragma: no cover
    """y (28,) <- the measurements, Rm (28,) their variances: each foot's position relative
    to the base (-R r), the base velocity it gives and its height on the ground, blended
    toward the estimate itself and distrusted by (1 - trust)."""
    for leg in range(4):
        dist = 1.0 + (1.0 - trust[leg]) * params[6]
        tr = trust[leg]
        for i in range(3):
            y[3 * leg + i] = -(R[i, 0] * feet_b[leg, 0] + R[i, 1] * feet_b[leg, 1]
                               + R[i, 2] * feet_b[leg, 2])
            y[12 + 3 * leg + i] = (1.0 - tr) * xhat[3 + i] + tr * vfoot[leg, i]
            Rm[3 * leg + i] = params[3]
            Rm[12 + 3 * leg + i] = params[4] * dist
        y[24 + leg] = (1.0 - tr) * xhat[8 + 3 * leg] + tr * foot_radius
        Rm[24 + leg] = params[5] * dist


@njit(fastmath=False)
def _copy(a, out, transposed):  # pragma: no cover
    """out <- a (2-D), or its transpose (element loops: a slice assignment or ``.copy()``
    costs numba seconds to compile)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if transposed:
                out[j, i] = a[i, j]
            else:
                out[i, j] = a[i, j]


@njit(fastmath=False)
def _cholesky(S, L):  # pragma: no cover
    """L <- lower triangular with L L^T = S; False if S is not positive definite."""
    n = S.shape[0]
    for i in range(n):
        for j in range(n):
            L[i, j] = 0.0
    for j in range(n):
        s = S[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return True


@njit(fastmath=False)
def kalman_step(xhat, P, since, eul, omega, acc, q, qd, feet_b, jac, stance, dt, gravity,
                foot_radius, rolling, params, R, feet_w):  # pragma: no cover
    """One tick: ``xhat`` (18,), ``P`` (18, 18) and ``since`` (4,) (s in stance, per leg)
    updated in place; ``R`` (3, 3) set to the body -> world rotation of ``eul`` and
    ``feet_w`` (4, 3) to the feet in the world frame.

    ``eul`` (yaw, pitch, roll) and ``omega`` body (3,) from the IMU, ``acc`` (3,) its
    acceleration without gravity (body frame); ``q``, ``qd`` (12,) encoders; ``feet_b``
    (4, 3), ``jac`` (4, 3, 3) the legs' kinematics at ``q``; ``stance`` (4,) bool, the
    schedule's; ``rolling``: subtract a rolling foot sphere's centre velocity; ``params``
    the :data:`PARAMS` values. Returns False if ``S`` is not positive definite (the state
    is then the prediction)."""
    _rotation(eul, R)
    a = np.empty(3)
    for i in range(3):
        a[i] = R[i, 0] * acc[0] + R[i, 1] * acc[1] + R[i, 2] * acc[2]
    a[2] -= gravity
    vfoot = np.empty((4, 3))
    _foot_velocities(R, omega, q, qd, feet_b, jac, foot_radius, rolling, vfoot)
    trust = np.empty(4)
    v_pred = np.empty(3)
    for i in range(3):
        v_pred[i] = xhat[3 + i] + a[i] * dt
    _trust(since, stance, vfoot, v_pred, dt, params[7], params[8], trust)
    x, Pp = np.empty(N_X), np.empty((N_X, N_X))
    _predict(xhat, P, a, trust, dt, params, x, Pp)
    y, Rm = np.empty(N_Y), np.empty(N_Y)
    _measure(xhat, R, feet_b, vfoot, trust, foot_radius, params, y, Rm)
    x1 = np.empty((N_X, 1))
    for i in range(N_X):
        x1[i, 0] = x[i]
    Cx = np.empty((N_Y, 1))
    _c_rows(x1, Cx)
    CP = np.empty((N_Y, N_X))
    _c_rows(Pp, CP)
    CPt = np.empty((N_X, N_Y))
    _copy(CP, CPt, True)
    S = np.empty((N_Y, N_Y))
    _c_rows(CPt, S)  # C (C P)^T = C P C^T (P symmetric)
    for i in range(N_Y):
        S[i, i] += Rm[i]
    L = np.empty((N_Y, N_Y))
    ok = _cholesky(S, L)
    if not ok:
        for i in range(N_X):
            xhat[i] = x[i]
        _copy(Pp, P, False)
    else:
        # with G = L^-1 (C P) and w = L^-1 (y - C x): xhat = x + G^T w, P <- P - G^T G
        w = np.empty((N_Y, 1))
        for i in range(N_Y):
            w[i, 0] = y[i] - Cx[i, 0]
        _forward(L, w)
        G = CP
        _forward(L, G)
        for i in range(N_X):
            s = x[i]
            for k in range(N_Y):
                s += G[k, i] * w[k, 0]
            xhat[i] = s
        for i in range(N_X):
            for j in range(i, N_X):
                s = 0.0
                for k in range(N_Y):
                    s += G[k, i] * G[k, j]
                P[i, j] = P[j, i] = Pp[i, j] - s
    for leg in range(4):
        for i in range(3):
            feet_w[leg, i] = xhat[i] + (R[i, 0] * feet_b[leg, 0] + R[i, 1] * feet_b[leg, 1]
                                        + R[i, 2] * feet_b[leg, 2])
    return ok


# the readings vector [eul, omega, acc (3 each), q, qd (12 each)] (33,)
N_Z = 33
Z_EUL, Z_OMEGA, Z_ACC, Z_Q, Z_QD = 0, 3, 6, 9, 21


@njit(fastmath=False)
def readings(eul, omega, R, v, v_prev, first, q, qd, bias, std, noise, dt, gravity,
             z):  # pragma: no cover
    """z (33,) <- the sensors' readings of the true state plus ``bias + std * noise``
    (each (33,)): ``eul`` (yaw wrapped to [-pi, pi)), body ``omega``, the body-frame
    acceleration without gravity ``R^T ((v - v_prev) / dt + g e_z)`` (zero velocity
    change on the ``first`` tick), joints ``q``, ``qd`` (12,)."""
    a = np.empty(3)
    for i in range(3):
        a[i] = 0.0 if first else (v[i] - v_prev[i]) / dt
    a[2] += gravity
    for i in range(3):
        z[Z_EUL + i] = eul[i]
        z[Z_OMEGA + i] = omega[i]
        z[Z_ACC + i] = R[0, i] * a[0] + R[1, i] * a[1] + R[2, i] * a[2]
    for i in range(12):
        z[Z_Q + i] = q[i]
        z[Z_QD + i] = qd[i]
    for i in range(N_Z):
        z[i] += bias[i] + std[i] * noise[i]
    z[Z_EUL] = (z[Z_EUL] + np.pi) % (2 * np.pi) - np.pi


@njit(fastmath=False)
def quat_of_eul(eul, out):  # pragma: no cover
    """out (4,) <- :func:`~quadretarget.spatial.quat_from_eul` of ``eul`` (3,)."""
    y, p, r = 0.5 * eul[0], 0.5 * eul[1], 0.5 * eul[2]
    cy, sy, cp, sp = math.cos(y), math.sin(y), math.cos(p), math.sin(p)
    cr, sr = math.cos(r), math.sin(r)
    out[0] = cr * cp * cy + sr * sp * sy
    out[1] = sr * cp * cy - cr * sp * sy
    out[2] = cr * sp * cy + sr * cp * sy
    out[3] = cr * cp * sy - sr * sp * cy


@njit(fastmath=False)
def estimate_step(xhat, P, since, eul, omega, R_true, v, v_prev, first, q, qd, bias, std,
                  noise, kin_rot, kin_trans, kin_axis, kin_foot, kin_sign, kin_zero, stance,
                  dt, gravity, foot_radius, rolling, params, z, R, feet_w,
                  quat):  # pragma: no cover
    """One estimator tick from the true state (``eul``, ``omega``, ``R_true``, ``v`` and the
    last tick's ``v_prev`` (3,), ``q``, ``qd`` (12,)): the readings into ``z``
    (:func:`readings`), the legs' kinematics at the read ``q`` (``kin_*``:
    :class:`~quadretarget.control.legkin.LegKinematics`'s arguments), the filter step
    (:func:`kalman_step`: ``xhat``, ``P``, ``since``, ``R``, ``feet_w``) and ``quat`` (4,)
    of the read ``eul``. Returns :func:`kalman_step`'s flag."""
    readings(eul, omega, R_true, v, v_prev, first, q, qd, bias, std, noise, dt, gravity, z)
    feet_b = np.empty((4, 3))
    jac = np.empty((4, 3, 3))
    zq = z[Z_Q:Z_Q + 12]
    fk_jac_kernel(kin_rot, kin_trans, kin_axis, kin_foot, kin_sign, kin_zero, zq, feet_b, jac)
    ok = kalman_step(xhat, P, since, z[Z_EUL:Z_EUL + 3], z[Z_OMEGA:Z_OMEGA + 3],
                     z[Z_ACC:Z_ACC + 3], zq, z[Z_QD:Z_QD + 12], feet_b, jac, stance, dt,
                     gravity, foot_radius, rolling, params, R, feet_w)
    quat_of_eul(z[Z_EUL:Z_EUL + 3], quat)
    return ok
