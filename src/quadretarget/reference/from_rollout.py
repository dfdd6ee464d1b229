"""A policy roll-out (:class:`quadretarget.source.rollout.Rollout`) as a :class:`Reference`
for a target robot.

Steps, all in the conventions of :mod:`quadretarget.reference.types`:

1. Contacts: the roll-out's per-step raw toe contacts, debounced (paper: window 5,
   threshold 0.5), then held between samples; phases from the result.
2. Body state at the reference step ``dt`` (default 0.011 s, the MPC's node step),
   interpolated linearly from the 30 Hz samples from ``start_time`` on (default: the end
   of the policy's 0.25 s warm-up): Euler angles and body angular velocity as the source
   did them; CoM height scaled by ``height_scale`` (default: the target's nominal CoM
   height over the source's, both from the robot registry) and capped at ``max_height``;
   horizontal CoM velocity scaled by ``velocity_scale`` and horizontal position its
   integral (the source displacement times the scale, starting at x = y = 0).
3. Swing joint angles: the source's canonical angles are the target's canonical angles
   (same convention for every robot), clipped to the target's joint limits.
4. Stance footholds: for each stance, the source foothold's horizontal offset from the
   source's nominal foot position (FK of its nominal pose, moved with the body; heading
   frame, at mid-stance) is scaled by ``velocity_scale`` and placed at the target's nominal
   foot position, on the ground (sphere centre at z = foot_radius); held fixed over
   the stance, ``foot_rel`` = foothold - CoM. In swing, ``foot_rel`` follows the target's
   FK of the swing angles.

The paper's Laikago pace on the Mini Cheetah: ``velocity_scale=0.5, max_height=0.28``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.reference.types import ContactSchedule, Reference
from quadretarget.robots import Robot, get_robot
from quadretarget.robots.kinematics import foot_position, foot_positions


@dataclass(frozen=True)
class RolloutReferenceOptions:
    """How a roll-out becomes a reference; see the module docstring."""

    dt: float = 0.011  # s
    start_time: float = 0.25  # s of the roll-out dropped at the start (warm-up)
    velocity_scale: float = 1.0
    height_scale: float | None = None  # None: target nominal CoM height / source's
    max_height: float | None = None  # m, cap on the CoM height
    debounce_window: int = 5  # policy steps
    debounce_threshold: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise QuadretargetError(f"reference dt must be positive, got {self.dt}")
        if not (np.isfinite(self.velocity_scale) and self.velocity_scale > 0):
            raise QuadretargetError(f"velocity scale must be positive, got {self.velocity_scale}")
        if self.height_scale is not None and not (np.isfinite(self.height_scale) and self.height_scale > 0):
            raise QuadretargetError(f"height scale must be positive, got {self.height_scale}")
        if self.max_height is not None and not (np.isfinite(self.max_height) and self.max_height > 0):
            raise QuadretargetError(f"max height must be positive, got {self.max_height}")
        if not (np.isfinite(self.start_time) and self.start_time >= 0):
            raise QuadretargetError(f"start time must be >= 0, got {self.start_time}")


def nominal_com_height(robot: Robot) -> float:
    """CoM height of ``robot`` standing at its nominal pose, m."""
    return float(robot.nominal_height + robot.com_offset[2])


def _rot_zyx(eul: np.ndarray) -> np.ndarray:
    """Body->world rotations (T,3,3) for [yaw, pitch, roll] (T,3)."""
    y, p, r = eul[:, 0], eul[:, 1], eul[:, 2]
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    R = np.empty((len(eul), 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R


def _interp(t_new: np.ndarray, t: np.ndarray, a: np.ndarray) -> np.ndarray:
    flat = a.reshape(len(t), -1)
    out = np.stack([np.interp(t_new, t, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(t_new),) + a.shape[1:])


def from_rollout(
    rollout,
    target: Robot | str = "mini_cheetah",
    options: RolloutReferenceOptions | None = None,
    **overrides,
) -> Reference:
    """Reference for ``target`` from a roll-out (a :class:`Rollout`, its ``.npz`` or its
    directory). ``overrides`` are fields of :class:`RolloutReferenceOptions`."""
    from dataclasses import replace

    from quadretarget.source.contacts import debounce, stances
    from quadretarget.source.rollout import Rollout

    opts = options or RolloutReferenceOptions()
    if overrides:
        try:
            opts = replace(opts, **overrides)
        except TypeError as exc:
            raise QuadretargetError(f"unknown reference option: {exc}") from None
    where = "roll-out"
    if isinstance(rollout, (str, Path)):
        where = str(rollout)
        rollout = Rollout.load_npz(rollout)
    ro: Rollout = rollout
    tgt = target if isinstance(target, Robot) else get_robot(target)
    src = get_robot(ro.robot)

    # -- samples kept, contacts -----------------------------------------------------------
    keep = ro.time >= opts.start_time - 1e-9
    if keep.sum() < 2:
        raise QuadretargetError(
            f"{where}: nothing left after start_time {opts.start_time} s (roll-out is {ro.time[-1]:.3f} s)"
        )
    if ro.fell:
        end = ro.fell_step
        keep &= np.arange(ro.steps) < end
        if keep.sum() < 2:
            raise QuadretargetError(f"{where}: the policy fell before start_time")
    idx = np.flatnonzero(keep)
    t_src = ro.time[idx] - ro.time[idx[0]]
    contact_src = debounce(ro.contact, opts.debounce_window, opts.debounce_threshold)[idx]
    if not contact_src.any():
        raise QuadretargetError(f"{where}: no foot is ever in contact after debouncing")

    n = int(np.floor(t_src[-1] / opts.dt + 1e-9)) + 1
    time = np.arange(n) * opts.dt
    hold = np.clip(np.searchsorted(t_src, time + 1e-9, side="right") - 1, 0, len(t_src) - 1)
    contact = contact_src[hold]

    # -- body state -------------------------------------------------------------------------
    hs = opts.height_scale
    if hs is None:
        hs = nominal_com_height(tgt) / nominal_com_height(src)
    c = opts.velocity_scale
    eul_src = ro.eul[idx].copy()
    eul_src[:, 0] = np.unwrap(eul_src[:, 0])
    eul = _interp(time, t_src, eul_src)
    omega = _interp(time, t_src, ro.omega[idx])
    com = _interp(time, t_src, ro.com[idx])
    com_vel = _interp(time, t_src, ro.com_vel[idx])
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    pos[:, :2] = c * (com[:, :2] - com[0, :2])
    vel[:, :2] = c * com_vel[:, :2]
    pos[:, 2] = hs * com[:, 2]
    vel[:, 2] = hs * com_vel[:, 2]
    if opts.max_height is not None:
        capped = pos[:, 2] > opts.max_height
        pos[capped, 2] = opts.max_height
        vel[capped, 2] = 0.0

    # -- joints ---------------------------------------------------------------------------
    joint = _interp(time, t_src, ro.joint[idx])
    joint = np.clip(joint, tgt.joint_lower, tgt.joint_upper)

    # -- footholds ------------------------------------------------------------------------
    rot = _rot_zyx(eul)
    rot_src = _rot_zyx(eul_src)
    body_src = ro.body_pos[idx]
    feet = np.empty((n, 4, 3))
    for leg in range(4):
        q3 = joint[:, 3 * leg : 3 * leg + 3]
        fk = np.array([foot_position(tgt, leg, q) for q in q3]) - tgt.com_offset
        feet[:, leg] = np.einsum("tij,tj->ti", rot, fk)
    toe_src = ro.toe_pos[idx]
    anchor_src = foot_positions(src, src.nominal_q)  # (4,3) body frame
    anchor_tgt = foot_positions(tgt, tgt.nominal_q)
    for s in stances(t_src, contact_src, toe_src):
        mid = (s.i0 + s.i1 - 1) // 2
        hip_src = body_src[mid] + rot_src[mid] @ anchor_src[s.leg]
        yaw = eul_src[mid, 0]
        cz, sz = np.cos(yaw), np.sin(yaw)
        d = s.foothold[:2] - hip_src[:2]
        off = np.array([cz * d[0] + sz * d[1], -sz * d[0] + cz * d[1]])  # heading frame
        # the same instant on the reference's clock
        k = int(np.clip(np.searchsorted(time, t_src[mid] - 1e-9), 0, n - 1))
        body_t = pos[k] - rot[k] @ tgt.com_offset
        hip_t = body_t + rot[k] @ anchor_tgt[s.leg]
        yk = eul[k, 0]
        off_w = c * np.array(
            [np.cos(yk) * off[0] - np.sin(yk) * off[1], np.sin(yk) * off[0] + np.cos(yk) * off[1]]
        )
        foothold = np.array([hip_t[0] + off_w[0], hip_t[1] + off_w[1], tgt.foot_radius])
        sel = (hold >= s.i0) & (hold < s.i1)
        feet[sel, s.leg] = foothold[None, :] - pos[sel]

    schedule = ContactSchedule.from_samples(time, contact)
    desc = (
        f"rollout:{ro.robot} policy={Path(ro.policy).name} motion={Path(ro.motion).name} "
        f"velocity_scale={c:g} height_scale={hs:.4g}"
        + (f" max_height={opts.max_height:g}" if opts.max_height is not None else "")
    )
    return Reference(
        robot=tgt.name,
        time=time,
        eul=eul,
        pos=pos,
        omega=omega,
        vel=vel,
        joint=joint.reshape(n, 12),
        foot_rel=feet,
        contact=contact,
        schedule=schedule,
        source=desc,
    )
