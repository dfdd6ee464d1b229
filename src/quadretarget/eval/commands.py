"""``quadretarget retarget``: run HKD-MPC on a target robot along a reference.

Writes ``DIR/metrics.json``, ``DIR/log.npz``, ``DIR/tracking.png`` and, with ``--video``,
``DIR/video.mp4``. Everything is validated before ``DIR`` is created; files are written
under temporary names and renamed, so bad input leaves no output behind.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadretarget.errors import QuadretargetError
from quadretarget.eval.checks import check_duration, check_out_dir, json_safe

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.control.settings import ControlSettings
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot

def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--reference", required=True, metavar="FILE_OR_DIR",
        help="reference .npz, roll-out directory (rollout.npz) or original CSV directory"
        " (contact_post.csv, state_post.csv)",
    )
    parser.add_argument(
        "--target", default="mini_cheetah", help="target robot (default: %(default)s)"
    )
    _common_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")


def _common_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim", choices=("mujoco", "pybullet"), default="mujoco")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="seconds of the reference to track (default: all of it)")
    parser.add_argument("--preset", default="control_default", metavar="NAME",
                        help="closed-loop preset (control gains, MPC preset name)")
    parser.add_argument("--latency", type=float, default=None, metavar="S",
                        help="fixed policy lag instead of the measured solve time")
    parser.add_argument("--video", action="store_true", help="also write DIR/video.mp4")


# --------------------------------------------------------------------------- input


def load_reference(path: str | Path, robot: Robot, settings: ControlSettings) -> Reference:
    """Read a reference for ``robot`` (``quadretarget.reference.load_reference``: a .npz,
    a roll-out directory or an original CSV directory) and check it can be tracked."""
    from quadretarget.reference import load_reference as read_reference

    ref = read_reference(path, robot)
    validate_reference(ref, robot, settings, str(path))
    return ref


def validate_reference(
    ref: Reference, robot: Robot, settings: ControlSettings, where: str = "reference"
) -> None:
    """Raise :class:`QuadretargetError` unless ``robot`` can track ``ref`` with the MPC of
    ``settings``: made for that robot and at least one horizon long (NaN and schedules
    without stance are refused when a :class:`Reference` is made)."""
    from quadretarget.mpc import load_mpc_settings

    if ref.robot != robot.name:
        raise QuadretargetError(
            f"{where} is a reference for {ref.robot!r}, not for target {robot.name!r}"
            " (make one with `quadretarget reference --target`)"
        )
    ref.require_duration(load_mpc_settings(settings.mpc_preset).horizon, where=where)








# --------------------------------------------------------------------------- running


def execute(
    robot: Robot,
    reference: Reference,
    out: str | Path,
    sim_kind: str = "mujoco",
    duration: float | None = None,
    settings: ControlSettings | None = None,
    latency: float | None = None,
    video: bool = False,
    progress: bool = True,
    title: str = "",
) -> dict[str, Any]:
    """Run the closed loop and write the output files into ``out``; returns the metrics."""
    from tqdm import tqdm

    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.closed_loop import run_closed_loop
    from quadretarget.eval.metrics import compute_metrics
    from quadretarget.eval.plots import plot_tracking
    from quadretarget.eval.video import VideoRecorder, frame_stride
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.sim import make_simulator

    settings = settings or load_control_settings()
    out = check_out_dir(out)
    check_duration(duration)
    if duration is not None:
        duration = min(float(duration), float(reference.duration))
    mpc = HKDMPC(robot, reference, load_mpc_settings(settings.mpc_preset))
    sim = make_simulator(sim_kind, robot, control_dt=settings.control_dt)
    tmp = Path(tempfile.mkdtemp(prefix=".quadretarget-", dir=out.resolve().parent))
    recorder = None
    try:
        stride = 0
        on_frame = None
        if video:
            stride, fps = frame_stride(settings.control_dt)
            recorder = VideoRecorder(tmp / "video.mp4", fps)

            def on_frame(_state: Any) -> None:
                recorder.add(sim.render(recorder.width, recorder.height))

        bar = tqdm(total=1, unit="tick", file=sys.stderr, disable=not progress,
                   desc=f"{robot.name} {sim_kind}", mininterval=0.5, leave=True)

        def on_tick(k: int, n: int) -> None:
            if bar.total != n:
                bar.total = n
            if k % 50 == 0 or k == n - 1:
                bar.update(k + 1 - bar.n)

        log = run_closed_loop(robot, reference, sim, mpc, settings, duration=duration,
                              latency=latency, on_tick=on_tick, on_frame=on_frame,
                              frame_every=stride)
        bar.close()
        if recorder is not None:
            recorder.close()
            recorder = None
        metrics = compute_metrics(log)
        metrics.update(
            target=robot.name, sim=sim_kind, reference=str(getattr(reference, "source", "")),
            latency_s=latency,
        )
        (tmp / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2) + "\n")
        log.save_npz(str(tmp / "log.npz"))
        plot_tracking(log, tmp / "tracking.png", title=title or f"{robot.name} ({sim_kind})")
        out.mkdir(parents=True, exist_ok=True)
        for f in sorted(tmp.iterdir()):
            os.replace(f, out / f.name)
        return metrics
    finally:
        if recorder is not None:
            recorder.close()
        sim.close()
        shutil.rmtree(tmp, ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    from quadretarget.control.settings import load_control_settings
    from quadretarget.robots import get_robot

    robot = get_robot(args.target)
    settings = load_control_settings(args.preset)
    reference = load_reference(args.reference, robot, settings)
    check_out_dir(args.out)
    check_duration(args.duration)
    metrics = execute(robot, reference, args.out, sim_kind=args.sim, duration=args.duration,
                      settings=settings, latency=args.latency, video=args.video)
    _print_summary(metrics, args.out)
    return 0


def _print_summary(m: dict[str, Any], out: str | Path) -> None:
    rms = m["rms"]
    parts = " ".join(f"{k}={v:.3f}" for k, v in rms.items() if v is not None)
    state = f"FELL at {m['survived_s']:.2f} s ({m['fall_reason']})" if m["fell"] else "no fall"
    print(f"{state}; survived {m['survived_s']:.2f}/{m['duration_s']:.2f} s; rms {parts}")
    print(f"solve ms median {m['solve_ms']['median']:.2f} p90 {m['solve_ms']['p90']:.2f}"
          f" max {m['solve_ms']['max']:.2f}; realtime factor {m['realtime_factor']:.2f}")
    print(f"wrote {out}")
