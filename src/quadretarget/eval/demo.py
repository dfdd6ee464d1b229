"""``quadretarget demo``: the paper's headline, on the policy the package ships.

The A1 trot policy (``quadretarget/data``, licences in its ``NOTICE.md``) is rolled out on
the A1 in its own PyBullet environment (warm-up, then 20 s of source motion; the roll-out
is cached, :mod:`quadretarget.source.cache`, so the second demo starts at once), turned
into a reference for the Mini Cheetah and tracked by HKD-MPC in MuJoCo over the whole
reference (lead-in and lead-out included): the ``reproduce`` case ``a1_trot``
(:func:`quadretarget.eval.reproduce.run_case`) on the packaged data; beside it the
direct-transfer baseline (the same policy driving the Mini Cheetah, PyBullet, paper
Fig. 4). Settings: the preset ``presets/demo.yaml``.

Writes into ``./quadretarget-demo/`` (or ``--out DIR``): ``metrics.json``, ``log.npz``,
``tracking.png``, ``side_by_side.png`` (source and target snapshots at the same reference
times), ``reference.npz``, ``summary.json`` (both runs and whether they meet the paper
cases' bars), ``baseline/`` (``metrics.json``, ``log.npz``, ``fall.png``,
``snapshots.png``) and with ``--video`` ``video.mp4`` (source left, target right, same
clock, captioned) and ``baseline/video.mp4``. Nothing appears in ``DIR`` unless every
part succeeds.

``--gait NAME`` runs a built-in gait instead (``--gait trot``: the trot at 0.5 m/s, 20 s,
the demo before the packaged policy), writing ``metrics.json``, ``log.npz`` and
``tracking.png`` as ``quadretarget retarget`` does.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from quadretarget.checks import out_dir
from quadretarget.eval.commands import (
    add_run_arguments,
    print_summary,
    settings_with_self_collision,
    settings_with_state,
    start_warmup,
)

PRESET = "demo"
DEMO_MAX_S = 600.0  # s, the longest --duration (as reproduce's)
SIDE_BY_SIDE = "side_by_side.png"


DEMO_GAIT = "trot"  # the built-in gait `bench loop` runs


@dataclasses.dataclass(frozen=True)
class GaitDemo:
    """``demo --gait``: the robot, speed m/s, duration s tracked, tail s of gait past it."""

    robot: str
    speed: float
    duration: float
    tail: float


@dataclasses.dataclass(frozen=True)
class DemoSettings:
    """The preset ``demo.yaml`` (see its comments)."""

    case: str
    baseline: bool
    duration: float
    gait: GaitDemo


def load_demo_settings(name: str = PRESET) -> DemoSettings:
    from quadretarget.config import load_preset
    from quadretarget.errors import QuadretargetError

    d = load_preset(DemoSettings, name)
    for what, v in (("duration", d.duration), ("gait.speed", d.gait.speed),
                    ("gait.duration", d.gait.duration)):
        if not (isinstance(v, (int, float)) and v > 0):
            raise QuadretargetError(f"{name}.yaml: {what} must be a positive number, got {v!r}")
    return d


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from quadretarget.reference.gait import PATTERNS

    parser.add_argument("--out", default="quadretarget-demo", metavar="DIR", type=out_dir(),
                        help="output directory (default: ./%(default)s)")
    add_run_arguments(parser, duration_help="seconds of source motion rolled out (default:"
                      " 20; the whole reference made from it is tracked); with --gait:"
                      " seconds of the gait tracked (at most 20)", duration_max_s=DEMO_MAX_S)
    parser.add_argument("--gait", choices=list(PATTERNS), default=None,
                        help="a built-in gait instead of the packaged policy (--gait trot:"
                        " the trot at 0.5 m/s)")
    parser.add_argument("--no-cache", action="store_true",
                        help="roll the policy out again instead of reading the cached roll-out")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args: argparse.Namespace) -> int:
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.checks import check_duration, check_latency, check_out_dir
    from quadretarget.eval.view import check_view

    demo = load_demo_settings()
    settings = settings_with_self_collision(
        settings_with_state(load_control_settings(args.preset), args.state), args.self_collision)
    check_out_dir(args.out)
    check_duration(args.duration, max_s=DEMO_MAX_S)
    check_latency(args.latency)
    check_view(args.view, args.sim)
    if args.video:
        from quadretarget.extras import require

        require("video", "--video")
    if args.gait is not None:
        return run_gait(args, demo.gait, settings)
    return run_policy(args, demo, settings)


def gait_reference(robot, name: str, gait: GaitDemo, duration: float, sway: bool = True):
    """The built-in gait ``name`` at ``gait.speed`` for ``duration`` s tracked (made
    ``gait.tail`` s longer, see the preset); ``sway``: a pace's CoM sway
    (:func:`~quadretarget.reference.gait.make_gait`)."""
    from quadretarget.reference.gait import make_gait

    return make_gait(robot, name, speed=gait.speed, duration=duration + gait.tail, sway=sway)


def run_gait(args: argparse.Namespace, gait: GaitDemo, settings) -> int:
    """``demo --gait NAME``: the built-in gait on the preset's robot."""
    from quadretarget.eval.commands import execute, validate_reference
    from quadretarget.robots import get_robot

    robot = get_robot(gait.robot)
    start_warmup((args.sim,), robot.name, None if not args.quiet else (lambda _m: None))
    reference = gait_reference(robot, args.gait, gait, gait.duration,
                               sway=settings.leg_avoidance.enabled)
    validate_reference(reference, robot, settings, f"built-in {args.gait}")
    duration = gait.duration if args.duration is None else min(args.duration, gait.duration)
    metrics = execute(robot, reference, args.out, sim_kind=args.sim, duration=duration,
                      settings=settings, latency=args.latency, video=args.video,
                      view=args.view, progress=not args.quiet,
                      title=f"demo: {args.gait} {gait.speed} m/s, {robot.name} ({args.sim})")
    print_summary(metrics, args.out)
    return 0


def meets(cat, name: str, e: dict) -> tuple[dict[str, bool], list[str]]:
    """Summary entry ``e`` of case ``name`` against the catalogue's bars: its ``meets``
    (``paper_bars``, ``fidelity_bars``; the baseline: ``baseline_falls_within_3s``; the
    deprecated keys beside them) and the printed lines."""
    from quadretarget.eval.catalogue import BASELINE_MEETS_KEY, DEPRECATED_MEETS_KEYS
    from quadretarget.eval.report import criteria

    baseline = name == cat.baseline.name
    out: dict[str, bool] = {}
    lines = []
    for t in cat.threshold_sets[:1] if baseline else cat.threshold_sets:
        ok, why = criteria(cat, name, e, float(e["duration_s"]), t)
        if baseline:
            fall = cat.baseline.fall_before
            out[BASELINE_MEETS_KEY.format(s=fall)] = ok
            claim = f"falls within {fall:g} s like the paper's baseline"
        else:
            out[t.key] = ok
            claim = f"meets the {t.label} ({t.describe()})"
        out[DEPRECATED_MEETS_KEYS[t.key]] = ok
        lines.append(f"{name}: {claim}: " + ("yes" if ok else f"no ({why})"))
    return out, lines


def run_policy(args: argparse.Namespace, demo: DemoSettings, settings) -> int:
    """The packaged policy retargeted (and the baseline): see the module docstring."""
    from quadretarget.eval.catalogue import load_inputs, packaged_data_dir
    from quadretarget.eval.report import summary_entry
    from quadretarget.eval.reproduce import CATALOGUE, Progress, run_baseline_case, run_case
    from quadretarget.fileio import staged_dir

    cat = CATALOGUE
    case = cat.case(demo.case)
    names = [case.name] + ([cat.baseline.name] if demo.baseline else [])
    inputs = load_inputs(cat, packaged_data_dir(), names)
    duration = demo.duration if args.duration is None else float(args.duration)
    out = Path(args.out)
    prog = Progress(args.quiet, len(names))
    # the target's loop, and PyBullet's for the source's snapshots and the baseline
    start_warmup(tuple(sorted({args.sim, "pybullet"})), cat.target,
                 lambda m: prog.say(1, case.name, m))
    with staged_dir(out) as tmp:  # renamed onto out at the end, removed on failure
        metrics, _ = run_case(case, inputs[case.name], tmp, duration, args.video, prog, 1,
                              args.latency, cache=not args.no_cache, settings=settings,
                              sim=args.sim, view=args.view)
        folder = tmp / case.name
        (folder / "snapshots.png").replace(folder / SIDE_BY_SIDE)
        entries = {case.name: summary_entry(metrics)}
        if demo.baseline:
            base = run_baseline_case(cat.baseline, inputs[cat.baseline.name], folder, duration,
                                     prog, 2, args.video)
            entries[cat.baseline.name] = summary_entry(base)
        lines = []
        for name, e in entries.items():
            e["meets"], said = meets(cat, name, e)
            lines += said
        (folder / "summary.json").write_text(json.dumps(entries, indent=2) + "\n")
        for f in list(folder.iterdir()):  # the case's files at the top of DIR
            f.rename(tmp / f.name)
        folder.rmdir()
    b = entries.get(cat.baseline.name)
    if b is not None:
        print(f"baseline (the policy directly on the {cat.target}): "
              + (f"FELL at {b['survived_s']:.2f} s" if b["fell"] else
                 f"no fall in {b['survived_s']:.2f} s"))
    for line in lines:
        print(line)
    print_summary(metrics, out)
    prog.say(len(names), "demo", "done")
    return 0
