"""Reference motion clips of the motion-imitation framework (JSON "Frames" files).

A clip holds ``N`` frames of 19 numbers: root position (3, m, world), root quaternion
(4, xyzw, world), 12 joint angles (legs FR, FL, RR, RL; URDF convention of the clip's
robot). On load the first frame's x, y are subtracted from every frame and quaternions are
normalised with ``w >= 0``. ``frame(t)`` interpolates (lerp for positions and joints, slerp
for the root rotation) and, with ``LoopMode`` "Wrap", repeats the clip, applying the cycle
offsets: each completed cycle adds the clip's net heading change (when
``EnableCycleOffsetRotation``) and its net x-y displacement (when
``EnableCycleOffsetPosition``, rotated by the accumulated heading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadretarget import quat
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import read_json_bounded

FRAME_SIZE = 19
POS = slice(0, 3)
ROT = slice(3, 7)
JOINTS = slice(7, 19)


@dataclass(frozen=True)
class MotionClip:
    """A loaded clip. ``frames`` (N, 19) as described in the module docstring."""

    frames: np.ndarray
    frame_duration: float  # s between frames
    wrap: bool
    cycle_offset_position: bool
    cycle_offset_rotation: bool
    name: str = ""

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def duration(self) -> float:
        """Length of one cycle, s: ``frame_duration * (N - 1)``."""
        return self.frame_duration * (self.num_frames - 1)

    @property
    def cycle_delta_pos(self) -> np.ndarray:
        """Root x-y displacement over one cycle (3,), z = 0."""
        d = self.frames[-1, POS] - self.frames[0, POS]
        d[2] = 0.0
        return d

    @property
    def cycle_delta_heading(self) -> float:
        """Root heading change over one cycle, rad."""
        q0 = self.frames[0, ROT]
        q1 = self.frames[-1, ROT]
        return quat.heading(quat.multiply(q1, quat.conjugate(q0)))

    def cycle_count(self, t: float) -> int:
        if not self.wrap:
            return 0
        return int(math.floor(t / self.duration))

    def _blend_index(self, t: float) -> tuple[int, int, float]:
        n = self.num_frames
        dur = self.duration
        if self.wrap:
            phase = t / dur
            phase -= math.floor(phase)
        else:
            phase = min(max(t / dur, 0.0), 1.0)
        f0 = int(phase * (n - 1))
        f1 = min(f0 + 1, n - 1)
        t0 = f0 * self.frame_duration
        t1 = f1 * self.frame_duration
        blend = 0.0 if t1 <= t0 else (phase * dur - t0) / (t1 - t0)
        return f0, f1, blend

    def _cycle_offsets(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        cache = self.__dict__.setdefault("_offset_cache", {})
        if count not in cache:
            cache[count] = self._compute_cycle_offsets(count)
        rot, pos = cache[count]
        return rot.copy(), pos.copy()

    def _compute_cycle_offsets(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        rot = quat.IDENTITY.copy()
        if self.cycle_offset_rotation:
            rot = quat.about_z(count * self.cycle_delta_heading)
        pos = np.zeros(3)
        if self.cycle_offset_position:
            if not self.cycle_offset_rotation:
                pos = count * self.cycle_delta_pos
            else:
                dh = self.cycle_delta_heading
                dp = self.cycle_delta_pos
                for i in range(count):  # no offset before the first cycle
                    pos = pos + quat.rotate(quat.about_z(i * dh), dp)
        return rot, pos

    def frame(self, t: float) -> np.ndarray:
        """The interpolated frame (19,) at clip time ``t`` (s), cycle offsets applied."""
        f0, f1, blend = self._blend_index(t)
        a = self.frames[f0]
        b = self.frames[f1]
        out = np.empty(FRAME_SIZE)
        out[POS] = (1.0 - blend) * a[POS] + blend * b[POS]
        out[ROT] = quat.slerp(a[ROT], b[ROT], blend)
        out[JOINTS] = (1.0 - blend) * a[JOINTS] + blend * b[JOINTS]
        count = self.cycle_count(t)
        if count != 0:
            rot, pos = self._cycle_offsets(count)
            out[ROT] = quat.multiply(rot, out[ROT])
            out[POS] = quat.rotate(rot, out[POS]) + pos
        return out


def load_motion(path: str | Path) -> MotionClip:
    """Read a motion-imitation JSON clip; a file that is not one raises QuadretargetError
    (as does one over :data:`~quadretarget.fileio.MAX_JSON_BYTES` or nested deeper than
    :data:`~quadretarget.fileio.MAX_JSON_DEPTH`: a clip is 2 deep)."""
    p = Path(path)
    data = read_json_bounded(p, "motion file")  # size and nesting bounded (fileio limits)
    if not isinstance(data, dict) or "Frames" not in data:
        raise QuadretargetError(f"motion file {p} has no 'Frames' entry")
    try:
        frames = np.array(data["Frames"], dtype=float)
    except (TypeError, ValueError):
        raise QuadretargetError(f"motion file {p}: 'Frames' is not a numeric table") from None
    if frames.ndim != 2 or frames.shape[1] != FRAME_SIZE or frames.shape[0] < 2:
        raise QuadretargetError(
            f"motion file {p}: 'Frames' must be N x {FRAME_SIZE} with N >= 2, got "
            f"{'x'.join(map(str, frames.shape))}"
        )
    if not np.all(np.isfinite(frames)):
        raise QuadretargetError(f"motion file {p}: 'Frames' holds NaN or inf")
    dt = data.get("FrameDuration")
    if not isinstance(dt, (int, float)) or not dt > 0:
        raise QuadretargetError(f"motion file {p}: 'FrameDuration' must be a positive number")
    loop = data.get("LoopMode", "Wrap")
    if loop not in ("Wrap", "Clamp"):
        raise QuadretargetError(f"motion file {p}: unknown LoopMode {loop!r}")
    frames[:, 0:2] -= frames[0, 0:2]
    for i in range(frames.shape[0]):
        q = frames[i, ROT]
        if np.linalg.norm(q) < 1e-9:
            raise QuadretargetError(f"motion file {p}: frame {i} has a zero quaternion")
        frames[i, ROT] = quat.standardize(quat.normalize(q))
    frames.setflags(write=False)
    return MotionClip(
        frames=frames,
        frame_duration=float(dt),
        wrap=loop == "Wrap",
        cycle_offset_position=bool(data.get("EnableCycleOffsetPosition", False)),
        cycle_offset_rotation=bool(data.get("EnableCycleOffsetRotation", False)),
        name=p.stem,
    )
