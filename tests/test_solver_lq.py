"""The DDP solver on linear-quadratic multi-phase problems: one iteration = the optimum.

The reference answer is the dense condensed KKT solution (all controls at once), so the
test checks the Riccati recursion, the reset-map handling (``Vx <- P^T Vx``,
``Vxx <- P^T Vxx P``), phase-terminal costs and the closed-form inactive controls.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.solver import (
    DDPData,
    DDPSettings,
    Derivatives,
    Gains,
    SolveStatus,
    Sparsity,
    Trajectory,
    feedback_gains,
    solve,
)

ALPHAS = (1.0, 0.1, 0.01, 0.001)


def settings(outer: int = 3, inner: int = 1) -> DDPSettings:
    return DDPSettings(max_outer=outer, max_inner=inner, alphas=ALPHAS, armijo=0.01)


def run(prob, x0, xbar, ubar, K=None, s: DDPSettings | None = None):
    """One solve of ``prob`` in fresh solver buffers."""
    return solve(prob, DDPData.for_problem(prob), x0, xbar, ubar, K, settings=s or settings())


class LQProblem:
    """x_{k+1}^- = A_k x_k^+ + B_k u_k + c_k; x_k^+ = P_k x_k^- + p_k at jump nodes."""

    def __init__(self, rng: np.random.Generator, n=12, nx=6, nu=4, jumps=(4, 8)) -> None:
        self.N, self.nx, self.nu = n, nx, nu
        mask = rng.random((n, nx, nx)) < 0.4
        self.A = np.eye(nx) + 0.1 * rng.standard_normal((n, nx, nx)) * mask
        self.B = 0.3 * rng.standard_normal((n, nx, nu))
        self.B[:, :, -1] = 0.0  # an inactive control: no effect, decoupled diagonal cost
        self.c = 0.05 * rng.standard_normal((n, nx))
        self.jump = np.zeros(n + 1, np.int8)
        self.jump[list(jumps)] = 1
        self.P = np.eye(nx) + 0.2 * rng.standard_normal((n + 1, nx, nx))
        self.P[:, 0, :] = 0.0  # a reset row that forgets the state
        self.p = 0.1 * rng.standard_normal((n + 1, nx))
        q = rng.standard_normal((n + 1, nx, nx))
        self.Q = np.einsum("kij,klj->kil", q, q) / nx + 0.1 * np.eye(nx)
        self.qv = rng.standard_normal((n + 1, nx))
        r = rng.standard_normal((n, nu, nu))
        self.R = np.einsum("kij,klj->kil", r, r) / nu + 0.5 * np.eye(nu)
        self.R[:, -1, :] = 0.0
        self.R[:, :, -1] = 0.0
        self.R[:, -1, -1] = 2.0
        self.rv = rng.standard_normal((n, nu))
        self.Phi = np.zeros((n + 1, nx, nx))
        self.phiv = np.zeros((n + 1, nx))
        for k in jumps:
            h = rng.standard_normal((2, nx))
            self.Phi[k] = h.T @ h
            self.phiv[k] = rng.standard_normal(nx)
        self.derivs = Derivatives.allocate(n, nx, nu)

    def cost_of(self, xs, xp, us) -> float:
        J = 0.0
        for k in range(self.N):
            J += 0.5 * xp[k] @ self.Q[k] @ xp[k] + self.qv[k] @ xp[k]
            J += 0.5 * us[k] @ self.R[k] @ us[k] + self.rv[k] @ us[k]
            J += 0.5 * xs[k] @ self.Phi[k] @ xs[k] + self.phiv[k] @ xs[k]
        J += 0.5 * xs[-1] @ self.Q[-1] @ xs[-1] + self.qv[-1] @ xs[-1]
        return float(J)

    def rollout(self, x0, guess: Trajectory, gains: Gains, alpha, out: Trajectory) -> float:
        return self.rollout_arrays(x0, guess.xs_plus, guess.us, gains.K, gains.kff, alpha,
                                   out.xs, out.xs_plus, out.us)

    def rollout_arrays(self, x0, xbar, ubar, K, kff, alpha, xs, xp, us) -> float:
        xs[0] = x0
        for k in range(self.N + 1):
            xp[k] = self.P[k] @ xs[k] + self.p[k] if self.jump[k] else xs[k]
            if k == self.N:
                break
            us[k] = ubar[k] + alpha * kff[k] + K[k] @ (xp[k] - xbar[k])
            xs[k + 1] = self.A[k] @ xp[k] + self.B[k] @ us[k] + self.c[k]
        return self.cost_of(xs, xp, us)

    def derivatives(self, traj: Trajectory) -> float:
        xs, xp, us, d = traj.xs, traj.xs_plus, traj.us, self.derivs
        d.A[:] = self.A
        d.B[:] = self.B
        d.lxx[:] = self.Q[:-1]
        d.luu[:] = self.R
        d.lux[:] = 0.0
        d.lx[:] = np.einsum("kij,kj->ki", self.Q[:-1], xp[:-1]) + self.qv[:-1]
        d.lu[:] = np.einsum("kij,kj->ki", self.R, us) + self.rv
        d.lxN[:] = self.Q[-1] @ xs[-1] + self.qv[-1]
        d.lxxN[:] = self.Q[-1]
        d.jump[:] = self.jump
        d.P[:] = self.P
        d.phix[:] = np.einsum("kij,kj->ki", self.Phi, xs) + self.phiv
        d.phixx[:] = self.Phi
        return self.cost_of(xs, xp, us)

    def update_penalties(self, traj: Trajectory) -> bool:
        return True

    def kkt_solution(self, x0) -> np.ndarray:
        """Minimize the condensed quadratic in all controls at once (dense linear solve)."""
        n, nx, nu = self.N, self.nx, self.nu

        def traj(u_flat):
            xs = np.zeros((n + 1, nx))
            xp = np.zeros((n + 1, nx))
            us = u_flat.reshape(n, nu)
            self.rollout_arrays(x0, xp.copy(), us, np.zeros((n, nu, nx)), np.zeros((n, nu)),
                                0.0, xs, xp, us.copy())
            return self.cost_of(xs, xp, us)

        # the cost is exactly quadratic in u: recover H, g by exact central differences
        m = n * nu
        z = np.zeros(m)
        J0 = traj(z)
        g = np.zeros(m)
        H = np.zeros((m, m))
        e = np.eye(m)
        for i in range(m):
            g[i] = (traj(e[i]) - traj(-e[i])) / 2.0
            H[i, i] = traj(e[i]) + traj(-e[i]) - 2 * J0
        for i in range(m):
            for j in range(i + 1, m):
                H[i, j] = H[j, i] = (traj(e[i] + e[j]) - traj(e[i]) - traj(e[j]) + J0)
        return np.linalg.solve(H, -g).reshape(n, nu)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_iteration_reaches_riccati_optimum(seed):
    rng = np.random.default_rng(seed)
    prob = LQProblem(rng)
    x0 = rng.standard_normal(prob.nx)
    u_star = prob.kkt_solution(x0)
    res = run(prob, x0, np.zeros((prob.N + 1, prob.nx)), np.zeros((prob.N, prob.nu)),
              s=settings(1, 1))
    assert res.iterations == 1
    assert res.status is SolveStatus.ITERATION_LIMIT
    np.testing.assert_allclose(res.us, u_star, rtol=1e-7, atol=1e-8)
    # the predicted decrease equals the true one for a quadratic (alpha = 1: dv1/2)
    xs = np.zeros((prob.N + 1, prob.nx))
    xp = xs.copy()
    us0 = np.zeros((prob.N, prob.nu))
    J0 = prob.rollout_arrays(x0, xp.copy(), us0, np.zeros((prob.N, prob.nu, prob.nx)), us0,
                             0.0, xs, xp, us0.copy())
    np.testing.assert_allclose(res.cost - J0, 0.5 * res.dv, rtol=1e-7)
    # a second solve from the optimum converges at once (zero predicted decrease)
    res2 = run(prob, x0, res.xs_plus, res.us, s=settings(2, 2))
    assert res2.status is SolveStatus.CONVERGED
    np.testing.assert_allclose(res2.us, u_star, rtol=1e-7, atol=1e-8)


def test_feedback_gains_are_the_optimal_policy():
    """K is the derivative of the optimal controls w.r.t. the state at each node."""
    rng = np.random.default_rng(5)
    prob = LQProblem(rng, jumps=(3,))
    x0 = rng.standard_normal(prob.nx)
    res = run(prob, x0, np.zeros((prob.N + 1, prob.nx)), np.zeros((prob.N, prob.nu)),
              s=settings(1, 1))
    dx = 1e-3 * rng.standard_normal(prob.nx)
    res2 = run(prob, x0 + dx, np.zeros((prob.N + 1, prob.nx)), np.zeros((prob.N, prob.nu)),
               s=settings(1, 1))
    np.testing.assert_allclose(res2.us[0] - res.us[0], res.K[0] @ dx, rtol=1e-6, atol=1e-10)


def test_tracking_gains_equal_the_solver_gains():
    """On an LQ problem the gains do not depend on the guess they are linearized along."""
    rng = np.random.default_rng(6)
    prob = LQProblem(rng, jumps=(4,))
    x0 = rng.standard_normal(prob.nx)
    res = run(prob, x0, np.zeros((prob.N + 1, prob.nx)), np.zeros((prob.N, prob.nu)),
              s=settings(1, 1))
    xs = rng.standard_normal((prob.N + 1, prob.nx))
    K = feedback_gains(prob, DDPData.for_problem(prob), xs, xs.copy(),
                       rng.standard_normal((prob.N, prob.nu)), settings())
    assert K is not None
    np.testing.assert_allclose(K, res.K, rtol=1e-9, atol=1e-12)


class _NaNProblem(LQProblem):
    def rollout(self, x0, guess, gains, alpha, out) -> float:
        J = super().rollout(x0, guess, gains, alpha, out)
        if alpha > 0:  # every trial step blows up
            out.xs[3] = np.nan
            return float("inf")
        return J


def test_nonconvergent_solve_is_flagged_and_finite():
    rng = np.random.default_rng(3)
    prob = _NaNProblem(rng)
    x0 = rng.standard_normal(prob.nx)
    res = run(prob, x0, np.zeros((prob.N + 1, prob.nx)), np.zeros((prob.N, prob.nu)))
    assert res.status is SolveStatus.LINE_SEARCH_FAILED
    assert not res.status.usable
    assert res.finite and np.isfinite(res.cost)


def test_nonfinite_warm_start_falls_back():
    rng = np.random.default_rng(4)
    prob = LQProblem(rng)
    x0 = np.full(prob.nx, np.nan)
    ubar = rng.standard_normal((prob.N, prob.nu))
    res = run(prob, x0, np.zeros((prob.N + 1, prob.nx)), ubar)
    assert res.status is SolveStatus.NONFINITE
    assert res.finite
    np.testing.assert_array_equal(res.us, ubar)


class _StructuralLQProblem(LQProblem):
    """Writes only the non-zeros of A, B and luu (as the generated HKD code does) and
    relies on the rest of its own derivative buffers staying zero."""

    def derivatives(self, traj: Trajectory) -> float:
        d = self.derivs
        full = Derivatives.allocate(self.N, self.nx, self.nu)
        self.derivs = full
        try:
            J = super().derivatives(traj)
        finally:
            self.derivs = d
        for name in ("A", "B", "luu"):
            src, dst = getattr(full, name), getattr(d, name)
            nz = src != 0.0
            dst[nz] = src[nz]
        for name in ("lx", "lu", "lxx", "lux", "lxN", "lxxN", "jump", "P", "phix", "phixx"):
            getattr(d, name)[...] = getattr(full, name)
        return J


def test_problems_of_one_size_share_no_buffers():
    """A dense problem solved first leaves nothing behind for a second problem of the same
    size that writes only its structural non-zeros (they shared derivative buffers once)."""
    rng = np.random.default_rng(7)
    dense = LQProblem(rng)
    dense.A += 0.01  # dense: every entry non-zero
    sparse = _StructuralLQProblem(np.random.default_rng(8))
    assert (sparse.A == 0.0).any()
    x0 = rng.standard_normal(dense.nx)
    z = (np.zeros((dense.N + 1, dense.nx)), np.zeros((dense.N, dense.nu)))
    run(dense, x0, *z, s=settings(1, 1))
    res = run(sparse, x0, *z, s=settings(1, 1))
    np.testing.assert_allclose(res.us, sparse.kkt_solution(x0), rtol=1e-7, atol=1e-8)
    assert not np.shares_memory(dense.derivs.A, sparse.derivs.A)


def test_declared_sparsity_gives_the_dense_gains():
    """A problem that declares its structural non-zeros (a superset: the union over
    nodes, plus entries that are zero at some nodes) gets the gains of the dense pass."""
    rng = np.random.default_rng(10)
    dense = LQProblem(rng)
    declared = LQProblem(np.random.default_rng(10))
    for p in (dense, declared):  # entries zero at every node: outside the pattern
        p.A[:, 0, 2:] = 0.0
        p.A[:, 4, :3] = 0.0
    d = declared.derivs
    pattern = {name: np.flatnonzero(np.any(getattr(declared, src) != 0.0, axis=0))
               for name, src in (("A", "A"), ("B", "B"), ("luu", "R"))}
    assert pattern["A"].size < declared.nx ** 2 and pattern["B"].size < declared.nx * declared.nu
    d.sparsity = Sparsity(declared.nx, declared.nu, pattern["A"], pattern["B"],
                          pattern["luu"], np.zeros(0, int))
    x0 = rng.standard_normal(dense.nx)
    z = (np.zeros((dense.N + 1, dense.nx)), np.zeros((dense.N, dense.nu)))
    a = run(dense, x0, *z, s=settings(1, 1))
    b = run(declared, x0, *z, s=settings(1, 1))
    np.testing.assert_allclose(b.K, a.K, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b.us, a.us, rtol=1e-12, atol=1e-14)


def test_sparsity_positions_are_checked():
    with pytest.raises(ValueError, match="positions outside"):
        Sparsity(2, 1, np.array([0, 4]), np.arange(2), np.arange(1), np.arange(2))
    sp = Sparsity(2, 1, np.array([3, 0, 3]), np.arange(2), np.arange(1), np.arange(2))
    assert sp.A.tolist() == [0, 3] and sp.A.dtype == np.int32


def test_solver_data_must_fit_the_problem():
    prob = LQProblem(np.random.default_rng(9))
    other = DDPData(prob.N + 1, prob.nx, prob.nu)
    with pytest.raises(ValueError, match="DDPData sized"):
        solve(prob, other, np.zeros(prob.nx), np.zeros((prob.N + 1, prob.nx)),
              np.zeros((prob.N, prob.nu)), settings=settings())


def test_settings_defaults_are_the_presets():
    """DDPSettings: what the preset sets has no default (solver and first_solver differ);
    a default may only exist for a key the preset leaves out. PenaltyRules: no defaults,
    every rule in the preset."""
    import dataclasses

    from quadretarget.config import preset_path, read_yaml
    from quadretarget.hkd import PenaltyRules

    raw = read_yaml(preset_path("mpc_default"))
    for section in ("solver", "first_solver"):
        for f in dataclasses.fields(DDPSettings):
            has_default = f.default is not dataclasses.MISSING
            assert has_default != (f.name in raw[section]), (section, f.name)
    rules = raw["constraints"]["rules"]
    for f in dataclasses.fields(PenaltyRules):
        assert f.default is dataclasses.MISSING and f.name in rules, f.name
    with pytest.raises(TypeError):
        PenaltyRules()  # type: ignore[call-arg]
