"""HKD-MPC: the horizon cut from a Reference, warm-started by shifting, solved by DDP.

Node k of a solve requested at t covers [t + k dt, t + (k+1) dt); its contact flags are
the reference's at the node's middle, so a phase switch rounds to the nearest node
boundary. Node k > 0 whose flags differ from node k-1's starts a new phase (reset map);
legs that go swing -> stance there carry the touchdown equality on the arriving state.
The terminal state keeps the meaning of node N-1; a touchdown exactly at node N is
constrained on the terminal state.
"""

from __future__ import annotations

import time

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.hkd import HKDProblem, load_library
from quadretarget.hkd import layout as L
from quadretarget.hkd.frames import rotation_matrix, wrap_to_pi
from quadretarget.mpc.plan import Plan, measured_state
from quadretarget.mpc.settings import MPCSettings, load_mpc_settings
from quadretarget.reference import Reference
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_positions
from quadretarget.robots.model import Robot
from quadretarget.solver import SolveResult, SolveStatus, feedback_gains, solve

GRAVITY = 9.81


class HKDMPC:
    """Receding-horizon controller for ``robot`` along ``reference``.

    robot: a :class:`Robot` or registry name; reference: the :class:`Reference` to track;
    settings: :class:`MPCSettings`, a preset name or YAML path (default ``mpc_default``).
    """

    def __init__(
        self, robot: Robot | str, reference: Reference,
        settings: MPCSettings | str | None = None,
    ) -> None:
        self.robot = get_robot(robot) if isinstance(robot, str) else robot
        if isinstance(settings, MPCSettings):
            self.settings = settings
        else:
            self.settings = load_mpc_settings(settings or "mpc_default")
        self.reference = reference
        s = self.settings
        self.N = s.nodes
        self.dt = s.dt
        self.problem = HKDProblem(load_library(self.robot), self.N, s.constraints.rules)
        self._prev: tuple[float, np.ndarray, SolveResult] | None = None
        self.last_result: SolveResult | None = None
        self._build_constant_weights()

    # -- public helpers ----------------------------------------------------------------------
    def contact_at(self, t: float) -> np.ndarray:
        """(4,) bool stance flags the MPC assumes for node 0 of a solve requested at t."""
        return np.asarray(self.reference.contact_at(t + 0.5 * self.dt), dtype=bool)

    def measured_state(self, t, com_pos, eul, omega_body, vel_world, q, feet_world=None):
        """:func:`measured_state` with the contact flags of node 0 at time t."""
        return measured_state(self.robot, com_pos, eul, omega_body, vel_world, q, feet_world,
                              self.contact_at(t))

    def reset(self) -> None:
        """Forget the previous solution (the next solve is a cold, long one)."""
        self._prev = None

    # -- set-up ------------------------------------------------------------------------------
    def _build_constant_weights(self) -> None:
        w, tm = self.settings.weights, self.settings.terminal
        self._wbody = np.concatenate([w.eul, w.pos, w.omega, w.vel]).astype(float)
        self._wjoint = np.asarray(w.swing_joint, float)
        self._wfoot = np.asarray(w.foot, float)
        self._wu = np.concatenate([np.full(12, w.force), np.full(12, w.joint_velocity)])
        self._ws = np.concatenate([np.full(12, w.smooth_force),
                                   np.full(12, w.smooth_joint_velocity)])
        self._term_body = tm.scale * np.asarray(tm.body_scale, float) * self._wbody
        self._term_joint = tm.scale * tm.joint_scale * self._wjoint
        self._term_foot = tm.foot_scale * self._wfoot
        self._qdef = np.tile(np.asarray(self.settings.q_default, float), 4)

    def _contacts(self, t: float) -> np.ndarray:
        """(N+1, 4) flags c_k = contact at t_k + dt/2."""
        tk = t + self.dt * (np.arange(self.N + 1) + 0.5)
        return np.asarray(self.reference.contact_at(tk), dtype=bool)

    def _reference_states(self, t: float, c: np.ndarray) -> np.ndarray:
        """(N+1, 24) reference states in the meaning of the flags c (N+1, 4)."""
        tk = t + self.dt * np.arange(self.N + 1)
        r = self.reference.interp(tk)
        feet = r["pos"][:, None, :] + r["foot_rel"]
        qd = np.where(c[:, :, None], feet, r["joint"].reshape(-1, 4, 3)).reshape(-1, 12)
        return np.concatenate([r["eul"], r["pos"], r["omega"], r["vel"], qd], axis=1)

    def _fill_parameters(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Fill the problem's par/rpar/jump for a solve at t; return flags (N+1,4), xr."""
        N, prob, cs = self.N, self.problem, self.settings.constraints
        cflags = self._contacts(t)
        cmean = cflags.copy()
        cmean[N] = cflags[N - 1]  # terminal state keeps node N-1's meaning
        c = cmean.astype(float)
        xr = self._reference_states(t, cmean)
        par = prob.par
        par[:, L.P_C] = c
        par[:, L.P_XR] = xr
        nst = np.maximum(c.sum(axis=1), 1.0)
        ur = np.zeros((N + 1, L.NU))
        ur[:, 2:12:3] = c * (self.robot.total_mass * GRAVITY / nst)[:, None]
        par[:, L.P_UR] = ur
        legw = np.where(cmean[:, :, None], self._wfoot, self._wjoint).reshape(-1, 12)
        par[:, L.P_WX] = np.concatenate([np.tile(self._wbody, (N + 1, 1)), legw], axis=1)
        legt = np.where(cmean[N][:, None], self._term_foot, self._term_joint).ravel()
        par[N, L.P_WX] = np.concatenate([self._term_body, legt])
        par[:, L.P_WU] = self._wu
        par[:, L.P_WS] = self._ws
        par[:, L.P_GLOB] = (self.dt, cs.friction_mu)
        jump = np.zeros(N + 1, np.int8)
        jump[1:N] = np.any(cflags[1:N] != cflags[0:N - 1], axis=1)
        prob.jump[:] = jump
        rp = prob.rpar
        rp[:, L.R_CPREV] = np.vstack([cflags[:1], cflags[:-1]]).astype(float)
        rp[:, L.R_CNEXT] = cflags.astype(float)
        rp[:, L.R_QDEF] = self._qdef
        return cflags, xr

    def _reset_penalties(self, nodes: slice) -> None:
        cs = self.settings.constraints
        self.problem.par[nodes, L.P_BAR] = (cs.friction_eps, cs.friction_delta,
                                            cs.clearance_eps, cs.clearance_delta)
        self.problem.rpar[nodes, L.R_SIGMA] = cs.touchdown_sigma
        self.problem.rpar[nodes, L.R_LAM] = cs.touchdown_lambda

    # -- warm start --------------------------------------------------------------------------
    def _warm_start(self, t: float, cflags: np.ndarray, ur: np.ndarray):
        N = self.N
        xbar = np.zeros((N + 1, L.NX))
        ubar = ur[:N].copy()
        K = np.zeros((N, L.NU, L.NX))
        prev = self._prev
        shift = None if prev is None else int(round((t - prev[0]) / self.dt))
        if prev is None or shift < 0 or shift >= N:
            self._reset_penalties(slice(None))
            return xbar, ubar, K, None, True
        _t0, pflags, res = prev
        keep = N - shift
        same = np.all(pflags[shift:shift + keep] == cflags[:keep], axis=1)
        idx = np.flatnonzero(same)
        ubar[idx] = res.us[idx + shift]
        K[idx] = res.K[idx + shift]
        xbar[:keep] = res.xs_plus[shift:shift + keep]
        # penalty parameters travel with their nodes
        prob = self.problem
        prob.par[:keep, L.P_BAR] = prob.par[shift:shift + keep, L.P_BAR].copy()
        prob.rpar[:keep + 1, L.R_SIGMA] = prob.rpar[shift:shift + keep + 1, L.R_SIGMA].copy()
        prob.rpar[:keep + 1, L.R_LAM] = prob.rpar[shift:shift + keep + 1, L.R_LAM].copy()
        self._reset_penalties(slice(keep, None))
        up = ur.copy()
        up[:keep] = res.us[shift:shift + keep]
        return xbar, ubar, K, up, False

    def _cold_guess(self, t: float, cflags: np.ndarray, xr: np.ndarray, ubar: np.ndarray):
        """Reference states (N+1, 24) and LQR gains along the reference for a cold solve.

        Rolling the reference forces out open loop lets the body tumble within a long
        horizon (a trot on two diagonal feet is unstable: at 84 nodes the first roll-out
        reached tens of radians and single shooting could not recover), so the first
        roll-out tracks the reference with gains from the model linearized along it.
        Gains None (non-finite or indefinite linearization): open loop.
        """
        cmean = cflags.copy()
        cmean[self.N] = cflags[self.N - 1]
        xminus = self._reference_states(t, np.vstack([cmean[:1], cmean[:-1]]))
        K = feedback_gains(self.problem, xminus, xr, ubar, self.settings.first_solver)
        return xr, K

    # -- solve -------------------------------------------------------------------------------
    def solve(self, t: float, x_measured: np.ndarray) -> Plan:
        """Plan from the measured HKD state (24,) at time t (see :meth:`measured_state`)."""
        t0 = time.perf_counter()
        x0 = np.array(x_measured, dtype=float).reshape(-1)
        if x0.shape != (L.NX,) or not np.all(np.isfinite(x0)):
            raise QuadretargetError(f"measured state must be 24 finite numbers, got {x0.shape}")
        cflags, xr = self._fill_parameters(t)
        x0[0] = xr[0, 0] + wrap_to_pi(x0[0] - xr[0, 0])  # yaw onto the reference's branch
        prob = self.problem
        ur = prob.par[:, L.P_UR].copy()
        xbar, ubar, K, up, cold = self._warm_start(t, cflags, ur)
        prob.par[:, L.P_UP] = ur if up is None else up
        s = self.settings
        if cold:
            xbar, K = self._cold_guess(t, cflags, xr, ubar)
        res = solve(prob, x0, xbar, ubar, K, s.first_solver if cold else s.solver)
        if res.status is SolveStatus.NONFINITE:
            self._prev = None
        else:
            self._prev = (t, cflags.copy(), res)
        self.last_result = res
        ms = 1e3 * (time.perf_counter() - t0)
        return self._plan(t, res, cflags, ms)

    def _plan(self, t: float, res: SolveResult, cflags: np.ndarray, ms: float) -> Plan:
        N = self.N
        cN = cflags[:N]
        forces = res.us[:, :12].reshape(N, 4, 3) * cN[:, :, None]
        footholds = self._footholds(res, cflags)
        return Plan(
            t0=float(t), dt=self.dt, states=res.xs_plus.copy(), forces=forces,
            contacts=cN.copy(), footholds=footholds, status=res.status.value, solve_ms=ms,
        )

    def _feet_from_joints(self, x: np.ndarray) -> np.ndarray:
        R = rotation_matrix(x[0:3])
        q = x[12:24]
        return x[3:6] + (foot_positions(self.robot, q) - self.robot.com_offset) @ R.T

    def _footholds(self, res: SolveResult, cflags: np.ndarray) -> np.ndarray:
        N, rad = self.N, self.robot.foot_radius
        out = np.zeros((4, 3))
        feet_N = None
        for leg in range(4):
            s = L.leg(leg)
            td = np.flatnonzero(~cflags[:N, leg] & cflags[1:, leg]) + 1
            if len(td) and td[0] < N:
                out[leg] = res.xs_plus[td[0], s]
                continue
            if cflags[:N, leg].all():
                out[leg] = res.xs_plus[0, s]
                continue
            if feet_N is None:
                feet_N = self._feet_from_joints(res.xs[N])
            if cflags[N - 1, leg]:
                out[leg] = res.xs[N, s]
            else:
                out[leg] = feet_N[leg]
            out[leg, 2] = rad
        return np.nan_to_num(out)
