"""The paper's tracking figure: vx, vy, z, roll, pitch, yaw; solid retargeted, dashed reference."""

from __future__ import annotations

from pathlib import Path

from quadretarget.core.log import ClosedLoopLog
from quadretarget.core.metrics import tracked_series

_LABELS = {
    "vx": "vx [m/s]", "vy": "vy [m/s]", "z": "z [m]",
    "roll": "roll [rad]", "pitch": "pitch [rad]", "yaw": "yaw [rad]",
}


def plot_tracking(log: ClosedLoopLog, path: str | Path, title: str = "") -> None:
    """Write the 3 x 2 tracking figure of ``log`` to ``path`` (PNG, matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = tracked_series(log)
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for ax, key in zip(axes.T.ravel(), _LABELS, strict=True):
        meas, ref = series[key]
        ax.plot(log.time, meas, "-", color="tab:blue", lw=1.0, label="retargeted")
        ax.plot(log.time, ref, "--", color="tab:red", lw=1.0, label="reference")
        ax.set_ylabel(_LABELS[key])
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
