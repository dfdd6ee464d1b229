"""``quadretarget reference``: turn a policy roll-out into a reference for a target robot.

``quadretarget reference --rollout DIR --target mini_cheetah [--velocity-scale S]
[--max-height H] [--height-scale auto|K] [--dt DT] [--start-time T] [--stand-time S]
[--blend-time S] [--blend-out-time S] [--end-stand-time S] [--min-phase S]
[--max-single-stance S] [--max-leg-extension F] [--leg-gap SHARE|none]
[--slip-speed MPS|none] [--slip-yaw-rate RAD_S|none]
[--policy-rate-timing] --out FILE`` writes the :class:`quadretarget.reference.Reference`
as ``.npz`` (atomically; with ``--csv DIR`` also in the original CSV format) and prints a
JSON summary with the contact-schedule statistics before and after the clean-up, the
legs kept apart (``legs_apart``) and the roll-out's stance-foot slips (``slips``: leg,
start_s, end_s, peak_speed_mps, distance_m per slide; also printed on stderr, per leg). The
paper's Laikago pace: ``--velocity-scale 0.5 --height-scale 1 --max-height 0.28``.
Every default comes from the preset ``presets/reference_default.yaml``; ``--level-body``
is experimental (off).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from quadretarget.checks import auto_or, input_path, number, out_dir, out_file
from quadretarget.fileio import staged_dir

_SCALE = number(0, 10, lo_open=True)  # a velocity or height scale
_SECONDS = number(0, 60, unit="s")  # lead-in, lead-out and phase times


def _height_scale(text: str) -> float | None:
    """``auto`` (None: the robots' nominal-height ratio) or a number."""
    v = auto_or(_SCALE)(text)
    return None if isinstance(v, str) else v


def _max_height(text: str) -> float | str | None:
    v = auto_or(number(0, 10, lo_open=True, unit="m"), "auto", "none")(text)
    return None if v == "none" else v


def _or_none(check):
    """A number checked by ``check``, or ``none`` (None)."""
    def parse(text: str) -> float | None:
        return None if str(text).strip().lower() == "none" else check(text)
    parse.__name__ = getattr(check, "__name__", "number")
    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options; their defaults are the preset ``reference_default``."""
    parser.add_argument("--rollout", required=True, type=input_path(),
                        help="roll-out directory or rollout.npz")
    parser.add_argument("--target", default="mini_cheetah", help="target robot (registry name)")
    add_reference_options(parser)
    parser.add_argument("--out", required=True, type=out_file(".npz"), help="output .npz")
    parser.add_argument("--csv", default=None, type=out_dir(),
                        help="also write the original CSV format into this folder")


def add_reference_options(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """How a roll-out becomes a reference (scales, lead-in and lead-out, contact clean-up):
    the options of ``reference`` that ``retarget --policy`` shares, read back by
    :func:`options_from_args`; defaults from the preset ``reference_default``."""
    from quadretarget.reference.from_rollout import reference_options

    d = reference_options()
    parser.add_argument(
        "--velocity-scale",
        type=auto_or(_SCALE),
        default=d.velocity_scale,
        help="scale on horizontal CoM velocity and stride, or 'auto': from the two robots'"
             " sizes (Froude similarity, capped by the target's reach; reference.scaling)"
             " (default: %(default)s; paper's Laikago pace: 0.5)",
    )
    parser.add_argument(
        "--max-height", type=_max_height, default=d.max_height,
        help="cap on the CoM height, m, 'auto' (what the target's legs hold bent) or 'none'"
             " (default: %(default)s; paper's Laikago pace: 0.28)",
    )
    parser.add_argument(
        "--height-scale",
        type=_height_scale,
        default=d.height_scale,
        help="CoM height scale; 'auto' (default) = target/source nominal height",
    )
    parser.add_argument("--dt", type=number(0, 1, lo_open=True, unit="s"), default=None,
                        help=f"reference step, s (default: the node step of {d.mpc_preset},"
                             f" {d.dt:g})")
    parser.add_argument(
        "--start-time",
        type=number(0, 3600, unit="s"),
        default=d.start_time,
        help="roll-out time dropped at the start, s (the policy warm-up)",
    )
    parser.add_argument("--stand-time", type=_SECONDS, default=d.stand_time,
                        help="lead-in standing on four feet, s (default: %(default)s)")
    parser.add_argument("--blend-time", type=_SECONDS, default=d.blend_time,
                        help="source motion blended in over this, s (default: %(default)s)")
    parser.add_argument("--blend-out-time", type=_SECONDS, default=d.blend_out_time,
                        help="lead-out: motion blended out to stepping in place over this, s"
                             " (default: %(default)s)")
    parser.add_argument("--end-stand-time", type=_SECONDS, default=d.end_stand_time,
                        help="lead-out: the final four-leg stand held, s (default: %(default)s;"
                             " 0: no lead-out)")
    parser.add_argument("--balance-time", type=_SECONDS, default=d.balance_time,
                        help="lead-in: its horizontal CoM made balanceable up to this long"
                             " after the blend, s (default: %(default)s; 0: as blended)")
    parser.add_argument("--min-phase", type=_SECONDS, default=None,
                        help="shorter contact phases are merged, s (default: the shortest"
                             f" phase of {d.mpc_preset} in node steps, {d.min_phase:g} s)")
    parser.add_argument("--max-single-stance", type=_SECONDS, default=d.max_single_stance,
                        help="one-leg phases up to this long join the neighbour with more"
                        " support, s (default: %(default)s; 0: keep them)")
    parser.add_argument("--max-leg-extension", type=number(0, 1, lo_open=True), default=d.max_leg_extension,
                        help="stance feet within this fraction of thigh + calf (default: %(default)s)")
    parser.add_argument("--stance-width", choices=("target", "source"), default=d.stance_width,
                        help="the stance feet's sideways spread: the target's own footprint, or"
                             " the source's scaled by the height scale (default: %(default)s)")
    parser.add_argument("--policy-rate-timing", action="store_true",
                        help="time contact changes at the 30 Hz policy steps only")
    parser.add_argument("--level-body", action="store_true",
                        help="experimental, off by default: level the body, no roll, pitch,"
                             " lateral sway or bounce (as the authors' post-processing of their"
                             " trot did)")
    parser.add_argument("--leg-gap", type=_or_none(number(0, 1, lo_open=True, hi_open=True)),
                        default=d.leg_gap, metavar="SHARE",
                        help="the front legs' and the hind legs' footholds and swing feet kept"
                        " this share of the pair's nominal foot spacing apart, or 'none': as"
                        " the source did them (default: %(default)s; reference.apart)")
    parser.add_argument("--slip-speed", type=_or_none(number(0, 100, lo_open=True, unit="m/s")),
                        default=d.slip_speed, metavar="MPS",
                        help="a stance foot faster than this slips (reported), m/s, or"
                        " 'none': not looked for (default: %(default)s; reference.slip)")
    parser.add_argument("--slip-yaw-rate",
                        type=_or_none(number(0, 100, lo_open=True, unit="rad/s")),
                        default=d.slip_yaw_rate, metavar="RAD_S",
                        help="where the source's stance feet slip, the reference's yaw rate is"
                        " held to this, the rest made up after the slip, rad/s; 'none': the"
                        " source's yaw (default: %(default)s)")
    parser.add_argument("--debounce-window", type=number(1, 1000, integer=True),
                        default=d.debounce_window, help="policy steps (default: %(default)s)")
    parser.add_argument("--debounce-threshold", type=number(0, 1), default=d.debounce_threshold,
                        help="on the window's mean stance (default: %(default)s)")


def options_from_args(args: argparse.Namespace):
    """The :class:`~quadretarget.reference.from_rollout.RolloutReferenceOptions` of the
    options :func:`add_reference_options` added."""
    from quadretarget.reference.from_rollout import reference_options

    preset = reference_options()
    return reference_options(
        preset,
        dt=args.dt,
        start_time=args.start_time,
        velocity_scale=args.velocity_scale,
        height_scale=args.height_scale,
        max_height=args.max_height,
        debounce_window=args.debounce_window,
        debounce_threshold=args.debounce_threshold,
        stand_time=args.stand_time,
        blend_time=args.blend_time,
        blend_out_time=args.blend_out_time,
        end_stand_time=args.end_stand_time,
        balance_time=args.balance_time,
        min_phase=args.min_phase,
        max_single_stance=args.max_single_stance,
        max_leg_extension=args.max_leg_extension,
        substep_timing=preset.substep_timing and not args.policy_rate_timing,
        level_body=preset.level_body or args.level_body,
        leg_gap=args.leg_gap,
        slip_speed=args.slip_speed,
        slip_yaw_rate=args.slip_yaw_rate,
        stance_width=args.stance_width,
    )


def slip_lines(slips, speed: float | None) -> list[str]:
    """The report's lines on the roll-out's stance-foot slips
    (:class:`~quadretarget.reference.slip.Slip`, threshold ``speed`` m/s)."""
    from quadretarget.robots.model import LEG_NAMES

    if speed is None:
        return ["stance-foot slip: not looked for (--slip-speed none)"]
    if not slips:
        return [f"stance-foot slip: none (no stance foot faster than {speed:g} m/s)"]
    out = [f"stance-foot slip (faster than {speed:g} m/s): {len(slips)} slides"]
    for leg in range(4):
        mine = [s for s in slips if s.leg == leg]
        if mine:
            out.append(f"  {LEG_NAMES[leg]}: " + ", ".join(
                f"{s.start:.2f}-{s.end:.2f} s ({s.peak_speed:.2f} m/s, {100 * s.distance:.1f} cm)"
                for s in mine))
    return out


def run(args: argparse.Namespace) -> int:
    from quadretarget.reference.checks import check_reference
    from quadretarget.reference.from_rollout import from_rollout_info
    from quadretarget.robots import get_robot

    target = get_robot(args.target)
    opts = options_from_args(args)
    ref, meta = from_rollout_info(args.rollout, target, opts)
    if args.csv:
        with staged_dir(args.csv) as tmp:  # the CSV pair appears whole or not at all
            ref.to_csv(tmp)
            ref.save_npz(args.out)
    else:
        ref.save_npz(args.out)
    info = {
        "robot": ref.robot,
        "samples": len(ref.time),
        "dt": ref.dt,
        "duration_s": round(ref.duration, 4),
        "phases": ref.schedule.n_phases,
        "mean_height": round(float(ref.pos[:, 2].mean()), 4),
        "mean_speed": round(float(np.linalg.norm(ref.vel[:, :2], axis=1).mean()), 4),
        "source": ref.source,
        "lead_time_s": round(meta.lead_time, 4),
        "rollout_time_offset_s": round(meta.rollout_time_offset, 4),
        "schedule_before": meta.schedule_before,
        "schedule_after": meta.schedule_after,
        "footholds": meta.footholds,
        "footholds_clipped": meta.footholds_clipped,
        "legs_apart": dataclasses.asdict(meta.apart) if opts.leg_gap is not None else None,
        "slip_speed": opts.slip_speed,
        "slip_yaw_rate": opts.slip_yaw_rate,
        "slips": [s.to_json() for s in meta.slips],
        "checks": check_reference(ref, target, opts.min_phase).as_dict(),
    }
    for line in slip_lines(meta.slips, opts.slip_speed):
        print(line, file=sys.stderr)
    if opts.leg_gap is not None:
        print(meta.apart.line(), file=sys.stderr)
    print(json.dumps(info))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
