"""The reference the MPC tracks: a contact schedule and a body/leg state trajectory.

Frames and units: world z up, ground at z = 0; positions m, velocities m/s, angles rad.
Euler angles ``eul = [yaw, pitch, roll]`` (ZYX, R = Rz(yaw) Ry(pitch) Rx(roll) body->world),
yaw unwrapped (continuous). Joint angles in the canonical convention of the target robot
(:mod:`quadretarget.robots.model`). Foot positions are foot-sphere centres: a foot resting
on the ground has z = robot.foot_radius.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import save_npz_atomic

STATE_DIM = 24


@dataclass(frozen=True)
class ContactSchedule:
    """Phases of constant contact, contiguous in time.

    contacts: [P,4] bool stance flags (FR, FL, HR, HL); start, end: [P] s, end[i] == start[i+1].
    """

    contacts: np.ndarray
    start: np.ndarray
    end: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.contacts, dtype=bool)
        s = np.asarray(self.start, dtype=float)
        e = np.asarray(self.end, dtype=float)
        if c.ndim != 2 or c.shape[1] != 4 or s.shape != (len(c),) or e.shape != (len(c),):
            raise QuadretargetError(
                f"contact schedule needs contacts [P,4], start [P], end [P]; got "
                f"{c.shape}, {s.shape}, {e.shape}"
            )
        if len(c) == 0:
            raise QuadretargetError("contact schedule has no phases")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(e))):
            raise QuadretargetError("contact schedule has non-finite phase times")
        if np.any(e <= s) or np.any(np.abs(s[1:] - e[:-1]) > 1e-9):
            raise QuadretargetError("contact schedule phases must be contiguous and of positive length")
        if not c.any():
            raise QuadretargetError("contact schedule has no stance at all: nothing can support the robot")
        object.__setattr__(self, "contacts", c)
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "end", e)

    @property
    def n_phases(self) -> int:
        return len(self.contacts)

    def phase_index(self, t: np.ndarray | float) -> np.ndarray:
        """Index of the phase holding time(s) ``t`` (clamped to the first/last phase)."""
        idx = np.searchsorted(self.end, np.asarray(t, dtype=float), side="right")
        return np.clip(idx, 0, self.n_phases - 1)

    def contact_at(self, t: np.ndarray | float) -> np.ndarray:
        """Stance flags [..., 4] at time(s) ``t``."""
        return self.contacts[self.phase_index(t)]

    @classmethod
    def from_samples(cls, time: np.ndarray, contact: np.ndarray) -> ContactSchedule:
        """Phases from per-sample contact flags [T,4] at uniform times [T]."""
        time = np.asarray(time, dtype=float)
        contact = np.asarray(contact, dtype=bool)
        if len(time) < 2:
            raise QuadretargetError("need at least two samples to build a contact schedule")
        dt = time[1] - time[0]
        change = np.flatnonzero(np.any(contact[1:] != contact[:-1], axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(time)]])
        return cls(contacts=contact[starts], start=time[starts], end=time[0] + ends * dt)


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

    def state24_at(self, t: np.ndarray | float) -> np.ndarray:
        """HKD state reference [..., 24] at time(s) t.

        [eul(3), pos(3), omega(3), vel(3), per leg qd(3)], where qd is the swing joint angles
        for a swinging leg and the world foot position (pos + foot_rel) for a stance leg, as
        the contact schedule says at t.
        """
        scalar = np.ndim(t) == 0
        r = self.interp(t)
        c = self.contact_at(np.atleast_1d(t))
        feet = r["pos"][:, None, :] + r["foot_rel"]
        joints = r["joint"].reshape(-1, 4, 3)
        qd = np.where(c[:, :, None], feet, joints).reshape(-1, 12)
        x = np.concatenate([r["eul"], r["pos"], r["omega"], r["vel"], qd], axis=1)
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
        try:
            with np.load(path, allow_pickle=False) as d:
                if "format" not in d or not str(d["format"]).startswith("quadretarget.Reference"):
                    raise QuadretargetError(f"{path} is not a quadretarget reference (.npz)")
                schedule = ContactSchedule(d["phase_contacts"], d["phase_start"], d["phase_end"])
                return cls(
                    robot=str(d["robot"]), source=str(d["source"]), time=d["time"], eul=d["eul"],
                    pos=d["pos"], omega=d["omega"], vel=d["vel"], joint=d["joint"],
                    foot_rel=d["foot_rel"], contact=d["contact"], schedule=schedule,
                )
        except QuadretargetError:
            raise
        except Exception as exc:  # zip/format errors from numpy
            raise QuadretargetError(f"cannot read reference {path}: {exc}") from None

    @classmethod
    def from_csv(cls, directory: str | Path, robot: str = "mini_cheetah") -> Reference:
        """Read the original controller's CSV reference (contact_post.csv, state_post.csv)."""
        from quadretarget.reference.csv_format import read_csv_reference

        return read_csv_reference(directory, robot)

    def to_csv(self, directory: str | Path) -> Path:
        """Write the original controller's CSV format into ``directory``."""
        from quadretarget.reference.csv_format import write_csv_reference

        return write_csv_reference(self, directory)
