"""Velocity-command schedules (``--commands SPEC``): what a command policy is asked to do.

SPEC is one of:

- ``vx,vy,wz``: a constant command (m/s forward, m/s to the left, rad/s counter-clockwise;
  base heading frame), held for the roll-out's ``--duration`` (default
  :data:`CONSTANT_DURATION_S`);
- ``demo``: :data:`DEMO_SCHEDULE`, the default demonstration (stand 1 s, 0.5 m/s 4 s,
  1.0 m/s 4 s, a 1 rad/s turn at 0.5 m/s 4 s, sideways 0.3 m/s 3 s, stop 2 s);
- a YAML file of segments, a list or a mapping ``segments:`` of them, each
  ``{duration: S, vx: .., vy: .., wz: .., ramp: S}`` (speeds default 0; ``ramp``, default 0,
  s over which the command moves linearly from the previous segment's to this one's).

A schedule's length is the sum of its segments'; ``--duration`` cuts it, or holds its last
command to that length.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quadretarget.config import from_dict
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import read_text_bounded

__all__ = ["CONSTANT_DURATION_S", "DEMO_SCHEDULE", "CommandSchedule", "Segment", "parse_commands"]

CONSTANT_DURATION_S = 8.0  # s, a constant command's roll-out unless --duration says otherwise
MAX_SCHEDULE_S = 3600.0  # s, the longest schedule read
MAX_SEGMENTS = 10_000
MAX_SPEED = 20.0  # m/s or rad/s: a larger command is a typing error


@dataclasses.dataclass(frozen=True)
class Segment:
    """``duration`` s of the command (``vx``, ``vy`` m/s, ``wz`` rad/s), reached from the
    previous segment's over its first ``ramp`` s."""

    duration: float
    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0
    ramp: float = 0.0
    label: str = ""

    @property
    def command(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.wz])


@dataclasses.dataclass(frozen=True)
class CommandSchedule:
    """Segments in order; ``spec``: the text it was read from (recorded in the roll-out)."""

    segments: tuple[Segment, ...]
    spec: str = ""

    @property
    def duration(self) -> float:
        return float(sum(s.duration for s in self.segments))

    def at(self, t: np.ndarray | float) -> np.ndarray:
        """The command [3] at time ``t`` s (or [N,3] at times [N]); after the end, the last."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((tt.size, 3))
        starts = np.cumsum([0.0] + [s.duration for s in self.segments[:-1]])
        prev = np.zeros(3)
        previous = []
        for s in self.segments:
            previous.append(prev)
            prev = s.command
        idx = np.clip(np.searchsorted(starts, tt, side="right") - 1, 0, len(self.segments) - 1)
        for i, seg in enumerate(self.segments):
            m = idx == i
            if not np.any(m):
                continue
            w = np.ones(int(m.sum())) if seg.ramp <= 0 else np.clip((tt[m] - starts[i]) / seg.ramp, 0, 1)
            out[m] = previous[i] + w[:, None] * (seg.command - previous[i])
        return out[0] if np.ndim(t) == 0 else out

    def with_duration(self, duration: float | None) -> CommandSchedule:
        """Cut at ``duration`` s, or the last command held to it (None: as it is)."""
        if duration is None:
            return self
        d = float(duration)
        segs, t = [], 0.0
        for s in self.segments:
            if t >= d - 1e-12:
                break
            segs.append(dataclasses.replace(s, duration=min(s.duration, d - t),
                                            ramp=min(s.ramp, d - t)))
            t += s.duration
        if t < d - 1e-12:
            last = self.segments[-1]
            segs.append(Segment(d - t, last.vx, last.vy, last.wz, 0.0, "held"))
        return CommandSchedule(tuple(segs), self.spec)

    def describe(self) -> list[dict[str, Any]]:
        """JSON-able segments (the roll-out's summary)."""
        return [{k: v for k, v in dataclasses.asdict(s).items() if v or k == "duration"}
                for s in self.segments]


DEMO_SCHEDULE = CommandSchedule((
    Segment(1.0, label="stand"),
    Segment(4.0, vx=0.5, ramp=0.5, label="walk 0.5 m/s"),
    Segment(4.0, vx=1.0, ramp=0.5, label="walk 1.0 m/s"),
    Segment(4.0, vx=0.5, wz=1.0, ramp=0.5, label="turn 1 rad/s at 0.5 m/s"),
    Segment(3.0, vy=0.3, ramp=0.5, label="sideways 0.3 m/s"),
    Segment(2.0, ramp=0.5, label="stop"),
), spec="demo")


def _segment(where: str, i: int, raw: Any) -> Segment:
    if not isinstance(raw, dict):
        raise QuadretargetError(f"{where}: segment {i} must be a mapping (duration, vx, vy, wz, ramp)")
    seg = from_dict(Segment, raw, f"{where} segment {i}")
    for key in ("duration", "vx", "vy", "wz", "ramp"):
        v = getattr(seg, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            what = "duration" if key in ("duration", "ramp") else "speed"
            raise QuadretargetError(f"{where}: segment {i} {key} must be a finite number"
                                    f" (a non-finite {what}), got {v!r}")
        if key in ("vx", "vy", "wz") and abs(v) > MAX_SPEED:
            raise QuadretargetError(f"{where}: segment {i} {key} {v:g} is beyond +-{MAX_SPEED:g}")
    if seg.duration <= 0:
        raise QuadretargetError(f"{where}: segment {i} has duration {seg.duration:g} s; a"
                                " duration must be positive")
    if not 0 <= seg.ramp <= seg.duration:
        raise QuadretargetError(f"{where}: segment {i} ramp {seg.ramp:g} s must be within"
                                f" 0 and its duration {seg.duration:g} s")
    return dataclasses.replace(seg, duration=float(seg.duration), vx=float(seg.vx),
                               vy=float(seg.vy), wz=float(seg.wz), ramp=float(seg.ramp),
                               label=str(seg.label))


def schedule_from_data(data: Any, where: str, spec: str = "") -> CommandSchedule:
    """A schedule from parsed YAML: a list of segments or ``{segments: [...]}``."""
    if isinstance(data, dict):
        unknown = sorted(set(data) - {"segments"})
        if unknown:
            raise QuadretargetError(f"unknown key(s) {', '.join(map(str, unknown))} in {where}"
                                    " (allowed: segments)")
        data = data.get("segments")
    if not isinstance(data, list) or not data:
        raise QuadretargetError(f"{where} must be a list of segments (or segments: [...])")
    if len(data) > MAX_SEGMENTS:
        raise QuadretargetError(f"{where} has {len(data)} segments (the limit is {MAX_SEGMENTS})")
    sched = CommandSchedule(tuple(_segment(where, i, s) for i, s in enumerate(data)), spec)
    if sched.duration > MAX_SCHEDULE_S:
        raise QuadretargetError(f"{where} lasts {sched.duration:g} s (the limit is {MAX_SCHEDULE_S:g} s)")
    return sched


def _constant(text: str) -> CommandSchedule | None:
    parts = text.split(",")
    if len(parts) != 3:
        return None
    try:
        v = [float(x) for x in parts]
    except ValueError:
        return None
    where = f"--commands {text}"
    return schedule_from_data([{"duration": CONSTANT_DURATION_S, "vx": v[0], "vy": v[1], "wz": v[2]}],
                              where, spec=text)


def parse_commands(spec: str | Path | None, duration: float | None = None) -> CommandSchedule:
    """The schedule of ``--commands SPEC`` (None: ``demo``), cut or held to ``duration`` s
    (see the module docstring)."""
    text = "demo" if spec is None else str(spec).strip()
    if text == "demo":
        sched = DEMO_SCHEDULE
    else:
        const = _constant(text)
        if const is not None:
            sched = const
        else:
            p = Path(text)
            if p.suffix.lower() not in (".yaml", ".yml") and not p.is_file():
                raise QuadretargetError(f"--commands {text!r} is neither vx,vy,wz (three numbers),"
                                        " 'demo' nor a YAML file of segments")
            where = f"command schedule {p}"
            raw = read_text_bounded(p, "command schedule", 4 << 20)
            try:
                data = yaml.safe_load(raw)
            except yaml.YAMLError as exc:
                raise QuadretargetError(f"{where} is not valid YAML: {' '.join(str(exc).split())[:160]}"
                                        ) from None
            sched = schedule_from_data(data, where, spec=str(p))
    if duration is not None and not (math.isfinite(duration) and 0 < duration <= MAX_SCHEDULE_S):
        raise QuadretargetError(f"--duration must be within 0 and {MAX_SCHEDULE_S:g} s, got {duration}")
    return sched.with_duration(duration)
