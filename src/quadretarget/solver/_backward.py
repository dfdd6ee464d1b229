"""Numba kernel of the DDP backward pass (Gauss-Newton, impact-aware through reset maps).

Structure is exploited generically, without knowing the model:
- Jacobians are scanned per node for their non-zero entries (column lists), so products
  with the usually sparse ``A``, ``B`` and ``P`` cost O(nnz * nx) instead of O(nx^3).
- A control whose column of ``B`` is zero and which is decoupled in the cost (zero row of
  ``lux``, zero off-diagonal of ``luu``) is solved in closed form (``K = 0``); only the
  remaining "active" controls enter the Cholesky factorization.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def _column_nonzeros(M, cnt, idx):
    """cnt[j] = number of non-zero rows in column j of M, idx[j, :cnt[j]] their indices."""
    nr, nc = M.shape
    for j in range(nc):
        c = 0
        for r in range(nr):
            if M[r, j] != 0.0:
                idx[j, c] = r
                c += 1
        cnt[j] = c


@njit(cache=True, fastmath=True)
def _sandwich(G, cnt, idx, V, Gt_V, out):
    """out = G^T V G (V symmetric) for a column-sparse G (nr x nc); Gt_V (nc x nr) scratch."""
    nr, nc = G.shape
    for j in range(nc):
        for i in range(nr):
            Gt_V[j, i] = 0.0
        for t in range(cnt[j]):
            r = idx[j, t]
            g = G[r, j]
            for i in range(nr):
                Gt_V[j, i] += g * V[r, i]
    for i in range(nc):
        for j in range(i, nc):
            s = 0.0
            for t in range(cnt[j]):
                r = idx[j, t]
                s += Gt_V[i, r] * G[r, j]
            out[i, j] = s
            out[j, i] = s


@njit(cache=True, fastmath=True)
def _cholesky(M, n, L):
    """Lower Cholesky factor of M[:n,:n] into L; False if not positive definite."""
    for j in range(n):
        s = M[j, j]
        for t in range(j):
            s -= L[j, t] * L[j, t]
        if not s > 1e-12:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s2 = M[i, j]
            for t in range(j):
                s2 -= L[i, t] * L[j, t]
            L[i, j] = s2 / d
    return True


@njit(cache=True, fastmath=True)
def _q_terms(Ak, Bk, lxk, luk, lxxk, Vx, Vxx, cntA, idxA, cntB, idxB, AtV, Qx, Qu, Qxx):
    """Q_x, Q_u and Q_xx = lxx + A^T Vxx A of one node."""
    nx = Ak.shape[0]
    nu = Bk.shape[1]
    _column_nonzeros(Ak, cntA, idxA)
    _column_nonzeros(Bk, cntB, idxB)
    for j in range(nx):
        s = lxk[j]
        for t in range(cntA[j]):
            s += Ak[idxA[j, t], j] * Vx[idxA[j, t]]
        Qx[j] = s
    for j in range(nu):
        s = luk[j]
        for t in range(cntB[j]):
            s += Bk[idxB[j, t], j] * Vx[idxB[j, t]]
        Qu[j] = s
    _sandwich(Ak, cntA, idxA, Vxx, AtV, Qxx)
    for i in range(nx):
        for j in range(nx):
            Qxx[i, j] += lxxk[i, j]


@njit(cache=True, fastmath=True)
def _is_active(j, cntB, luuk, luxk):
    """A control is active unless it has no effect and a decoupled diagonal cost."""
    if cntB[j] > 0:
        return True
    for i in range(luxk.shape[1]):
        if luxk[j, i] != 0.0:
            return True
    for i in range(luuk.shape[0]):
        if i != j and luuk[j, i] != 0.0:
            return True
    return False


@njit(cache=True, fastmath=True)
def _active_blocks(Ak, Bk, luuk, luxk, Vxx, mu, act, na, cntA, idxA, cntB, idxB, BtV, Qu,
                   Quu_a, W, w):
    """Q_uu (+ mu I) and Q_ux restricted to the active controls (into Quu_a, W, w)."""
    nx = Ak.shape[0]
    for a in range(na):
        j = act[a]
        for i in range(nx):
            BtV[a, i] = 0.0
        for t in range(cntB[j]):
            r = idxB[j, t]
            g = Bk[r, j]
            for i in range(nx):
                BtV[a, i] += g * Vxx[r, i]
    for a in range(na):
        ja = act[a]
        for b in range(a, na):
            jb = act[b]
            s = luuk[ja, jb]
            for t in range(cntB[jb]):
                r = idxB[jb, t]
                s += BtV[a, r] * Bk[r, jb]
            Quu_a[a, b] = s
            Quu_a[b, a] = s
        Quu_a[a, a] += mu
        for j in range(nx):
            s = luxk[ja, j]
            for t in range(cntA[j]):
                r = idxA[j, t]
                s += BtV[a, r] * Ak[r, j]
            W[a, j] = s
        w[a] = Qu[ja]


@njit(cache=True, fastmath=True)
def _lower_solve(L, na, W, w):
    """W <- L^-1 W, w <- L^-1 w (forward substitution)."""
    nx = W.shape[1]
    for a in range(na):
        d = L[a, a]
        for t in range(a):
            lat = L[a, t]
            w[a] -= lat * w[t]
            for j in range(nx):
                W[a, j] -= lat * W[t, j]
        w[a] /= d
        for j in range(nx):
            W[a, j] /= d


@njit(cache=True, fastmath=True)
def _upper_solve(L, na, W, w):
    """W <- L^-T W, w <- L^-T w (back substitution)."""
    nx = W.shape[1]
    for a in range(na - 1, -1, -1):
        d = L[a, a]
        for t in range(a + 1, na):
            lta = L[t, a]
            w[a] -= lta * w[t]
            for j in range(nx):
                W[a, j] -= lta * W[t, j]
        w[a] /= d
        for j in range(nx):
            W[a, j] /= d


@njit(cache=True, fastmath=True)
def _value_update(Qx, Qxx, W, w, na, Vx, Vxx):
    """Vx = Q_x - W^T w, Vxx = Q_xx - W^T W (W = L^-1 Q_ux, w = L^-1 Q_u)."""
    nx = Qx.shape[0]
    for i in range(nx):
        s = Qx[i]
        for a in range(na):
            s -= W[a, i] * w[a]
        Vx[i] = s
    for i in range(nx):
        for j in range(i, nx):
            s = Qxx[i, j]
            for a in range(na):
                s -= W[a, i] * W[a, j]
            Vxx[i, j] = s
            Vxx[j, i] = s


@njit(cache=True, fastmath=True)
def _through_reset(Pk, Vx, Vxx, cnt, idx, PtV, tmp_x, tmp_xx):
    """Vx <- P^T Vx, Vxx <- P^T Vxx P."""
    nx = Pk.shape[0]
    _column_nonzeros(Pk, cnt, idx)
    for j in range(nx):
        s = 0.0
        for t in range(cnt[j]):
            s += Pk[idx[j, t], j] * Vx[idx[j, t]]
        tmp_x[j] = s
    _sandwich(Pk, cnt, idx, Vxx, PtV, tmp_xx)
    Vx[:] = tmp_x
    Vxx[:, :] = tmp_xx


@njit(cache=True, fastmath=True)
def backward_pass(A, B, lx, lu, lxx, luu, lux, lxN, lxxN, jump, P, phix, phixx, mu, K, kff):
    """Riccati recursion; fills K (N,nu,nx) and kff (N,nu).

    Returns (ok, dv1, dv2): ok False when Q_uu (+ mu I) is not positive definite at some
    node; dv1 = sum k^T Q_u, dv2 = sum k^T Q_uu k (predicted change alpha dv1 + alpha^2/2 dv2).
    """
    N, nx = lx.shape
    nu = lu.shape[1]
    Vx = lxN.copy()
    Vxx = lxxN.copy()
    cntA = np.zeros(nx, np.int64)
    idxA = np.zeros((nx, nx), np.int64)
    cntB = np.zeros(nu, np.int64)
    idxB = np.zeros((nu, nx), np.int64)
    AtV = np.zeros((nx, nx))
    BtV = np.zeros((nu, nx))
    Qxx = np.zeros((nx, nx))
    Qx = np.zeros(nx)
    Qu = np.zeros(nu)
    act = np.zeros(nu, np.int64)
    Quu_a = np.zeros((nu, nu))
    L = np.zeros((nu, nu))
    W = np.zeros((nu, nx))
    w = np.zeros(nu)
    dv1 = 0.0
    dv2 = 0.0
    for k in range(N - 1, -1, -1):
        _q_terms(A[k], B[k], lx[k], lu[k], lxx[k], Vx, Vxx, cntA, idxA, cntB, idxB, AtV,
                 Qx, Qu, Qxx)
        na = 0
        for j in range(nu):
            if _is_active(j, cntB, luu[k], lux[k]):
                act[na] = j
                na += 1
                continue
            h = luu[k, j, j] + mu
            if not h > 1e-12:
                return False, 0.0, 0.0
            kj = -Qu[j] / h
            kff[k, j] = kj
            K[k, j, :] = 0.0
            dv1 += kj * Qu[j]
            dv2 += kj * kj * h
        _active_blocks(A[k], B[k], luu[k], lux[k], Vxx, mu, act, na, cntA, idxA, cntB, idxB,
                       BtV, Qu, Quu_a, W, w)
        if not _cholesky(Quu_a, na, L):
            return False, 0.0, 0.0
        _lower_solve(L, na, W, w)
        for a in range(na):
            dv1 -= w[a] * w[a]
            dv2 += w[a] * w[a]
        _value_update(Qx, Qxx, W, w, na, Vx, Vxx)
        _upper_solve(L, na, W, w)
        for a in range(na):
            kff[k, act[a]] = -w[a]
            for j in range(nx):
                K[k, act[a], j] = -W[a, j]
        if jump[k] != 0:
            _through_reset(P[k], Vx, Vxx, cntA, idxA, AtV, Qx, Qxx)
            for i in range(nx):
                Vx[i] += phix[k, i]
                for j in range(nx):
                    Vxx[i, j] += phixx[k, i, j]
    return True, dv1, dv2
