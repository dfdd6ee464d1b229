"""The reference the MPC tracks: a contact schedule and a body/leg state trajectory.

File formats: ``.npz`` (:meth:`Reference.save_npz` / :meth:`Reference.load_npz`, format
``quadretarget.Reference/1``) and the original controller's CSV pair
(:meth:`Reference.from_csv` / :meth:`Reference.to_csv`, :mod:`quadretarget.core.csv_format`).

Frames and units: world z up, ground at z = 0; positions m, velocities m/s, angles rad.
Euler angles ``eul = [yaw, pitch, roll]`` (ZYX, R = Rz(yaw) Ry(pitch) Rx(roll) body->world),
yaw unwrapped (continuous). Joint angles in the canonical convention of the target robot
(:mod:`quadretarget.robots.model`). Foot positions are foot-sphere centres: a foot resting
on the ground has z = robot.foot_radius.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from quadretarget.core import csv_format, reftable
from quadretarget.core.schedule import ContactSchedule
from quadretarget.core.state import NX, leg_coordinates, pack
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import load_npz_bounded, save_npz_atomic

# the arrays of a reference .npz (Reference.save_npz)
_NPZ_FIELDS = ("format", "robot", "source", "time", "eul", "pos", "omega", "vel", "joint",
               "foot_rel", "contact", "phase_contacts", "phase_start", "phase_end")

STATE_DIM = NX

__all__ = ["STATE_DIM", "ContactSchedule", "Reference"]


@dataclass(frozen=True)
class Reference:
    """State reference for a target robot, sampled at a uniform step ``dt``.

    Fields (T samples):
      robot: name of the target robot (registry name).
      time [T] s, uniform, time[0] = 0 by convention.
      eul [T,3] rad (yaw, pitch, roll; yaw unwrapped).
      pos [T,3] m, CoM position, world.
      omega [T,3] rad/s, body angular velocity, body frame.
      vel [T,3] m/s, CoM velocity, world.
      joint [T,12] rad, canonical joint angles (meaningful while a leg swings).
      foot_rel [T,4,3] m, foot position minus CoM, world axes (meaningful in stance).
      contact [T,4] bool stance flags, consistent with ``schedule``.
      schedule: the phases.
      source: free text: where this reference came from.
    """

    robot: str
    time: np.ndarray
    eul: np.ndarray
    pos: np.ndarray
    omega: np.ndarray
    vel: np.ndarray
    joint: np.ndarray
    foot_rel: np.ndarray
    contact: np.ndarray
    schedule: ContactSchedule
    source: str = ""
    dt: float = field(init=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        n = len(t)
        if t.ndim != 1 or n < 2:
            raise QuadretargetError("reference needs a time vector with at least two samples")
        shapes = {"eul": (n, 3), "pos": (n, 3), "omega": (n, 3), "vel": (n, 3),
                  "joint": (n, 12), "foot_rel": (n, 4, 3), "contact": (n, 4)}
        for name, shape in shapes.items():
            arr = np.asarray(getattr(self, name), dtype=bool if name == "contact" else float)
            if arr.shape != shape:
                raise QuadretargetError(f"reference field {name} has shape {arr.shape}, expected {shape}")
            if name != "contact" and not np.all(np.isfinite(arr)):
                raise QuadretargetError(f"reference field {name} contains NaN or inf")
            object.__setattr__(self, name, arr)
        if not np.all(np.isfinite(t)):
            raise QuadretargetError("reference time contains NaN or inf")
        dt = np.diff(t)
        if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * max(1.0, dt.mean()):
            raise QuadretargetError("reference time must be uniform and increasing")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "dt", float(dt.mean()))
        if not self.contact.any():
            raise QuadretargetError("reference has no stance at all: nothing can support the robot")

    # -- queries ---------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Covered time span, s (from time[0] to the end of the last phase)."""
        return float(max(self.time[-1], self.schedule.end[-1]) - self.time[0])

    def require_duration(
        self, seconds: float, what: str = "one MPC horizon", where: str = "reference"
    ) -> None:
        if self.duration < seconds - 1e-9:
            raise QuadretargetError(
                f"{where} is {self.duration:.3f} s long, shorter than {what} ({seconds:.3f} s)"
            )

    def contact_at(self, t: np.ndarray | float) -> np.ndarray:
        """Stance flags [..., 4] at time(s) t (from the schedule)."""
        return self.schedule.contact_at(t)

    def interp(self, t: np.ndarray | float) -> dict[str, np.ndarray]:
        """Linear interpolation of every state field at time(s) t (clamped to the range)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.clip((t - self.time[0]) / self.dt, 0.0, len(self.time) - 1.0)
        i0 = np.minimum(np.floor(s).astype(int), len(self.time) - 2)
        w = (s - i0)
        out = {}
        for name in ("eul", "pos", "omega", "vel", "joint", "foot_rel"):
            a = getattr(self, name)
            ww = w.reshape((-1,) + (1,) * (a.ndim - 1))
            out[name] = (1 - ww) * a[i0] + ww * a[i0 + 1]
        return out

    @cached_property
    def table(self) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray]:
        """``(time0, dt, table, end, contacts)``: this reference for numba kernels
        (:mod:`quadretarget.core.reftable`), built on first use."""
        return reftable.reference_table(self)

    def state24_at(self, t: np.ndarray | float) -> np.ndarray:
        """HKD state reference [..., 24] at time(s) t.

        Layout :mod:`quadretarget.core.state`: a swinging leg holds its joint angles, a stance
        leg its world foot position (pos + foot_rel), as the contact schedule says at t.
        A single time is sampled by index in one kernel (:func:`reftable.state24`, the
        same arithmetic as :meth:`interp` and ``contact_at``).
        """
        scalar = type(t) is float or np.ndim(t) == 0
        if scalar:
            out = np.empty(NX)
            reftable.state24(float(t), *self.table, out)
            return out
        r = self.interp(t)
        c = self.contact_at(np.atleast_1d(t))
        feet = r["pos"][:, None, :] + r["foot_rel"]
        x = pack(r["eul"], r["pos"], r["omega"], r["vel"], leg_coordinates(c, feet, r["joint"]))
        return x[0] if scalar else x

    # -- persistence -----------------------------------------------------------------------
    def save_npz(self, path: str | Path) -> Path:
        """Write to ``path`` (.npz) atomically."""
        return save_npz_atomic(
            path, format="quadretarget.Reference/1", robot=self.robot, source=self.source,
            time=self.time, eul=self.eul, pos=self.pos, omega=self.omega, vel=self.vel,
            joint=self.joint, foot_rel=self.foot_rel, contact=self.contact,
            phase_contacts=self.schedule.contacts, phase_start=self.schedule.start,
            phase_end=self.schedule.end,
        )

    @classmethod
    def load_npz(cls, path: str | Path) -> Reference:
        path = Path(path)
        if not path.is_file():
            raise QuadretargetError(f"reference file not found: {path}")
        d = load_npz_bounded(path, "reference file")  # sizes checked before reading
        if "format" not in d or not str(d["format"]).startswith("quadretarget.Reference"):
            raise QuadretargetError(f"{path} is not a quadretarget reference (.npz)")
        missing = [k for k in _NPZ_FIELDS if k not in d]
        if missing:
            raise QuadretargetError(f"reference file {path} lacks {', '.join(missing)}")
        try:
            schedule = ContactSchedule(d["phase_contacts"], d["phase_start"], d["phase_end"])
            return cls(
                robot=str(d["robot"]), source=str(d["source"]), time=d["time"], eul=d["eul"],
                pos=d["pos"], omega=d["omega"], vel=d["vel"], joint=d["joint"],
                foot_rel=d["foot_rel"], contact=d["contact"], schedule=schedule,
            )
        except QuadretargetError as exc:
            raise QuadretargetError(f"reference file {path}: {exc}") from None
        except (ValueError, TypeError, IndexError) as exc:  # shapes numpy cannot use
            raise QuadretargetError(f"reference file {path} is malformed: {exc}") from None

    @classmethod
    def from_csv(cls, directory: str | Path, robot: str = "mini_cheetah") -> Reference:
        """Read the original controller's CSV reference (contact_post.csv, state_post.csv)
        in ``directory``, for target ``robot`` (:mod:`quadretarget.core.csv_format`)."""
        return cls(**csv_format.read_fields(directory, robot))

    def to_csv(self, directory: str | Path) -> Path:
        """Write the original controller's CSV format into ``directory`` (atomically)."""
        return csv_format.write(self, directory)
