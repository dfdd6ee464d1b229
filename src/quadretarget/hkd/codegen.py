"""Generate C for the HKD functions, compile it once per robot and cache the library.

The cache key is a hash of the model parameters (every number the symbolic model reads
from the robot), the CasADi version, the compiler flags and :data:`CODE_VERSION` (bump
it whenever the symbolic model or the wrapper below changes). Libraries live in
``$QUADRETARGET_CACHE`` or ``$XDG_CACHE_HOME/quadretarget`` (default
``~/.cache/quadretarget``); each is compiled into a temporary file and renamed into
place atomically, so parallel processes are safe.

Besides the CasADi functions the library holds two batch loops (``hkd_derivs``,
``hkd_rollout``) so that one ctypes call covers a whole horizon.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.hkd import layout as L
from quadretarget.robots.model import Robot

CODE_VERSION = "hkd-4"
CFLAGS = ("-O3", "-march=native", "-fPIC", "-shared", "-fno-math-errno")


def cache_dir() -> Path:
    env = os.environ.get("QUADRETARGET_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "quadretarget"


def _cpu_tag() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") or line.startswith("flags"):
                return hashlib.sha1(line.encode()).hexdigest()[:8] + platform.machine()
    except OSError:
        pass
    return platform.machine()


def model_key(robot: Robot) -> str:
    """Hash of everything the generated code depends on."""
    import casadi

    def arr(a) -> list:
        return np.round(np.asarray(a, dtype=float), 12).ravel().tolist()

    data = {
        "version": CODE_VERSION, "casadi": casadi.__version__, "cflags": CFLAGS,
        "cpu": _cpu_tag(), "mass": robot.total_mass, "inertia": arr(robot.lumped_inertia),
        "com": arr(robot.com_offset), "radius": robot.foot_radius,
        "sign": arr(robot.joint_sign), "zero": arr(robot.joint_zero),
        "legs": [[arr(c.rot), arr(c.trans), arr(c.axis), arr(c.foot)] for c in robot.legs],
    }
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


_WRAPPER = r"""
/* ---- batch loops over the horizon (quadretarget.hkd.codegen) ---- */
#include <math.h>
#include <string.h>
#define NX {NX}
#define NU {NU}
#define NP {NP}
#define NR {NR}
#define WSZ {WSZ}
#define IWSZ {IWSZ}

static int all_finite(const casadi_real* a, int n) {{
  for (int i = 0; i < n; ++i) if (!isfinite(a[i])) return 0;
  return 1;
}}

/* Derivatives along a trajectory; returns 1 if everything is finite, else 0. */
int hkd_derivs(int N, const casadi_real* xm, const casadi_real* xp, const casadi_real* us,
               const casadi_real* par, const casadi_real* rpar, const signed char* jump,
               casadi_real* A, casadi_real* B, casadi_real* lx, casadi_real* lu,
               casadi_real* lxx, casadi_real* luu, casadi_real* lux, casadi_real* gmin,
               casadi_real* lxN, casadi_real* lxxN, casadi_real* hN, casadi_real* P,
               casadi_real* phix, casadi_real* phixx, casadi_real* h) {{
  casadi_real w[WSZ];
  casadi_int iw[IWSZ + 1];
  casadi_real xn[NX], l, phi, xr[NX], lN;
  const casadi_real* arg[4];
  casadi_real* res[10];
  int ok = 1;
  for (int k = 0; k < N; ++k) {{
    arg[0] = xp + k * NX; arg[1] = us + k * NU; arg[2] = par + k * NP;
    res[0] = xn; res[1] = A + k * NX * NX; res[2] = B + k * NX * NU; res[3] = &l;
    res[4] = lx + k * NX; res[5] = lu + k * NU; res[6] = lxx + k * NX * NX;
    res[7] = luu + k * NU * NU; res[8] = lux + k * NU * NX; res[9] = gmin + 2 * k;
    hkd_node_full(arg, res, iw, w, 0);
  }}
  for (int k = 0; k <= N; ++k) {{
    if (k > 0 && k < N && jump[k]) {{
      arg[0] = xm + k * NX; arg[1] = rpar + k * NR;
      res[0] = xr; res[1] = P + k * NX * NX; res[2] = &phi; res[3] = phix + k * NX;
      res[4] = phixx + k * NX * NX; res[5] = h + 4 * k;
      hkd_reset_full(arg, res, iw, w, 0);
    }} else {{
      memset(P + k * NX * NX, 0, sizeof(casadi_real) * NX * NX);
      memset(phix + k * NX, 0, sizeof(casadi_real) * NX);
      memset(phixx + k * NX * NX, 0, sizeof(casadi_real) * NX * NX);
      memset(h + 4 * k, 0, sizeof(casadi_real) * 4);
    }}
  }}
  arg[0] = xm + N * NX; arg[1] = par + N * NP; arg[2] = rpar + N * NR;
  res[0] = &lN; res[1] = lxN; res[2] = lxxN; res[3] = hN;
  hkd_term_full(arg, res, iw, w, 0);
  ok = all_finite(A, N * NX * NX) && all_finite(B, N * NX * NU) && all_finite(lx, N * NX)
       && all_finite(lu, N * NU) && all_finite(lxx, N * NX * NX) && all_finite(luu, N * NU * NU)
       && all_finite(lxN, NX) && all_finite(lxxN, NX * NX) && all_finite(P, (N + 1) * NX * NX)
       && all_finite(phix, (N + 1) * NX) && all_finite(phixx, (N + 1) * NX * NX);
  return ok;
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
    res[2] = gmin + 2 * k;
    hkd_node_val(arg, res, iw, w, 0);
    J += l;
    if (!isfinite(J)) return INFINITY;
  }}
  if (!isfinite(J) || !all_finite(xm, (N + 1) * NX) || !all_finite(us, N * NU)) return INFINITY;
  return J;
}}
"""


def generate_source(robot: Robot) -> str:
    """The complete C source (CasADi functions + batch loops) for ``robot``."""
    import casadi as ca

    from quadretarget.hkd.symbolic import HKDSymbolic

    sym = HKDSymbolic(robot)
    funcs = sym.functions()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("hkd_gen.c", {"with_header": False, "casadi_real": "double"})
        for f in funcs:
            cg.add(f)
        cg.generate(tmp + os.sep)
        text = Path(tmp, "hkd_gen.c").read_text()
    wsz = max(int(f.sz_w()) for f in funcs) + 8
    iwsz = max(int(f.sz_iw()) for f in funcs) + 1
    return text + _WRAPPER.format(NX=L.NX, NU=L.NU, NP=L.NP, NR=L.NR, WSZ=wsz, IWSZ=iwsz)


def build_library(robot: Robot, force: bool = False) -> Path:
    """Path of the compiled library for ``robot`` (generated and compiled if missing)."""
    key = model_key(robot)
    out_dir = cache_dir()
    lib = out_dir / f"hkd_{robot.name}_{key}.so"
    if lib.exists() and not force:
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    src = generate_source(robot)
    fd, c_path = tempfile.mkstemp(suffix=".c", prefix=f"hkd_{robot.name}_", dir=out_dir)
    os.close(fd)
    so_tmp = c_path[:-2] + ".so.tmp"
    try:
        Path(c_path).write_text(src)
        cmd = ["gcc", *CFLAGS, "-o", so_tmp, c_path, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise QuadretargetError(
                f"compiling the HKD model failed (gcc exit {proc.returncode}): "
                f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''}"
            )
        os.replace(so_tmp, lib)
    except FileNotFoundError:
        raise QuadretargetError("gcc not found: it is needed to compile the HKD model") from None
    finally:
        for p in (c_path, so_tmp):
            if os.path.exists(p):
                os.remove(p)
    return lib
