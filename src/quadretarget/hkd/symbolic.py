"""The HKD model in CasADi (SX): dynamics, costs, constraints, reset maps, derivatives.

Layout of every vector: :mod:`quadretarget.hkd.layout`. Physics (facts "Model"):
single rigid body with the robot's total mass and lumped inertia; Euler-rate map of ZYX
angles; a stance leg's force acts at its foothold on the ground (x, y of qd, z = 0);
swing joints integrate their velocity command; forward Euler with step ``dt``.

Derivatives are Gauss-Newton: exact for the quadratic costs and the (linear) friction
barrier, ``B''(h) h_x h_x^T`` for the nonlinear swing clearance, legs' gap and touchdown
terms.

The legs' distance constraint (``leg_gap``: a model generated with it): the two legs of
the front pair (FR, FL) and of the hind pair (HR, HL) put their feet down a lateral gap
apart, in the body's heading frame (its yaw; left minus right along the heading's left
axis), of at least the node's ``gap`` parameter (m, per pair), less a relief for feet
apart fore and aft: a landing foot (its foothold from the reset map, the forward
kinematics of its swing joints) against the other leg's foothold (its stance foothold, or
the last one of a leg that lifted off a moment ago: parameters ``lift``, ``lift_on``,
:func:`quadretarget.mpc._horizon.fill_leg_gap`); a relaxed barrier like the clearance's,
its own weight and relaxation (``bar[4:6]``), its smallest slack the third ``gmin``
entry. It is evaluated at the nodes where a leg lands (parameter ``touchdown``), on the
state after the reset map: linear in the footholds but for the heading, and through the
reset map's Jacobian it moves the swing joints that make the touchdown. Only footholds:
the model's swing joints are not what the low level follows (its own swing curve, which
keeps the swing shank away from the other leg's: :mod:`quadretarget.control.swing`).
Being lateral in the heading frame it keeps a pair's feet from landing across each other
however fast the body turns.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from quadretarget.constants import GRAVITY
from quadretarget.core.state import BODY, EUL, EUL_0, OMEGA, POS, VEL, YAW
from quadretarget.hkd import layout as L
from quadretarget.robots.kinematics import casadi_foot_position
from quadretarget.robots.model import Robot

BIG = 1e6  # "no constraint" value of the per-node minimum slack


def rotation(eul):
    """R = Rz(yaw) Ry(pitch) Rx(roll), body -> world, for eul = [yaw, pitch, roll]."""
    y, p, r = eul[0], eul[1], eul[2]
    cy, sy, cp, sp, cr, sr = ca.cos(y), ca.sin(y), ca.cos(p), ca.sin(p), ca.cos(r), ca.sin(r)
    return ca.vertcat(
        ca.horzcat(cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        ca.horzcat(sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        ca.horzcat(-sp, cp * sr, cp * cr),
    )


def relaxed_barrier(g, delta):
    """-ln g for g > delta, else 1/2 (((g - 2 delta)/delta)^2 - 1) - ln delta (C2)."""
    quad = 0.5 * (((g - 2 * delta) / delta) ** 2 - 1) - ca.log(delta)
    return ca.if_else(g > delta, -ca.log(ca.fmax(g, delta)), quad)


def relaxed_barrier_d1(g, delta):
    """dB/dg of :func:`relaxed_barrier`."""
    return ca.if_else(g > delta, -1.0 / ca.fmax(g, delta), (g - 2 * delta) / delta**2)


def relaxed_barrier_d2(g, delta):
    """d2B/dg2 of :func:`relaxed_barrier`."""
    return ca.if_else(g > delta, 1.0 / ca.fmax(g, delta) ** 2, 1.0 / delta**2)


# the lateral pairs of the legs' distance constraint: (right, left) legs, front then hind
GAP_PAIRS = ((0, 1), (2, 3))
GAP_FLOOR = 0.1  # m, the largest shortfall of a gap the barrier grows with


class HKDSymbolic:
    """Symbolic HKD functions for one robot (CasADi ``Function`` objects); ``leg_gap``:
    with the legs' distance constraint (module docstring)."""

    def __init__(self, robot: Robot, leg_gap: bool = False) -> None:
        self.robot = robot
        self.leg_gap = bool(leg_gap)
        self.mass = float(robot.total_mass)
        self.inertia = np.asarray(robot.lumped_inertia, float)
        self.com_offset = np.asarray(robot.com_offset, float)
        self.foot_radius = float(robot.foot_radius)
        x = ca.SX.sym("x", L.NX)
        u = ca.SX.sym("u", L.NU)
        par = ca.SX.sym("par", L.NP)
        rpar = ca.SX.sym("rpar", L.NR)
        self.x, self.u, self.par, self.rpar = x, u, par, rpar
        self._build()

    # -- pieces ----------------------------------------------------------------------------
    def foot_world(self, x, i):
        """World foot-sphere centre of leg i from its joint angles (swing meaning of qd)."""
        R = rotation(x[EUL])
        fk = casadi_foot_position(self.robot, i, x[L.leg(i)])
        return x[POS] + ca.mtimes(R, fk - ca.DM(self.com_offset))

    def leg_gaps(self, x, par):
        """The legs' distance constraint on a running node's state ``x`` (after its reset
        map): a list of (g, active) SX scalars, g = lateral gap in ``x``'s heading frame
        minus the pair's minimum (m, >= 0 wanted), one per pair of :data:`GAP_PAIRS`,
        active where one of the two legs has just landed (its ``touchdown`` flag: the node
        begins its stance, its foothold the reset map's, the forward kinematics of its
        swing joints as it landed) and the other one holds a foothold: its stance foothold,
        or where its ``lift_on`` is 1 (it lifted off a moment ago: the model's joints then
        jump to their default, under the hip, while the real foot still stands near its
        foothold) ``lift``. Feet apart fore and aft by ``dx`` pass each other's shanks
        closer: the gap wanted is less by ``slope (sqrt(dx^2 + soft^2) - soft)`` (``gap``
        parameters 2 and 3; 0: a plain lateral gap)."""
        c, lift, lift_on, td = par[L.P_C], par[L.P_LIFT], par[L.P_LIFT_ON], par[L.P_TD]
        slope, soft = par[L.P_GAP][2], par[L.P_GAP][3]
        psi = x[EUL_0 + YAW]
        left = ca.vertcat(-ca.sin(psi), ca.cos(psi))
        ahead = ca.vertcat(ca.cos(psi), ca.sin(psi))
        out = []
        for k, (r, l) in enumerate(GAP_PAIRS):
            hold, has = {}, {}
            for i in (r, l):
                hold[i] = c[i] * x[L.leg(i)][0:2] + (1 - c[i]) * lift[2 * i: 2 * i + 2]
                has[i] = c[i] + (1 - c[i]) * lift_on[i]
            d = hold[l] - hold[r]
            dx = ca.dot(ahead, d)
            relief = slope * (ca.sqrt(dx * dx + soft * soft) - soft)
            active = td[r] * has[l] + td[l] * has[r] * (1 - td[r])
            out.append((ca.dot(left, d) - par[L.P_GAP][k] + relief, active))
        return out

    def flow(self, x, u, c):
        """Continuous dynamics x' [24] for stance flags c [4]."""
        eul, p, w, v = x[EUL], x[POS], x[OMEGA], x[VEL]
        pitch, roll = eul[1], eul[2]
        sr, cr = ca.sin(roll), ca.cos(roll)
        a = sr * w[1] + cr * w[2]
        eul_dot = ca.vertcat(a / ca.cos(pitch), cr * w[1] - sr * w[2], w[0] + ca.tan(pitch) * a)
        R = rotation(eul)
        Inn = ca.DM(self.inertia)
        torque = ca.SX.zeros(3)
        ftot = ca.SX.zeros(3)
        for i in range(L.N_LEGS):
            qd = x[L.leg(i)]
            f = u[L.force(i)]
            arm = ca.mtimes(R.T, ca.vertcat(qd[0], qd[1], 0.0) - p)
            torque += c[i] * ca.cross(arm, ca.mtimes(R.T, f))
            ftot += c[i] * f
        w_dot = ca.solve(Inn, torque - ca.cross(w, ca.mtimes(Inn, w)))
        v_dot = ftot / self.mass + ca.DM([0.0, 0.0, -GRAVITY])
        qd_dot = ca.vertcat(*[(1 - c[i]) * u[L.leg(i)] for i in range(L.N_LEGS)])  # qdot
        return ca.vertcat(eul_dot, v, w_dot, v_dot, qd_dot)

    def tracking(self, x, par):
        """State tracking + foot regularization, 1/2 sum w r^2 (no dt).

        Horizontal position and velocity errors, and the stance feet's (relative to the
        CoM), are weighted in the reference's heading frame (forward, left, up): a turning
        reference keeps its forward and lateral weights, whatever its heading in the world.
        """
        c, xr, wx = par[L.P_C], par[L.P_XR], par[L.P_WX]
        psi = xr[EUL_0 + YAW]
        cz, sz = ca.cos(psi), ca.sin(psi)

        def heading(v):  # world (3,) -> reference heading frame (forward, left, up)
            return ca.vertcat(cz * v[0] + sz * v[1], -sz * v[0] + cz * v[1], v[2])

        d = x[BODY] - xr[BODY]
        e = ca.vertcat(d[EUL], heading(d[POS]), d[OMEGA], heading(d[VEL]))
        cost = 0.5 * ca.sum1(wx[BODY] * e * e)
        for i in range(L.N_LEGS):
            s = L.leg(i)
            ej = x[s] - xr[s]
            ef = heading((x[s] - x[POS]) - (xr[s] - xr[POS]))
            cost += 0.5 * ca.sum1(wx[s] * ((1 - c[i]) * ej * ej + c[i] * ef * ef))
        return cost

    def friction_slacks(self, u, mu):
        """Per leg 5 slacks (fz, mu fz -+ fx, mu fz -+ fy) >= 0, as a list of 4 SX [5]."""
        out = []
        for i in range(L.N_LEGS):
            fx, fy, fz = u[3 * i], u[3 * i + 1], u[3 * i + 2]
            out.append(ca.vertcat(fz, mu * fz - fx, mu * fz + fx, mu * fz - fy, mu * fz + fy))
        return out

    def clearance(self, x, i):
        """Swing foot height above the ground (sphere bottom), m."""
        return self.foot_world(x, i)[2] - self.foot_radius

    # -- functions -------------------------------------------------------------------------
    def _build(self) -> None:
        x, u, par, rpar = self.x, self.u, self.par, self.rpar
        c = par[L.P_C]
        dt, mu = par[L.P_GLOB][0], par[L.P_GLOB][1]
        eps_f, del_f, eps_c, del_c = (par[L.P_BAR][j] for j in range(4))
        xn = x + dt * self.flow(x, u, c)
        ur, wu, up, wsm = par[L.P_UR], par[L.P_WU], par[L.P_UP], par[L.P_WS]
        quad = self.tracking(x, par) + 0.5 * ca.sum1(wu * (u - ur) ** 2)
        quad += 0.5 * ca.sum1(wsm * (u - up) ** 2)
        fric = 0
        gmin_f = ca.SX(BIG)
        for i, g in enumerate(self.friction_slacks(u, mu)):
            for j in range(5):
                fric += c[i] * relaxed_barrier(g[j], del_f)
                gmin_f = ca.fmin(gmin_f, c[i] * g[j] + (1 - c[i]) * BIG)
        clear = 0
        gn_hess = ca.SX.zeros(L.NX, L.NX)
        clear_grad = ca.SX.zeros(L.NX)
        gmin_c = ca.SX(BIG)
        for i in range(L.N_LEGS):
            h = self.clearance(x, i)
            hx = ca.jacobian(h, x)
            b = relaxed_barrier(h, del_c)
            db = relaxed_barrier_d1(h, del_c)
            ddb = relaxed_barrier_d2(h, del_c)
            clear += (1 - c[i]) * b
            clear_grad += (1 - c[i]) * db * hx.T
            gn_hess += (1 - c[i]) * ddb * ca.mtimes(hx.T, hx)
            gmin_c = ca.fmin(gmin_c, (1 - c[i]) * h + c[i] * BIG)
        smooth = quad + eps_f * fric
        cost = dt * (smooth + eps_c * clear)
        z = ca.vertcat(x, u)
        grad = dt * (ca.jacobian(smooth, z).T + eps_c * ca.vertcat(clear_grad, ca.SX.zeros(L.NU)))
        H = ca.hessian(smooth, z)[0]
        Hxx = dt * (H[: L.NX, : L.NX] + eps_c * gn_hess)
        Huu = dt * H[L.NX:, L.NX:]
        Hux = dt * H[L.NX:, : L.NX]
        gmins = [gmin_f, gmin_c]
        if self.leg_gap:
            eps_g, del_g = par[L.P_BAR][4], par[L.P_BAR][5]
            gap_cost, gap_grad, gap_hess, gmin_g = self._gap_terms(x, par, del_g)
            cost += dt * eps_g * gap_cost
            grad += dt * eps_g * ca.vertcat(gap_grad, ca.SX.zeros(L.NU))
            Hxx += dt * eps_g * gap_hess
            gmins.append(gmin_g)
        A = ca.jacobian(xn, x)
        B = ca.jacobian(xn, u)
        d = ca.densify
        # A^T, B^T, Huu, Hux^T keep their structural sparsity (the C wrapper scatters the
        # non-zeros into zero-initialized dense buffers, see codegen.SPARSE_OUTPUTS)
        self.node_val = ca.Function(
            "hkd_node_val", [x, u, par], [xn, cost, ca.vertcat(*gmins)]
        )
        self.node_full = ca.Function(
            "hkd_node_full", [x, u, par],
            [xn, A.T, B.T, cost, d(grad[: L.NX]), d(grad[L.NX:]), d(Hxx), Huu, Hux.T,
             ca.vertcat(*gmins)],
        )
        # terminal (tracking with the node-N weights) + touchdown AL at node N
        phi, phix, phixx, hvec = self._touchdown(x, rpar)
        term = self.tracking(x, par)
        tx = ca.jacobian(term, x).T
        txx = ca.hessian(term, x)[0]
        self.term_val = ca.Function("hkd_term_val", [x, par, rpar], [term + phi, hvec])
        self.term_full = ca.Function(
            "hkd_term_full", [x, par, rpar], [term + phi, d(tx + phix), d(txx + phixx), hvec]
        )
        # reset map
        xp = self._reset(x, rpar)
        P = ca.jacobian(xp, x)
        self.reset_val = ca.Function("hkd_reset_val", [x, rpar], [xp, phi, hvec])
        self.reset_full = ca.Function(
            "hkd_reset_full", [x, rpar], [xp, d(P.T), phi, d(phix), d(phixx), hvec]
        )
        feet = ca.horzcat(*[self.foot_world(x, i) for i in range(L.N_LEGS)])
        self.feet = ca.Function("hkd_feet", [x], [d(feet)])

    def _gap_terms(self, x, par, delta):
        """The legs' distance constraint's barrier on the node's state ``x``: its sum over
        the active gaps, gradient (NX,), Gauss-Newton Hessian (NX, NX) and smallest active
        slack (BIG: none)."""
        cost = 0
        grad = ca.SX.zeros(L.NX)
        hess = ca.SX.zeros(L.NX, L.NX)
        gmin = ca.SX(BIG)
        for g, active in self.leg_gaps(x, par):
            # a shortfall beyond GAP_FLOOR is a state far off (a diverging roll-out), not a
            # foothold to move: the barrier's quadratic side stops growing there
            g = ca.fmax(g, -GAP_FLOOR)
            gx = ca.jacobian(g, x)
            cost += active * relaxed_barrier(g, delta)
            grad += active * relaxed_barrier_d1(g, delta) * gx.T
            hess += active * relaxed_barrier_d2(g, delta) * ca.mtimes(gx.T, gx)
            gmin = ca.fmin(gmin, active * g + (1 - active) * BIG)
        return cost, grad, hess, gmin

    def _touchdown(self, x, rpar):
        """AL of the touchdown equality h = foot height = 0 for legs swing -> stance."""
        cp, cn = rpar[L.R_CPREV], rpar[L.R_CNEXT]
        sig, lam = rpar[L.R_SIGMA], rpar[L.R_LAM]
        phi = 0
        g = ca.SX.zeros(L.NX)
        H = ca.SX.zeros(L.NX, L.NX)
        hs = []
        for i in range(L.N_LEGS):
            td = (1 - cp[i]) * cn[i]
            h = self.clearance(x, i)
            hx = ca.jacobian(h, x).T
            phi += td * (0.5 * sig[i] * h * h + lam[i] * h)
            g += td * (sig[i] * h + lam[i]) * hx
            H += td * sig[i] * ca.mtimes(hx, hx.T)
            hs.append(td * h)
        return phi, g, H, ca.vertcat(*hs)

    def _reset(self, x, rpar):
        """Reset map: swing -> stance foothold = FK with z on the ground; stance -> swing
        joints = q_default; otherwise identity."""
        cp, cn, qdef = rpar[L.R_CPREV], rpar[L.R_CNEXT], rpar[L.R_QDEF]
        parts = [x[BODY]]
        for i in range(L.N_LEGS):
            td = (1 - cp[i]) * cn[i]
            lo = cp[i] * (1 - cn[i])
            foot = self.foot_world(x, i)
            hold = ca.vertcat(foot[0], foot[1], self.foot_radius)
            q = x[L.leg(i)]
            parts.append((1 - td - lo) * q + td * hold + lo * qdef[3 * i: 3 * i + 3])
        return ca.vertcat(*parts)

    def functions(self) -> list[ca.Function]:
        return [self.node_val, self.node_full, self.term_val, self.term_full, self.reset_val,
                self.reset_full, self.feet]
