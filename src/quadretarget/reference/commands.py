"""``quadretarget reference``: turn a policy roll-out into a reference for a target robot.

``quadretarget reference --rollout DIR --target mini_cheetah [--velocity-scale S]
[--max-height H] [--height-scale auto|K] [--dt DT] [--start-time T] --out FILE`` writes
the :class:`quadretarget.reference.Reference` as ``.npz`` (atomically; with ``--csv DIR``
also in the original CSV format).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from quadretarget.errors import QuadretargetError


def _height_scale(text: str) -> float | None:
    if text == "auto":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or a number, got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rollout", required=True, help="roll-out directory or rollout.npz")
    parser.add_argument("--target", default="mini_cheetah", help="target robot (registry name)")
    parser.add_argument(
        "--velocity-scale",
        type=float,
        default=1.0,
        help="scale on horizontal CoM velocity and stride (paper's pace: 0.5)",
    )
    parser.add_argument(
        "--max-height", type=float, default=None, help="cap on the CoM height, m (paper's pace: 0.28)"
    )
    parser.add_argument(
        "--height-scale",
        type=_height_scale,
        default=None,
        help="CoM height scale; 'auto' (default) = target/source nominal height",
    )
    parser.add_argument("--dt", type=float, default=0.011, help="reference step, s")
    parser.add_argument(
        "--start-time",
        type=float,
        default=0.25,
        help="roll-out time dropped at the start, s (the policy warm-up)",
    )
    parser.add_argument("--debounce-window", type=int, default=5)
    parser.add_argument("--debounce-threshold", type=float, default=0.5)
    parser.add_argument("--out", required=True, help="output .npz")
    parser.add_argument("--csv", default=None, help="also write the original CSV format here")


def run(args: argparse.Namespace) -> int:
    from quadretarget.reference.from_rollout import RolloutReferenceOptions, from_rollout
    from quadretarget.robots import get_robot

    if not str(args.out).endswith(".npz"):
        raise QuadretargetError(f"--out must name a .npz file, got {args.out}")
    target = get_robot(args.target)
    opts = RolloutReferenceOptions(
        dt=args.dt,
        start_time=args.start_time,
        velocity_scale=args.velocity_scale,
        height_scale=args.height_scale,
        max_height=args.max_height,
        debounce_window=args.debounce_window,
        debounce_threshold=args.debounce_threshold,
    )
    ref = from_rollout(args.rollout, target, opts)
    ref.save_npz(args.out)
    if args.csv:
        ref.to_csv(args.csv)
    info = {
        "robot": ref.robot,
        "samples": len(ref.time),
        "dt": ref.dt,
        "duration_s": round(ref.duration, 4),
        "phases": ref.schedule.n_phases,
        "mean_height": round(float(ref.pos[:, 2].mean()), 4),
        "mean_speed": round(float(np.linalg.norm(ref.vel[:, :2], axis=1).mean()), 4),
        "source": ref.source,
    }
    print(json.dumps(info))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
