"""HKD-MPC: the horizon cut from a Reference, warm-started by shifting, solved by DDP.

Node k of a solve requested at t covers [t + k dt, t + (k+1) dt); its contact flags are
the reference's at the node's middle, so a phase switch rounds to the nearest node
boundary. Node k > 0 whose flags differ from node k-1's starts a new phase (reset map);
legs that go swing -> stance there carry the touchdown equality on the arriving state.
The terminal state keeps the meaning of node N-1; a touchdown exactly at node N is
constrained on the terminal state.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from quadretarget.constants import GRAVITY
from quadretarget.errors import QuadretargetError
from quadretarget.hkd import HKDProblem, load_library
from quadretarget.hkd import layout as L
from quadretarget.mpc._horizon import fill_horizon, shift_warm_start
from quadretarget.mpc.forces import static_vertical_forces
from quadretarget.mpc.plan import Plan, measured_state
from quadretarget.mpc.settings import MPCSettings, load_mpc_settings
from quadretarget.reference import Reference
from quadretarget.robots import get_robot
from quadretarget.robots.inertia import articulated_inertia
from quadretarget.robots.kinematics import foot_positions
from quadretarget.robots.model import Robot
from quadretarget.solver import SolveResult, SolveStatus, feedback_gains, solve
from quadretarget.spatial import rot_zyx, wrap_to_pi

# warm-solve outcomes retried at once from the reference (the warm start was too far off)
_RETRY = (SolveStatus.REGULARIZATION_FAILED, SolveStatus.NONFINITE,
          SolveStatus.LINE_SEARCH_FAILED)


def _rigid_body_robot(robot: Robot, body_inertia: str) -> Robot:
    """``robot`` as the HKD model sees it: ``lumped_inertia`` is the model's body inertia."""
    if body_inertia == "composite":
        return robot
    return dataclasses.replace(robot, lumped_inertia=articulated_inertia(robot))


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
        s = self.settings
        self.N = s.nodes
        self.dt = s.dt
        self.model_robot = _rigid_body_robot(self.robot, s.body_inertia)
        self.problem = HKDProblem(load_library(self.model_robot), self.N, s.constraints.rules)
        self._prev: tuple[float, np.ndarray, SolveResult] | None = None
        self.last_result: SolveResult | None = None
        self._build_constant_weights()
        self.reference = reference
        self._warm_up_kernels()

    @property
    def reference(self) -> Reference:
        """The tracked reference (assigning another one takes effect at the next solve)."""
        return self._reference

    @reference.setter
    def reference(self, ref: Reference) -> None:
        self._reference = ref
        n = len(ref.time)
        # rows [eul, pos, omega, vel, joint (12), foot_rel (12)] for the horizon kernel
        self._table = np.ascontiguousarray(np.concatenate(
            [ref.eul, ref.pos, ref.omega, ref.vel, ref.joint, ref.foot_rel.reshape(n, 12)],
            axis=1), dtype=float)
        self._phase_end = np.ascontiguousarray(ref.schedule.end, dtype=float)
        self._phase_contacts = np.ascontiguousarray(ref.schedule.contacts, dtype=np.bool_)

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
        cs = self.settings.constraints
        self._bar0 = np.array([cs.friction_eps, cs.friction_delta, cs.clearance_eps,
                               cs.clearance_delta])
        self._weight = float(self.robot.total_mass * GRAVITY)
        # parameters that no solve changes
        prob = self.problem
        prob.par[:, L.P_WU] = self._wu
        prob.par[:, L.P_WS] = self._ws
        prob.par[:, L.P_GLOB] = (self.dt, cs.friction_mu)
        prob.rpar[:, L.R_QDEF] = self._qdef
        n1 = self.N + 1
        self._xbar = np.zeros((n1, L.NX))
        self._ubar = np.zeros((self.N, L.NU))
        self._up = np.zeros((n1, L.NU))
        self._K = np.zeros((self.N, L.NU, L.NX))

    def _warm_up_kernels(self) -> None:
        """Load the compiled numba kernels now (tens of ms from numba's cache the first time
        in a process) rather than inside the first warm replan."""
        n1 = self.N + 1
        cflags, _xr = self._fill_parameters(self._reference.time[0])
        z = np.zeros
        shift_warm_start(1, cflags.copy(), cflags, z((self.N, L.NU)),
                         z((self.N, L.NU, L.NX)), z((n1, L.NX)), z((n1, L.NU)),
                         self.problem.par.copy(), self.problem.rpar.copy(), self._bar0, 0.0,
                         0.0, z((n1, L.NX)), z((self.N, L.NU)), z((self.N, L.NU, L.NX)),
                         z((n1, L.NU)))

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
        """Fill the problem's par/rpar/jump for a solve at t; return flags (N+1,4), xr.

        Node k's flags c_k = contact at t_k + dt/2 (:meth:`_contacts`), the terminal keeps
        node N-1's; xr (N+1, 24) the reference states in those flags' meaning
        (:meth:`_reference_states`); force reference m g / n_stance up per stance leg;
        state weights by meaning; the terminal weights on node N; jumps where flags change.
        One numba call (:func:`quadretarget.mpc._horizon.fill_horizon`).
        """
        n1 = self.N + 1
        prob = self.problem
        cflags = np.empty((n1, 4), dtype=np.bool_)
        xr = np.empty((n1, L.NX))
        ref = self._reference
        fill_horizon(
            float(t), self.dt, float(ref.time[0]), float(ref.dt), self._table,
            self._phase_end, self._phase_contacts, self._wbody, self._wjoint, self._wfoot,
            self._term_body, self._term_joint, self._term_foot, self._weight, prob.par,
            prob.rpar, prob.jump, cflags, xr,
        )
        return cflags, xr

    def _reset_penalties(self, nodes: slice) -> None:
        cs = self.settings.constraints
        self.problem.par[nodes, L.P_BAR] = (cs.friction_eps, cs.friction_delta,
                                            cs.clearance_eps, cs.clearance_delta)
        self.problem.rpar[nodes, L.R_SIGMA] = cs.touchdown_sigma
        self.problem.rpar[nodes, L.R_LAM] = cs.touchdown_lambda

    # -- warm start --------------------------------------------------------------------------
    def _warm_start(self, t: float, cflags: np.ndarray, ur: np.ndarray):
        """(xbar, ubar, K, up, cold): the previous solution shifted to t, or a cold start.

        Node k takes the previous node k+shift's control and gain where both have the same
        contact flags, else the reference ``ur`` open loop; the touchdown sigma travels
        with its node, the other penalty parameters restart from the preset
        (:func:`quadretarget.mpc._horizon.shift_warm_start`).
        """
        N = self.N
        prev = self._prev
        shift = None if prev is None else int(round((t - prev[0]) / self.dt))
        if prev is None or shift < 0 or shift >= N:
            self._reset_penalties(slice(None))
            return np.zeros((N + 1, L.NX)), ur[:N].copy(), None, None, True
        _t0, pflags, res = prev
        cs = self.settings.constraints
        xbar, ubar, K, up = self._xbar, self._ubar, self._K, self._up  # read by solve only
        prob = self.problem
        shift_warm_start(shift, pflags, cflags, res.us, res.K, res.xs_plus, ur, prob.par,
                         prob.rpar, self._bar0, float(cs.touchdown_sigma),
                         float(cs.touchdown_lambda), xbar, ubar, K, up)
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
        self._set_force_reference(x0, xr)
        prob = self.problem
        ur = prob.par[:, L.P_UR].copy()
        xbar, ubar, K, up, cold = self._warm_start(t, cflags, ur)
        prob.par[:, L.P_UP] = ur if up is None else up
        s = self.settings
        if cold:
            xbar, K = self._cold_guess(t, cflags, xr, ubar)
        res = solve(prob, x0, xbar, ubar, K, s.first_solver if cold else s.solver)
        if not cold and res.status in _RETRY:
            res = self._retry_from_reference(t, x0, cflags, xr, ur, res)
        if res.status is SolveStatus.NONFINITE:
            self._prev = None
        else:
            self._prev = (t, cflags.copy(), res)
        if not res.status.usable:
            # the touchdown sigmas that travel with their nodes may have made this solve
            # fail: the next one starts from the preset's penalties everywhere
            self._reset_penalties(slice(None))
        self.last_result = res
        ms = 1e3 * (time.perf_counter() - t0)
        return self._plan(t, res, cflags, ms)

    def _retry_from_reference(self, t, x0, cflags, xr, ur, failed: SolveResult) -> SolveResult:
        """A warm solve that failed (typically: after a large state jump the shifted
        feedback rolled out to a diverging trajectory, so the line search found no step,
        Q_uu could not be regularized, or the roll-out overflowed): solve again at once
        with the run-time budget from the cold guess (the reference tracked by LQR gains),
        preset penalties and the reference as smoothness target. The retry is kept if it
        is usable or the warm solve was non-finite; else the warm solve's result."""
        N = self.N
        prob = self.problem
        self._reset_penalties(slice(None))
        prob.par[:, L.P_UP] = ur
        ubar = ur[:N].copy()
        xbar, K = self._cold_guess(t, cflags, xr, ubar)
        res = solve(prob, x0, xbar, ubar, K, self.settings.solver)
        if res.status.usable or failed.status is SolveStatus.NONFINITE:
            return res
        return failed

    def _set_force_reference(self, x0: np.ndarray, xr: np.ndarray) -> None:
        """Vertical force reference: the static split (:mod:`.forces`) over the footholds.

        Feet standing now keep their measured footholds while their stance lasts; later
        stances use the reference's footholds.
        """
        par = self.problem.par
        c = par[:, L.P_C] > 0.5
        mass = self.robot.total_mass
        # rows with fewer than 3 stance feet get the equal split: computed here as
        # static_vertical_forces does (same operations, same numbers), skipping its KKT
        # solves, which only the rows with 3-4 stance feet need
        cf = c.astype(float)
        n = cf.sum(axis=1)
        weight = mass * GRAVITY
        equal = cf * (weight / np.maximum(n, 1.0))[:, None]
        total = equal.sum(axis=1)
        fz = equal * np.where(total > 0, weight / np.where(total > 0, total, 1.0), 0.0)[:, None]
        many = n >= 3
        if many.any():
            feet = xr[:, 12:].reshape(-1, 4, 3).copy()
            for leg in np.flatnonzero(c[0]):
                holding = np.cumprod(c[:, leg]).astype(bool)
                feet[holding, leg] = x0[L.leg(leg)]
            fz[many] = static_vertical_forces((feet - xr[:, None, 3:6])[many], c[many], mass)
        par[:, L.P_UR.start + 2 : L.P_UR.start + 12 : 3] = fz

    def _plan(self, t: float, res: SolveResult, cflags: np.ndarray, ms: float) -> Plan:
        N = self.N
        cN = cflags[:N]
        forces = res.us[:, :12].reshape(N, 4, 3) * cN[:, :, None]
        footholds = self._footholds(res, cflags)
        return Plan(
            t0=float(t), dt=self.dt, states=res.xs_plus.copy(), forces=forces,
            contacts=cN.copy(), footholds=footholds, status=res.status.value, solve_ms=ms,
            schedule=self._reference.schedule,
        )

    def _feet_from_joints(self, x: np.ndarray) -> np.ndarray:
        R = rot_zyx(x[0:3])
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
