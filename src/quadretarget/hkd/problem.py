"""The HKD horizon as a :class:`quadretarget.solver.Problem`, backed by generated C.

Model/Data after Crocoddyl:

- :class:`HKDModel` (immutable): the compiled library, the number of nodes ``N`` and the
  outer-loop :class:`PenaltyRules`; :meth:`HKDModel.create_data` allocates an
- :class:`HKDData`, which owns every buffer the C code reads or writes for one horizon:
  per-node parameters ``par`` (N+1, NP) and ``rpar`` (N+1, NR) (layout:
  :mod:`quadretarget.hkd.layout`), ``jump`` (N+1,) int8 (nodes with a reset map), the
  constraint values of the last roll-out (``gmin``, ``h``, ``hN``), the
  :class:`~quadretarget.solver.Derivatives` and their scratch, and the ctypes addresses
  of all of these (computed once). The caller (the MPC) writes the nodes through its
  named setters before each solve.
- :class:`HKDProblem` binds a model to one data: it is what the DDP solver sees.

One ctypes call evaluates all node derivatives (``hkd_derivs``) or a whole roll-out
(``hkd_rollout``); no per-node Python work.

Outer-loop penalty updates (facts "Constraints"):
- touchdown AL per (node, leg): if |h| > touchdown_tol then sigma *= sigma_factor
  (capped), else lambda += sigma h;
- relaxed barrier per (node, constraint type: friction, clearance and, in a model with
  the legs' distance constraint, their gap): if the node's smallest slack is below
  -violation_tol then eps *= eps_factor and delta = max(delta_factor delta, delta_min).
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
from pathlib import Path
from typing import ClassVar

import numpy as np

from quadretarget.core.jit import njit
from quadretarget.core.state import EUL_0, FORCES, PITCH, ROLL, VEL
from quadretarget.hkd import layout as L
from quadretarget.native import address
from quadretarget.solver.problem import Derivatives, Gains, Sparsity, Trajectory

_dp = ctypes.c_void_p
_CP0 = L.R_CPREV.start
_CN0 = L.R_CNEXT.start
_SIG0 = L.R_SIGMA.start
_LAM0 = L.R_LAM.start
_BAR0 = L.P_BAR.start
# indices into the packed rules array (PenaltyRules.packed)
_TD_TOL, _SIG_FACTOR, _SIG_MAX, _VTOL, _EPS_FACTOR, _EPS_MAX, _DELTA_FACTOR, _DELTA_MIN = range(8)


@dataclasses.dataclass(frozen=True)
class PenaltyRules:
    """Update rules of the outer loop (preset ``constraints.rules:``; no defaults: the
    preset is their only source)."""

    touchdown_tol: float  # m
    sigma_factor: float
    sigma_max: float
    violation_tol: float  # slack units (N for friction, m for clearance)
    eps_factor: float
    eps_max: float
    delta_factor: float
    delta_min: float

    def packed(self) -> np.ndarray:
        """(8,) the rules in field order, for the numba kernel."""
        return np.array([float(getattr(self, f.name)) for f in dataclasses.fields(self)])


@njit
def _update_penalties(rules, h, hN, jump, gmin, par, rpar):
    """The rules of the module docstring, in place on par/rpar; True if all constraints hold.

    rules (8,): :meth:`PenaltyRules.packed`. Touchdown nodes: 0 < k < N with a reset map,
    or k = N (constrained on the terminal state), where some leg goes swing -> stance;
    h (N+1, 4) / hN (4,) their foot heights; gmin (N, G) the smallest slack per node and
    constraint type (friction, clearance, with G = 3 the legs' gap).
    """
    td_tol = rules[_TD_TOL]
    sig_factor = rules[_SIG_FACTOR]
    sig_max = rules[_SIG_MAX]
    vtol = rules[_VTOL]
    eps_factor = rules[_EPS_FACTOR]
    eps_max = rules[_EPS_MAX]
    delta_factor = rules[_DELTA_FACTOR]
    delta_min = rules[_DELTA_MIN]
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
        for j in range(gmin.shape[1]):
            if gmin[k, j] < -vtol:
                ok = False
                ie = _BAR0 + 2 * j
                par[k, ie] = min(par[k, ie] * eps_factor, eps_max)
                par[k, ie + 1] = max(par[k, ie + 1] * delta_factor, delta_min)
    return ok


class HKDLibrary:
    """ctypes handle on a compiled HKD library (see :mod:`quadretarget.hkd.codegen`).

    ``path`` names the model exactly (robot name and the hash of every number the model
    reads), so one path is one model; :func:`quadretarget.hkd.load_library` caches one
    handle per path.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.lib = ctypes.CDLL(str(path))
        self.derivs = self.lib.hkd_derivs
        self.derivs.argtypes = [ctypes.c_int] + [_dp] * 21
        self.derivs.restype = ctypes.c_double
        self.rollout = self.lib.hkd_rollout
        self.rollout.argtypes = [ctypes.c_int] + [_dp] * 5 + [ctypes.c_double] + [_dp] * 9
        self.rollout.restype = ctypes.c_double
        self.sparsity = self._sparsity()
        ngmin = self.lib.hkd_ngmin
        ngmin.restype = ctypes.c_int
        # smallest slacks per node: 2 (friction, clearance), 3 with the legs' gap
        self.n_gmin = int(ngmin())
        self.leg_gap = self.n_gmin > 2

    def _sparsity(self) -> Sparsity:
        """The structural non-zeros the generated code writes (``hkd_sparsity``)."""
        fn = self.lib.hkd_sparsity
        fn.argtypes = [ctypes.c_int, _dp]
        fn.restype = ctypes.c_int
        blocks = []
        for which in range(4):
            pos = np.zeros(max(fn(which, None), 0), dtype=np.int32)
            fn(which, pos.ctypes.data if pos.size else None)
            blocks.append(pos)
        return Sparsity(L.NX, L.NU, *blocks)


@dataclasses.dataclass(frozen=True)
class HKDModel:
    """The immutable HKD horizon: compiled ``library``, ``N`` nodes, outer-loop ``rules``."""

    library: HKDLibrary
    N: int
    rules: PenaltyRules
    nx: ClassVar[int] = L.NX
    nu: ClassVar[int] = L.NU
    _rules: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.N < 2:
            raise ValueError(f"an HKD horizon needs N >= 2 nodes, got {self.N}")
        packed = self.rules.packed()
        packed.flags.writeable = False  # the model is immutable: so is its packed copy
        object.__setattr__(self, "_rules", packed)

    def create_data(self) -> HKDData:
        """Fresh buffers for one horizon of this model."""
        return HKDData(self)

    # -- what the solver calls, on a data --------------------------------------------------
    def rollout(self, data: HKDData, x0: np.ndarray, guess: Trajectory, gains: Gains,
                alpha: float, out: Trajectory) -> float:
        """See :meth:`quadretarget.solver.Problem.rollout`; records gmin/h/hN in ``data``."""
        x0 = np.ascontiguousarray(x0, dtype=float)
        p = data._rollout_ptrs
        _xs, xp, us = guess.addresses
        return float(self.library.rollout(
            self.N, x0.ctypes.data, xp, us, *gains.addresses, float(alpha), p[0], p[1], p[2],
            *out.addresses, p[3], p[4], p[5],
        ))

    def derivatives(self, data: HKDData, traj: Trajectory) -> float:
        """Fill ``data.derivs`` along ``traj``; return its total cost (inf if anything is
        non-finite)."""
        return float(self.library.derivs(self.N, *traj.addresses, *data._derivs_ptrs))

    def update_penalties(self, data: HKDData) -> bool:
        """One outer-loop update from the constraint values of the last roll-out (the
        solver calls this right after rolling out the current iterate)."""
        return bool(_update_penalties(
            self._rules, data.h, data.hN, data.jump, data.gmin, data.par, data.rpar,
        ))


class HKDData:
    """Every buffer of one HKD horizon (see the module docstring), zeroed at creation.

    The C code writes only the structural non-zeros of ``derivs.A``, ``B``, ``luu`` and
    ``lux``; the rest stays as allocated: zero. Nothing here is shared with another data.
    """

    def __init__(self, model: HKDModel) -> None:
        n = model.N
        self.N = n
        self.par = np.zeros((n + 1, L.NP))
        self.rpar = np.zeros((n + 1, L.NR))
        self.jump = np.zeros(n + 1, dtype=np.int8)
        # constraint values recorded by the last roll-out (read by the penalty update)
        self.gmin = np.zeros((n, model.library.n_gmin))
        self.h = np.zeros((n + 1, 4))
        self.hN = np.zeros(4)
        # the same quantities as seen by the last derivative evaluation (scratch)
        self._gmin_d = np.zeros((n, model.library.n_gmin))
        self._h_d = np.zeros((n + 1, 4))
        self._hN_d = np.zeros(4)
        d = Derivatives.allocate(n, L.NX, L.NU)
        d.jump = self.jump  # the reset nodes are this horizon's
        d.sparsity = model.library.sparsity
        self.derivs = d
        a = functools.partial(address, what="HKD buffers")
        # the C functions' own-buffer arguments: roll-out par, rpar, jump | gmin, h, hN
        # (the solver's trajectories go between); derivatives everything after the
        # trajectory
        self._rollout_ptrs = (a(self.par), a(self.rpar), a(self.jump), a(self.gmin),
                              a(self.h), a(self.hN))
        self._derivs_ptrs = (
            a(self.par), a(self.rpar), a(self.jump), a(d.A), a(d.B), a(d.lx), a(d.lu),
            a(d.lxx), a(d.luu), a(d.lux), a(self._gmin_d), a(d.lxN), a(d.lxxN), a(self._hN_d),
            a(d.P), a(d.phix), a(d.phixx), a(self._h_d),
        )

    # -- named setters of the node parameters ----------------------------------------------
    def set_constants(self, wu: np.ndarray, ws: np.ndarray, dt: float, friction_mu: float,
                      q_default: np.ndarray,
                      leg_gap: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> None:
        """Parameters no solve changes: control weights ``wu`` (24,), smoothness weights
        ``ws`` (24,), the step ``dt`` s and friction coefficient at every node, the swing
        joint angles after lift-off ``q_default`` (12,) at every reset node and the legs'
        distance constraint's ``leg_gap`` (front gap m, hind gap m, slope, rounding m: the
        layout's gap; read by a model with the constraint only)."""
        self.par[:, L.P_WU] = wu
        self.par[:, L.P_WS] = ws
        self.par[:, L.P_GLOB] = (dt, friction_mu)
        self.par[:, L.P_GAP] = leg_gap
        self.rpar[:, L.R_QDEF] = q_default

    def stance_flags(self) -> np.ndarray:
        """(N+1, 4) bool: the stance flags the nodes hold now."""
        return self.par[:, L.P_C] > 0.5

    def reference_controls(self) -> np.ndarray:
        """(N+1, 24) a copy of the nodes' reference controls (forces N, joint rates)."""
        return self.par[:, L.P_UR].copy()

    def set_force_reference(self, fz: np.ndarray, fxy: np.ndarray | None = None) -> None:
        """Reference force per node and leg: vertical ``fz`` (N+1, 4) N (world z) and, if
        given, horizontal ``fxy`` (N+1, 4, 2) N (world x y; else left as they are)."""
        ur = self.par[:, L.P_UR.start + FORCES.start : L.P_UR.start + FORCES.stop]
        ur[:, 2::3] = fz
        if fxy is not None:
            ur[:, 0::3] = fxy[:, :, 0]
            ur[:, 1::3] = fxy[:, :, 1]

    def shift_reference_velocity(self, dv: np.ndarray) -> None:
        """Add ``dv`` (N+1, 3) m/s world to every node's reference CoM velocity."""
        self.par[:, L.P_XR.start + VEL.start : L.P_XR.start + VEL.stop] += dv

    def shift_reference_attitude(self, d: np.ndarray) -> None:
        """Add ``d`` (2,) rad (pitch, roll) to every node's reference attitude."""
        self.par[:, L.P_XR.start + EUL_0 + PITCH] += d[0]
        self.par[:, L.P_XR.start + EUL_0 + ROLL] += d[1]

    def set_previous_controls(self, up: np.ndarray) -> None:
        """Smoothness target ``up`` (N+1, 24): the previous solution's controls."""
        self.par[:, L.P_UP] = up

    def reset_penalties(self, nodes: slice, barrier: np.ndarray, sigma: float,
                        lam: float) -> None:
        """Penalty parameters of ``nodes`` to their initial values: the relaxed barrier's
        ``barrier`` (6,) (eps_friction, delta_friction, eps_clearance, delta_clearance,
        eps_leg_gap, delta_leg_gap) and the touchdown augmented Lagrangian's sigma and
        lambda (every leg)."""
        self.par[nodes, L.P_BAR] = barrier
        self.rpar[nodes, L.R_SIGMA] = sigma
        self.rpar[nodes, L.R_LAM] = lam

    # -- diagnostics -----------------------------------------------------------------------
    def touchdown_violation(self) -> float:
        """Largest |foot height| at the touchdown nodes of the last roll-out, m."""
        h = np.vstack([self.h[: self.N], self.hN[None]])
        return float(np.abs(h).max())


class HKDProblem:
    """An :class:`HKDModel` bound to one :class:`HKDData`: the
    :class:`quadretarget.solver.Problem` the DDP solver sees (``data`` defaults to a fresh
    ``model.create_data()``)."""

    nx = L.NX
    nu = L.NU

    def __init__(self, model: HKDModel, data: HKDData | None = None) -> None:
        self.model = model
        self.data = model.create_data() if data is None else data
        if self.data.N != model.N:
            raise ValueError(f"HKDData of {self.data.N} nodes for a model of {model.N}")
        self.N = model.N

    @property
    def derivs(self) -> Derivatives:
        return self.data.derivs

    @property
    def par(self) -> np.ndarray:
        """(N+1, NP) the data's running-node parameters (see :mod:`.layout`)."""
        return self.data.par

    @property
    def rpar(self) -> np.ndarray:
        """(N+1, NR) the data's reset-node parameters."""
        return self.data.rpar

    @property
    def jump(self) -> np.ndarray:
        """(N+1,) int8 the data's reset-map flags."""
        return self.data.jump

    def rollout(self, x0: np.ndarray, guess: Trajectory, gains: Gains, alpha: float,
                out: Trajectory) -> float:
        return self.model.rollout(self.data, x0, guess, gains, alpha, out)

    def derivatives(self, traj: Trajectory) -> float:
        return self.model.derivatives(self.data, traj)

    def update_penalties(self, traj: Trajectory) -> bool:
        return self.model.update_penalties(self.data)

    def touchdown_violation(self) -> float:
        return self.data.touchdown_violation()
