"""Generate C for the HKD functions, compile it once per robot and cache the library.

The cache key is a hash of the model parameters (every number the symbolic model reads
from the robot), the CasADi version and :data:`CODE_VERSION` (bump it whenever the
symbolic model or the wrapper below changes); :func:`quadretarget.native.compiled_library`
adds the compiler flags and the CPU, and caches the build.

Besides the CasADi functions the library holds two batch loops (``hkd_derivs``,
``hkd_rollout``) so that one ctypes call covers a whole horizon, and ``hkd_sparsity``,
the structural non-zeros of the derivative blocks (the solver's
:class:`~quadretarget.solver.problem.Sparsity`).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from quadretarget.hkd import layout as L
from quadretarget.native import compiled_library
from quadretarget.robots.model import Robot

# 6: heading-frame horizontal tracking; 7: hkd_derivs returns the cost, hkd_sparsity;
# 8: the legs' distance constraint (a model with it, ``leg_gap``), the parameter layout's
# bar [6] and gap [2], hkd_ngmin; 9: its landing footholds, lifting legs, relief and floor
CODE_VERSION = "hkd-9"


def model_key(robot: Robot, leg_gap: bool = False) -> str:
    """Hash of everything the generated code depends on (CasADi's version read from its
    package metadata: importing CasADi costs 14 ms and 9 MB a run does not otherwise need)."""
    from importlib.metadata import version

    def arr(a) -> list:
        return np.round(np.asarray(a, dtype=float), 12).ravel().tolist()

    data = {
        "version": CODE_VERSION, "casadi": version("casadi"),
        "mass": robot.total_mass, "inertia": arr(robot.lumped_inertia),
        "com": arr(robot.com_offset), "radius": robot.foot_radius,
        "sign": arr(robot.joint_sign), "zero": arr(robot.joint_zero),
        "legs": [[arr(c.rot), arr(c.trans), arr(c.axis), arr(c.foot)] for c in robot.legs],
        "leg_gap": bool(leg_gap), "layout": [L.NX, L.NU, L.NP, L.NR],
    }
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


_WRAPPER = r"""
/* ---- batch loops over the horizon (quadretarget.hkd.codegen) ---- */
#include <math.h>
#include <stdint.h>
#include <string.h>
#define NX {NX}
#define NU {NU}
#define NP {NP}
#define NR {NR}
#define WSZ {WSZ}
#define IWSZ {IWSZ}
#define NG {NG}  /* smallest slacks per node: friction, clearance(, the legs' gap) */

int hkd_ngmin(void) {{ return NG; }}

static int all_finite(const casadi_real* a, int n) {{
  /* branch-free, vectorizable: an exponent field of all ones is inf or NaN */
  const uint64_t e = 0x7ff0000000000000ULL;
  uint64_t bad = 0;
  for (int i = 0; i < n; ++i) {{
    uint64_t b;
    memcpy(&b, a + i, sizeof b);
    bad |= (uint64_t)((b & e) == e);
  }}
  return bad == 0;
}}

/* row-major positions of the structural non-zeros of A, B, luu, lux (CasADi order) */
{TABLES}

static void scatter(casadi_real* dst, const casadi_real* src, const int* idx, int n) {{
  for (int i = 0; i < n; ++i) dst[idx[i]] = src[i];
}}

/* Structural non-zeros of A (which 0), B (1), luu (2), lux (3): their row-major
   positions into out (if not NULL); returns their number, -1 for an unknown block. */
int hkd_sparsity(int which, int* out) {{
  const int* idx;
  int n;
  switch (which) {{
    case 0: idx = IDX_A; n = NNZ_A; break;
    case 1: idx = IDX_B; n = NNZ_B; break;
    case 2: idx = IDX_UU; n = NNZ_UU; break;
    case 3: idx = IDX_UX; n = NNZ_UX; break;
    default: return -1;
  }}
  if (out) memcpy(out, idx, sizeof(int) * n);
  return n;
}}

/* Derivatives along a trajectory; returns the trajectory's total cost (as hkd_rollout
   sums it) if everything is finite, else +inf.
   A, B, luu, lux: only their structural non-zeros are written (the caller zeroes the
   buffers once); P, phix, phixx: written at jump nodes only (read there only). */
double hkd_derivs(int N, const casadi_real* xm, const casadi_real* xp, const casadi_real* us,
               const casadi_real* par, const casadi_real* rpar, const signed char* jump,
               casadi_real* A, casadi_real* B, casadi_real* lx, casadi_real* lu,
               casadi_real* lxx, casadi_real* luu, casadi_real* lux, casadi_real* gmin,
               casadi_real* lxN, casadi_real* lxxN, casadi_real* hN, casadi_real* P,
               casadi_real* phix, casadi_real* phixx, casadi_real* h) {{
  casadi_real w[WSZ];
  casadi_int iw[IWSZ + 1];
  casadi_real xn[NX], l, phi, xr[NX], lN;
  double J = 0.0;
  casadi_real sA[NNZ_A + 1], sB[NNZ_B + 1], sUU[NNZ_UU + 1], sUX[NNZ_UX + 1];
  const casadi_real* arg[4];
  casadi_real* res[10];
  int ok = 1;
  for (int k = 0; k < N; ++k) {{
    arg[0] = xp + k * NX; arg[1] = us + k * NU; arg[2] = par + k * NP;
    res[0] = xn; res[1] = sA; res[2] = sB; res[3] = &l;
    res[4] = lx + k * NX; res[5] = lu + k * NU; res[6] = lxx + k * NX * NX;
    res[7] = sUU; res[8] = sUX; res[9] = gmin + NG * k;
    hkd_node_full(arg, res, iw, w, 0);
    J += l;
    ok &= all_finite(sA, NNZ_A) & all_finite(sB, NNZ_B) & all_finite(sUU, NNZ_UU)
          & all_finite(sUX, NNZ_UX) & all_finite(lx + k * NX, NX)
          & all_finite(lu + k * NU, NU) & all_finite(lxx + k * NX * NX, NX * NX);
    scatter(A + k * NX * NX, sA, IDX_A, NNZ_A);
    scatter(B + k * NX * NU, sB, IDX_B, NNZ_B);
    scatter(luu + k * NU * NU, sUU, IDX_UU, NNZ_UU);
    scatter(lux + k * NU * NX, sUX, IDX_UX, NNZ_UX);
  }}
  for (int k = 1; k < N; ++k) {{
    if (jump[k]) {{
      arg[0] = xm + k * NX; arg[1] = rpar + k * NR;
      res[0] = xr; res[1] = P + k * NX * NX; res[2] = &phi; res[3] = phix + k * NX;
      res[4] = phixx + k * NX * NX; res[5] = h + 4 * k;
      hkd_reset_full(arg, res, iw, w, 0);
      J += phi;
      ok &= all_finite(P + k * NX * NX, NX * NX) & all_finite(phix + k * NX, NX)
            & all_finite(phixx + k * NX * NX, NX * NX);
    }}
  }}
  arg[0] = xm + N * NX; arg[1] = par + N * NP; arg[2] = rpar + N * NR;
  res[0] = &lN; res[1] = lxN; res[2] = lxxN; res[3] = hN;
  hkd_term_full(arg, res, iw, w, 0);
  J += lN;
  ok &= all_finite(lxN, NX) & all_finite(lxxN, NX * NX);
  return (ok && isfinite(J)) ? J : INFINITY;
}}

/* Roll out u_k = ubar_k + alpha kff_k + K_k (x_k^+ - xbar_k^+); returns the cost or +inf. */
double hkd_rollout(int N, const casadi_real* x0, const casadi_real* xbar,
                   const casadi_real* ubar, const casadi_real* K, const casadi_real* kff,
                   double alpha, const casadi_real* par, const casadi_real* rpar,
                   const signed char* jump, casadi_real* xm, casadi_real* xp, casadi_real* us,
                   casadi_real* gmin, casadi_real* h, casadi_real* hN) {{
  casadi_real w[WSZ];
  casadi_int iw[IWSZ + 1];
  casadi_real l, phi, dx[NX];
  const casadi_real* arg[4];
  casadi_real* res[4];
  double J = 0.0;
  memcpy(xm, x0, sizeof(casadi_real) * NX);
  for (int k = 0; k <= N; ++k) {{
    casadi_real* xmk = xm + k * NX;
    casadi_real* xpk = xp + k * NX;
    if (k > 0 && k < N && jump[k]) {{
      arg[0] = xmk; arg[1] = rpar + k * NR; res[0] = xpk; res[1] = &phi; res[2] = h + 4 * k;
      hkd_reset_val(arg, res, iw, w, 0);
      J += phi;
    }} else {{
      memcpy(xpk, xmk, sizeof(casadi_real) * NX);
      memset(h + 4 * k, 0, sizeof(casadi_real) * 4);
    }}
    if (k == N) {{
      arg[0] = xmk; arg[1] = par + N * NP; arg[2] = rpar + N * NR; res[0] = &l; res[1] = hN;
      hkd_term_val(arg, res, iw, w, 0);
      J += l;
      break;
    }}
    const casadi_real* xb = xbar + k * NX;
    for (int i = 0; i < NX; ++i) dx[i] = xpk[i] - xb[i];
    casadi_real* uk = us + k * NU;
    const casadi_real* Kk = K + k * NU * NX;
    for (int j = 0; j < NU; ++j) {{
      double s = ubar[k * NU + j] + alpha * kff[k * NU + j];
      const casadi_real* Kr = Kk + j * NX;
      for (int i = 0; i < NX; ++i) s += Kr[i] * dx[i];
      uk[j] = s;
    }}
    arg[0] = xpk; arg[1] = uk; arg[2] = par + k * NP; res[0] = xm + (k + 1) * NX; res[1] = &l;
    res[2] = gmin + NG * k;
    hkd_node_val(arg, res, iw, w, 0);
    J += l;
    if (!isfinite(J)) return INFINITY;
  }}
  if (!isfinite(J) || !all_finite(xm, (N + 1) * NX) || !all_finite(us, N * NU)) return INFINITY;
  return J;
}}
"""


def generate_source(robot: Robot, leg_gap: bool = False) -> str:
    """The complete C source (CasADi functions + batch loops) for ``robot``; ``leg_gap``:
    with the legs' distance constraint (:mod:`quadretarget.hkd.symbolic`)."""
    import casadi as ca

    from quadretarget.hkd.symbolic import HKDSymbolic

    sym = HKDSymbolic(robot, leg_gap=leg_gap)
    funcs = sym.functions()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("hkd_gen.c", {"with_header": False, "casadi_real": "double"})
        for f in funcs:
            cg.add(f)
        cg.generate(tmp + os.sep)
        text = Path(tmp, "hkd_gen.c").read_text()
    wsz = max(int(f.sz_w()) for f in funcs) + 8
    iwsz = max(int(f.sz_iw()) for f in funcs) + 1
    tables = _scatter_tables(sym.node_full)
    return text + _WRAPPER.format(NX=L.NX, NU=L.NU, NP=L.NP, NR=L.NR, WSZ=wsz, IWSZ=iwsz,
                                  NG=3 if leg_gap else 2, TABLES=tables)


# node_full outputs passed sparse: (output index, C name); each is the transpose of the
# row-major matrix the solver reads (A^T, B^T, Huu (symmetric), Hux^T)
SPARSE_OUTPUTS = ((1, "A"), (2, "B"), (7, "UU"), (8, "UX"))


def _scatter_tables(node_full) -> str:
    """C tables: for each sparse output, the row-major position of every non-zero."""
    lines = []
    for i, name in SPARSE_OUTPUTS:
        sp = node_full.sparsity_out(i)
        rows, cols = sp.get_triplet()
        # entry (r, c) of M^T (column-major CCS) is M[c, r], row-major c * ncol(M) + r
        idx = [c * sp.size1() + r for r, c in zip(rows, cols, strict=True)]
        body = ", ".join(str(v) for v in idx) if idx else "0"
        lines.append(f"#define NNZ_{name} {len(idx)}")
        lines.append(f"static const int IDX_{name}[{max(len(idx), 1)}] = {{{body}}};")
    return "\n".join(lines)


def build_library(robot: Robot, leg_gap: bool = False) -> Path:
    """Path of the compiled library for ``robot`` (generated and compiled if missing);
    ``leg_gap``: the model with the legs' distance constraint (its own library)."""
    name = f"hkd_{robot.name}" + ("_leg_gap" if leg_gap else "")
    return compiled_library(name, lambda: generate_source(robot, leg_gap),
                            model_key(robot, leg_gap))
