"""Every HKD derivative against finite differences, and the compiled C against CasADi.

Tolerances: central differences with eps = 1e-6 on O(1) functions are accurate to about
1e-8 relative; 1e-6 leaves room for the larger weights (Hessians are checked by
differencing the analytic gradients, which are themselves exact).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from quadretarget.hkd import HKDModel, HKDProblem, load_library
from quadretarget.hkd import layout as L
from quadretarget.hkd.symbolic import (
    BIG,
    GAP_FLOOR,
    HKDSymbolic,
    relaxed_barrier,
    relaxed_barrier_d1,
    relaxed_barrier_d2,
)
from quadretarget.mpc.settings import load_mpc_settings
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_positions
from quadretarget.solver import Gains, Trajectory
from quadretarget.solver.fdcheck import assert_jacobian, fd_jacobian
from quadretarget.spatial import rot_zyx

CONTACTS = [(1, 0, 0, 1), (0, 1, 1, 0), (1, 1, 1, 1), (0, 0, 0, 0), (1, 1, 0, 1)]


@pytest.fixture(scope="module")
def sym():
    return HKDSymbolic(get_robot("mini_cheetah"))


def _sample(rng, robot, c):
    """A state near a trot pose in the meaning of flags c, a control, node parameters."""
    eul = rng.normal(0, 0.15, 3)
    p = np.array([0.1, -0.05, 0.27]) + rng.normal(0, 0.02, 3)
    q = robot.nominal_q + rng.normal(0, 0.2, 12)
    R = rot_zyx(eul)
    feet = p + (foot_positions(robot, q) - robot.com_offset) @ R.T
    feet[:, 2] = robot.foot_radius + rng.normal(0, 0.003, 4)
    qd = np.where(np.asarray(c, bool)[:, None], feet, q.reshape(4, 3)).ravel()
    x = np.concatenate([eul, p, rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3), qd])
    u = np.concatenate([rng.normal([0, 0, 25] * 4, 8), rng.normal(0, 1, 12)])
    par = np.zeros(L.NP)
    par[L.P_C] = c
    par[L.P_XR] = x + rng.normal(0, 0.05, 24)
    par[L.P_UR] = rng.normal(0, 5, 24)
    par[L.P_WX] = rng.uniform(0.1, 20, 24)
    par[L.P_WU] = rng.uniform(0.01, 1, 24)
    par[L.P_UP] = u + rng.normal(0, 1, 24)
    par[L.P_WS] = rng.uniform(0, 0.1, 24)
    par[L.P_BAR] = (0.1, 1.0, 0.1, 0.01, 0.05, 0.01)
    par[L.P_GLOB] = (0.011, 0.6)
    par[L.P_GAP] = (0.08, 0.07, 0.6, 0.02)
    return x, u, par


def _check_cost_gradient(sym, x, u, par):
    """Asserts the running cost's gradient (lx, lu) of ``sym`` at ``x``, ``u``, ``par``
    against finite differences of its value; returns its second-order blocks (lxx, luu,
    lux)."""
    o = sym.node_full(x, u, par)
    lx, lu = np.array(o[4]).ravel(), np.array(o[5]).ravel()
    cost = lambda xx, uu: float(sym.node_val(xx, uu, par)[1])  # noqa: E731
    assert_jacobian(lambda z: cost(z, u), lx, x, what="lx")
    assert_jacobian(lambda z: cost(x, z), lu, u, what="lu")
    return np.array(o[6]), np.array(o[7]), np.array(o[8]).T


@pytest.mark.parametrize("c", CONTACTS)
def test_dynamics_jacobians(sym, c):
    rng = np.random.default_rng(1)
    x, u, par = _sample(rng, sym.robot, c)
    A = np.array(sym.node_full(x, u, par)[1]).T  # the functions output A^T (C row-major)
    B = np.array(sym.node_full(x, u, par)[2]).T
    assert_jacobian(lambda z: np.array(sym.node_val(z, u, par)[0]), A, x, what="A")
    assert_jacobian(lambda z: np.array(sym.node_val(x, z, par)[0]), B, u, what="B")


@pytest.mark.parametrize("c, clearance", list(itertools.product(CONTACTS, (0.0, 0.1))))
def test_running_cost_derivatives(sym, c, clearance):
    rng = np.random.default_rng(2)
    x, u, par = _sample(rng, sym.robot, c)
    par[L.P_BAR][:4] = (0.1, 30.0, clearance, 0.02)  # delta 30 N: both barrier branches visited
    lxx, luu, lux = _check_cost_gradient(sym, x, u, par)
    grad_x = lambda xx, uu: np.array(sym.node_full(xx, uu, par)[4]).ravel()  # noqa: E731
    grad_u = lambda xx, uu: np.array(sym.node_full(xx, uu, par)[5]).ravel()  # noqa: E731
    assert_jacobian(lambda z: grad_u(x, z), luu, u, what="luu")
    assert_jacobian(lambda z: grad_u(z, u), lux, x, what="lux")
    if clearance == 0.0:
        assert_jacobian(lambda z: grad_x(z, u), lxx, x, what="lxx")
    else:
        # Gauss-Newton: exact Hessian of the rest + dt eps B''(h) h_x h_x^T per swing leg
        p0 = par.copy()
        p0[L.P_BAR][2] = 0.0
        rest = fd_jacobian(lambda z: np.array(sym.node_full(z, u, p0)[4]).ravel(), x)
        gn = np.zeros((24, 24))
        for i in range(4):
            if c[i]:
                continue
            h = lambda z, i=i: float(np.array(sym.feet(z))[2, i]) - sym.foot_radius  # noqa: E731
            hx = fd_jacobian(h, x).ravel()
            ddb = float(relaxed_barrier_d2(h(x), 0.02))
            gn += 0.011 * clearance * ddb * np.outer(hx, hx)
        np.testing.assert_allclose(lxx, rest + gn, rtol=1e-5, atol=1e-5 * np.abs(lxx).max())


@pytest.fixture(scope="module")
def sym_gap():
    return HKDSymbolic(get_robot("mini_cheetah"), leg_gap=True)


def _gaps_numpy(robot, x, par):
    """The legs' distance constraint's (g, active) list of the model: per lateral pair the
    footholds' lateral gap (a stance leg's foothold, a lifting leg's ``lift``) less the
    pair's minimum, relieved with their fore-aft distance, active where one of them has
    just landed and the other holds a foothold."""
    c, lift, lift_on = par[L.P_C], par[L.P_LIFT].reshape(4, 2), par[L.P_LIFT_ON]
    td = par[L.P_TD]
    psi = x[0]  # the body's heading
    left = np.array([-np.sin(psi), np.cos(psi)])
    ahead = np.array([np.cos(psi), np.sin(psi)])
    slope, soft = par[L.P_GAP][2], par[L.P_GAP][3]
    out = []
    for k, (r, l) in enumerate(((0, 1), (2, 3))):
        hold = {i: x[L.leg(i)][:2] if c[i] else lift[i] for i in (r, l)}
        has = {i: 1.0 if c[i] else float(lift_on[i]) for i in (r, l)}
        d = hold[l] - hold[r]
        relief = slope * (np.hypot(ahead @ d, soft) - soft)
        active = td[r] * has[l] + td[l] * has[r] * (1 - td[r])
        out.append((float(left @ d - par[L.P_GAP][k] + relief), float(active)))
    return out


@pytest.mark.parametrize("c", CONTACTS)
def test_leg_gap_values(sym_gap, c):
    """The constraint's gaps are the lateral distances of feet, footholds and knees in the
    body's heading frame (numpy kinematics), less the pair's minimum."""
    import casadi as ca

    rng = np.random.default_rng(7)
    x, _u, par = _sample(rng, sym_gap.robot, c)
    _lifting(rng, x, par)
    pairs = sym_gap.leg_gaps(sym_gap.x, sym_gap.par)
    f = ca.Function("gaps", [sym_gap.x, sym_gap.par],
                    [ca.vertcat(*[ca.vertcat(g, a) for g, a in pairs])])
    got = np.array(f(x, par)).reshape(-1, 2)
    want = np.array(_gaps_numpy(sym_gap.robot, x, par), dtype=float)
    np.testing.assert_allclose(got, want, atol=1e-12)
    # per pair: active where a leg has just landed and the other holds a foothold
    td, lift_on = par[L.P_TD], par[L.P_LIFT_ON]
    has = [1.0 if c[i] else lift_on[i] for i in range(4)]
    active = sum(1.0 if (td[r] and has[l]) or (td[l] and has[r]) else 0.0
                 for r, l in ((0, 1), (2, 3)))
    assert want[:, 1].sum() == active


def _lifting(rng, x, par, share=0.6):
    """Each stance leg just landed (chance ``share``); each swing leg lifting (lift_on 1)
    from a foothold near the body (chance ``share``)."""
    feet = x[3:5] + rng.normal(0, 0.15, (4, 2))
    par[L.P_LIFT] = feet.ravel()
    stance = par[L.P_C] > 0.5
    par[L.P_TD] = stance & (rng.random(4) < share)
    par[L.P_LIFT_ON] = ~stance & (rng.random(4) < share)


@pytest.mark.parametrize("c", CONTACTS)
def test_leg_gap_derivatives(sym_gap, c):
    """The running cost with the legs' distance constraint: its gradient against finite
    differences of the cost, its state Hessian the exact Hessian of the rest plus the
    Gauss-Newton dt eps B''(g) g_x g_x^T of every active gap, both barrier branches
    visited, the control blocks untouched (the gap is on the state); the gaps' smallest
    active slack is the third gmin entry."""
    rng = np.random.default_rng(8)
    robot = sym_gap.robot
    x, u, par = _sample(rng, robot, c)
    _lifting(rng, x, par, share=1.0)
    gaps = _gaps_numpy(robot, x, par)
    # minimums that put the front pair's gap below delta and the hind pair's above it
    for k, want in ((0, 0.004), (1, 0.03)):
        par[L.P_GAP][k] += gaps[k][0] - want
    eps, delta = 0.05, 0.01
    par[L.P_BAR][2] = 0.0  # no clearance barrier (Gauss-Newton too: its own test)
    par[L.P_BAR][4:6] = (eps, delta)
    lxx, luu, lux = _check_cost_gradient(sym_gap, x, u, par)
    p0 = par.copy()
    p0[L.P_BAR][4] = 0.0
    rest = fd_jacobian(lambda z: np.array(sym_gap.node_full(z, u, p0)[4]).ravel(), x)
    gn = np.zeros((24, 24))
    values = _gaps_numpy(robot, x, par)
    for j, (g, active) in enumerate(values):
        if active:
            gx = fd_jacobian(lambda z, j=j: _gaps_numpy(robot, z, par)[j][0], x).ravel()
            gn += 0.011 * eps * float(relaxed_barrier_d2(g, delta)) * np.outer(gx, gx)
    actives = [(k, g) for k, (g, a) in enumerate(values) if a]
    if len(actives) == 2:  # both pairs: both branches of the barrier
        assert min(g for _k, g in actives) < delta < max(g for _k, g in actives)
    np.testing.assert_allclose(lxx, rest + gn, rtol=1e-5, atol=1e-5 * np.abs(lxx).max())
    plain = HKDSymbolic(robot).node_full(x, u, par)
    np.testing.assert_allclose(luu, np.array(plain[7]), atol=1e-12)
    np.testing.assert_allclose(lux, np.array(plain[8]).T, atol=1e-12)
    gmin = np.array(sym_gap.node_val(x, u, par)[2]).ravel()
    assert gmin.shape == (3,)
    assert gmin[2] == pytest.approx(min([g for _k, g in actives] or [BIG]), abs=1e-12)
    # without the constraint the model's gmin has two entries, the same
    assert np.array(plain[9]).ravel().shape == (2,)
    np.testing.assert_allclose(gmin[:2], np.array(plain[9]).ravel(), atol=1e-12)


def test_leg_gap_needs_a_landing_leg(sym_gap):
    """Nothing is constrained where no leg lands, whatever the feet's gap."""
    rng = np.random.default_rng(9)
    x, u, par = _sample(rng, sym_gap.robot, (1, 1, 1, 1))
    par[L.P_GAP][:2] = 1.0  # every gap far too small
    par[L.P_TD] = 0.0
    assert all(not a for _g, a in _gaps_numpy(sym_gap.robot, x, par))
    plain = HKDSymbolic(sym_gap.robot).node_val(x, u, par)
    assert float(sym_gap.node_val(x, u, par)[1]) == pytest.approx(float(plain[1]), abs=1e-12)
    par[L.P_TD][1] = 1.0  # FL lands beside the standing FR: the barrier's relaxed side
    (g, active), _hind = _gaps_numpy(sym_gap.robot, x, par)
    assert active and g < -0.1  # so far short that the barrier stops growing (GAP_FLOOR)
    eps, delta = par[L.P_BAR][4], par[L.P_BAR][5]
    for short, want in ((g, max(g, -GAP_FLOOR)), (-0.05, -0.05)):
        par[L.P_GAP][0] += g - short if short != g else 0.0
        extra = float(sym_gap.node_val(x, u, par)[1]) - float(plain[1])
        assert extra == pytest.approx(0.011 * eps * float(relaxed_barrier(want, delta)), rel=1e-9)
        par[L.P_GAP][0] = 1.0


def test_relaxed_barrier_derivatives():
    for delta in (0.01, 1.0):
        for g in np.linspace(-3 * delta, 4 * delta, 29):
            b = lambda z, d=delta: float(relaxed_barrier(z[0], d))  # noqa: E731
            d1 = lambda z, d=delta: float(relaxed_barrier_d1(z[0], d))  # noqa: E731
            assert_jacobian(b, float(relaxed_barrier_d1(g, delta)), np.array([g]), eps=1e-7 * delta)
            assert_jacobian(d1, float(relaxed_barrier_d2(g, delta)), np.array([g]),
                            eps=1e-7 * delta, tol=1e-5)
    # continuity of value and slope at the switch g = delta
    for delta in (0.1, 2.0):
        lo, hi = delta * (1 - 1e-9), delta * (1 + 1e-9)
        assert abs(float(relaxed_barrier(lo, delta)) - float(relaxed_barrier(hi, delta))) < 1e-7


@pytest.mark.parametrize("cp, cn", [((1, 0, 0, 1), (0, 1, 1, 0)), ((0, 0, 0, 0), (1, 1, 1, 1)),
                                    ((1, 1, 1, 1), (0, 1, 1, 0)), ((0, 1, 1, 0), (1, 1, 1, 1))])
def test_reset_map_and_touchdown(sym, cp, cn):
    rng = np.random.default_rng(3)
    x, _u, _par = _sample(rng, sym.robot, cp)
    rpar = np.zeros(L.NR)
    rpar[L.R_CPREV], rpar[L.R_CNEXT] = cp, cn
    rpar[L.R_QDEF] = np.tile([0.0, -0.8, 1.8], 4)
    rpar[L.R_SIGMA] = rng.uniform(10, 100, 4)
    rpar[L.R_LAM] = rng.normal(0, 1, 4)
    o = sym.reset_full(x, rpar)
    xp, P = np.array(o[0]).ravel(), np.array(o[1]).T
    phix, phixx, h = np.array(o[3]).ravel(), np.array(o[4]), np.array(o[5]).ravel()
    assert_jacobian(lambda z: np.array(sym.reset_val(z, rpar)[0]), P, x, what="P")
    assert_jacobian(lambda z: float(sym.reset_val(z, rpar)[1]), phix, x, what="phix")
    gn = np.zeros((24, 24))
    feet = np.array(sym.feet(x))
    for i in range(4):
        s = L.leg(i)
        if not cp[i] and cn[i]:  # touchdown: foothold = FK with z on the ground
            np.testing.assert_allclose(xp[s][:2], feet[:2, i], atol=1e-12)
            assert xp[s][2] == pytest.approx(sym.foot_radius)
            assert h[i] == pytest.approx(feet[2, i] - sym.foot_radius)
            hx = fd_jacobian(lambda z, i=i: float(np.array(sym.feet(z))[2, i]), x).ravel()
            gn += rpar[L.R_SIGMA][i] * np.outer(hx, hx)
        elif cp[i] and not cn[i]:  # lift-off: default joints, zero Jacobian rows
            np.testing.assert_allclose(xp[s], [0.0, -0.8, 1.8])
            assert not P[s].any()
        else:
            np.testing.assert_allclose(xp[s], x[s])
            assert h[i] == 0.0
    np.testing.assert_allclose(phixx, gn, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(gn).max()))
    np.testing.assert_array_equal(xp[:12], x[:12])


@pytest.mark.parametrize("c", CONTACTS[:3])
def test_terminal_derivatives(sym, c):
    rng = np.random.default_rng(4)
    x, _u, par = _sample(rng, sym.robot, c)
    rpar = np.zeros(L.NR)
    rpar[L.R_CPREV] = rpar[L.R_CNEXT] = c
    o = sym.term_full(x, par, rpar)
    assert_jacobian(lambda z: float(sym.term_val(z, par, rpar)[0]), np.array(o[1]).ravel(), x)
    assert_jacobian(lambda z: np.array(sym.term_full(z, par, rpar)[1]).ravel(), np.array(o[2]), x)


def test_casadi_feet_match_numpy_kinematics(sym):
    rng = np.random.default_rng(5)
    robot = sym.robot
    x, _u, _par = _sample(rng, robot, (0, 0, 0, 0))
    R = rot_zyx(x[0:3])
    want = x[3:6] + (foot_positions(robot, x[12:24]) - robot.com_offset) @ R.T
    np.testing.assert_allclose(np.array(sym.feet(x)).T, want, atol=1e-12)


@pytest.mark.parametrize("leg_gap", [False, True])
def test_compiled_batch_matches_casadi(sym, sym_gap, leg_gap):
    """hkd_derivs / hkd_rollout of the generated C give CasADi's numbers node by node (the
    model without and with the legs' distance constraint)."""
    rng = np.random.default_rng(6)
    sym = sym_gap if leg_gap else sym
    robot = sym.robot
    n = 4
    lib = load_library(robot, leg_gap=leg_gap)
    assert lib.n_gmin == (3 if leg_gap else 2) and lib.leg_gap == leg_gap
    prob = HKDProblem(HKDModel(lib, n, load_mpc_settings().constraints.rules))
    flags = [(1, 0, 0, 1), (1, 0, 0, 1), (1, 1, 1, 1), (0, 1, 1, 0), (0, 1, 1, 0)]
    xs = np.zeros((n + 1, 24))
    us = np.zeros((n, 24))
    for k in range(n + 1):
        x, u, par = _sample(rng, robot, flags[k])
        xs[k] = x
        prob.par[k] = par
        if k < n:
            us[k] = u
        prob.rpar[k, L.R_CPREV] = flags[max(k - 1, 0)]
        prob.rpar[k, L.R_CNEXT] = flags[k]
        prob.rpar[k, L.R_QDEF] = np.tile([0.0, -0.8, 1.8], 4)
        prob.rpar[k, L.R_SIGMA] = 50.0
    prob.par[n, L.P_C] = flags[n - 1]
    prob.rpar[n, L.R_CPREV] = flags[n - 1]
    prob.jump[:] = [0, 0, 1, 1, 0]
    d = prob.derivs  # the problem data's own buffers, zero at creation: the C code writes
    # only the structural non-zeros of A, B, luu, lux
    traj = Trajectory(xs, xs.copy(), us)
    assert np.isfinite(prob.derivatives(traj))
    for k in range(n):
        o = sym.node_full(xs[k], us[k], prob.par[k])
        np.testing.assert_allclose(d.A[k], np.array(o[1]).T, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.B[k], np.array(o[2]).T, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.lxx[k], np.array(o[6]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.luu[k], np.array(o[7]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.lux[k], np.array(o[8]).T, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.lu[k], np.array(o[5]).ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(prob.data._gmin_d[k], np.array(o[9]).ravel(), rtol=1e-12,
                                   atol=1e-12)
    # the declared sparsity covers every non-zero the code wrote
    sp = d.sparsity
    for name in ("A", "B", "luu", "lux"):
        written = np.flatnonzero(np.any(getattr(d, name) != 0.0, axis=0))
        assert np.isin(written, getattr(sp, name)).all(), name
    assert sp.A.size < 24 * 24 and sp.B.size < 24 * 24
    # a non-finite entry anywhere (running node, reset node, terminal) is reported
    for k in (1, 2, n):
        bad = xs.copy()
        bad[k, 1] = np.inf if k == 2 else np.nan
        assert np.isinf(prob.derivatives(Trajectory(bad, bad.copy(), us)))
    assert np.isfinite(prob.derivatives(traj))
    for k in (2, 3):
        o = sym.reset_full(xs[k], prob.rpar[k])
        np.testing.assert_allclose(d.P[k], np.array(o[1]).T, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.phix[k], np.array(o[3]).ravel(), rtol=1e-12, atol=1e-12)
    # roll-out: open loop from xs[0] with us, against stepping CasADi by hand
    out = Trajectory.zeros(n, 24, 24)
    xm = out.xs
    J = prob.rollout(xs[0], Trajectory.guess(xs, us), Gains.zeros(n, 24, 24), 0.0, out)
    x = xs[0].copy()
    Jc = 0.0
    for k in range(n + 1):
        if prob.jump[k]:
            r = sym.reset_val(x, prob.rpar[k])
            x, Jc = np.array(r[0]).ravel(), Jc + float(r[1])
        if k == n:
            Jc += float(sym.term_val(x, prob.par[n], prob.rpar[n])[0])
            break
        o = sym.node_val(x, us[k], prob.par[k])
        x, Jc = np.array(o[0]).ravel(), Jc + float(o[1])
    np.testing.assert_allclose(xm[n], x, rtol=1e-12, atol=1e-12)
    assert J == pytest.approx(Jc, rel=1e-12)
    # the derivative evaluation returns the same cost for the rolled-out trajectory
    assert prob.derivatives(out) == pytest.approx(J, rel=1e-12)
    # a second data of the same model owns its own buffers: evaluating it elsewhere
    # leaves this one's derivatives as they were
    arrays = {k: v for k, v in vars(d).items() if isinstance(v, np.ndarray)}
    before = {k: v.copy() for k, v in arrays.items()}
    other = HKDProblem(prob.model)
    other.par[:] = prob.par
    other.rpar[:] = prob.rpar
    other.jump[:] = prob.jump
    moved = xs + 0.05 * rng.standard_normal(xs.shape)
    assert np.isfinite(other.derivatives(Trajectory(moved, moved.copy(), us)))
    assert not np.array_equal(other.derivs.A, d.A)
    for k, v in arrays.items():
        np.testing.assert_array_equal(v, before[k], err_msg=k)
        assert not np.shares_memory(v, getattr(other.derivs, k)), k
