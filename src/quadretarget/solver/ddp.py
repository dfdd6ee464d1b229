"""Multi-phase DDP (Gauss-Newton iLQR, single shooting) with an outer penalty loop.

Notation as in :mod:`quadretarget.solver.problem`. One solve::

    for outer in range(max_outer):          # penalty (AL / relaxed-barrier) updates
        for inner in range(max_inner):      # DDP sweeps
            derivatives -> backward pass (regularized Q_uu) -> backtracking line search
        problem.update_penalties(...)       # only if a step was accepted (or converged)

Regularization schedule: on a failed Cholesky ``mu = max(mu_increase * mu, mu_fail_min)``;
after an accepted step ``mu /= mu_decrease`` and ``mu = 0`` below ``mu_zero_below``.
Line search: step ``alpha`` from ``alphas`` is accepted when
``J_new <= J + armijo * alpha * (1 - alpha / 2) * dv`` with ``dv = sum k^T Q_u`` (< 0).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quadretarget.solver._backward import backward_pass
from quadretarget.solver.problem import Derivatives, Problem
from quadretarget.solver.result import SolveResult, SolveStatus


@dataclasses.dataclass(frozen=True)
class DDPSettings:
    """Iteration budget and numerical settings of one solve (preset ``solver:`` section)."""

    max_outer: int = 3
    max_inner: int = 1
    mu_init: float = 0.0
    mu_fail_min: float = 1e-3
    mu_increase: float = 3.0
    mu_decrease: float = 20.0
    mu_zero_below: float = 1e-6
    mu_max: float = 1e8
    alphas: tuple[float, ...] = (1.0, 0.1, 0.01, 0.001)
    armijo: float = 0.01
    tol_dv: float = 1e-7

    def __post_init__(self) -> None:
        if self.max_outer < 1 or self.max_inner < 1:
            raise ValueError("max_outer and max_inner must be >= 1")
        if not self.alphas or any(not 0.0 < a <= 1.0 for a in self.alphas):
            raise ValueError("alphas must be a non-empty list in (0, 1]")


class _Workspace:
    """Buffers reused across solves of problems of the same size."""

    def __init__(self, n: int, nx: int, nu: int) -> None:
        self.shape = (n, nx, nu)
        self.d = Derivatives.allocate(n, nx, nu)
        self.xs = [np.zeros((n + 1, nx)) for _ in range(2)]
        self.xp = [np.zeros((n + 1, nx)) for _ in range(2)]
        self.us = [np.zeros((n, nu)) for _ in range(2)]
        self.K = np.zeros((n, nu, nx))
        self.kff = np.zeros((n, nu))
        self.K0 = np.zeros((n, nu, nx))
        self.k0 = np.zeros((n, nu))


_WORKSPACES: dict[tuple[int, int, int], _Workspace] = {}


def _workspace(n: int, nx: int, nu: int) -> _Workspace:
    key = (n, nx, nu)
    ws = _WORKSPACES.get(key)
    if ws is None:
        ws = _WORKSPACES[key] = _Workspace(n, nx, nu)
    return ws


def _result(status, xs, xp, us, K, kff, cost, it, outer, dv) -> SolveResult:
    return SolveResult(
        status=status, xs=xs.copy(), xs_plus=xp.copy(), us=us.copy(), K=K.copy(),
        kff=kff.copy(), cost=float(cost), iterations=it, outer=outer, dv=float(dv),
    )


def _regularized_backward(d: Derivatives, mu: float, s: DDPSettings, K, kff):
    """Backward pass, raising mu on failure; returns (ok, mu, dv1)."""
    while True:
        ok, dv1, _dv2 = backward_pass(
            d.A, d.B, d.lx, d.lu, d.lxx, d.luu, d.lux, d.lxN, d.lxxN, d.jump, d.P,
            d.phix, d.phixx, mu, K, kff,
        )
        if ok and np.isfinite(dv1):
            return True, mu, dv1
        mu = max(mu * s.mu_increase, s.mu_fail_min)
        if mu > s.mu_max:
            return False, mu, 0.0


def _line_search(problem, x0, ws, cur, nxt, K, kff, J, dv1, s: DDPSettings):
    """Backtracking; the accepted roll-out is left in buffer ``nxt``; None if none."""
    for alpha in s.alphas:
        Jn = problem.rollout(
            x0, ws.xp[cur], ws.us[cur], K, kff, alpha, ws.xs[nxt], ws.xp[nxt], ws.us[nxt]
        )
        if np.isfinite(Jn) and Jn <= J + s.armijo * alpha * (1.0 - 0.5 * alpha) * dv1:
            return Jn
    return None


def _rerun(problem, x0, ws, cur, nxt) -> float:
    """Roll out the iterate in buffer ``cur`` again (into ``nxt``), no step."""
    return problem.rollout(
        x0, ws.xp[cur], ws.us[cur], ws.K0, ws.k0, 0.0, ws.xs[nxt], ws.xp[nxt], ws.us[nxt]
    )


def feedback_gains(
    problem: Problem,
    xs: np.ndarray,
    xs_plus: np.ndarray,
    us: np.ndarray,
    settings: DDPSettings | None = None,
) -> np.ndarray | None:
    """Time-varying LQR gains (N, nu, nx) of the problem linearized along a guess.

    ``xs``/``xs_plus`` (N+1, nx) are the guess's states before/after the reset maps and
    ``us`` (N, nu) its controls (e.g. a reference that is not a roll-out). A cold solve
    warm-started with these gains rolls out ``u = us + K (x^+ - xs_plus)``, which keeps an
    unstable system near the guess over a long horizon where the open-loop ``us`` would
    diverge. None if the derivatives are non-finite or no regularization makes Q_uu
    positive definite.
    """
    s = settings or DDPSettings()
    n, nx, nu = problem.N, problem.nx, problem.nu
    ws = _workspace(n, nx, nu)
    xs = np.ascontiguousarray(xs, dtype=float)
    xs_plus = np.ascontiguousarray(xs_plus, dtype=float)
    us = np.ascontiguousarray(us, dtype=float)
    if not problem.derivatives(xs, xs_plus, us, ws.d):
        return None
    K = np.zeros((n, nu, nx))
    ok, _mu, _dv1 = _regularized_backward(ws.d, s.mu_init, s, K, np.zeros((n, nu)))
    return K if ok else None


def solve(
    problem: Problem,
    x0: np.ndarray,
    xbar: np.ndarray,
    ubar: np.ndarray,
    K: np.ndarray | None = None,
    settings: DDPSettings | None = None,
) -> SolveResult:
    """Solve ``problem`` from the initial state ``x0`` (nx,).

    Warm start: the first roll-out applies ``u_k = ubar_k + K_k (x_k^+ - xbar_k^+)``
    (``xbar`` (N+1, nx), ``ubar`` (N, nu), ``K`` (N, nu, nx) or None for open loop).
    Never returns NaN: if the warm start itself cannot be rolled out, the result holds
    ``xbar``/``ubar`` (made finite) with status NONFINITE.
    """
    s = settings or DDPSettings()
    n, nx, nu = problem.N, problem.nx, problem.nu
    ws = _workspace(n, nx, nu)
    d = ws.d
    cur, nxt = 0, 1
    Kw = ws.K0 if K is None else K
    J = problem.rollout(x0, xbar, ubar, Kw, ws.k0, 0.0, ws.xs[cur], ws.xp[cur], ws.us[cur])
    if not np.isfinite(J) and K is not None:
        J = problem.rollout(x0, xbar, ubar, ws.K0, ws.k0, 0.0, ws.xs[cur], ws.xp[cur], ws.us[cur])
    if not np.isfinite(J):
        xb = np.nan_to_num(np.asarray(xbar, float), nan=0.0, posinf=0.0, neginf=0.0)
        ub = np.nan_to_num(np.asarray(ubar, float), nan=0.0, posinf=0.0, neginf=0.0)
        return _result(SolveStatus.NONFINITE, xb, xb, ub, ws.K0, ws.k0, np.inf, 0, 0, 0.0)
    mu = s.mu_init
    status = SolveStatus.ITERATION_LIMIT
    iters = 0
    outer_done = 0
    dv1 = 0.0
    Kg, kg = ws.K, ws.kff
    Kg[:] = 0.0
    kg[:] = 0.0
    stop = False
    for _outer in range(s.max_outer):
        converged = False
        moved = False
        for _inner in range(s.max_inner):
            if not problem.derivatives(ws.xs[cur], ws.xp[cur], ws.us[cur], d):
                status, stop = SolveStatus.NONFINITE, True
                break
            ok, mu, dv1 = _regularized_backward(d, mu, s, Kg, kg)
            if not ok:
                status, stop = SolveStatus.REGULARIZATION_FAILED, True
                break
            if abs(dv1) < s.tol_dv:
                converged = True
                break
            Jn = _line_search(problem, x0, ws, cur, nxt, Kg, kg, J, dv1, s)
            if Jn is not None:
                cur, nxt = nxt, cur
                J = Jn
                iters += 1
                moved = True
                mu = mu / s.mu_decrease
                if mu < s.mu_zero_below:
                    mu = 0.0
                status = SolveStatus.ITERATION_LIMIT
            else:
                status = SolveStatus.LINE_SEARCH_FAILED
                mu = max(mu * s.mu_increase, s.mu_fail_min)
                _rerun(problem, x0, ws, cur, nxt)
                cur, nxt = nxt, cur
                break
        if stop:
            break
        outer_done += 1
        if not (moved or converged):
            # no step was accepted: the iterate is the one the penalties were last updated
            # on, and stiffening them again would only worsen the conditioning of the retry
            # (with a larger mu)
            continue
        satisfied = problem.update_penalties(ws.xs[cur], ws.xp[cur], ws.us[cur])
        if converged and satisfied:
            status = SolveStatus.CONVERGED
            break
        if _outer == s.max_outer - 1:
            break  # the cost is reported with the parameters it was computed with
        J = _rerun(problem, x0, ws, cur, nxt)
        cur, nxt = nxt, cur
    return _result(status, ws.xs[cur], ws.xp[cur], ws.us[cur], Kg, kg, J, iters, outer_done, dv1)
