"""Numba kernel of the DDP backward pass (Gauss-Newton, impact-aware through reset maps).

Structure is exploited generically, without knowing the model:
- A square Jacobian (``A``, reset map ``P``) is split per node into its diagonal and a
  list of off-diagonal non-zeros (``A = I + dt A_c`` is mostly diagonal), so the
  sandwich ``G^T V G`` costs O(nnz * nx) in flat loops: row axpys of length nx
  (vectorized) plus one scalar update per non-zero and row.
- ``B`` is scanned per node for its non-zero rows per column.
- A control whose column of ``B`` is zero and which is decoupled in the cost (zero row of
  ``lux``, zero off-diagonal of ``luu``) is solved in closed form (``K = 0``); only the
  remaining "active" controls enter the Cholesky factorization.
- Rank updates run over contiguous rows (``Vxx -= W^T W`` as na rank-1 row updates), so
  the inner loops are length-nx and vectorize; ``Vxx`` is symmetrized once per node.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def _split(M: np.ndarray, dg: np.ndarray, er: np.ndarray, ec: np.ndarray,
           ev: np.ndarray) -> int:
    """dg = diag(M); (er, ec, ev)[:m] = off-diagonal non-zeros of the square M; returns m."""
    n = M.shape[0]
    m = 0
    for r in range(n):
        for c in range(n):
            v = M[r, c]
            if r == c:
                dg[r] = v
            elif v != 0.0:
                er[m] = r
                ec[m] = c
                ev[m] = v
                m += 1
    return m


@njit(cache=True, fastmath=True)
def _column_nonzeros(M: np.ndarray, cnt: np.ndarray, idx: np.ndarray) -> None:
    """cnt[j] = number of non-zero rows in column j of M, idx[j, :cnt[j]] their indices."""
    nr, nc = M.shape
    for j in range(nc):
        cnt[j] = 0
    for r in range(nr):
        for j in range(nc):
            if M[r, j] != 0.0:
                idx[j, cnt[j]] = r
                cnt[j] += 1


@njit(cache=True, fastmath=True)
def _grad(g: np.ndarray, dg: np.ndarray, er: np.ndarray, ec: np.ndarray, ev: np.ndarray,
          m: int, v: np.ndarray, out: np.ndarray) -> None:
    """out = g + G^T v for G = diag(dg) + off-diagonal entries."""
    n = dg.shape[0]
    for j in range(n):
        out[j] = g[j] + dg[j] * v[j]
    for e in range(m):
        out[ec[e]] += ev[e] * v[er[e]]


@njit(cache=True, fastmath=True)
def _sandwich(dg: np.ndarray, er: np.ndarray, ec: np.ndarray, ev: np.ndarray, m: int,
              V: np.ndarray, T: np.ndarray, out: np.ndarray) -> None:
    """out = G^T V G (V symmetric) for G = diag(dg) + off-diagonal entries; T scratch."""
    n = dg.shape[0]
    for j in range(n):
        d = dg[j]
        for i in range(n):
            T[j, i] = d * V[j, i]
    for e in range(m):
        r = er[e]
        c = ec[e]
        v = ev[e]
        for i in range(n):
            T[c, i] += v * V[r, i]
    for i in range(n):
        for c in range(n):
            out[i, c] = T[i, c] * dg[c]
        for e in range(m):
            out[i, ec[e]] += T[i, er[e]] * ev[e]


@njit(cache=True, fastmath=True)
def _cholesky(M: np.ndarray, n: int, L: np.ndarray) -> bool:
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
def _active_blocks(Bk: np.ndarray, luuk: np.ndarray, luxk: np.ndarray, Vxx: np.ndarray,
                   mu: float, act: np.ndarray, na: int, cntB: np.ndarray, idxB: np.ndarray,
                   dg: np.ndarray, er: np.ndarray, ec: np.ndarray, ev: np.ndarray, m: int,
                   BtV: np.ndarray, Qu: np.ndarray, Quu_a: np.ndarray, W: np.ndarray,
                   w: np.ndarray) -> None:
    """Q_uu (+ mu I) and Q_ux = lux + B^T Vxx A restricted to the active controls."""
    nx = Vxx.shape[0]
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
        for i in range(nx):
            W[a, i] = luxk[ja, i] + BtV[a, i] * dg[i]
        for e in range(m):
            W[a, ec[e]] += BtV[a, er[e]] * ev[e]
        w[a] = Qu[ja]


@njit(cache=True, fastmath=True)
def _lower_solve(L: np.ndarray, na: int, W: np.ndarray, w: np.ndarray) -> None:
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
def _upper_solve(L: np.ndarray, na: int, W: np.ndarray, w: np.ndarray) -> None:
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
def _value_update(Qx: np.ndarray, Qxx: np.ndarray, W: np.ndarray, w: np.ndarray, na: int,
                  Vx: np.ndarray, Vxx: np.ndarray) -> None:
    """Vx = Q_x - W^T w, Vxx = Q_xx - W^T W (W = L^-1 Q_ux, w = L^-1 Q_u), symmetrized."""
    nx = Qx.shape[0]
    for i in range(nx):
        Vx[i] = Qx[i]
        for j in range(nx):
            Vxx[i, j] = Qxx[i, j]
    for a in range(na):
        wa = w[a]
        for i in range(nx):
            wi = W[a, i]
            Vx[i] -= wi * wa
            for j in range(nx):
                Vxx[i, j] -= wi * W[a, j]
    for i in range(nx):
        for j in range(i + 1, nx):
            s = 0.5 * (Vxx[i, j] + Vxx[j, i])
            Vxx[i, j] = s
            Vxx[j, i] = s


@njit(cache=True, fastmath=True)
def _q_vectors(lxk: np.ndarray, luk: np.ndarray, Bk: np.ndarray, dg: np.ndarray,
               er: np.ndarray, ec: np.ndarray, ev: np.ndarray, m: int, cntB: np.ndarray,
               idxB: np.ndarray, Vx: np.ndarray, Qx: np.ndarray, Qu: np.ndarray) -> None:
    """Q_x = l_x + A^T V_x, Q_u = l_u + B^T V_x."""
    _grad(lxk, dg, er, ec, ev, m, Vx, Qx)
    for j in range(Qu.shape[0]):
        s = luk[j]
        for t in range(cntB[j]):
            r = idxB[j, t]
            s += Bk[r, j] * Vx[r]
        Qu[j] = s


@njit(cache=True, fastmath=True)
def _is_coupled(j: int, cntB: np.ndarray, luuk: np.ndarray, luxk: np.ndarray) -> bool:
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
def _decoupled_controls(k: int, cntB: np.ndarray, luuk: np.ndarray, luxk: np.ndarray,
                        mu: float, Qu: np.ndarray, act: np.ndarray, K: np.ndarray,
                        kff: np.ndarray, dv: np.ndarray) -> int:
    """Closed form k_j = -Q_u,j / (l_uu,jj + mu), K_j = 0 for the inactive controls; the
    active ones are listed in act. Returns their number, or -1 if some h <= 0."""
    na = 0
    for j in range(Qu.shape[0]):
        if _is_coupled(j, cntB, luuk, luxk):
            act[na] = j
            na += 1
            continue
        h = luuk[j, j] + mu
        if not h > 1e-12:
            return -1
        kj = -Qu[j] / h
        kff[k, j] = kj
        for i in range(K.shape[2]):
            K[k, j, i] = 0.0
        dv[0] += kj * Qu[j]
        dv[1] += kj * kj * h
    return na


@njit(cache=True, fastmath=True)
def _through_reset(Pk: np.ndarray, phixk: np.ndarray, phixxk: np.ndarray, dg: np.ndarray,
                   er: np.ndarray, ec: np.ndarray, ev: np.ndarray, T: np.ndarray,
                   Qx: np.ndarray, Qxx: np.ndarray, Vx: np.ndarray, Vxx: np.ndarray) -> None:
    """V_x <- P^T V_x + phi_x, V_xx <- P^T V_xx P + phi_xx."""
    nx = Vx.shape[0]
    mp = _split(Pk, dg, er, ec, ev)
    _grad(phixk, dg, er, ec, ev, mp, Vx, Qx)
    _sandwich(dg, er, ec, ev, mp, Vxx, T, Qxx)
    for i in range(nx):
        Vx[i] = Qx[i]
        for j in range(nx):
            Vxx[i, j] = Qxx[i, j] + phixxk[i, j]


@njit(cache=True, fastmath=True)
def backward_pass(A: np.ndarray, B: np.ndarray, lx: np.ndarray, lu: np.ndarray,
                  lxx: np.ndarray, luu: np.ndarray, lux: np.ndarray, lxN: np.ndarray,
                  lxxN: np.ndarray, jump: np.ndarray, P: np.ndarray, phix: np.ndarray,
                  phixx: np.ndarray, mu: float, K: np.ndarray,
                  kff: np.ndarray) -> tuple[bool, float, float]:
    """Riccati recursion; fills K (N,nu,nx) and kff (N,nu).

    Returns (ok, dv1, dv2): ok False when Q_uu (+ mu I) is not positive definite at some
    node; dv1 = sum k^T Q_u, dv2 = sum k^T Q_uu k (predicted change alpha dv1 + alpha^2/2 dv2).
    """
    N, nx = lx.shape
    nu = lu.shape[1]
    Vx = lxN.copy()
    Vxx = lxxN.copy()
    nmax = nx * nx
    dg = np.zeros(nx)
    er = np.zeros(nmax, np.int64)
    ec = np.zeros(nmax, np.int64)
    ev = np.zeros(nmax)
    cntB = np.zeros(nu, np.int64)
    idxB = np.zeros((nu, nx), np.int64)
    T = np.zeros((nx, nx))
    BtV = np.zeros((nu, nx))
    Qxx = np.zeros((nx, nx))
    Qx = np.zeros(nx)
    Qu = np.zeros(nu)
    act = np.zeros(nu, np.int64)
    Quu_a = np.zeros((nu, nu))
    L = np.zeros((nu, nu))
    W = np.zeros((nu, nx))
    w = np.zeros(nu)
    dv = np.zeros(2)
    for k in range(N - 1, -1, -1):
        Bk = B[k]
        m = _split(A[k], dg, er, ec, ev)
        _column_nonzeros(Bk, cntB, idxB)
        _q_vectors(lx[k], lu[k], Bk, dg, er, ec, ev, m, cntB, idxB, Vx, Qx, Qu)
        _sandwich(dg, er, ec, ev, m, Vxx, T, Qxx)
        lxxk = lxx[k]
        for i in range(nx):
            for j in range(nx):
                Qxx[i, j] += lxxk[i, j]
        na = _decoupled_controls(k, cntB, luu[k], lux[k], mu, Qu, act, K, kff, dv)
        if na < 0:
            return False, 0.0, 0.0
        _active_blocks(Bk, luu[k], lux[k], Vxx, mu, act, na, cntB, idxB, dg, er, ec, ev, m,
                       BtV, Qu, Quu_a, W, w)
        if not _cholesky(Quu_a, na, L):
            return False, 0.0, 0.0
        _lower_solve(L, na, W, w)
        for a in range(na):
            dv[0] -= w[a] * w[a]
            dv[1] += w[a] * w[a]
        _value_update(Qx, Qxx, W, w, na, Vx, Vxx)
        _upper_solve(L, na, W, w)
        for a in range(na):
            ja = act[a]
            kff[k, ja] = -w[a]
            for j in range(nx):
                K[k, ja, j] = -W[a, j]
        if jump[k] != 0:
            _through_reset(P[k], phix[k], phixx[k], dg, er, ec, ev, T, Qx, Qxx, Vx, Vxx)
    return True, dv[0], dv[1]
