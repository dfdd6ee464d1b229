"""Offscreen video of a closed-loop run: frames from ``Simulator.render`` into an mp4."""

from __future__ import annotations

from pathlib import Path

import numpy as np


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
