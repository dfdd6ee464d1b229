"""The numba horizon cut and warm-start shift against plain numpy versions of the same rules."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.core.state import VEL
from quadretarget.hkd import layout as L
from quadretarget.mpc import HKDMPC
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot

GRAVITY = 9.81


@pytest.fixture(scope="module")
def mpc():
    robot = get_robot("mini_cheetah")
    return HKDMPC(robot, make_gait(robot, "trot", speed=0.5, duration=4.0))


def numpy_fill(mpc: HKDMPC, t: float):
    """par, rpar, jump, flags, xr of a solve at t, written with the Reference's own
    contact_at/interp (the rules of HKDMPC's docstrings)."""
    n, dt, ref = mpc.N, mpc.dt, mpc.reference
    cflags = np.asarray(ref.contact_at(t + dt * (np.arange(n + 1) + 0.5)), dtype=bool)
    cm = cflags.copy()
    cm[n] = cflags[n - 1]
    r = ref.interp(t + dt * np.arange(n + 1))
    feet = r["pos"][:, None, :] + r["foot_rel"]
    qd = np.where(cm[:, :, None], feet, r["joint"].reshape(-1, 4, 3)).reshape(-1, 12)
    xr = np.concatenate([r["eul"], r["pos"], r["omega"], r["vel"], qd], axis=1)
    par = mpc.problem.par.copy()
    rpar = mpc.problem.rpar.copy()
    c = cm.astype(float)
    par[:, L.P_C] = c
    par[:, L.P_XR] = xr
    ur = np.zeros((n + 1, L.NU))
    ur[:, 2:12:3] = c * (mpc.robot.total_mass * GRAVITY / np.maximum(c.sum(axis=1), 1.0))[:, None]
    par[:, L.P_UR] = ur
    w, tm = mpc.settings.weights, mpc.settings.terminal
    wbody = np.concatenate([w.eul, w.pos, w.omega, w.vel]).astype(float)
    legw = np.where(cm[:, :, None], w.foot, w.swing_joint).reshape(-1, 12)
    par[:, L.P_WX] = np.concatenate([np.tile(wbody, (n + 1, 1)), legw], axis=1)
    tjoint = tm.scale * tm.joint_scale * np.asarray(w.swing_joint, float)
    tfoot = tm.foot_scale * np.asarray(w.foot, float)
    legt = np.where(cm[n][:, None], tfoot, tjoint).ravel()
    par[n, L.P_WX] = np.concatenate([tm.scale * np.asarray(tm.body_scale, float) * wbody, legt])
    jump = np.zeros(n + 1, np.int8)
    jump[1:n] = np.any(cflags[1:n] != cflags[:n - 1], axis=1)
    rpar[:, L.R_CPREV] = np.vstack([cflags[:1], cflags[:-1]])
    rpar[:, L.R_CNEXT] = cflags
    return par, rpar, jump, cflags, xr


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0, 2.0, 2.0371, 2.9999, 3.7, 10.0, -0.5])
def test_horizon_cut_equals_numpy(mpc, t):
    par_np, rpar_np, jump_np, c_np, xr_np = numpy_fill(mpc, t)
    cflags, xr = mpc._fill_parameters(t)
    np.testing.assert_array_equal(cflags, c_np)
    np.testing.assert_array_equal(xr, xr_np)
    np.testing.assert_array_equal(mpc.problem.jump, jump_np)
    np.testing.assert_array_equal(mpc.problem.par, par_np)
    np.testing.assert_array_equal(mpc.problem.rpar, rpar_np)
    # the public helpers agree with the kernel
    np.testing.assert_array_equal(mpc.node_contacts(t), c_np)
    cm = c_np.copy()
    cm[-1] = c_np[-2]
    np.testing.assert_array_equal(mpc.reference_states(t, cm), xr_np)


def test_a1_csv_horizon_cut_equals_numpy(shared_dir):
    from quadretarget.reference import Reference

    ref = Reference.from_csv(shared_dir / "data/references/hkd_csv/trot_a1")
    mpc = HKDMPC("mini_cheetah", ref)
    for t in np.linspace(0.0, ref.duration, 37):
        par_np, rpar_np, jump_np, c_np, xr_np = numpy_fill(mpc, float(t))
        cflags, xr = mpc._fill_parameters(float(t))
        np.testing.assert_array_equal(cflags, c_np)
        np.testing.assert_array_equal(xr, xr_np)
        np.testing.assert_array_equal(mpc.problem.par, par_np)
        np.testing.assert_array_equal(mpc.problem.rpar, rpar_np)
        np.testing.assert_array_equal(mpc.problem.jump, jump_np)


class _Prev:
    def __init__(self, rng, n):
        self.us = rng.standard_normal((n, L.NU))
        self.K = rng.standard_normal((n, L.NU, L.NX))
        self.xs_plus = rng.standard_normal((n + 1, L.NX))


@pytest.mark.parametrize("shift", [1, 2, 5, 41])
def test_warm_start_shift_equals_numpy(mpc, shift):
    rng = np.random.default_rng(shift)
    n, t0 = mpc.N, 2.0
    cflags, _ = mpc._fill_parameters(t0 + shift * mpc.dt)
    pflags = np.vstack([cflags[:1]] * shift + [cflags[:-shift]])  # same schedule, shifted
    kc = (n - shift - 1) // 2 + shift
    pflags[kc] = ~pflags[kc]  # one node whose flags changed
    prev = _Prev(rng, n)
    prob = mpc.problem
    prob.par[:, L.P_BAR] = rng.random((n + 1, 6))
    prob.rpar[:, L.R_SIGMA] = rng.random((n + 1, 4))
    prob.rpar[:, L.R_LAM] = rng.random((n + 1, 4))
    par0, rpar0 = prob.par.copy(), prob.rpar.copy()
    ur = prob.par[:, L.P_UR].copy()
    mpc.data.prev = (t0, pflags, prev)
    xbar, ubar, K, up, cold = mpc._warm_start(t0 + shift * mpc.dt, cflags, ur)
    assert not cold
    # numpy version of the rules
    keep = n - shift
    same = np.flatnonzero(np.all(pflags[shift:shift + keep] == cflags[:keep], axis=1))
    assert len(same) == keep - 1
    ub = ur[:n].copy()
    ub[same] = prev.us[same + shift]
    Kn = np.zeros_like(prev.K)
    Kn[same] = prev.K[same + shift]
    xb = np.zeros((n + 1, L.NX))
    xb[:keep] = prev.xs_plus[shift:shift + keep]
    upn = ur.copy()
    upn[:keep] = prev.us[shift:shift + keep]
    np.testing.assert_array_equal(ubar, ub)
    np.testing.assert_array_equal(K, Kn)
    np.testing.assert_array_equal(xbar, xb)
    np.testing.assert_array_equal(up, upn)
    cs = mpc.settings.constraints
    bar = (cs.friction_eps, cs.friction_delta, cs.clearance_eps, cs.clearance_delta,
           cs.leg_gap.eps, cs.leg_gap.delta)
    np.testing.assert_array_equal(prob.par[:, L.P_BAR], np.tile(bar, (n + 1, 1)))
    sig = rpar0[:, L.R_SIGMA].copy()
    sig[:keep] = rpar0[shift:shift + keep, L.R_SIGMA]  # sigma travels with its node
    sig[keep:] = cs.touchdown_sigma
    np.testing.assert_array_equal(prob.rpar[:, L.R_SIGMA], sig)
    np.testing.assert_array_equal(prob.rpar[:, L.R_LAM], cs.touchdown_lambda)
    assert not np.shares_memory(par0, prob.par)
    mpc.reset()


@pytest.mark.parametrize("source", ["trot", "a1"])
def test_force_reference_equals_static_split(mpc, source, request):
    """The force reference (equal split computed in place for rows with < 3 stance feet)
    is static_vertical_forces over the whole horizon, number for number."""
    from quadretarget.mpc.forces import static_vertical_forces

    if source == "a1":
        from quadretarget.reference import Reference

        shared = request.getfixturevalue("shared_dir")
        m = HKDMPC("mini_cheetah",
                   Reference.from_csv(shared / "data/references/hkd_csv/trot_a1"))
    else:
        m = mpc
    rng = np.random.default_rng(1)
    seen_many = False
    for t in np.linspace(0.2, m.reference.duration - 0.5, 23):
        _c, xr = m._fill_parameters(float(t))
        x0 = xr[0] + rng.normal(0, 0.01, 24)
        m._set_force_reference(x0, xr)
        c = m.problem.par[:, L.P_C] > 0.5
        seen_many |= bool((c.sum(axis=1) >= 3).any())
        feet = xr[:, 12:].reshape(-1, 4, 3).copy()
        for leg in np.flatnonzero(c[0]):
            feet[np.cumprod(c[:, leg]).astype(bool), leg] = x0[L.leg(leg)]
        want = static_vertical_forces(feet - xr[:, None, 3:6], c, m.robot.total_mass)
        np.testing.assert_array_equal(m.problem.par[:, L.P_UR][:, 2:12:3], want)
    if source == "trot":
        assert seen_many  # the built-in gait stands on four feet first (the KKT path)


def test_attitude_bias_shifts_the_tracked_pitch_and_roll():
    """set_attitude_bias((pitch, roll)): every node's reference pitch and roll move by the
    bias, in the returned states and the nodes' parameters; nothing else changes."""
    from quadretarget.core.state import EUL_0, PITCH, ROLL
    from quadretarget.errors import QuadretargetError

    robot = get_robot("mini_cheetah")
    m = HKDMPC(robot, make_gait(robot, "trot", speed=0.5, duration=4.0))
    _, xr0 = m._fill_parameters(2.0)
    par0 = m.problem.data.par.copy()
    m.set_attitude_bias(np.array([0.03, -0.02]))
    _, xr1 = m._fill_parameters(2.0)
    par1 = m.problem.data.par
    d = np.zeros(24)
    d[EUL_0 + PITCH], d[EUL_0 + ROLL] = 0.03, -0.02
    np.testing.assert_allclose(xr1 - xr0, np.broadcast_to(d, xr0.shape), atol=1e-12)
    xr = slice(L.P_XR.start, L.P_XR.stop)
    np.testing.assert_allclose(par1[:, xr] - par0[:, xr], np.broadcast_to(d, xr0.shape),
                               atol=1e-12)
    others = np.ones(par0.shape[1], dtype=bool)
    others[xr] = False
    np.testing.assert_array_equal(par1[:, others], par0[:, others])
    with pytest.raises(QuadretargetError):
        m.set_attitude_bias(np.array([0.0, np.inf]))


def test_velocity_bias_shifts_the_tracked_velocity_in_the_heading_frame():
    """set_velocity_bias((forward, left)): every node's reference velocity moves by the
    bias turned into the world by that node's reference yaw; nothing else changes."""
    from quadretarget.core.state import EUL_0, VEL, YAW
    from quadretarget.errors import QuadretargetError

    robot = get_robot("mini_cheetah")
    m = HKDMPC(robot, make_gait(robot, "turn", speed=0.5, yaw_rate=1.0, duration=4.0))
    t = 2.0
    _, xr0 = m._fill_parameters(t)
    par0 = m.problem.data.par.copy()
    m.set_velocity_bias(np.array([0.1, -0.05]))
    _, xr1 = m._fill_parameters(t)
    par1 = m.problem.data.par
    yaw = xr0[:, EUL_0 + YAW]
    assert np.ptp(yaw) > 0.3  # the heading turns over the horizon
    want = np.stack([0.1 * np.cos(yaw) + 0.05 * np.sin(yaw),
                     0.1 * np.sin(yaw) - 0.05 * np.cos(yaw)], axis=1)
    np.testing.assert_allclose(xr1[:, VEL][:, :2] - xr0[:, VEL][:, :2], want, atol=1e-12)
    np.testing.assert_allclose(xr1[:, VEL][:, 2], xr0[:, VEL][:, 2], atol=0)
    v = slice(L.P_XR.start + VEL.start, L.P_XR.start + VEL.stop)
    np.testing.assert_allclose(par1[:, v][:, :2] - par0[:, v][:, :2], want, atol=1e-12)
    others = np.ones(par0.shape[1], dtype=bool)
    others[v] = False
    np.testing.assert_array_equal(par1[:, others], par0[:, others])
    with pytest.raises(QuadretargetError):
        m.set_velocity_bias(np.array([np.nan, 0.0]))


def test_force_reference_accelerating_adds_the_reference_acceleration(request):
    """With force_reference: accelerating (the preset's) the horizontal force reference
    of every node with stance sums to m times the acceleration of the nodes' reference
    velocity; with static it is zero. The vertical part is the same in both."""
    import dataclasses

    from quadretarget.mpc import load_mpc_settings
    from quadretarget.reference import Reference

    shared = request.getfixturevalue("shared_dir")
    csv = Reference.from_csv(shared / "data/references/hkd_csv/trot_a1")
    vel = csv.vel.copy()  # the authors' trot is at constant speed: give it a sway and a surge
    vel[:, 0] += 0.2 * np.sin(2 * np.pi * 0.7 * csv.time)
    vel[:, 1] += 0.1 * np.sin(2 * np.pi * 1.6 * csv.time)
    ref = dataclasses.replace(csv, vel=vel)
    base = load_mpc_settings()
    assert base.force_reference == "accelerating"
    acc_m = HKDMPC("mini_cheetah", ref, base)
    static = HKDMPC("mini_cheetah", ref, dataclasses.replace(base, force_reference="static"))
    mass = acc_m.robot.total_mass
    for t in (0.5, 3.3, 7.1):
        out = []
        for m in (acc_m, static):
            _c, xr = m._fill_parameters(t)
            m._set_force_reference(xr[0], xr)
            out.append((m.problem.par[:, L.P_UR][:, :12].reshape(-1, 4, 3).copy(), xr,
                        m.problem.par[:, L.P_C] > 0.5))
        (fa, xr, c), (fs, _, _) = out
        np.testing.assert_array_equal(fa[:, :, 2], fs[:, :, 2])
        assert np.all(fs[:, :, :2] == 0.0)
        acc = np.diff(xr[:, VEL], axis=0)[:, :2] / m.dt
        rows = c[:-1].any(axis=1)
        assert np.abs(acc[rows]).max() > 0.5  # m/s^2: the check below has something to check
        np.testing.assert_allclose(fa[:-1, :, :2].sum(axis=1)[rows], mass * acc[rows], atol=1e-9)
        assert np.all(fa[:, :, :2][~c] == 0.0)



def test_plan_footholds_cases():
    """Each leg's foothold rule: the first touchdown before N, standing throughout (node 0),
    swinging at N-1 (left to the caller's FK, also when the touchdown is at N)."""
    from quadretarget.core.state import LEGS_0, NX
    from quadretarget.mpc._horizon import plan_footholds

    T, F = True, False
    c = np.array([[T, T, F, T, T, T, T],   # leg 0: touchdown at node 3
                  [T, T, T, T, T, T, T],   # leg 1: standing throughout
                  [T, T, F, F, F, F, F],   # leg 2: swinging to the end
                  [T, T, F, F, F, F, T]]).T  # leg 3: touchdown at node N = 6
    n = c.shape[0] - 1
    rng = np.random.default_rng(3)
    xs_plus, xs = rng.standard_normal((n + 1, NX)), rng.standard_normal((n + 1, NX))
    out = np.full((4, 3), np.nan)
    fk = np.zeros(4, dtype=bool)
    plan_footholds(c, xs_plus, xs, 0.02, out, fk)
    assert np.array_equal(out[0], xs_plus[3, LEGS_0:LEGS_0 + 3])
    assert np.array_equal(out[1], xs_plus[0, LEGS_0 + 3:LEGS_0 + 6])
    assert fk.tolist() == [False, False, True, True]
