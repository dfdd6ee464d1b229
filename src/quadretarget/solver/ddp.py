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
The cost ``J`` of the iterate is the one its derivative evaluation returns, so a penalty
update needs no new roll-out (the iterate does not change, only its cost).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quadretarget.solver._backward import BoundBackward
from quadretarget.solver.problem import Derivatives, Gains, Problem, Trajectory
from quadretarget.solver.result import SolveResult, SolveStatus


@dataclasses.dataclass(frozen=True)
class DDPSettings:
    """Iteration budget and numerical settings of one solve.

    The budget and line search (``max_outer``, ``max_inner``, ``alphas``, ``armijo``) have
    no defaults: they come from the preset (``mpc_default.yaml`` sections ``solver:`` and
    ``first_solver:``, which differ). The regularization schedule and the tolerance are
    not in the preset; their defaults here are their only source.
    """

    max_outer: int
    max_inner: int
    alphas: tuple[float, ...]
    armijo: float
    mu_init: float = 0.0
    mu_fail_min: float = 1e-3
    mu_increase: float = 3.0
    mu_decrease: float = 20.0
    mu_zero_below: float = 1e-6
    mu_max: float = 1e8
    tol_dv: float = 1e-7

    def __post_init__(self) -> None:
        if self.max_outer < 1 or self.max_inner < 1:
            raise ValueError("max_outer and max_inner must be >= 1")
        if not self.alphas or any(not 0.0 < a <= 1.0 for a in self.alphas):
            raise ValueError("alphas must be a non-empty list in (0, 1]")


class DDPData:
    """The solver's buffers for one problem (Crocoddyl's solver data): two iterates
    ``traj`` (:class:`Trajectory`, swapped on an accepted step), the gains of the last
    backward pass ``gains`` (K (N, nu, nx), kff (N, nu)) and zero gains ``zero`` for plain
    roll-outs. Created once by the caller for its problem (:meth:`for_problem`) and
    passed to every :func:`solve` / :func:`feedback_gains`; nothing is shared between two
    datas. The derivatives are the problem's own (:attr:`Problem.derivs`).
    """

    def __init__(self, n: int, nx: int, nu: int) -> None:
        self.shape = (n, nx, nu)
        self.traj = (Trajectory.zeros(n, nx, nu), Trajectory.zeros(n, nx, nu))
        self.gains = Gains.zeros(n, nx, nu)
        self.zero = Gains.zeros(n, nx, nu)
        self._backward: tuple[Derivatives, BoundBackward] | None = None

    def backward(self, problem: Problem) -> BoundBackward:
        """The backward pass of ``problem``'s derivatives into :attr:`gains` (bound once
        per derivative buffers)."""
        d = problem.derivs
        if self._backward is None or self._backward[0] is not d:
            self._backward = (d, BoundBackward(d, self.gains))
        return self._backward[1]

    @classmethod
    def for_problem(cls, problem: Problem) -> DDPData:
        """Buffers sized for ``problem`` (N, nx, nu)."""
        return cls(problem.N, problem.nx, problem.nu)

    def check(self, problem: Problem) -> None:
        """Raise ValueError unless these buffers fit ``problem``."""
        if self.shape != (problem.N, problem.nx, problem.nu):
            raise ValueError(
                f"DDPData sized (N, nx, nu) = {self.shape} used for a problem of "
                f"{(problem.N, problem.nx, problem.nu)}"
            )


def _result(status: SolveStatus, traj: Trajectory, gains: Gains, cost: float, it: int,
            outer: int, dv: float) -> SolveResult:
    return SolveResult(
        status=status, xs=traj.xs.copy(), xs_plus=traj.xs_plus.copy(), us=traj.us.copy(),
        K=gains.K.copy(), kff=gains.kff.copy(), cost=float(cost), iterations=it, outer=outer,
        dv=float(dv),
    )


def _regularized_backward(
    backward: BoundBackward, mu: float, s: DDPSettings
) -> tuple[bool, float, float]:
    """Backward pass, raising mu on failure; returns (ok, mu, dv1)."""
    while True:
        ok, dv1, _dv2 = backward(mu)
        if ok and np.isfinite(dv1):
            return True, mu, float(dv1)
        mu = max(mu * s.mu_increase, s.mu_fail_min)
        if mu > s.mu_max:
            return False, mu, 0.0


def _line_search(problem: Problem, x0: np.ndarray, ws: DDPData, cur: int, nxt: int, J: float,
                 dv1: float, s: DDPSettings) -> float | None:
    """Backtracking along ``ws.gains``; the accepted roll-out is left in buffer ``nxt``;
    None if none."""
    for alpha in s.alphas:
        Jn = problem.rollout(x0, ws.traj[cur], ws.gains, alpha, ws.traj[nxt])
        if np.isfinite(Jn) and Jn <= J + s.armijo * alpha * (1.0 - 0.5 * alpha) * dv1:
            return Jn
    return None


def _rerun(problem: Problem, x0: np.ndarray, ws: DDPData, cur: int, nxt: int) -> float:
    """Roll out the iterate in buffer ``cur`` again (into ``nxt``), no step."""
    return problem.rollout(x0, ws.traj[cur], ws.zero, 0.0, ws.traj[nxt])


def feedback_gains(
    problem: Problem,
    data: DDPData,
    xs: np.ndarray,
    xs_plus: np.ndarray,
    us: np.ndarray,
    settings: DDPSettings,
) -> np.ndarray | None:
    """Time-varying LQR gains (N, nu, nx) of the problem linearized along a guess.

    ``xs``/``xs_plus`` (N+1, nx) are the guess's states before/after the reset maps and
    ``us`` (N, nu) its controls (e.g. a reference that is not a roll-out). A cold solve
    warm-started with these gains rolls out ``u = us + K (x^+ - xs_plus)``, which keeps an
    unstable system near the guess over a long horizon where the open-loop ``us`` would
    diverge. None if the derivatives are non-finite or no regularization makes Q_uu
    positive definite.
    """
    s = settings
    data.check(problem)
    n, nx, nu = data.shape
    traj = Trajectory(np.ascontiguousarray(xs, dtype=float),
                      np.ascontiguousarray(xs_plus, dtype=float),
                      np.ascontiguousarray(us, dtype=float))
    if not np.isfinite(problem.derivatives(traj)):
        return None
    gains = Gains.zeros(n, nx, nu)
    ok, _mu, _dv1 = _regularized_backward(BoundBackward(problem.derivs, gains), s.mu_init, s)
    return gains.K if ok else None


def solve(
    problem: Problem,
    data: DDPData,
    x0: np.ndarray,
    xbar: np.ndarray,
    ubar: np.ndarray,
    K: np.ndarray | None = None,
    *,
    settings: DDPSettings,
) -> SolveResult:
    """Solve ``problem`` from the initial state ``x0`` (nx,) in the buffers ``data``.

    Warm start: the first roll-out applies ``u_k = ubar_k + K_k (x_k^+ - xbar_k^+)``
    (``xbar`` (N+1, nx), ``ubar`` (N, nu), ``K`` (N, nu, nx) or None for open loop).
    Never returns NaN: if the warm start itself cannot be rolled out, the result holds
    ``xbar``/``ubar`` (made finite) with status NONFINITE.
    """
    s = settings
    data.check(problem)
    ws = data
    backward = ws.backward(problem)
    cur, nxt = 0, 1
    guess = Trajectory.guess(xbar, ubar)
    warm = ws.zero if K is None else Gains(np.ascontiguousarray(K, dtype=float), ws.zero.kff)
    J = problem.rollout(x0, guess, warm, 0.0, ws.traj[cur])
    if not np.isfinite(J) and K is not None:
        J = problem.rollout(x0, guess, ws.zero, 0.0, ws.traj[cur])
    if not np.isfinite(J):
        xb = np.nan_to_num(np.asarray(xbar, float), nan=0.0, posinf=0.0, neginf=0.0)
        ub = np.nan_to_num(np.asarray(ubar, float), nan=0.0, posinf=0.0, neginf=0.0)
        return _result(SolveStatus.NONFINITE, Trajectory(xb, xb, ub), ws.zero, np.inf, 0, 0,
                       0.0)
    mu = s.mu_init
    status = SolveStatus.ITERATION_LIMIT
    iters = 0
    outer_done = 0
    dv1 = 0.0
    ws.gains.K[:] = 0.0
    ws.gains.kff[:] = 0.0
    stop = False
    for _outer in range(s.max_outer):
        converged = False
        moved = False
        for _inner in range(s.max_inner):
            J = problem.derivatives(ws.traj[cur])
            if not np.isfinite(J):
                status, stop = SolveStatus.NONFINITE, True
                break
            ok, mu, dv1 = _regularized_backward(backward, mu, s)
            if not ok:
                status, stop = SolveStatus.REGULARIZATION_FAILED, True
                break
            if abs(dv1) < s.tol_dv:
                converged = True
                break
            Jn = _line_search(problem, x0, ws, cur, nxt, J, dv1, s)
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
        satisfied = problem.update_penalties(ws.traj[cur])
        if converged and satisfied:
            status = SolveStatus.CONVERGED
            break
        # the next derivative evaluation gives the iterate's cost with the new penalties
    return _result(status, ws.traj[cur], ws.gains, J, iters, outer_done, dv1)
