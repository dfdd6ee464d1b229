"""The HKD horizon as a :class:`quadretarget.solver.Problem`, backed by generated C.

One ctypes call evaluates all node derivatives (``hkd_derivs``) or a whole roll-out
(``hkd_rollout``); no per-node Python work. Per-node parameters live in ``par``
(N+1, NP) and ``rpar`` (N+1, NR) (layout: :mod:`quadretarget.hkd.layout`), filled by the
caller (the MPC) before each solve; ``jump`` (N+1,) int8 marks nodes with a reset map.

Outer-loop penalty updates (facts "Constraints"):
- touchdown AL per (node, leg): if |h| > touchdown_tol then sigma *= sigma_factor
  (capped), else lambda += sigma h;
- relaxed barrier per (node, constraint type): if the node's smallest slack is below
  -violation_tol then eps *= eps_factor and delta = max(delta_factor delta, delta_min).
"""

from __future__ import annotations

import ctypes
import dataclasses
from pathlib import Path

import numpy as np
from numba import njit

from quadretarget.hkd import layout as L
from quadretarget.solver.problem import Derivatives

_dp = ctypes.c_void_p
_CP0 = L.R_CPREV.start
_CN0 = L.R_CNEXT.start
_SIG0 = L.R_SIGMA.start
_LAM0 = L.R_LAM.start
_BAR0 = L.P_BAR.start


@dataclasses.dataclass(frozen=True)
class PenaltyRules:
    """Update rules of the outer loop (preset ``constraints:`` section)."""

    touchdown_tol: float = 0.002  # m
    sigma_factor: float = 6.0
    sigma_max: float = 1e6
    violation_tol: float = 0.003  # slack units (N for friction, m for clearance)
    eps_factor: float = 7.0
    eps_max: float = 1e3
    delta_factor: float = 0.1
    delta_min: float = 1e-3


@njit(cache=True)
def _update_penalties(h, hN, jump, gmin, par, rpar, td_tol, sig_factor, sig_max, vtol,
                      eps_factor, eps_max, delta_factor, delta_min):
    """The rules of the module docstring, in place on par/rpar; True if all constraints hold.

    Touchdown nodes: 0 < k < N with a reset map, or k = N (constrained on the terminal
    state), where some leg goes swing -> stance; h (N+1, 4) / hN (4,) their foot heights.
    """
    n = gmin.shape[0]
    ok = True
    for k in range(1, n + 1):
        if k < n and jump[k] == 0:
            continue
        for leg in range(4):
            if (1.0 - rpar[k, _CP0 + leg]) * rpar[k, _CN0 + leg] <= 0.5:
                continue
            hk = hN[leg] if k == n else h[k, leg]
            if abs(hk) > td_tol:
                ok = False
                rpar[k, _SIG0 + leg] = min(rpar[k, _SIG0 + leg] * sig_factor, sig_max)
            else:
                rpar[k, _LAM0 + leg] += rpar[k, _SIG0 + leg] * hk
    for k in range(n):
        for j in range(2):
            if gmin[k, j] < -vtol:
                ok = False
                ie = _BAR0 + 2 * j
                par[k, ie] = min(par[k, ie] * eps_factor, eps_max)
                par[k, ie + 1] = max(par[k, ie + 1] * delta_factor, delta_min)
    return ok


class HKDLibrary:
    """ctypes handle on a compiled HKD library (see :mod:`quadretarget.hkd.codegen`)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.lib = ctypes.CDLL(str(path))
        self.derivs = self.lib.hkd_derivs
        self.derivs.argtypes = [ctypes.c_int] + [_dp] * 21
        self.derivs.restype = ctypes.c_int
        self.rollout = self.lib.hkd_rollout
        self.rollout.argtypes = [ctypes.c_int] + [_dp] * 5 + [ctypes.c_double] + [_dp] * 9
        self.rollout.restype = ctypes.c_double


_PTRS: dict[int, tuple[np.ndarray, int]] = {}


def _ptr(a: np.ndarray) -> int:
    """Data address of a C-contiguous array, memoized for the solver's persistent buffers."""
    hit = _PTRS.get(id(a))
    if hit is not None and hit[0] is a:
        return hit[1]
    if not a.flags.c_contiguous:
        raise ValueError("HKD buffers must be C-contiguous")
    if len(_PTRS) > 256:
        _PTRS.clear()
    ptr = a.ctypes.data
    _PTRS[id(a)] = (a, ptr)
    return ptr


class HKDProblem:
    """Multi-phase HKD problem of ``N`` nodes for the generic DDP solver."""

    nx = L.NX
    nu = L.NU

    def __init__(self, lib: HKDLibrary, n: int, rules: PenaltyRules | None = None) -> None:
        self.lib = lib
        self.N = n
        self.rules = rules or PenaltyRules()
        self.par = np.zeros((n + 1, L.NP))
        self.rpar = np.zeros((n + 1, L.NR))
        self.jump = np.zeros(n + 1, dtype=np.int8)
        self.gmin = np.zeros((n, 2))
        self.h = np.zeros((n + 1, 4))
        self.hN = np.zeros(4)
        # the same quantities as seen by the last derivative evaluation (scratch)
        self._gmin_d = np.zeros((n, 2))
        self._h_d = np.zeros((n + 1, 4))
        self._hN_d = np.zeros(4)
        self._own = [self.par, self.rpar, self.jump, self.gmin, self.h, self.hN]
        self._d_ptrs: tuple | None = None
        self._d_id = None

    # -- solver interface -----------------------------------------------------------------
    def rollout(self, x0, xbar, ubar, K, kff, alpha, xs, xs_plus, us) -> float:
        x0 = np.ascontiguousarray(x0, dtype=float)
        return float(self.lib.rollout(
            self.N, x0.ctypes.data, _ptr(xbar), _ptr(ubar), _ptr(K), _ptr(kff), float(alpha),
            _ptr(self.par), _ptr(self.rpar), _ptr(self.jump), _ptr(xs), _ptr(xs_plus), _ptr(us),
            _ptr(self.gmin), _ptr(self.h), _ptr(self.hN),
        ))

    def _derivative_pointers(self, d: Derivatives) -> tuple:
        if self._d_id is not d:
            # the C code writes only the structural non-zeros of A, B, luu, lux: the rest
            # must be zero, whatever this buffer held before
            for a in (d.A, d.B, d.luu, d.lux):
                a[...] = 0.0
            self._d_ptrs = (
                _ptr(d.A), _ptr(d.B), _ptr(d.lx), _ptr(d.lu), _ptr(d.lxx), _ptr(d.luu),
                _ptr(d.lux), _ptr(self._gmin_d), _ptr(d.lxN), _ptr(d.lxxN), _ptr(self._hN_d),
                _ptr(d.P), _ptr(d.phix), _ptr(d.phixx), _ptr(self._h_d),
            )
            self._d_id = d
        return self._d_ptrs

    def derivatives(self, xs, xs_plus, us, d: Derivatives) -> bool:
        ok = self.lib.derivs(
            self.N, _ptr(xs), _ptr(xs_plus), _ptr(us), _ptr(self.par), _ptr(self.rpar),
            _ptr(self.jump), *self._derivative_pointers(d),
        )
        d.jump[:] = self.jump
        return bool(ok)

    def update_penalties(self, xs, xs_plus, us) -> bool:
        """One outer-loop update from the constraint values of the last roll-out (the
        solver calls this right after rolling out the current iterate)."""
        r = self.rules
        return bool(_update_penalties(
            self.h, self.hN, self.jump, self.gmin, self.par, self.rpar, r.touchdown_tol,
            r.sigma_factor, r.sigma_max, r.violation_tol, r.eps_factor, r.eps_max,
            r.delta_factor, r.delta_min,
        ))

    # -- diagnostics ------------------------------------------------------------------------
    def touchdown_violation(self) -> float:
        """Largest |foot height| at the touchdown nodes of the last roll-out, m."""
        h = np.vstack([self.h[: self.N], self.hN[None]])
        return float(np.abs(h).max())
