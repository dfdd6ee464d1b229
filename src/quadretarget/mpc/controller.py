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
from quadretarget.control.legkin import LegKinematics
from quadretarget.core.state import (
    BODY,
    EUL,
    EUL_0,
    FORCES,
    LEGS,
    NU,
    NX,
    PITCH,
    POS,
    ROLL,
    VEL,
    YAW,
    leg,
    leg_coordinates,
    pack,
    pack_body,
)
from quadretarget.errors import QuadretargetError
from quadretarget.hkd import HKDModel, HKDProblem, load_library
from quadretarget.mpc._horizon import (
    PEN_COLS,
    PEN_LAMBDA,
    PEN_SIGMA,
    W_BODY0,
    W_COLS,
    W_FOOT0,
    W_JOINT0,
    fill_horizon,
    fill_leg_gap,
    plan_footholds,
    plan_forces_gains,
    shift_warm_start,
)
from quadretarget.mpc.forces import (
    acceleration_forces,
    equal_vertical_forces,
    static_vertical_forces,
)
from quadretarget.mpc.plan import Plan, measured_state
from quadretarget.mpc.settings import MPCSettings, load_mpc_settings
from quadretarget.reference import Reference
from quadretarget.robots import get_robot
from quadretarget.robots.inertia import articulated_inertia
from quadretarget.robots.kinematics import centred_footprint
from quadretarget.robots.model import Robot
from quadretarget.solver import DDPData, SolveResult, SolveStatus, feedback_gains, solve
from quadretarget.spatial import rot_zyx, wrap_to_pi

# warm-solve outcomes retried at once from the reference (the warm start was too far off)
_RETRY = (SolveStatus.REGULARIZATION_FAILED, SolveStatus.NONFINITE,
          SolveStatus.LINE_SEARCH_FAILED)


def _rigid_body_robot(robot: Robot, body_inertia: str) -> Robot:
    """``robot`` as the HKD model sees it: ``lumped_inertia`` is the model's body inertia."""
    if body_inertia == "composite":
        return robot
    return dataclasses.replace(robot, lumped_inertia=articulated_inertia(robot))


def leg_gaps(robot: Robot, ratio: float) -> tuple[float, float]:
    """m: the smallest lateral gap of the front legs (FR, FL) and of the hind legs (HR,
    HL), ``ratio`` times their nominal lateral foot spacing (the centred footprint)."""
    feet = centred_footprint(robot)
    return (float(ratio * (feet[1, 1] - feet[0, 1])), float(ratio * (feet[3, 1] - feet[2, 1])))


def _frozen(a) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class MPCModel:
    """What no replan changes (Crocoddyl's model): the robot, the settings, the HKD model
    and the constant weights, packed for the kernels (arrays read-only).

    weights (2, W_COLS): running / terminal node rows [body (12), swinging leg's joints
    (3), standing leg's foot (3)] (:mod:`quadretarget.mpc._horizon`); wu, ws (24,) control
    and smoothness weights; q_default (12,) swing joints after lift-off for all legs;
    penalties (PEN_COLS,) the preset's initial barrier (eps/delta friction, eps/delta
    clearance, eps/delta legs' gap), touchdown sigma and lambda; weight = m g, N;
    leg_gap (4,): the smallest lateral gap of the front and the hind legs, m
    (:func:`leg_gaps`), the relief's slope and rounding length, m (read by the model with
    the legs' distance constraint only).
    """

    robot: Robot
    settings: MPCSettings
    model_robot: Robot
    hkd: HKDModel
    weights: np.ndarray
    wu: np.ndarray
    ws: np.ndarray
    q_default: np.ndarray
    penalties: np.ndarray
    weight: float
    leg_gap: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def build(cls, robot: Robot, settings: MPCSettings) -> MPCModel:
        """The model of ``robot`` with ``settings`` scaled to it (:meth:`MPCSettings.sized`)."""
        s = settings.sized(robot)
        model_robot = _rigid_body_robot(robot, s.body_inertia)
        w, tm = s.weights, s.terminal
        wbody = pack_body(w.eul, w.pos, w.omega, w.vel)
        wjoint = np.asarray(w.swing_joint, float)
        wfoot = np.asarray(w.foot, float)
        weights = np.zeros((2, W_COLS))
        weights[0, W_BODY0:W_JOINT0] = wbody
        weights[0, W_JOINT0:W_FOOT0] = wjoint
        weights[0, W_FOOT0:W_COLS] = wfoot
        weights[1, W_BODY0:W_JOINT0] = tm.scale * np.asarray(tm.body_scale, float) * wbody
        weights[1, W_JOINT0:W_FOOT0] = tm.scale * tm.joint_scale * wjoint
        weights[1, W_FOOT0:W_COLS] = tm.foot_scale * wfoot
        cs = s.constraints
        pen = np.zeros(PEN_COLS)
        pen[:PEN_SIGMA] = (cs.friction_eps, cs.friction_delta, cs.clearance_eps,
                           cs.clearance_delta, cs.leg_gap.eps, cs.leg_gap.delta)
        pen[PEN_SIGMA] = float(cs.touchdown_sigma)
        pen[PEN_LAMBDA] = float(cs.touchdown_lambda)
        return cls(
            robot=robot, settings=s, model_robot=model_robot,
            hkd=HKDModel(load_library(model_robot, leg_gap=cs.leg_gap.enabled), s.nodes,
                         cs.rules),
            weights=_frozen(weights),
            wu=_frozen(np.concatenate([np.full(12, w.force), np.full(12, w.joint_velocity)])),
            ws=_frozen(np.concatenate([np.full(12, w.smooth_force),
                                       np.full(12, w.smooth_joint_velocity)])),
            q_default=_frozen(np.resize(np.asarray(s.q_default, float), 12)),  # 3: every leg
            penalties=_frozen(pen), weight=float(robot.total_mass * GRAVITY),
            leg_gap=(*leg_gaps(robot, cs.leg_gap.ratio), cs.leg_gap.slope, cs.leg_gap.soft),
        )

    @property
    def N(self) -> int:
        return self.settings.nodes

    @property
    def dt(self) -> float:
        return self.settings.dt

    def create_data(self) -> MPCData:
        return MPCData(self)


class MPCData:
    """What replans change (Crocoddyl's data): the HKD problem's data (bound to the model
    in ``problem``), the solver's buffers, the warm-start buffers (xbar (N+1, nx), ubar
    (N, nu), K (N, nu, nx), up (N+1, nu)), the previous solution ``prev`` = (t, flags
    (N+1, 4), result) and the last result."""

    def __init__(self, model: MPCModel) -> None:
        n = model.N
        self.problem = HKDProblem(model.hkd)
        self.ddp = DDPData.for_problem(self.problem)
        self.problem.data.set_constants(model.wu, model.ws, model.dt,
                                        model.settings.constraints.friction_mu,
                                        model.q_default, model.leg_gap)
        self.xbar = np.zeros((n + 1, NX))
        self.ubar = np.zeros((n, NU))
        self.up = np.zeros((n + 1, NU))
        self.K = np.zeros((n, NU, NX))
        self.prev: tuple[float, np.ndarray, SolveResult] | None = None
        self.last_result: SolveResult | None = None
        # m/s, (forward, left) in each node's reference heading: added to the reference
        # velocity the horizon tracks (set_velocity_bias)
        self.velocity_bias = np.zeros(2)
        # rad, (pitch, roll): added to every node's reference attitude (set_attitude_bias)
        self.attitude_bias = np.zeros(2)
        # (4, 3) world m, the measured feet (set_measured_feet; None: not told)
        self.measured_feet: np.ndarray | None = None


class HKDMPC:
    """Receding-horizon controller for ``robot`` along ``reference``.

    robot: a :class:`Robot` or registry name; reference: the :class:`Reference` to track;
    settings: :class:`MPCSettings`, a preset name or YAML path (default ``mpc_default``).
    Holds an immutable :class:`MPCModel` (``model``) and its :class:`MPCData` (``data``).
    """

    def __init__(
        self, robot: Robot | str, reference: Reference,
        settings: MPCSettings | str | None = None,
    ) -> None:
        robot = get_robot(robot) if isinstance(robot, str) else robot
        if not isinstance(settings, MPCSettings):
            settings = load_mpc_settings(settings or "mpc_default")
        self.model = MPCModel.build(robot, settings)
        self.data = self.model.create_data()
        self._legkin = LegKinematics(robot)  # the feet of a plan's end state (numba FK)
        self.reference = reference
        self._warm_up_kernels()

    # -- the model's and the data's parts, by their old names ---------------------------------
    @property
    def robot(self) -> Robot:
        return self.model.robot

    @property
    def settings(self) -> MPCSettings:
        return self.model.settings

    @property
    def model_robot(self) -> Robot:
        return self.model.model_robot

    @property
    def N(self) -> int:
        return self.model.N

    @property
    def dt(self) -> float:
        return self.model.dt

    @property
    def problem(self) -> HKDProblem:
        return self.data.problem

    @property
    def last_result(self) -> SolveResult | None:
        return self.data.last_result

    @property
    def reference(self) -> Reference:
        """The tracked reference (assigning another one takes effect at the next solve)."""
        return self._reference

    @reference.setter
    def reference(self, ref: Reference) -> None:
        self._reference = ref
        # the table of the horizon kernel (core.reftable), shared with the reference
        self._ref_args = ref.table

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
        self.data.prev = None

    def node_contacts(self, t: float) -> np.ndarray:
        """(N+1, 4) bool flags of the nodes of a solve at t: c_k = contact at t_k + dt/2."""
        tk = t + self.dt * (np.arange(self.N + 1) + 0.5)
        return np.asarray(self.reference.contact_at(tk), dtype=bool)

    def reference_states(self, t: float, flags: np.ndarray | None = None) -> np.ndarray:
        """(N+1, 24) reference states at the node times t_k = t + k dt, legs in the meaning
        of ``flags`` (N+1, 4) (default :meth:`node_contacts`: row 0 is then the reference
        state a solve at t starts from)."""
        c = self.node_contacts(t) if flags is None else flags
        tk = t + self.dt * np.arange(self.N + 1)
        r = self.reference.interp(tk)
        feet = r["pos"][:, None, :] + r["foot_rel"]
        legs = leg_coordinates(c, feet, r["joint"])
        return pack(r["eul"], r["pos"], r["omega"], r["vel"], legs)

    # -- set-up ------------------------------------------------------------------------------
    def _warm_up_kernels(self) -> None:
        """Load the compiled numba kernels now (tens of ms from numba's cache the first time
        in a process) rather than inside the first warm replan."""
        n1 = self.N + 1
        cflags, _xr = self._fill_parameters(self._reference.time[0])
        z = np.zeros
        hkd = self.problem.data
        shift_warm_start(1, cflags.copy(), cflags,
                         (z((self.N, NU)), z((self.N, NU, NX)), z((n1, NX))), z((n1, NU)),
                         self.model.penalties, (hkd.par.copy(), hkd.rpar.copy()),
                         (z((n1, NX)), z((self.N, NU)), z((self.N, NU, NX)), z((n1, NU))))
        self._legkin.fk_jac(z(12))
        plan_footholds(cflags, z((n1, NX)), z((n1, NX)), 0.0, z((4, 3)), z(4, dtype=np.bool_))
        plan_forces_gains(z((self.N, NU)), z((self.N, NU, NX)), cflags[:self.N],
                          z((self.N, 4, 3)), z((self.N, 12, 12)))
        acceleration_forces(z((n1, 3)), self.dt, cflags, 1.0)
        equal_vertical_forces(cflags, 1.0)
        if self.model.hkd.library.leg_gap:
            _t0, _dt, _table, end, pcontacts = self._ref_args
            fill_leg_gap(float(self._reference.time[0]), self.dt, end, pcontacts, cflags,
                         z(NX), z((4, 3)), z((n1, NX)), 0.5, hkd.par.copy())

    def _fill_parameters(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Set the nodes' reference (flags, states, force reference, state weights) and
        the reset nodes for a solve at t; return flags (N+1,4), xr.

        Node k's flags c_k = contact at t_k + dt/2 (:meth:`node_contacts`), the terminal
        keeps node N-1's; xr (N+1, 24) the reference states in those flags' meaning
        (:meth:`reference_states`); force reference m g / n_stance up per stance leg;
        state weights by meaning; the terminal weights on node N; jumps where flags change.
        One numba call (:func:`quadretarget.mpc._horizon.fill_horizon`).
        """
        n1 = self.N + 1
        hkd = self.problem.data
        cflags = np.empty((n1, 4), dtype=np.bool_)
        xr = np.empty((n1, NX))
        fill_horizon(float(t), self.dt, self._ref_args, self.model.weights, self.model.weight,
                     (hkd.par, hkd.rpar, hkd.jump, cflags, xr))
        b = self.data.velocity_bias
        if b.any():
            yaw = xr[:, EUL_0 + YAW]
            dv = np.zeros((n1, 3))
            dv[:, 0] = np.cos(yaw) * b[0] - np.sin(yaw) * b[1]
            dv[:, 1] = np.sin(yaw) * b[0] + np.cos(yaw) * b[1]
            xr[:, VEL] += dv
            hkd.shift_reference_velocity(dv)
        a = self.data.attitude_bias
        if a.any():
            xr[:, EUL_0 + PITCH] += a[0]
            xr[:, EUL_0 + ROLL] += a[1]
            hkd.shift_reference_attitude(a)
        return cflags, xr

    def _set_leg_gap_nodes(self, t: float, x0: np.ndarray, cflags: np.ndarray,
                           xr: np.ndarray) -> None:
        """The landing and lifting legs of the legs' distance constraint
        (:func:`quadretarget.mpc._horizon.fill_leg_gap`), the lifting ones from the feet of
        :meth:`set_measured_feet` (else the model's own: ``x0``'s footholds and forward
        kinematics)."""
        feet = self.data.measured_feet
        if feet is None:
            feet = np.where(cflags[0][:, None], x0[LEGS].reshape(4, 3),
                            self._feet_from_joints(x0))
        _t0, _dt, _table, end, pcontacts = self._ref_args
        fill_leg_gap(float(t), self.dt, end, pcontacts, cflags, x0, feet, xr,
                     self.settings.constraints.leg_gap.lifting, self.problem.data.par)

    def set_measured_feet(self, feet: np.ndarray | None) -> None:
        """The measured feet (4, 3) world m for the next solves (None: none): where the
        legs' distance constraint counts a leg that lifted off before the solve's time."""
        if feet is None:
            self.data.measured_feet = None
            return
        f = np.array(feet, dtype=float).reshape(4, 3)
        if not np.all(np.isfinite(f)):
            raise QuadretargetError("measured feet must be finite")
        self.data.measured_feet = f

    def set_velocity_bias(self, bias: np.ndarray) -> None:
        """Track the reference velocity plus ``bias`` (2,) m/s, (forward, left) in the
        reference's heading at every node, from the next solve on (the runner's integral
        action on the velocity error)."""
        b = np.asarray(bias, dtype=float).reshape(2)
        if not np.all(np.isfinite(b)):
            raise QuadretargetError("velocity bias must be finite")
        self.data.velocity_bias = b

    def set_attitude_bias(self, bias: np.ndarray) -> None:
        """Track the reference pitch and roll plus ``bias`` (2,) rad (pitch, roll) at every
        node, from the next solve on (the runner's integral action on attitude)."""
        b = np.asarray(bias, dtype=float).reshape(2)
        if not np.all(np.isfinite(b)):
            raise QuadretargetError("attitude bias must be finite")
        self.data.attitude_bias = b

    def _reset_penalties(self, nodes: slice) -> None:
        pen = self.model.penalties
        self.problem.data.reset_penalties(nodes, pen[:PEN_SIGMA], pen[PEN_SIGMA],
                                          pen[PEN_LAMBDA])

    # -- warm start ----------------------------------------------------------------------
    def _warm_start(self, t: float, cflags: np.ndarray, ur: np.ndarray):
        """(xbar, ubar, K, up, cold): the previous solution shifted to t, or a cold start
        (then the penalties restart from the preset everywhere)."""
        N = self.N
        prev = self.data.prev
        shift = None if prev is None else int(round((t - prev[0]) / self.dt))
        if shift is None or shift < 0 or shift >= N:
            self._reset_penalties(slice(None))
            return np.zeros((N + 1, NX)), ur[:N].copy(), None, None, True
        xbar, ubar, K, up = self._shift_horizon(shift, cflags, ur)
        return xbar, ubar, K, up, False

    def _shift_horizon(self, shift: int, cflags: np.ndarray, ur: np.ndarray):
        """Move the horizon ``shift`` nodes on (0 <= shift < N, flags ``cflags`` of the new
        one): the one place the horizon shifts. Returns the warm start (xbar, ubar, K, up),
        the data's buffers (read by the solve only).

        Node k takes the previous node k+shift's control and gain where both have the same
        contact flags, else the reference ``ur`` open loop; the touchdown sigma travels
        with its node, the other penalty parameters restart from the preset
        (:func:`quadretarget.mpc._horizon.shift_warm_start`).
        """
        assert self.data.prev is not None
        _t0, pflags, res = self.data.prev
        d = self.data
        hkd = self.problem.data
        shift_warm_start(shift, pflags, cflags, (res.us, res.K, res.xs_plus), ur,
                         self.model.penalties, (hkd.par, hkd.rpar), (d.xbar, d.ubar, d.K, d.up))
        return d.xbar, d.ubar, d.K, d.up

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
        xminus = self.reference_states(t, np.vstack([cmean[:1], cmean[:-1]]))
        K = feedback_gains(self.problem, self.data.ddp, xminus, xr, ubar,
                           self.settings.first_solver)
        return xr, K

    # -- solve -------------------------------------------------------------------------------
    def solve(self, t: float, x_measured: np.ndarray) -> Plan:
        """Plan from the measured HKD state (24,) at time t (see :meth:`measured_state`)."""
        t0 = time.perf_counter()
        x0 = np.array(x_measured, dtype=float).reshape(-1)
        if x0.shape != (NX,):
            raise QuadretargetError(f"measured state must be 24 numbers, got {x0.shape}")
        cflags, xr = self._fill_parameters(t)
        if not np.all(np.isfinite(x0)):  # a failed measurement: a flagged plan, no solve
            return self._plan(t, self._rejected(xr), cflags, 1e3 * (time.perf_counter() - t0))
        x0[0] = xr[0, 0] + wrap_to_pi(x0[0] - xr[0, 0])  # yaw onto the reference's branch
        if self.model.hkd.library.leg_gap:
            self._set_leg_gap_nodes(t, x0, cflags, xr)
        self._set_force_reference(x0, xr)
        prob = self.problem
        ur = prob.data.reference_controls()
        xbar, ubar, K, up, cold = self._warm_start(t, cflags, ur)
        prob.data.set_previous_controls(ur if up is None else up)
        s = self.settings
        if cold:
            xbar, K = self._cold_guess(t, cflags, xr, ubar)
        res = solve(prob, self.data.ddp, x0, xbar, ubar, K,
                    settings=s.first_solver if cold else s.solver)
        if not cold and res.status in _RETRY:
            res = self._retry_from_reference(t, x0, cflags, xr, ur, res)
        if res.status is SolveStatus.NONFINITE:
            self.data.prev = None
        else:
            self.data.prev = (t, cflags.copy(), res)
        if not res.status.usable:
            # the touchdown sigmas that travel with their nodes may have made this solve
            # fail: the next one starts from the preset's penalties everywhere
            self._reset_penalties(slice(None))
        self.data.last_result = res
        ms = 1e3 * (time.perf_counter() - t0)
        return self._plan(t, res, cflags, ms)

    def _rejected(self, xr: np.ndarray) -> SolveResult:
        """The result for a measured state with NaN or inf: status NONFINITE (the closed
        loop keeps its previous plan), the reference states and controls in place of a
        solution (finite, so nothing downstream breaks on them), the warm start kept."""
        N = self.N
        ur = self.problem.data.reference_controls()[:N].copy()
        nx, nu = xr.shape[1], ur.shape[1]
        return SolveResult(status=SolveStatus.NONFINITE, xs=xr.copy(), xs_plus=xr.copy(), us=ur,
                           K=np.zeros((N, nu, nx)), kff=np.zeros((N, nu)), cost=float("inf"),
                           iterations=0, outer=0, dv=0.0)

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
        prob.data.set_previous_controls(ur)
        ubar = ur[:N].copy()
        xbar, K = self._cold_guess(t, cflags, xr, ubar)
        res = solve(prob, self.data.ddp, x0, xbar, ubar, K, settings=self.settings.solver)
        if res.status.usable or failed.status is SolveStatus.NONFINITE:
            return res
        return failed

    def _set_force_reference(self, x0: np.ndarray, xr: np.ndarray) -> None:
        """Force reference (:mod:`.forces`): vertically the static split over the
        footholds; horizontally the reference's acceleration (``force_reference:
        accelerating``) or zero (``static``).

        Feet standing now keep their measured footholds while their stance lasts; later
        stances use the reference's footholds.
        """
        hkd = self.problem.data
        c = hkd.stance_flags()
        mass = self.robot.total_mass
        # rows with fewer than 3 stance feet get the equal split (the numbers
        # static_vertical_forces gives them, without its KKT solves, which only the rows
        # with 3-4 stance feet need)
        fz = equal_vertical_forces(c, mass)
        many = c.sum(axis=1) >= 3
        if many.any():
            feet = xr[:, LEGS].reshape(-1, 4, 3).copy()
            for i in np.flatnonzero(c[0]):
                holding = np.cumprod(c[:, i]).astype(bool)
                feet[holding, i] = x0[leg(int(i))]
            fz[many] = static_vertical_forces((feet - xr[:, None, POS])[many], c[many], mass)
        fxy = None
        if self.settings.force_reference == "accelerating":
            fxy = acceleration_forces(xr[:, VEL], self.dt, c, mass)
        hkd.set_force_reference(fz, fxy)

    def _plan(self, t: float, res: SolveResult, cflags: np.ndarray, ms: float) -> Plan:
        N = self.N
        cN = cflags[:N]
        forces = np.empty((N, 4, 3))
        gains = np.empty((N, FORCES.stop - FORCES.start, BODY.stop - BODY.start))
        plan_forces_gains(res.us, res.K, cN, forces, gains)
        footholds = self._footholds(res, cflags)
        return Plan(
            t0=float(t), dt=self.dt, states=res.xs_plus.copy(), forces=forces,
            contacts=cN.copy(), footholds=footholds, status=res.status, solve_ms=ms,
            schedule=self._reference.schedule, gains=gains,
        )

    def _feet_from_joints(self, x: np.ndarray) -> np.ndarray:
        R = rot_zyx(x[EUL])
        q = x[LEGS]
        pos, _jac = self._legkin.fk_jac(q)
        return x[POS] + (pos - self.robot.com_offset) @ R.T

    def _footholds(self, res: SolveResult, cflags: np.ndarray) -> np.ndarray:
        """Per leg: the planned foot at its first touchdown node before N, else its foot at
        node 0 if it stands through the horizon, else its foot in the terminal state (from
        the joints by FK if it swings at node N-1) at the foot radius' height
        (:func:`quadretarget.mpc._horizon.plan_footholds`)."""
        rad = self.robot.foot_radius
        out = np.zeros((4, 3))
        from_fk = np.zeros(4, dtype=np.bool_)
        plan_footholds(cflags, res.xs_plus, res.xs, rad, out, from_fk)
        if from_fk.any():
            out[from_fk] = self._feet_from_joints(res.xs[self.N])[from_fk]
            out[from_fk, 2] = rad
        return out if np.isfinite(out).all() else np.nan_to_num(out)
