/* Riccati backward pass of multi-phase Gauss-Newton DDP with reset maps
   (quadretarget.solver; notation of quadretarget/solver/problem.py).

   NX (states) and NU (controls) are compile-time constants (-DNX=.. -DNU=..): the
   compiler unrolls and vectorizes the length-NX row loops, which makes this about 2x
   faster than the same loops with run-time sizes. Matrices are row-major.

   Structure is exploited without knowing the model:
   - A (and a reset map P) = diag + off-diagonal non-zeros; A's are visited at the
     problem's structural positions only (P is scanned: jump nodes are few), numerical
     zeros skipped. With the off-diagonals grouped by column, Q_xx = A^T V A is two
     passes of row operations: T = A^T V, then A^T T^T (T^T = V A for a symmetric V).
   - B's non-zero rows per column; a control whose column is zero and that is decoupled
     in the cost (no non-zero in its row of l_ux or off the diagonal of l_uu) is solved in
     closed form with K = 0, the others ("active") through a Cholesky factor of their
     Q_uu block.
   - Q_ux = l_ux + B^T (V A) reads only the rows of V A that B touches.
   Returns 1, or 0 when some Q_uu (+ mu I) is not positive definite. */
#include <math.h>
#include <string.h>

#if !defined(NX) || !defined(NU)
#error "compile with -DNX=<states> -DNU=<controls>"
#endif

typedef double real;

typedef struct {      /* a square NX x NX matrix: diagonal + off-diagonal non-zeros */
  real dg[NX];
  int er[NX * NX];    /* row of each off-diagonal non-zero, column by column */
  real ev[NX * NX];   /* its value */
  int cs[NX + 1];     /* column c holds entries cs[c] .. cs[c+1]-1 */
} split_t;

/* every off-diagonal non-zero of M (a reset map) */
static void split_scan(const real *restrict M, split_t *restrict s) {
  int m = 0;
  s->cs[0] = 0;
  for (int c = 0; c < NX; ++c) {
    for (int r = 0; r < NX; ++r) {
      const real v = M[r * NX + c];
      if (r == c) {
        s->dg[r] = v;
      } else if (v != 0.0) {
        s->er[m] = r;
        s->ev[m] = v;
        ++m;
      }
    }
    s->cs[c + 1] = m;
  }
}

/* the non-zeros of M among the structural off-diagonals prow (column c: pcs[c]..) */
static void split_pattern(const real *restrict M, const int *restrict prow,
                          const int *restrict pcs, split_t *restrict s) {
  int m = 0;
  for (int i = 0; i < NX; ++i) s->dg[i] = M[i * NX + i];
  s->cs[0] = 0;
  for (int c = 0; c < NX; ++c) {
    for (int e = pcs[c]; e < pcs[c + 1]; ++e) {
      const int r = prow[e];
      const real v = M[r * NX + c];
      if (v != 0.0) {
        s->er[m] = r;
        s->ev[m] = v;
        ++m;
      }
    }
    s->cs[c + 1] = m;
  }
}

/* out = g + G^T v */
static void grad(const real *restrict g, const split_t *restrict s, const real *restrict v,
                 real *restrict out) {
  for (int c = 0; c < NX; ++c) {
    real acc = g[c] + s->dg[c] * v[c];
    for (int e = s->cs[c]; e < s->cs[c + 1]; ++e) acc += s->ev[e] * v[s->er[e]];
    out[c] = acc;
  }
}

/* row c of G^T S (+ add): dst = dg[c] S[c] + sum_{e in column c} ev[e] S[er[e]] (+ add) */
static void gts_row(real *restrict dst, const split_t *restrict s, int c,
                    const real *restrict S, const real *restrict add) {
  real acc[NX];
  const real d = s->dg[c];
  const real *restrict Sc = S + c * NX;
  if (add) {
    for (int i = 0; i < NX; ++i) acc[i] = d * Sc[i] + add[i];
  } else {
    for (int i = 0; i < NX; ++i) acc[i] = d * Sc[i];
  }
  for (int e = s->cs[c]; e < s->cs[c + 1]; ++e) {
    const real v = s->ev[e];
    const real *restrict Sr = S + s->er[e] * NX;
    for (int i = 0; i < NX; ++i) acc[i] += v * Sr[i];
  }
  memcpy(dst, acc, sizeof acc);
}

/* out = G^T V G + add for a symmetric V; T = G^T V, U = T^T = V G (scratch, U kept) */
static void sandwich(const split_t *restrict s, const real *restrict V, real *restrict T,
                     real *restrict U, const real *restrict add, real *restrict out) {
  for (int c = 0; c < NX; ++c) gts_row(T + c * NX, s, c, V, NULL);
  for (int i = 0; i < NX; ++i)
    for (int c = 0; c < NX; ++c) U[c * NX + i] = T[i * NX + c];
  for (int c = 0; c < NX; ++c) gts_row(out + c * NX, s, c, U, add + c * NX);
}

/* lower Cholesky factor L of the leading n x n block of M (row stride NU) */
static int cholesky(const real *restrict M, int n, real *restrict L) {
  for (int j = 0; j < n; ++j) {
    real sj = M[j * NU + j];
    for (int t = 0; t < j; ++t) sj -= L[j * NU + t] * L[j * NU + t];
    if (!(sj > 1e-12)) return 0;
    const real d = sqrt(sj);
    L[j * NU + j] = d;
    for (int i = j + 1; i < n; ++i) {
      real si = M[i * NU + j];
      for (int t = 0; t < j; ++t) si -= L[i * NU + t] * L[j * NU + t];
      L[i * NU + j] = si / d;
    }
  }
  return 1;
}

/* W <- L^-1 W, w <- L^-1 w (forward substitution over the first n rows) */
static void lower_solve(const real *restrict L, int n, real *restrict W, real *restrict w) {
  for (int a = 0; a < n; ++a) {
    real *restrict Wa = W + a * NX;
    for (int t = 0; t < a; ++t) {
      const real l = L[a * NU + t];
      const real *restrict Wt = W + t * NX;
      w[a] -= l * w[t];
      for (int j = 0; j < NX; ++j) Wa[j] -= l * Wt[j];
    }
    const real d = 1.0 / L[a * NU + a];
    w[a] *= d;
    for (int j = 0; j < NX; ++j) Wa[j] *= d;
  }
}

/* W <- L^-T W, w <- L^-T w (back substitution) */
static void upper_solve(const real *restrict L, int n, real *restrict W, real *restrict w) {
  for (int a = n - 1; a >= 0; --a) {
    real *restrict Wa = W + a * NX;
    for (int t = a + 1; t < n; ++t) {
      const real l = L[t * NU + a];
      const real *restrict Wt = W + t * NX;
      w[a] -= l * w[t];
      for (int j = 0; j < NX; ++j) Wa[j] -= l * Wt[j];
    }
    const real d = 1.0 / L[a * NU + a];
    w[a] *= d;
    for (int j = 0; j < NX; ++j) Wa[j] *= d;
  }
}

int qr_backward(int N, const real *restrict A, const real *restrict B,
                const real *restrict lx, const real *restrict lu, const real *restrict lxx,
                const real *restrict luu, const real *restrict lux, const real *restrict lxN,
                const real *restrict lxxN, const signed char *restrict jump,
                const real *restrict P, const real *restrict phix, const real *restrict phixx,
                const int *restrict arow, const int *restrict acs, int nb,
                const int *restrict pb, int nuu, const int *restrict puu, int nux,
                const int *restrict pux, double mu, real *restrict K, real *restrict kff,
                double *restrict dv) {
  split_t sp;
  real Vx[NX], Vxx[NX * NX], T[NX * NX], U[NX * NX], Qxx[NX * NX], Qx[NX], Qu[NU];
  real valB[NU * NX], Quu[NU * NU], L[NU * NU], W[NU * NX], BtV[NU * NX], w[NU];
  int cntB[NU], idxB[NU * NX], act[NU];
  char coupled[NU];
  double dv1 = 0.0, dv2 = 0.0;
  memcpy(Vx, lxN, sizeof Vx);
  memcpy(Vxx, lxxN, sizeof Vxx);
  for (int k = N - 1; k >= 0; --k) {
    const real *restrict Bk = B + (size_t)k * NX * NU;
    const real *restrict luuk = luu + (size_t)k * NU * NU;
    const real *restrict luxk = lux + (size_t)k * NU * NX;
    const real *restrict luk = lu + (size_t)k * NU;
    real *restrict Kk = K + (size_t)k * NU * NX;
    real *restrict kffk = kff + (size_t)k * NU;
    split_pattern(A + (size_t)k * NX * NX, arow, acs, &sp);
    for (int j = 0; j < NU; ++j) cntB[j] = 0;
    for (int e = 0; e < nb; ++e) {
      const int p = pb[e], r = p / NU, j = p - r * NU;
      const real v = Bk[p];
      if (v != 0.0) {
        idxB[j * NX + cntB[j]] = r;
        valB[j * NX + cntB[j]] = v;
        ++cntB[j];
      }
    }
    /* Q_x = l_x + A^T V_x, Q_u = l_u + B^T V_x, Q_xx = l_xx + A^T V_xx A */
    grad(lx + (size_t)k * NX, &sp, Vx, Qx);
    for (int j = 0; j < NU; ++j) {
      real s = luk[j];
      for (int t = 0; t < cntB[j]; ++t) s += valB[j * NX + t] * Vx[idxB[j * NX + t]];
      Qu[j] = s;
    }
    sandwich(&sp, Vxx, T, U, lxx + (size_t)k * NX * NX, Qxx);
    /* decoupled controls in closed form; the rest listed in act */
    for (int j = 0; j < NU; ++j) coupled[j] = cntB[j] > 0;
    for (int e = 0; e < nuu; ++e) {
      const int p = puu[e], r = p / NU, c = p - r * NU;
      if (r != c && luuk[p] != 0.0) coupled[r] = coupled[c] = 1;
    }
    for (int e = 0; e < nux; ++e)
      if (luxk[pux[e]] != 0.0) coupled[pux[e] / NX] = 1;
    int na = 0;
    for (int j = 0; j < NU; ++j) {
      if (coupled[j]) {
        act[na++] = j;
        continue;
      }
      const real h = luuk[j * NU + j] + mu;
      if (!(h > 1e-12)) return 0;
      const real kj = -Qu[j] / h;
      kffk[j] = kj;
      memset(Kk + j * NX, 0, sizeof(real) * NX);
      dv1 += kj * Qu[j];
      dv2 += kj * kj * h;
    }
    /* active rows: W = Q_ux = l_ux + B^T U (U = V A), BtV = B^T V, Q_uu = l_uu + BtV B */
    for (int a = 0; a < na; ++a) {
      const int ja = act[a];
      real *restrict Wa = W + a * NX;
      real *restrict Ba = BtV + a * NX;
      memcpy(Wa, luxk + ja * NX, sizeof(real) * NX);
      memset(Ba, 0, sizeof(real) * NX);
      for (int t = 0; t < cntB[ja]; ++t) {
        const real g = valB[ja * NX + t];
        const real *restrict Ur = U + idxB[ja * NX + t] * NX;
        const real *restrict Vr = Vxx + idxB[ja * NX + t] * NX;
        for (int i = 0; i < NX; ++i) {
          Wa[i] += g * Ur[i];
          Ba[i] += g * Vr[i];
        }
      }
      w[a] = Qu[ja];
    }
    for (int a = 0; a < na; ++a) {
      const int ja = act[a];
      const real *restrict Ba = BtV + a * NX;
      for (int b = a; b < na; ++b) {
        const int jb = act[b];
        real s = luuk[ja * NU + jb];
        for (int t = 0; t < cntB[jb]; ++t) s += Ba[idxB[jb * NX + t]] * valB[jb * NX + t];
        Quu[a * NU + b] = s;
        Quu[b * NU + a] = s;
      }
      Quu[a * NU + a] += mu;
    }
    if (!cholesky(Quu, na, L)) return 0;
    lower_solve(L, na, W, w);
    for (int a = 0; a < na; ++a) {
      dv1 -= w[a] * w[a];
      dv2 += w[a] * w[a];
    }
    /* V_x = Q_x - W^T w, V_xx = Q_xx - W^T W (W = L^-1 Q_ux, w = L^-1 Q_u) */
    for (int i = 0; i < NX; ++i) {
      real s = Qx[i];
      for (int a = 0; a < na; ++a) s -= W[a * NX + i] * w[a];
      Vx[i] = s;
    }
    for (int i = 0; i < NX; ++i) {
      real acc[NX];
      memcpy(acc, Qxx + i * NX, sizeof acc);
      for (int a = 0; a < na; ++a) {
        const real *restrict Wa = W + a * NX;
        const real wi = Wa[i];
        for (int j = 0; j < NX; ++j) acc[j] -= wi * Wa[j];
      }
      memcpy(Vxx + i * NX, acc, sizeof acc);
    }
    /* gains: K = -L^-T W, k = -L^-T w */
    upper_solve(L, na, W, w);
    for (int a = 0; a < na; ++a) {
      const int ja = act[a];
      kffk[ja] = -w[a];
      for (int j = 0; j < NX; ++j) Kk[ja * NX + j] = -W[a * NX + j];
    }
    /* through a reset map: V_x <- P^T V_x + phi_x, V_xx <- P^T V_xx P + phi_xx */
    if (jump[k]) {
      split_scan(P + (size_t)k * NX * NX, &sp);
      grad(phix + (size_t)k * NX, &sp, Vx, Qx);
      sandwich(&sp, Vxx, T, U, phixx + (size_t)k * NX * NX, Qxx);
      memcpy(Vx, Qx, sizeof Vx);
      memcpy(Vxx, Qxx, sizeof Vxx);
    }
  }
  dv[0] = dv1;
  dv[1] = dv2;
  return 1;
}
