"""Perturbations of a closed-loop run, typed: what the simulated robot, its ground and its
sensors have that the controller's model does not.

One :class:`Perturbations` holds them all; its defaults are "none", and a run with the
defaults is bit-identical to a run without any. Where each one acts:

- in the simulator (:mod:`quadretarget.sim`): ``payload_kg`` at ``payload_offset`` (base
  frame, m, from the base's CoM), ``friction``, ``motor_strength`` (every motor delivers
  that share of the commanded, clipped torque), ``joint_damping`` (N m s/rad added to every
  joint's viscous damping), ``terrain_rms`` (MuJoCo only: a height field of that RMS
  height, seeded by ``terrain_seed``);
- in the closed loop (:mod:`quadretarget.runtime`): ``pushes`` (a base velocity change at
  a reference time), ``latency`` (s added to every plan's lag) and the sensor noise
  ``imu_noise`` / ``encoder_noise`` (multiples of the ``sensors`` preset's noise, seeded by
  ``noise_seed``; None: the state mode's default, 0 with the true state).

:func:`perturbations_from_dict` builds one from a mapping (a sweep spec's entry, the
command line's options) and checks every value: bad input is one
:class:`~quadretarget.errors.QuadretargetError` line.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.errors import QuadretargetError

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.schedule import ContactSchedule

MAX_PUSH = 5.0  # m/s, the largest base velocity change accepted
MAX_TERRAIN_RMS = 0.1  # m
MAX_NOISE = 100.0  # multiple of the sensors preset's noise


@dataclasses.dataclass(frozen=True)
class Push:
    """A push: at reference time ``time`` s the base's velocity changes by ``dv`` m/s
    horizontally, towards ``direction`` degrees in the robot's heading frame (0 forward, 90
    left, 180 backward, 270 right) at that moment.

    ``phase`` (in [0, 1), None: none) times the push within a stride of the reference
    instead: it comes at ``t_d + phase T``, where ``t_d`` is the first touchdown at or
    after ``time`` of the first leg (FR, FL, HR, HL order) that has two touchdowns after
    ``time`` in the schedule, and ``T`` the time to that leg's next touchdown (one stride);
    without such a leg (a stand) at ``time`` (:meth:`at`)."""

    time: float
    dv: float
    direction: float = 0.0
    phase: float | None = None

    def at(self, schedule: ContactSchedule | None) -> float:
        """The push's reference time, s, on ``schedule`` (None, or no phase: ``time``)."""
        if self.phase is None or schedule is None:
            return self.time
        stride = stride_after(schedule, self.time)
        if stride is None:
            return self.time
        return stride[0] + self.phase * (stride[1] - stride[0])


def stride_after(schedule: ContactSchedule, t: float) -> tuple[float, float] | None:
    """(first, next) touchdown times, s, of the first leg (FR, FL, HR, HL order) with two
    touchdowns (swing -> stance phase switches) at or after ``t``; None without one."""
    c = np.asarray(schedule.contacts, dtype=bool)
    start = np.asarray(schedule.start, dtype=float)
    for leg in range(c.shape[1]):
        down = np.flatnonzero(c[1:, leg] & ~c[:-1, leg]) + 1
        times = start[down]
        times = times[times >= t - 1e-12]
        if len(times) >= 2:
            return float(times[0]), float(times[1])
    return None


@dataclasses.dataclass(frozen=True)
class Perturbations:
    """See the module docstring. All defaults: no perturbation."""

    pushes: tuple[Push, ...] = ()
    payload_kg: float | None = None
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction: float | None = None
    latency: float = 0.0
    motor_strength: float = 1.0
    joint_damping: float = 0.0
    imu_noise: float | None = None
    encoder_noise: float | None = None
    noise_seed: int = 0
    terrain_rms: float = 0.0
    terrain_seed: int = 0

    def __post_init__(self) -> None:
        for p in self.pushes:
            _finite("push time", p.time, lo=0.0)
            _finite("push dv", p.dv, lo=0.0, hi=MAX_PUSH)
            _finite("push direction", p.direction)
            if p.phase is not None:
                _finite("push phase", p.phase, lo=0.0, hi=1.0)
                if p.phase >= 1.0:
                    raise QuadretargetError(f"push phase must be in [0, 1), got {p.phase!r}")
        if self.payload_kg is not None:
            _finite("payload_kg", self.payload_kg, lo=0.0)
        if len(self.payload_offset) != 3:
            raise QuadretargetError(f"payload_offset must be 3 numbers (m), got {self.payload_offset}")
        for v in self.payload_offset:
            _finite("payload_offset", v, lo=-1.0, hi=1.0)
        if self.friction is not None:  # its upper bound: sim.params.check_friction
            _finite("friction", self.friction, lo=0.0, open_lo=True)
        _finite("latency", self.latency, lo=0.0, hi=1.0)
        _finite("motor_strength", self.motor_strength, lo=0.0, hi=2.0, open_lo=True)
        _finite("joint_damping", self.joint_damping, lo=0.0, hi=100.0)
        for name in ("imu_noise", "encoder_noise"):
            v = getattr(self, name)
            if v is not None:
                _finite(name, v, lo=0.0, hi=MAX_NOISE)
        _finite("terrain_rms", self.terrain_rms, lo=0.0, hi=MAX_TERRAIN_RMS)
        for name in ("noise_seed", "terrain_seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise QuadretargetError(f"{name} must be an integer >= 0, got {v!r}")

    @property
    def in_simulator(self) -> bool:
        """True if the simulated model itself differs (beyond payload at the CoM and
        friction, which the simulators took before)."""
        return (self.motor_strength != 1.0 or self.joint_damping != 0.0
                or self.terrain_rms > 0.0 or any(self.payload_offset))

    def label(self) -> str:
        """A short text of what differs from none (``"none"`` if nothing)."""
        base = Perturbations()
        parts = []
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v == getattr(base, f.name):
                continue
            if f.name == "pushes":
                v = ";".join(f"{p.dv:g}m/s@{p.direction:g}deg,t={p.time:g}"
                             + ("" if p.phase is None else f",phase={p.phase:g}") for p in v)
            parts.append(f"{f.name}={v}")
        return " ".join(parts) or "none"


def _finite(name: str, v: Any, lo: float | None = None, hi: float | None = None,
            open_lo: bool = False) -> None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = math.nan
    bad = not math.isfinite(x) or isinstance(v, bool)
    if lo is not None and (x < lo or (open_lo and x <= lo)):
        bad = True
    if hi is not None and x > hi:
        bad = True
    if bad:
        lo_s = "" if lo is None else (f" > {lo:g}" if open_lo else f" >= {lo:g}")
        hi_s = "" if hi is None else f" <= {hi:g}"
        raise QuadretargetError(f"{name} must be a finite number{lo_s}{hi_s}, got {v!r}")


FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Perturbations))


def push_from_dict(data: Any, where: str = "push") -> Push:
    """A :class:`Push` from ``{time, dv, direction, phase}`` (direction optional, degrees;
    phase optional, the share of a stride after ``time``'s next touchdown)."""
    if not isinstance(data, dict):
        raise QuadretargetError(f"{where} must be a mapping with time, dv, direction; got {data!r}")
    unknown = sorted(set(data) - {"time", "dv", "direction", "phase"})
    if unknown or "time" not in data or "dv" not in data:
        raise QuadretargetError(
            f"{where} needs keys time, dv (and optionally direction, phase), got {sorted(data)}")
    for k in data:
        if not (k == "phase" and data[k] is None):
            _finite(f"{where} {k}", data[k])
    phase = data.get("phase")
    return Push(time=float(data["time"]), dv=float(data["dv"]),
                direction=float(data.get("direction", 0.0)),
                phase=None if phase is None else float(phase))


def perturbations_from_dict(data: Any, where: str = "perturbations") -> Perturbations:
    """Checked :class:`Perturbations` from a mapping of its field names (``pushes``: a list
    of :func:`push_from_dict` mappings; ``push``: one of them). None or ``{}``: none."""
    if data is None or data == "none":
        return Perturbations()
    if not isinstance(data, dict):
        raise QuadretargetError(f"{where} must be a mapping of {', '.join(FIELDS)}; got {data!r}")
    data = dict(data)
    if "push" in data:
        if "pushes" in data:
            raise QuadretargetError(f"{where}: give push or pushes, not both")
        data["pushes"] = [data.pop("push")]
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise QuadretargetError(
            f"unknown perturbation(s) {', '.join(unknown)} in {where} (known: push, {', '.join(FIELDS)})")
    kw: dict[str, Any] = {}
    for k, v in data.items():
        if k == "pushes":
            if not isinstance(v, (list, tuple)):
                raise QuadretargetError(f"{where}.pushes must be a list of pushes")
            kw[k] = tuple(push_from_dict(p, f"{where}.pushes[{i}]") for i, p in enumerate(v))
        elif k == "payload_offset":
            if not isinstance(v, (list, tuple)) or len(v) != 3:
                raise QuadretargetError(f"{where}.payload_offset must be 3 numbers (m), got {v!r}")
            for x in v:
                _finite(f"{where}.payload_offset", x)
            kw[k] = (float(v[0]), float(v[1]), float(v[2]))
        elif k in ("noise_seed", "terrain_seed"):
            kw[k] = v
        elif v is None:
            kw[k] = None
        else:
            _finite(f"{where}.{k}", v)
            kw[k] = float(v)
    return Perturbations(**kw)
