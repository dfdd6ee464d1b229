"""Numba kernels of the per-replan bookkeeping: the horizon cut and the shifted warm start.

They do what :class:`~quadretarget.mpc.controller.HKDMPC` describes in numpy terms
(``node_contacts``, ``reference_states``, the parameter layout of
:mod:`quadretarget.hkd.layout`), in one call each, with the same arithmetic (no fastmath):
the reference interpolation and phase lookup of :mod:`quadretarget.core.reftable`, as
:meth:`quadretarget.reference.Reference.interp` and ``contact_at`` do.
"""

from __future__ import annotations

import numpy as np

from quadretarget.core.jit import njit
from quadretarget.core.reftable import TABLE_FOOT0, TABLE_JOINT0
from quadretarget.core.reftable import interp_row as _interp_row
from quadretarget.core.reftable import phase as _phase
from quadretarget.core.state import BODY, FORCES, LEGS_0, NX, POS_0
from quadretarget.hkd import layout as L

# columns of the weight table (HKDMPC's model): body state weights (12), the per-axis leg
# weight of a swinging leg's joints (3) and of a standing leg's foot (3); row 0 running
# nodes, row 1 the terminal node
W_BODY0 = 0
W_JOINT0 = BODY.stop
W_FOOT0 = W_JOINT0 + 3
W_COLS = W_FOOT0 + 3
# the packed initial penalty parameters (HKDMPC's model): the barriers' 6 (P_BAR order),
# then the touchdown sigma and lambda
PEN_SIGMA = 6
PEN_LAMBDA = 7
PEN_COLS = 8
_C0 = L.P_C.start
_XR0 = L.P_XR.start
_UR0 = L.P_UR.start
_WX0 = L.P_WX.start
_BAR0 = L.P_BAR.start
_F0 = FORCES.start
_LIFT0 = L.P_LIFT.start
_LIFT_ON0 = L.P_LIFT_ON.start
_TD0 = L.P_TD.start
_CP0 = L.R_CPREV.start
_CN0 = L.R_CNEXT.start
_SIG0 = L.R_SIGMA.start
_LAM0 = L.R_LAM.start


@njit
def _node_row(r, flags, w, weight, xrk, row):
    """Reference state xrk (24,) in the meaning of flags (4,), and par's C/XR/UR/WX;
    w (W_COLS,) the node's weight row."""
    for i in range(LEGS_0):
        xrk[i] = r[i]
    nst = 0.0
    for leg in range(4):
        st = flags[leg]
        nst += 1.0 if st else 0.0
        for a in range(3):
            i = 3 * leg + a
            xrk[LEGS_0 + i] = r[POS_0 + a] + r[TABLE_FOOT0 + i] if st else r[TABLE_JOINT0 + i]
    if nst < 1.0:
        nst = 1.0
    fz = weight / nst
    for i in range(NX):
        row[_XR0 + i] = xrk[i]
        row[_UR0 + i] = 0.0
    for i in range(LEGS_0):
        row[_WX0 + i] = w[W_BODY0 + i]
    for leg in range(4):
        st = flags[leg]
        row[_C0 + leg] = 1.0 if st else 0.0
        if st:
            row[_UR0 + 3 * leg + 2] = fz
        for a in range(3):
            row[_WX0 + LEGS_0 + 3 * leg + a] = w[W_FOOT0 + a] if st else w[W_JOINT0 + a]


@njit
def fill_horizon(t, dt, ref, weights, weight, out):
    """Fill par/rpar/jump of an N-node solve requested at t (s, node step dt s).

    ref = (time0, rdt, table, end, pcontacts): table (T, TABLE_COLS) reference rows [eul,
    pos, omega, vel, joint(12), foot_rel(12)] at times time0 + i rdt; end (P,) phase
    ends, pcontacts (P, 4) bool. weights (2, W_COLS): rows running / terminal node (see
    W_*); ``weight`` = m g (split evenly over the stance legs as the force reference).
    out = (par (N+1, NP), rpar (N+1, NR), jump (N+1,) int8, cflags (N+1, 4) bool,
    xr (N+1, 24)), all written.
    """
    time0, rdt, table, end, pcontacts = ref
    par, rpar, jump, cflags, xr = out
    n = par.shape[0] - 1
    r = np.empty(table.shape[1])
    for k in range(n + 1):
        ph = _phase(end, t + dt * (k + 0.5))
        for leg in range(4):
            cflags[k, leg] = pcontacts[ph, leg]
    for k in range(n + 1):
        # the interpolated position and foot_rel are summed as Reference.state24_at does
        _interp_row(t + dt * k, time0, rdt, table, r)
        kk = k if k < n else n - 1  # terminal state keeps node N-1's meaning
        _node_row(r, cflags[kk], weights[1] if k == n else weights[0], weight, xr[k], par[k])
    for k in range(n + 1):
        jump[k] = 0
        if 0 < k < n:
            for leg in range(4):
                if cflags[k, leg] != cflags[k - 1, leg]:
                    jump[k] = 1
        kp = k - 1 if k > 0 else 0
        for leg in range(4):
            rpar[k, _CP0 + leg] = 1.0 if cflags[kp, leg] else 0.0
            rpar[k, _CN0 + leg] = 1.0 if cflags[k, leg] else 0.0


@njit
def _swing_bounds(end, pcontacts, leg, t):
    """(lift-off, touchdown) times, s, of the swing of ``leg`` holding time ``t`` in the
    phases ``end`` (P,) / ``pcontacts`` (P, 4); lift-off -inf for a swing from the
    schedule's start."""
    ph = _phase(end, t)
    p0 = ph
    while p0 > 0 and not pcontacts[p0 - 1, leg]:
        p0 -= 1
    p1 = ph
    while p1 < end.shape[0] - 1 and not pcontacts[p1 + 1, leg]:
        p1 += 1
    lo = end[p0 - 1] if p0 > 0 else -np.inf
    return lo, end[p1]


@njit
def fill_leg_gap(t, dt, end, pcontacts, cflags, x0, feet, xr, share, par):
    """The legs' distance constraint's node parameters (``par``'s touchdown, lift,
    lift_on; see :mod:`quadretarget.hkd.symbolic`) of a solve at ``t`` (node step ``dt``).

    Running node k (its state at t + k dt, flags ``cflags[k]`` (N+1, 4)): ``touchdown``
    marks the legs that land there (swing at node k - 1, stance at k; 0 < k < N); a leg
    swinging there counts with its last foothold while it is in the first ``share`` of
    its swing (the reference schedule's phases ``end``, ``pcontacts``): the real foot
    leaves its foothold along the low level's curve, not where the model's reset puts it.
    That foothold: the leg's measured foot ``feet`` (4, 3) world if it lifted off by
    ``t``; its foothold in ``x0`` (24,) if it stands from node 0 to its lift-off; else the
    reference foothold of the node before its lift-off (``xr`` (N+1, 24))."""
    n = par.shape[0] - 1
    for k in range(n + 1):
        tk = t + dt * k
        kk = k if k < n else n - 1
        for leg in range(4):
            par[k, _TD0 + leg] = 1.0 if 0 < k < n and not cflags[k - 1, leg] and cflags[k, leg] \
                else 0.0
            par[k, _LIFT_ON0 + leg] = 0.0
            par[k, _LIFT0 + 2 * leg] = 0.0
            par[k, _LIFT0 + 2 * leg + 1] = 0.0
            if cflags[kk, leg]:
                continue
            lo, td = _swing_bounds(end, pcontacts, leg, tk + 0.5 * dt)  # the node's flags
            if not np.isfinite(lo) or (tk - lo) >= share * max(td - lo, dt):
                continue
            c0 = LEGS_0 + 3 * leg
            if lo <= t + 1e-9:
                px, py = feet[leg, 0], feet[leg, 1]
            else:
                k_lo = int(np.floor((lo - t) / dt + 0.5))
                if k_lo < 1:
                    k_lo = 1
                if k_lo > n:
                    k_lo = n
                standing = True
                for j in range(k_lo):
                    if not cflags[j, leg]:
                        standing = False
                        break
                src = x0 if standing else xr[k_lo - 1]
                px, py = src[c0], src[c0 + 1]
            par[k, _LIFT_ON0 + leg] = 1.0
            par[k, _LIFT0 + 2 * leg] = px
            par[k, _LIFT0 + 2 * leg + 1] = py


@njit
def _same_flags(a, b):
    for leg in range(4):
        if a[leg] != b[leg]:
            return False
    return True


@njit
def _shift_penalties(shift, keep, par, rpar, pen0):
    """Barrier eps/delta and touchdown lambda from the preset at every node; the touchdown
    sigma of node k from node k+shift (new tail nodes: the preset's)."""
    sig0 = pen0[PEN_SIGMA]
    lam0 = pen0[PEN_LAMBDA]
    for k in range(par.shape[0]):
        for i in range(PEN_SIGMA):
            par[k, _BAR0 + i] = pen0[i]
        for i in range(4):
            rpar[k, _SIG0 + i] = rpar[k + shift, _SIG0 + i] if k < keep else sig0
            rpar[k, _LAM0 + i] = lam0


@njit
def shift_warm_start(shift, pflags, cflags, prev, ur, pen0, params, out):
    """Warm start of a solve ``shift`` nodes after the previous one (0 <= shift < N).

    From the previous solution prev = (us (N,nu), K (N,nu,nx), xs_plus (N+1,nx)) and its
    flags pflags (N+1,4) fill out = (xbar (N+1,nx), ubar (N,nu), Kw (N,nu,nx), up
    (N+1,nu)), up being the smoothness target: node k takes node k+shift's control and
    gain where both have the same contact flags cflags (else the reference ur (N+1,nu) and
    no feedback), xbar the shifted states (zero in the new tail). Penalties in params =
    (par, rpar), pen0 (PEN_COLS,) the preset's initial values: the touchdown sigma travels
    with its node (new tail nodes get the preset's); the barrier eps/delta (par) and the
    touchdown multipliers lambda (rpar) restart from the preset at every node. Carried
    over replans they only ever grew (each solve's outer loop stiffens them, nothing
    relaxes them): eps reached its cap 1e3 with delta 1e-3, lambda overshot so that h sat
    at -lambda/sigma_max, and the ill-conditioned solves failed in cascades under state
    noise.
    """
    us, K, xs_plus = prev
    par, rpar = params
    xbar, ubar, Kw, up = out
    n = us.shape[0]
    keep = n - shift
    nu, nx = K.shape[1], K.shape[2]
    # element loops, not row assignments: numba's broadcasting setitem costs 4 s to compile
    for k in range(n):
        same = k < keep and _same_flags(pflags[k + shift], cflags[k])
        for i in range(nu):
            ubar[k, i] = us[k + shift, i] if same else ur[k, i]
            for j in range(nx):
                Kw[k, i, j] = K[k + shift, i, j] if same else 0.0
    for k in range(n + 1):
        for j in range(nx):
            xbar[k, j] = xs_plus[k + shift, j] if k < keep else 0.0
        for i in range(nu):
            up[k, i] = us[k + shift, i] if k < keep else ur[k, i]
    _shift_penalties(shift, keep, par, rpar, pen0)


@njit
def plan_footholds(cflags, xs_plus, xs, rad, out, from_fk):
    """The footholds of a plan (HKDMPC._footholds) that need no kinematics, into out (4, 3).

    Per leg, from the nodes' flags cflags (N+1, 4): the state at its first touchdown node
    if that is before N; its foot at node 0 if it stands through all N nodes; its foot in
    the terminal state xs[N] if it stands at node N-1, at the height ``rad`` (the foot
    radius). Otherwise from_fk[leg] is set: the caller puts the terminal state's FK foot
    there, at the height rad.
    """
    n = xs.shape[0] - 1
    for i in range(4):
        c0 = LEGS_0 + 3 * i
        from_fk[i] = False
        td = -1
        for k in range(1, n + 1):
            if not cflags[k - 1, i] and cflags[k, i]:
                td = k
                break
        if td >= 0 and td < n:
            for a in range(3):
                out[i, a] = xs_plus[td, c0 + a]
            continue
        standing = True
        for k in range(n):
            if not cflags[k, i]:
                standing = False
                break
        if standing:
            for a in range(3):
                out[i, a] = xs_plus[0, c0 + a]
            continue
        if cflags[n - 1, i]:
            out[i, 0] = xs[n, c0]
            out[i, 1] = xs[n, c0 + 1]
            out[i, 2] = rad
        else:
            from_fk[i] = True


@njit
def plan_forces_gains(us, K, cflags, forces, gains):
    """A plan's stance forces and their feedback (HKDMPC._plan): forces (N, 4, 3) the
    solution's forces (controls FORCES of us (N, nu)) of the legs in stance at each node,
    zero for the others; gains (N, 12, 12) the rows FORCES x columns BODY of K (N, nu, nx)
    of the stance legs, zero rows for the others."""
    n = forces.shape[0]
    for k in range(n):
        for leg in range(4):
            st = cflags[k, leg]
            for a in range(3):
                r = _F0 + 3 * leg + a
                forces[k, leg, a] = us[k, r] * (1.0 if st else 0.0)
                for j in range(LEGS_0):
                    gains[k, r, j] = K[k, r, j] * (1.0 if st else 0.0)
