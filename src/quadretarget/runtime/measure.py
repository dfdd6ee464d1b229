"""The MPC's measured state from the simulator, and the start pose of a run.

States are HKD states, layout :mod:`quadretarget.core.state`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.core import state as S
from quadretarget.core.jit import njit
from quadretarget.core.measure import measured_state
from quadretarget.robots.kinematics import foot_positions

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.control.wholebody import WholeBody
    from quadretarget.core.controller import Controller
    from quadretarget.mpc.plan import Plan
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot
    from quadretarget.sim import SimState


def com_state(body: WholeBody, state: SimState) -> tuple[np.ndarray, np.ndarray]:
    """Whole-body CoM position (3,) and velocity (3,), world, from the full configuration.

    The MPC's rigid body is the whole robot, so its state is the true CoM of the current
    configuration (:meth:`WholeBody.com`), not the nominal-stance ``robot.com_offset``
    point of the base. ``body``: the robot's Pinocchio model (the caller owns it).
    """
    return body.com(state.base_pos, state.R, state.base_vel, state.omega, state.q, state.qd)


def state_from_sim(body: WholeBody, state: SimState, stance: np.ndarray,
                   com_vel: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(24,) HKD state from the simulator, by :func:`quadretarget.core.measure.measured_state`.

    CoM and its velocity: the whole-body ones (:func:`com_state`, or ``com_vel`` where
    the caller has them); ``omega``: the base's. Per leg the world foot position (the
    simulator's full FK) when ``stance`` (4,) says stance, else the joint angles
    (shared/facts/hkd-mpc.md, "Model").
    """
    com, vel = com_state(body, state) if com_vel is None else com_vel
    return measured_state(body.robot, com, state.eul, state.omega, vel, state.q,
                          state.foot_pos, stance)


def planned_swing_joints(plan: Plan | None, t: float, leg: int) -> np.ndarray | None:
    """(3,) joint angles of swing leg ``leg`` at ``t`` in ``plan`` (linear between nodes),
    or None where the plan does not have it swinging then."""
    if plan is None:
        return None
    u = (t - float(plan.t0)) / float(plan.dt)
    k = int(np.floor(u + 1e-9))
    n = len(plan.contacts)
    if k < 0 or k >= n or plan.contacts[k, leg]:
        return None
    j = S.leg(leg)
    a = np.asarray(plan.states[k, j], dtype=float)
    if k + 1 < n and plan.contacts[k + 1, leg]:
        return a  # touches down at the next node: its entry holds a foot position
    b = np.asarray(plan.states[k + 1, j], dtype=float)
    return a + (b - a) * min(max(u - k, 0.0), 1.0)


def plan_state_at(plan: Plan, t: float) -> np.ndarray:
    """(24,) the plan's state at ``t``, linear between its nodes (clamped to its horizon)."""
    u = min(max((t - float(plan.t0)) / float(plan.dt), 0.0), float(len(plan.states) - 1))
    k = min(int(np.floor(u)), len(plan.states) - 2)
    a = np.asarray(plan.states[k], dtype=float)
    return a + (np.asarray(plan.states[k + 1], dtype=float) - a) * (u - k)


def plan_feedback(
    plan: Plan, t: float, state: SimState, com: np.ndarray, vel: np.ndarray
) -> np.ndarray | None:
    """(4, 3) N world: the plan's feedback on the stance forces at ``t``, ``gains[k]`` times
    the body state's error from the plan's state at ``t`` (yaw difference wrapped); None
    where the plan has no gains."""
    if plan.gains is None:
        return None
    out = np.empty((S.N_LEGS, 3))
    _plan_feedback(plan.gains[plan.at(t)], plan.states, float(plan.t0), float(plan.dt), t,
                   state.eul, com, state.omega, vel, out)
    return out


@njit(fastmath=False)
def _plan_feedback(gain, states, t0, dt, t, eul, com, omega, vel, out):  # pragma: no cover
    """:func:`plan_feedback` into ``out`` (4, 3): ``gain`` (12, 12) times the body state
    [eul, com, omega, vel] minus the plan's (``states`` (N+1, 24), linear between its
    nodes as :func:`plan_state_at`), the yaw difference wrapped to [-pi, pi)."""
    n = states.shape[0]
    u = min(max((t - t0) / dt, 0.0), float(n - 1))
    k = min(int(np.floor(u)), n - 2)
    err = np.empty(S.LEGS_0)
    for i in range(3):
        err[S.EUL_0 + i] = eul[i]
        err[S.POS_0 + i] = com[i]
        err[S.OMEGA_0 + i] = omega[i]
        err[S.VEL_0 + i] = vel[i]
    for i in range(S.LEGS_0):
        a = states[k, i]
        err[i] -= a + (states[k + 1, i] - a) * (u - k)
    err[S.EUL_0 + S.YAW] = (err[S.EUL_0 + S.YAW] + np.pi) % (2 * np.pi) - np.pi  # wrap_to_pi
    for r in range(gain.shape[0]):
        acc = 0.0
        for c in range(S.LEGS_0):
            acc += gain[r, c] * err[c]
        out[r // 3, r % 3] = acc


def predicted_state(x: np.ndarray, plan: Plan, t: float, ts: float) -> np.ndarray:
    """The state ``x`` (24,) measured at ``t`` (legs already in the meaning of ``ts``'s
    contact flags) moved to ``ts`` > t along ``plan``: the body by the plan's own change
    from ``t`` to ``ts``; a leg the plan has landing by ``ts`` (stance then, swinging at
    ``t``) at the plan's foothold, as the measurement cannot give a foot still in the air."""
    out = np.array(x, dtype=float)
    a, b = plan_state_at(plan, t), plan_state_at(plan, ts)
    out[S.BODY] += b[S.BODY] - a[S.BODY]
    ka, kb = plan.at(t), plan.at(ts)
    for leg in range(S.N_LEGS):
        if plan.contacts[kb, leg] and not plan.contacts[ka, leg]:
            out[S.leg(leg)] = plan.footholds[leg]
    return out


def controller_state(
    controller: Controller, body: WholeBody, state: SimState, t: float,
    plan: Plan | None = None, com_vel: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The controller's measured state at ``t``: stance flags as its node 0 expects them.

    With ``plan`` (the plan in use), a swinging leg's joint angles are the plan's own
    prediction for ``t`` instead of the measured ones: the low level swings the foot along
    its own curve, not the MPC's joint plan, so measured swing angles feed back a foot
    that the MPC then tries to bring down (by lowering the body) for its touchdown.
    ``com_vel``: ``state``'s :func:`com_state` where the caller has it (else computed).
    """
    contact = np.asarray(controller.contact_at(t), dtype=bool)
    x = state_from_sim(body, state, contact, com_vel)
    if plan is not None:
        for leg in np.flatnonzero(~contact):
            q = planned_swing_joints(plan, t, int(leg))
            if q is not None:
                x[S.leg(int(leg))] = q
    return x


def start_pose(
    robot: Robot, reference: Reference, q_start: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Base position (3,) and eul (3,) that put the feet of pose ``q_start`` on the ground
    under the reference's first CoM position and heading."""
    feet = foot_positions(robot, q_start)
    yaw = float(reference.eul[0, 0])
    eul = np.array([yaw, 0.0, 0.0])
    c, s = math.cos(yaw), math.sin(yaw)
    off = np.asarray(robot.com_offset, dtype=float)
    off_w = np.array([c * off[0] - s * off[1], s * off[0] + c * off[1]])
    z = float(robot.foot_radius) - float(feet[:, 2].min()) + 1e-3
    xy = np.asarray(reference.pos[0, :2], dtype=float) - off_w
    return np.array([xy[0], xy[1], z]), eul
