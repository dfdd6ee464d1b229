"""Pictures for the reproduction report: source poses replayed in PyBullet, snapshot sheets
(paper Fig. 3) and the baseline's fall (paper Fig. 4).

A roll-out stores the source robot's body pose (project body frame: origin, ZYX Euler
angles) and canonical joint angles at every policy step; :class:`PoseReplay` puts a robot
kinematically into such a pose in a :class:`~quadretarget.sim.pybullet_sim.PybulletSimulator`
(no stepping: ``reset`` sets the pose, zero velocity) and renders it, so a source frame is
drawn from exactly the recorded state. Times between samples are interpolated linearly
(yaw is unwrapped in the roll-out).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.errors import QuadretargetError

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot

FRAME_SIZE = (448, 336)  # width, height of one rendered frame (multiples of 16 for H.264)


def snapshot_times(duration: float, n: int = 5, margin: float = 0.05) -> np.ndarray:
    """``n`` evenly spaced times in [margin * duration, (1 - margin) * duration], s."""
    if not (np.isfinite(duration) and duration > 0) or n < 1:
        raise QuadretargetError(f"snapshot times need a positive duration, got {duration}")
    if n == 1:
        return np.array([0.5 * duration])
    return np.linspace(margin * duration, (1.0 - margin) * duration, n)


class PoseReplay:
    """Render ``robot`` in recorded poses: ``time`` (T,) s, ``body_pos`` (T, 3) world m,
    ``eul`` (T, 3) [yaw, pitch, roll] rad (yaw unwrapped), ``joint`` (T, 12) canonical rad."""

    def __init__(
        self,
        robot: Robot,
        time: np.ndarray,
        body_pos: np.ndarray,
        eul: np.ndarray,
        joint: np.ndarray,
    ) -> None:
        from quadretarget.sim.pybullet_sim import PybulletSimulator

        self.time = np.asarray(time, dtype=float)
        self.body_pos = np.asarray(body_pos, dtype=float)
        self.eul = np.asarray(eul, dtype=float)
        self.joint = np.asarray(joint, dtype=float)
        n = len(self.time)
        shapes = {"body_pos": (n, 3), "eul": (n, 3), "joint": (n, 12)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise QuadretargetError(f"pose replay: {name} must be {shape}")
        if n < 1 or np.any(np.diff(self.time) <= 0):
            raise QuadretargetError("pose replay: times must be increasing")
        self.robot = robot
        self.sim = PybulletSimulator(robot)

    @classmethod
    def from_rollout(cls, robot: Robot, rollout) -> PoseReplay:
        """Replay of a :class:`quadretarget.source.rollout.Rollout` of ``robot``."""
        return cls(robot, rollout.time, rollout.body_pos, rollout.eul, rollout.joint)

    def pose_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(body_pos (3,), eul (3,), joint (12,)) at time ``t`` (clamped to the record)."""
        tt = self.time
        t = float(np.clip(t, tt[0], tt[-1]))
        i = int(np.clip(np.searchsorted(tt, t, side="right") - 1, 0, max(len(tt) - 2, 0)))
        if len(tt) == 1:
            return self.body_pos[0], self.eul[0], self.joint[0]
        w = (t - tt[i]) / (tt[i + 1] - tt[i])
        w = float(np.clip(w, 0.0, 1.0))

        def lerp(a: np.ndarray) -> np.ndarray:
            return (1.0 - w) * a[i] + w * a[i + 1]

        return lerp(self.body_pos), lerp(self.eul), lerp(self.joint)

    def place(self, t: float) -> None:
        """Put the robot into its pose at ``t``."""
        pos, eul, q = self.pose_at(t)
        self.sim.reset(pos, eul, q)

    def render(self, t: float, width: int = FRAME_SIZE[0], height: int = FRAME_SIZE[1]):
        """(height, width, 3) uint8 image of the pose at ``t``."""
        self.place(t)
        return self.sim.render(width, height)

    def close(self) -> None:
        self.sim.close()


def compose_snapshots(
    rows: Sequence[tuple[str, Sequence[np.ndarray | str]]],
    times: Sequence[float],
    path: str | Path,
    title: str = "",
) -> None:
    """One PNG: a row of frames per (label, frames) in ``rows``, a column per time. A frame
    given as a string (e.g. "fell at 0.8 s": the run never got there) is drawn as a grey
    panel with that text."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows, n_cols = len(rows), len(times)
    if n_rows == 0 or n_cols == 0:
        raise QuadretargetError("a snapshot sheet needs at least one row and one time")
    for label, frames in rows:
        if len(frames) != n_cols:
            raise QuadretargetError(f"snapshot row {label!r} has {len(frames)} frames, not {n_cols}")
    images = [np.asarray(f) for _, frames in rows for f in frames if not isinstance(f, str)]
    h, w = images[0].shape[:2] if images else (FRAME_SIZE[1], FRAME_SIZE[0])
    fig_w = 2.4 * n_cols
    fig_h = fig_w / n_cols * h / w * n_rows + 0.6
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(fig_w, fig_h), squeeze=False)
    for r, (label, frames) in enumerate(rows):
        for c, frame in enumerate(frames):
            ax = axes[r, c]
            if isinstance(frame, str):
                ax.imshow(np.full((h, w, 3), 200, dtype=np.uint8))
                ax.text(w / 2, h / 2, frame, ha="center", va="center", fontsize=9)
            else:
                ax.imshow(np.asarray(frame, dtype=np.uint8))
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"t = {times[c]:.2f} s", fontsize=9)
            if c == 0:
                ax.set_ylabel(label, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_baseline_fall(
    time: np.ndarray,
    height: np.ndarray,
    rpy: np.ndarray,
    fell_at: float | None,
    nominal_height: float,
    path: str | Path,
    title: str = "",
) -> None:
    """Base height and roll/pitch of the baseline over time (3 stacked panels), the fall
    time as a vertical line, the target's nominal height dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    series = [
        (height, "base height [m]", nominal_height),
        (np.degrees(np.unwrap(rpy[:, 0])), "roll [deg]", None),
        (np.degrees(np.unwrap(rpy[:, 1])), "pitch [deg]", None),
    ]
    for ax, (y, label, nominal) in zip(axes, series, strict=True):
        ax.plot(time, y, "-", color="tab:blue", lw=1.2)
        if nominal is not None:
            ax.axhline(nominal, ls="--", color="tab:gray", lw=1.0, label="nominal")
            ax.legend(loc="best", fontsize=8)
        if fell_at is not None:
            ax.axvline(fell_at, color="tab:red", lw=1.0)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    if fell_at is not None:
        axes[0].set_title(f"falls at {fell_at:.2f} s (red line)", fontsize=9)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
