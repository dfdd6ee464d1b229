"""The lead-in and lead-out of a reference: it starts from a four-leg stand at rest and its
motion blends in (:func:`add_lead_in`); it ends blended out to a four-leg stand that it
holds (:func:`add_lead_out`).

The MPC plans one horizon (0.46 s) past the time it is at; past the end of a reference it
sees the last sample held and the last phase of the schedule held forever: a robot at
full speed, or with a leg in the air forever. Its last horizon is a cliff (the A1 trot
roll-out fell 0.16 s before its end, the authors' pace CSV 0.1 s). :func:`add_lead_out`
gives any reference an end the target can hold:

1. **Stop node** ``k_stop``: the last node, at least ``blend_time`` after the start, at
   which every leg that swings then lands again before the reference's end (the swings
   under way finish as the reference has them). Where no node allows that (a leg that
   never lands, as the right hind foot of the A1 pace_03 policy), the last node with the
   fewest such legs, which land ``FORCED_LANDING`` s after it at the nominal foot.
2. **Blend-out** over ``[t_stop - blend_time, t_stop]`` by a smoothstep weight ``w``
   (1 -> 0), as the lead-in of :mod:`.from_rollout` blends in: horizontal CoM velocity and
   yaw rate are ``w`` times the reference's, positions and yaw the integrals of the
   weighted increments; roll, pitch, CoM height and the swing joints blend to the stand
   (level body, the stand's CoM height, the nominal joints); each stance's foothold keeps
   ``w`` (at its mid-stance, at most ``k_stop``) of its offset from the nominal foot under
   the new body, so the strides shrink to stepping in place. After ``t_stop`` the body
   stands still.
3. **Landing**: from ``k_stop`` on, a leg that is in stance stays in stance; once every
   leg stands, the four-leg stand is held for ``hold_time`` s (appended nodes).

A reference that already ends in such a stand (its last ``hold_time`` s on four feet,
at rest) is returned unchanged.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadretarget.core.reference import Reference
from quadretarget.core.schedule import ContactSchedule, true_runs
from quadretarget.errors import QuadretargetError
from quadretarget.robots import Robot
from quadretarget.robots.kinematics import centred_footprint, foot_position
from quadretarget.spatial import rot2, rot_zyx

REST_SPEED = 1e-6  # m/s and rad/s: "at rest"


def _at_rest(ref: Reference, seconds: float, end: bool) -> bool:
    """Whether ``ref``'s first (or, ``end``, last) ``seconds`` are a four-leg stand at rest."""
    n = max(1, int(round(seconds / ref.dt)))
    if len(ref.time) < n:
        return False
    part = slice(len(ref.time) - n, None) if end else slice(0, n)
    still = (np.abs(ref.vel[part]).max() < REST_SPEED and np.abs(ref.omega[part]).max() < REST_SPEED)
    phase = -1 if end else 0
    return bool(ref.contact[part].all() and ref.schedule.contacts[phase].all() and still)


def ends_in_stand(ref: Reference, hold_time: float) -> bool:
    """Whether ``ref``'s last ``hold_time`` s are a four-leg stand at rest."""
    return _at_rest(ref, hold_time, end=True)


def starts_in_stand(ref: Reference, stand_time: float) -> bool:
    """Whether ``ref``'s first ``stand_time`` s are a four-leg stand at rest."""
    return _at_rest(ref, stand_time, end=False)


def smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """w(x) = 3x^2 - 2x^3 on [0,1] (clamped) and dw/dx: the blend of the lead-in and out."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x), 6 * x * (1 - x)


def _blend_down(left: np.ndarray, span: float) -> tuple[np.ndarray, np.ndarray]:
    """w = :func:`smoothstep` of ``left`` / ``span`` (s to go over the blend's length), and
    dw/dt = -(dw/dx) / span (time runs against ``left``), 1/s."""
    w, dwdx = smoothstep(left / span)
    inside = (left > 0) & (left < span)
    return w, np.where(inside, -dwdx / span, 0.0)


FORCED_LANDING = 0.1  # s after the stop node at which a leg that would never land does


def _stop_node(contact: np.ndarray, first: int) -> tuple[int, np.ndarray]:
    """The last node >= ``first`` at which every swinging leg has a stance node later, and
    the legs (4,) bool that swing there and never stand again (none, unless no node lets
    every leg land: then the last node with the fewest such legs)."""
    n = len(contact)
    # last stance node per leg (-1: never stands)
    last_stance = np.array([np.flatnonzero(contact[:, leg])[-1] if contact[:, leg].any() else -1
                            for leg in range(4)])
    best, best_stuck = first, np.ones(4, dtype=bool)
    for k in range(n - 1, first - 1, -1):
        stuck = ~contact[k] & (last_stance <= k)
        if not stuck.any():
            return k, stuck
        if stuck.sum() < best_stuck.sum():
            best, best_stuck = k, stuck
    return best, best_stuck


def _landing(contact: np.ndarray, k_stop: int, forced: np.ndarray, n_force: int
             ) -> tuple[np.ndarray, int]:
    """Flags with every leg kept in stance from its first stance node >= k_stop (the
    ``forced`` legs (4,) from node k_stop + n_force), and the node from which all four
    stand."""
    c = np.concatenate([contact, np.ones((n_force + 1, 4), dtype=bool)])
    c[len(contact):] = contact[-1] | ~forced  # past the end: the others as they were
    c[k_stop + n_force:, forced] = True
    c[k_stop:] = np.maximum.accumulate(c[k_stop:], axis=0)
    rows = np.flatnonzero(c[k_stop:].all(axis=1))
    return c, k_stop + int(rows[0])


class _Blended(NamedTuple):
    """Body and joints [m, ...] of nodes blended between a reference and the stand."""

    pos: np.ndarray
    vel: np.ndarray
    eul: np.ndarray
    omega: np.ndarray
    joint: np.ndarray


def _blend(ref: Reference, robot: Robot, src: np.ndarray, prev: int, w: np.ndarray,
           dw: np.ndarray) -> _Blended:
    """Nodes i = 0..m-1 taking the reference's node ``src[i]`` at weight ``w[i]`` (dw/dt
    ``dw[i]``, 1/s) toward the stand: horizontal motion and yaw the integrals of the weighted
    increments from node ``prev`` (the one before, or ``src[0]`` itself: no increment),
    roll, pitch, CoM height and joints blended with the stand's (level, z_stand, nominal)."""
    feet_c = centred_footprint(robot)
    z_stand = float(-feet_c[:, 2].min() + robot.foot_radius)
    w_mid = np.concatenate([[w[0] if prev == src[0] else 1.0], 0.5 * (w[1:] + w[:-1])])
    chain = np.r_[prev, src]
    d_pos = np.diff(ref.pos[chain], axis=0)
    d_yaw = np.diff(ref.eul[chain, 0])
    m = len(src)
    pos, vel, eul = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    pos[:, :2] = ref.pos[prev, :2] + np.cumsum(w_mid[:, None] * d_pos[:, :2], axis=0)
    z = ref.pos[src, 2]
    pos[:, 2] = w * z + (1 - w) * z_stand
    vel[:, :2] = w[:, None] * ref.vel[src, :2]
    vel[:, 2] = w * ref.vel[src, 2] + dw * (z - z_stand)
    eul[:, 0] = ref.eul[prev, 0] + np.cumsum(w_mid * d_yaw)
    eul[:, 1:] = w[:, None] * ref.eul[src, 1:]
    omega = w[:, None] * ref.omega[src]
    omega[:, 0] += dw * ref.eul[src, 2]  # d(w roll)/dt about body x (small angles)
    omega[:, 1] += dw * ref.eul[src, 1]
    joint = np.clip((1 - w)[:, None] * robot.nominal_q + w[:, None] * ref.joint[src],
                    robot.joint_lower, robot.joint_upper)
    return _Blended(pos, vel, eul, omega, joint)


def _swing_feet(robot: Robot, joint: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """[m,4,3] foot minus CoM, world axes, by FK of the joints [m,12] (body rotations rot)."""
    feet = np.empty((len(joint), 4, 3))
    for leg in range(4):
        fk = np.array([foot_position(robot, leg, q) for q in joint[:, 3 * leg : 3 * leg + 3]])
        feet[:, leg] = np.einsum("tij,tj->ti", rot, fk - robot.com_offset)
    return feet


def _foothold(ref: Reference, robot: Robot, pos: np.ndarray, eul: np.ndarray, j: int,
              wk: float, leg: int) -> np.ndarray:
    """(3,) foothold of a stance whose middle is a node at ``pos``, ``eul`` (3,) taking the
    reference's node ``j`` at weight ``wk``: the nominal foot under the body plus ``wk`` of
    the reference's offset from its own nominal foot (in the heading frame), on the ground."""
    feet_c = centred_footprint(robot)
    foothold = pos + rot_zyx(eul) @ feet_c[leg]
    if ref.contact[j, leg] and wk > 0:
        old = ref.pos[j] + ref.foot_rel[j, leg] - (ref.pos[j] + rot_zyx(ref.eul[j]) @ feet_c[leg])
        foothold[:2] += wk * (rot2(eul[0] - ref.eul[j, 0]) @ old[:2])
    foothold[2] = robot.foot_radius
    return foothold


def _check(ref: Reference, robot: Robot, what: str, **times: float) -> None:
    if robot.name != ref.robot:
        raise QuadretargetError(f"{what} for {robot.name!r} of a reference for {ref.robot!r}")
    for name, v in times.items():
        if not (np.isfinite(v) and v >= 0):
            raise QuadretargetError(f"{what} {name.replace('_', ' ')} must be >= 0, got {v}")


def add_lead_in(ref: Reference, robot: Robot, stand_time: float, blend_time: float,
                balance_time: float = 0.0) -> Reference:
    """``ref`` opening with a four-leg stand at rest for ``stand_time`` s at its first CoM
    position and heading, then its own motion blended in over ``blend_time`` s (the
    mirror of :func:`add_lead_out`; the lead-in of :mod:`.from_rollout` for any reference);
    with ``balance_time`` > 0 the stand lasts ``WEIGHT_SHIFT`` s longer and the horizontal
    CoM from ``stand_time`` s on is made balanceable up to ``balance_time`` s after the
    blend (:func:`quadretarget.reference.balance.balance_lead_in`): the body shifts its
    weight on four feet before the first step.
    A reference that already starts with such a stand is returned unchanged."""
    _check(ref, robot, "lead-in", stand_time=stand_time, blend_time=blend_time,
           balance_time=balance_time)
    if stand_time == 0 or starts_in_stand(ref, stand_time):
        return ref
    from quadretarget.reference.balance import WEIGHT_SHIFT, balance_lead_in

    dt, n0 = ref.dt, len(ref.time)
    shift = WEIGHT_SHIFT if balance_time > 0 else 0.0  # four feet, the body free to move
    n_s = int(round((stand_time + shift) / dt))
    n = n_s + n0
    time = ref.time[0] + np.arange(n) * dt
    src = np.maximum(np.arange(n) - n_s, 0)
    t_from_start = time - time[n_s]
    if blend_time > 0:
        w, dw = _blend_down(blend_time - t_from_start, blend_time)
        w, dw = 1.0 - w, -dw
    else:
        w, dw = (t_from_start >= 0).astype(float), np.zeros(n)
    w[:n_s] = 0.0
    dw[:n_s] = 0.0
    b = _blend(ref, robot, src, 0, w, dw)
    contact = np.concatenate([np.ones((n_s, 4), dtype=bool), ref.contact])
    rot = rot_zyx(b.eul)
    feet = _swing_feet(robot, b.joint, rot)
    for leg in range(4):
        for k0, k1 in true_runs(contact[:, leg]):
            km = 0 if k0 < n_s else (k0 + k1 - 1) // 2
            foothold = _foothold(ref, robot, b.pos[km], b.eul[km], int(src[km]), float(w[km]), leg)
            feet[k0:k1, leg] = foothold[None, :] - b.pos[k0:k1]
    out = Reference(
        robot=ref.robot, time=time, eul=b.eul, pos=b.pos, omega=b.omega, vel=b.vel,
        joint=b.joint.reshape(n, 12), foot_rel=feet, contact=contact,
        schedule=ContactSchedule.from_samples(time, contact),
        source=ref.source + f" lead_in={stand_time:g}s+{blend_time:g}s",
    )
    if balance_time > 0:
        t_blend = float(time[n_s] - time[0])
        out = balance_lead_in(out, robot, stand_time, t_blend + blend_time, balance_time)
    return out


def add_lead_out(
    ref: Reference, robot: Robot, blend_time: float, hold_time: float
) -> Reference:
    """``ref`` ending in a four-leg stand held ``hold_time`` s (see the module docstring).

    ``robot``: the reference's target (``ref.robot``); ``blend_time`` s of blend-out
    (0: the body stops at once at the stop node), ``hold_time`` s of the final stand.
    """
    _check(ref, robot, "lead-out", blend_time=blend_time, hold_time=hold_time)
    if hold_time == 0 or ends_in_stand(ref, hold_time):
        return ref
    dt = ref.dt
    n0 = len(ref.time)
    n_blend = int(round(blend_time / dt))
    k_stop, forced = _stop_node(ref.contact, min(n_blend, n0 - 1))
    landed, k_all = _landing(ref.contact, k_stop, forced, max(1, int(round(FORCED_LANDING / dt))))
    n = k_all + int(round(hold_time / dt))
    kb = k_stop - n_blend  # first node the blend-out changes (earlier ones stay as they are)
    time = ref.time[0] + np.arange(n) * dt
    contact = np.ones((n, 4), dtype=bool)
    contact[:k_all] = landed[:k_all]
    src = np.minimum(np.arange(kb, n), n0 - 1)  # the reference's node (held past its end)
    # the weight over nodes kb..n-1: 1 -> 0 at the stop node, 0 after
    if n_blend > 0:
        w, dw = _blend_down(float(ref.time[k_stop]) - time[kb:], n_blend * dt)
    else:
        w, dw = np.zeros(n - kb), np.zeros(n - kb)
    b = _blend(ref, robot, src, max(kb - 1, 0), w, dw)
    pos, vel, eul, omega, joint = (np.concatenate([a[:kb], x]) for a, x in zip(
        (ref.pos, ref.vel, ref.eul, ref.omega, ref.joint), b, strict=True))
    rot = rot_zyx(eul)
    feet = np.concatenate([ref.foot_rel[:kb], _swing_feet(robot, joint[kb:], rot[kb:])])
    for leg in range(4):
        for k0, k1 in true_runs(contact[:, leg]):
            if k1 <= kb:
                continue  # before the blend-out: as it was
            if k0 < kb:  # planted before the blend-out: the foot stays where it stood
                foothold = ref.pos[k0] + ref.foot_rel[k0, leg]
            else:
                km = (k0 + min(k1, k_stop + 1) - 1) // 2 if k0 <= k_stop else k0
                foothold = _foothold(ref, robot, pos[km], eul[km], min(km, n0 - 1),
                                     float(w[km - kb]), leg)
            feet[max(k0, kb):k1, leg] = foothold[None, :] - pos[max(k0, kb):k1]
    return Reference(
        robot=ref.robot, time=time, eul=eul, pos=pos, omega=omega, vel=vel,
        joint=joint.reshape(n, 12), foot_rel=feet, contact=contact,
        schedule=ContactSchedule.from_samples(time, contact),
        source=ref.source + f" lead_out={blend_time:g}s+{hold_time:g}s",
    )
