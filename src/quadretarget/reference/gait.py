"""Built-in gait references (trot, pace, bound, turn) for any robot of the registry.

The embedded default that needs no files: a stand phase, then alternating pairs of stance
legs at a fixed period; forward speed (and yaw rate) ramp up after the stand; stance
footholds at the nominal footprint centred on the CoM (so that every support line passes
under the CoM, even for a robot whose CoM is off its base's centre), shifted by half a
stance length along the velocity. A pace's CoM sways towards each side's support line as
an inverted pendulum on it (:func:`_pace_sway`): a pace on feet that stay apart, as legs
that collide need.
"""

from __future__ import annotations

import numpy as np

from quadretarget.core.reference import Reference
from quadretarget.core.schedule import ContactSchedule, node_timing
from quadretarget.errors import QuadretargetError
from quadretarget.robots.kinematics import centred_footprint, nominal_com_height
from quadretarget.robots.model import Robot
from quadretarget.spatial import rot_zyx

# two alternating stance patterns per gait, legs FR, FL, HR, HL
PATTERNS: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {
    "trot": ((1, 0, 0, 1), (0, 1, 1, 0)),
    "turn": ((1, 0, 0, 1), (0, 1, 1, 0)),
    "pace": ((1, 0, 1, 0), (0, 1, 0, 1)),
    "bound": ((1, 1, 0, 0), (0, 0, 1, 1)),
}
DEFAULT_TURN_RATE = 0.5  # rad/s, the "turn" gait when no yaw rate is given


def _pace_sway(schedule: ContactSchedule, time: np.ndarray, dt: float, ramp: np.ndarray,
               yaw: np.ndarray, side: float, height: float, pos: np.ndarray,
               vel: np.ndarray) -> None:
    """In place: a pace's lateral sway added to ``pos`` and ``vel`` (n, 3) world. On one
    side's two feet (``side`` m from the CoM, laterally) the CoM is an inverted pendulum
    (``omega^2 = g / height``) on that side's support line: over each phase of ``h`` s it
    leaves the middle towards the support and comes back, ``y = -+ side (1 - cosh(omega
    (tau - h/2)) / cosh(omega h / 2))``, the periodic motion that needs no foot under the
    body (without it, the MPC could only balance a pace by putting the feet under the
    centre line, across each other). Scaled by the speed ramp ``ramp`` (n,), along the
    heading's left axis (``yaw`` (n,))."""
    from quadretarget.constants import GRAVITY

    w = float(np.sqrt(GRAVITY / height))
    y = np.zeros(len(time))
    vy = np.zeros(len(time))
    for i in range(schedule.n_phases):
        c = schedule.contacts[i]
        if c.sum() != 2 or c[0] != c[2] or c[0] == c[1]:
            continue  # not one side's pair
        sign = -1.0 if c[0] else 1.0  # FR, HR: the right side
        t0, t1 = float(schedule.start[i]), float(schedule.end[i])
        h = t1 - t0
        last = i == schedule.n_phases - 1
        sel = (time >= t0) & ((time < t1) | (last & (time <= t1 + 1e-9)))
        tau = time[sel] - t0 - 0.5 * h
        y[sel] = sign * side * (1.0 - np.cosh(w * tau) / np.cosh(0.5 * w * h))
        vy[sel] = -sign * side * w * np.sinh(w * tau) / np.cosh(0.5 * w * h)
    y *= ramp
    vy *= ramp
    left = np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    pos[:, :2] += y[:, None] * left
    vel[:, :2] += vy[:, None] * left


def make_gait(
    robot: Robot,
    gait: str = "trot",
    speed: float = 0.5,
    height: float | None = None,
    duration: float = 20.0,
    yaw_rate: float = 0.0,
    lateral_speed: float = 0.0,
    half_period: float = 0.176,
    stand_time: float = 0.5,
    ramp_time: float = 1.0,
    dt: float | None = None,
    sway: bool = True,
) -> Reference:
    """A gait reference for ``robot``.

    speed, lateral_speed: m/s in the heading frame; height: CoM height, m (default: the
    robot's nominal stance); yaw_rate rad/s (``gait="turn"`` defaults to 0.5); half_period:
    duration of each stance pair, s; all times are rounded to multiples of ``dt`` (default:
    the MPC preset's node step, :func:`quadretarget.core.schedule.node_timing`); ``sway``:
    a pace sways its CoM over each support line (:func:`_pace_sway`; False: the pace's
    CoM goes straight, as before the legs collided, ``--self-collision off``).
    """
    if dt is None:
        dt = node_timing().dt
    if gait not in PATTERNS:
        raise QuadretargetError(f"unknown gait {gait!r} (known: {', '.join(PATTERNS)})")
    if not (duration > 0 and half_period > 0 and dt > 0 and stand_time >= 0 and ramp_time >= 0):
        raise QuadretargetError("gait durations must be positive")
    values = np.array([speed, height or 0.0, yaw_rate, lateral_speed], dtype=float)
    if not np.all(np.isfinite(values)):
        raise QuadretargetError("gait parameters must be finite")
    if gait == "turn" and yaw_rate == 0.0:
        yaw_rate = DEFAULT_TURN_RATE
    feet_base = centred_footprint(robot)  # [4,3] relative to the CoM
    z_com = nominal_com_height(robot) if height is None else float(height)

    n = int(np.ceil(duration / dt - 1e-9)) + 1
    time = np.arange(n) * dt
    n_stand, n_half = int(round(stand_time / dt)), max(1, int(round(half_period / dt)))
    ramp = np.clip((time - n_stand * dt) / ramp_time, 0.0, 1.0) if ramp_time > 0 else \
        (time >= n_stand * dt).astype(float)

    # schedule
    bounds = [0] + list(range(n_stand, n, n_half)) if n_stand > 0 else list(range(0, n, n_half))
    bounds = sorted(set(bounds)) + [n - 1]
    contacts: list[tuple[int, ...]] = []
    for i, b in enumerate(bounds[:-1]):
        if b < n_stand:
            contacts.append((1, 1, 1, 1))
        else:
            contacts.append(PATTERNS[gait][(i - (1 if n_stand > 0 else 0)) % 2])
    edges = np.array(bounds, dtype=float) * dt
    keep = edges[1:] > edges[:-1]
    schedule = ContactSchedule(np.array(contacts, bool)[keep], edges[:-1][keep], edges[1:][keep])
    contact = schedule.contact_at(time)

    # body
    wz = yaw_rate * ramp
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (wz[1:] + wz[:-1]) * dt)])
    v_head = np.stack([speed * ramp, lateral_speed * ramp], axis=1)
    c, s = np.cos(yaw), np.sin(yaw)
    vel = np.zeros((n, 3))
    vel[:, 0] = c * v_head[:, 0] - s * v_head[:, 1]
    vel[:, 1] = s * v_head[:, 0] + c * v_head[:, 1]
    pos = np.zeros((n, 3))
    pos[1:, :2] = np.cumsum(0.5 * (vel[1:, :2] + vel[:-1, :2]) * dt, axis=0)
    pos[:, 2] = z_com
    if gait == "pace" and sway:
        _pace_sway(schedule, time, dt, ramp, yaw, float(-feet_base[0, 1]), z_com, pos, vel)
    eul = np.stack([yaw, np.zeros(n), np.zeros(n)], axis=1)
    omega = np.stack([np.zeros(n), np.zeros(n), wz], axis=1)

    # stance footholds: under the hip at touchdown, half a stance length ahead
    rot = rot_zyx(np.stack([yaw, np.zeros(n), np.zeros(n)], axis=1))  # [n,3,3]
    foot_rel = np.einsum("kij,lj->kli", rot, feet_base)  # nominal placement (while swinging)
    foot_rel[:, :, 2] = robot.foot_radius - z_com
    for i in range(schedule.n_phases):
        k0 = int(round(schedule.start[i] / dt))
        k1 = min(n, int(round(schedule.end[i] / dt)) + 1)
        for leg in np.flatnonzero(schedule.contacts[i]):
            if i > 0 and schedule.contacts[i - 1][leg]:
                continue  # stance continues from the previous phase: same foothold
            k_end = k1
            j = i + 1
            while j < schedule.n_phases and schedule.contacts[j][leg]:
                k_end = min(n, int(round(schedule.end[j] / dt)) + 1)
                j += 1
            t_stance = (k_end - 1 - k0) * dt
            hold = pos[k0] + rot[k0] @ feet_base[leg] + 0.5 * vel[k0] * t_stance
            hold[2] = robot.foot_radius
            foot_rel[k0:k_end, leg] = hold - pos[k0:k_end]
    joint = np.tile(robot.nominal_q, (n, 1))
    return Reference(
        robot=robot.name, time=time, eul=eul, pos=pos, omega=omega, vel=vel, joint=joint,
        foot_rel=foot_rel, contact=contact, schedule=schedule,
        source=f"gait:{gait} speed={speed:g} yaw_rate={yaw_rate:g} height={z_com:.3f}",
    )
