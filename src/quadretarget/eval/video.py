"""Offscreen video of a closed-loop run: frames from ``Simulator.render`` into an mp4
(:class:`VideoRecorder`; :class:`VideoObserver` records a run as it goes)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.runtime.observers import Observer

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.sim import SimState, Simulator


class VideoRecorder:
    """Streams RGB frames (H, W, 3) uint8 to an H.264 mp4 through imageio-ffmpeg."""

    def __init__(self, path: str | Path, fps: float, width: int = 640, height: int = 480):
        import imageio.v2 as imageio

        self.path = Path(path)
        self.width, self.height = int(width), int(height)
        self.frames = 0
        self._writer = imageio.get_writer(
            str(self.path), fps=float(fps), codec="libx264", quality=7,
            macro_block_size=16, ffmpeg_log_level="error",
        )

    def add(self, frame: np.ndarray) -> None:
        frame = np.asarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"a frame must be (H, W, 3) uint8, got {frame.shape}")
        self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> None:
        self._writer.close()


def frame_stride(control_dt: float, fps: float = 30.0) -> tuple[int, float]:
    """Control ticks between frames for about ``fps`` frames per simulated second, and the
    exact frame rate that gives real-time playback."""
    stride = max(1, round(1.0 / (fps * control_dt)))
    return stride, 1.0 / (stride * control_dt)


class VideoObserver(Observer):
    """Closed-loop observer: every ``stride`` ticks (about 30 frames per simulated second)
    a frame of the simulator into ``path`` (mp4)."""

    def __init__(self, path: str | Path, control_dt: float) -> None:
        self.stride, fps = frame_stride(control_dt)
        self.recorder = VideoRecorder(path, fps)
        self.sim: Simulator | None = None

    def on_start(self, sim: Simulator, n_stand: int, n_ticks: int) -> None:
        self.sim = sim

    def on_tick(self, k: int, n: int, state: SimState) -> None:
        if self.sim is not None and k % self.stride == 0:
            self.recorder.add(self.sim.render(self.recorder.width, self.recorder.height))

    def close(self) -> None:
        self.recorder.close()


CAPTION_HEIGHT = 22  # px of the dark strip a caption is written on


def caption(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 with ``text`` in white on a dark strip along its top."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(np.asarray(frame, dtype=np.uint8))
    draw = ImageDraw.Draw(img)
    draw.rectangle((0, 0, img.width, CAPTION_HEIGHT), fill=(30, 30, 30))
    draw.text((6, 5), text, fill=(255, 255, 255))
    return np.asarray(img)
