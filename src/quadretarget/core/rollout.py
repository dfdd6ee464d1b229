"""A policy roll-out on its own robot (:class:`Rollout`): the record, its ``.npz`` file and checks.

Samples are taken at every policy step ``k`` (time ``k dt``, dt = 0.033 s, before the
action of step ``k`` is applied), like the original's logs; raw contacts are also kept
after every 1 kHz sub-step. The record is made by :func:`quadretarget.source.rollout.run_rollout`.

Frames. *Base* is PyBullet's base frame of the simulated URDF, i.e. the base link's
inertial frame (the original's "base position"). *Body* is the project's body frame: the
base link frame of the registry's URDF for that robot (:mod:`quadretarget.robots`); for the
A1 it is the URDF trunk frame (origin 13 mm behind the base CoM), for the Laikago it is the
frame of ``laikago_toes_zup.urdf``, which is the y-up ``laikago_toes_limits.urdf`` chassis
inertial frame turned z-up, for the Mini Cheetah (same URDF in the environment and the
registry) it is the base frame itself. *CoM* is the whole-body centre of mass (all PyBullet links).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from quadretarget.core.contacts import classify_gait, debounce, stride_period
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import load_npz_bounded, save_npz_atomic

__all__ = ["FORMAT", "Rollout"]

FORMAT = "quadretarget.Rollout/1"


@dataclass(frozen=True)
class Rollout:
    """One roll-out (T policy steps, S = T * action_repeat sub-steps).

    Arrays (legs FR, FL, HR, HL; joints per leg abad, hip, knee):
      time [T] s; sub_time [S] s (after each sub-step).
      base_pos [T,3] m world, PyBullet base = base link CoM (the original's base position);
      base_vel [T,3] m/s world, its velocity.
      body_pos [T,3] m world, origin of the project body frame; com [T,3] m world,
      whole-body CoM; com_vel [T,3] m/s world.
      eul [T,3] rad, body frame [yaw, pitch, roll] ZYX, yaw unwrapped.
      omega [T,3] rad/s, body angular velocity in the body frame.
      joint [T,12] rad, joint_vel [T,12] rad/s: canonical convention of the robot.
      motor_q, motor_qd [T,12]: the original's motor convention (oracle comparison).
      toe_pos [T,4,3] m world, toe-sphere centres.
      contact [T,4] bool raw toe-ground contact at each sample; sub_contact [S,4] raw.
      action [T,12] policy output (clipped); obs [T,160] the observation it saw.
      ref_pos [T,3] m world, the imitation reference's root (with its x-y re-sync).
      joint_work [T] J: sum over joints of |tau qd| dt accumulated since the reset, at each
        sample (the environment's own 1 kHz torques and velocities); None in files written
        before it was recorded.
      commands [T,3] the velocity command (vx, vy m/s heading frame, wz rad/s) a command
        policy followed at each sample; None for a motion-imitation roll-out.
    """

    robot: str
    policy: str
    motion: str
    dt: float
    sub_dt: float
    fell: bool
    fell_step: int  # first step flagged as a fall, -1 if none
    fell_reason: str
    wall_time_s: float
    time: np.ndarray
    base_pos: np.ndarray
    base_vel: np.ndarray
    body_pos: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    eul: np.ndarray
    omega: np.ndarray
    joint: np.ndarray
    joint_vel: np.ndarray
    motor_q: np.ndarray
    motor_qd: np.ndarray
    toe_pos: np.ndarray
    contact: np.ndarray
    sub_time: np.ndarray
    sub_contact: np.ndarray
    action: np.ndarray
    obs: np.ndarray
    ref_pos: np.ndarray
    joint_work: np.ndarray | None = None
    commands: np.ndarray | None = None

    @property
    def steps(self) -> int:
        return int(len(self.time))

    def save_npz(self, path: str | Path) -> Path:
        """Write atomically to ``path``."""
        data = {k: v for k, v in asdict(self).items() if v is not None}
        return save_npz_atomic(path, compressed=True, format=FORMAT, **data)

    @classmethod
    def load_npz(cls, path: str | Path) -> Rollout:
        """Read a roll-out file (or a directory holding ``rollout.npz``)."""
        p = Path(path)
        if p.is_dir():
            p = p / "rollout.npz"
        if not p.is_file():
            raise QuadretargetError(f"roll-out file not found: {p}")
        d = load_npz_bounded(p, "roll-out file")  # sizes checked before reading
        if "format" not in d or str(d["format"]) != FORMAT:
            raise QuadretargetError(f"{p} is not a quadretarget roll-out ({FORMAT})")
        kw: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in ("joint_work", "commands") and f.name not in d:
                continue  # older files, motion-imitation roll-outs: not recorded
            if f.name not in d:
                raise QuadretargetError(f"roll-out file {p} lacks the field {f.name!r}")
            v = d[f.name]
            kw[f.name] = v if v.ndim else v.item()
        try:
            ro = cls(**kw)
            ro.validate(str(p))
        except (TypeError, ValueError, AttributeError) as exc:  # fields of the wrong kind
            raise QuadretargetError(f"roll-out file {p} is malformed: {exc}") from None
        return ro

    def validate(self, where: str = "roll-out") -> None:
        n = self.steps
        shapes = {
            "base_pos": (n, 3),
            "base_vel": (n, 3),
            "body_pos": (n, 3),
            "com": (n, 3),
            "com_vel": (n, 3),
            "eul": (n, 3),
            "omega": (n, 3),
            "joint": (n, 12),
            "joint_vel": (n, 12),
            "toe_pos": (n, 4, 3),
            "contact": (n, 4),
            "sub_contact": (len(self.sub_time), 4),
            "ref_pos": (n, 3),
        }
        if n < 2:
            raise QuadretargetError(f"{where}: needs at least 2 samples, has {n}")
        for name, shape in shapes.items():
            a = getattr(self, name)
            if a.shape != shape:
                raise QuadretargetError(f"{where}: field {name} has shape {a.shape}, not {shape}")
            if a.dtype != bool and not np.all(np.isfinite(a)):
                raise QuadretargetError(f"{where}: field {name} holds NaN or inf")
        if self.joint_work is not None:
            w = np.asarray(self.joint_work)
            if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(np.diff(w) < 0):
                raise QuadretargetError(f"{where}: field joint_work must be {n} finite,"
                                        " non-decreasing numbers")
        if self.commands is not None:
            c = np.asarray(self.commands)
            if c.shape != (n, 3) or not np.all(np.isfinite(c)):
                raise QuadretargetError(f"{where}: field commands must be {n} x 3 finite numbers")

    # -- analysis ---------------------------------------------------------------------
    def debounced_contact(self, window: int = 5, threshold: float = 0.5) -> np.ndarray:
        """Per-step stance flags (T,4) after the paper's debounce."""
        return debounce(self.contact, window, threshold)

    def summary(self, window: int = 5, threshold: float = 0.5) -> dict[str, Any]:
        """Key numbers (JSON-able). Speeds and heights use the base (the original's)."""
        c = self.debounced_contact(window, threshold)
        yaw = self.eul[:, 0]
        heading = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        fwd = np.sum(self.base_vel[:, :2] * heading, axis=1)
        gait = classify_gait(c)
        duration = float(self.time[-1] - self.time[0]) if self.steps > 1 else 0.0
        return {
            "robot": self.robot,
            "policy": self.policy,
            "motion": self.motion,
            "steps": self.steps,
            "dt": self.dt,
            "fell": self.fell,
            "fell_step": self.fell_step,
            "fell_reason": self.fell_reason,
            "survived_s": float(self.fell_step * self.dt) if self.fell else self.steps * self.dt,
            "mean_forward_speed": float(fwd.mean()),
            "mean_speed": float(np.linalg.norm(self.base_vel[:, :2], axis=1).mean()),
            "mean_lateral_speed": float(
                np.mean(-self.base_vel[:, 0] * heading[:, 1] + self.base_vel[:, 1] * heading[:, 0])
            ),
            "mean_height": float(self.base_pos[:, 2].mean()),
            "mean_com_height": float(self.com[:, 2].mean()),
            "mean_yaw_rate": float((yaw[-1] - yaw[0]) / duration) if duration > 0 else 0.0,
            "duty_factor": [round(float(x), 4) for x in c.mean(axis=0)],
            "gait": gait["gait"],
            "gait_period_s": stride_period(self.time, c),
            "pair_agreement": {k: round(v, 4) for k, v in gait["pair_agreement"].items()},
            "wall_time_s": round(self.wall_time_s, 3),
        }
