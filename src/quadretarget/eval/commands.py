"""``quadretarget retarget``: run HKD-MPC on a target robot along a reference.

``--reference FILE_OR_DIR`` tracks a reference made before; ``--policy ZIP --motion CLIP
--source ROBOT`` (a motion-imitation policy) or ``--policy FILE --policy-config FILE.yaml
[--commands SPEC] [--source ROBOT]`` (a velocity-command policy, TorchScript or ONNX)
instead rolls the policy out on its own robot, makes the reference for ``--target`` and
tracks it, in one command (what ``rollout``, ``reference`` and ``retarget --reference``
do, by the same functions), and also writes ``DIR/rollout/`` (``rollout.npz``,
``summary.json``) and ``DIR/reference.npz``.

``--payload KG`` and ``--friction MU`` perturb the simulated target only (a mass on the
trunk, the ground's friction); ``metrics.json`` records them as ``payload_kg`` and
``friction`` (null when not given), next to ``latency_s``. The other perturbations
(:class:`quadretarget.core.perturb.Perturbations`: ``--push T,DV,DIR``, ``--payload-offset``,
``--extra-latency``, ``--motor-strength``, ``--joint-damping``, ``--imu-noise``,
``--encoder-noise``, ``--noise-seed``, ``--terrain-rms``, ``--terrain-seed``) are recorded,
when given, as the text ``perturbations``; ``--state true|estimated`` (default: the
preset's) chooses what the controller reads, recorded as ``state``.

Writes ``DIR/metrics.json``, ``DIR/log.npz``, ``DIR/tracking.png`` and, with ``--video``,
``DIR/video.mp4``. Everything is validated before ``DIR`` is created; files are written
under temporary names and renamed, so bad input leaves no output behind.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadretarget.checks import input_path, number, out_dir
from quadretarget.core.metrics import BaselineMetrics, Metrics, RunLabels
from quadretarget.errors import QuadretargetError
from quadretarget.eval.checks import (
    LATENCY_MAX_S,
    RUN_MAX_S,
    check_duration,
    check_latency,
    check_out_dir,
    check_run_length,
    json_safe,
)
from quadretarget.extras import require
from quadretarget.fileio import staged_dir

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.control.settings import ControlSettings
    from quadretarget.core.log import ClosedLoopLog
    from quadretarget.core.perturb import Perturbations
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot

def add_arguments(parser: argparse.ArgumentParser) -> None:
    from quadretarget.reference.commands import add_reference_options
    from quadretarget.source.commands import add_policy_arguments

    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--reference", metavar="FILE_OR_DIR", type=input_path(),
        help="reference .npz, roll-out directory (rollout.npz) or original CSV directory"
        " (contact_post.csv, state_post.csv)",
    )
    parser.add_argument(
        "--target", default="mini_cheetah", help="target robot (default: %(default)s)"
    )
    add_run_arguments(parser)
    add_perturbation_arguments(parser)
    add_more_perturbation_arguments(parser)
    parser.add_argument("--allow-long", action="store_true",
                        help="track a reference longer than the limit of one run"
                        " (eval.checks.LONG_RUN_S) in full")
    parser.add_argument("--out", required=True, metavar="DIR", type=out_dir(),
                        help="output directory")
    policy = parser.add_argument_group(
        "one command from a policy (instead of --reference)",
        "--policy ZIP --motion CLIP --source ROBOT, or --policy FILE --policy-config YAML"
        " [--commands SPEC]: roll the policy out on its own robot"
        " (as `quadretarget rollout`), make the reference for --target (as `quadretarget"
        " reference`, with its options below) and run it; DIR/rollout/ and"
        " DIR/reference.npz are written as well")
    add_policy_arguments(policy, robot_option="--source", required=False, policy_parser=what)
    add_reference_options(policy)


def add_perturbation_arguments(parser: argparse.ArgumentParser) -> None:
    """--payload, --friction: perturbations of the simulated target (the controller keeps
    its nominal model), checked by :func:`check_perturbations`."""
    parser.add_argument("--payload", type=number(0, unit="kg"), default=None, metavar="KG",
                        help="mass added to the simulated trunk at its centre of mass, kg"
                        " (0 to 2x the target's mass; default: none)")
    parser.add_argument("--friction", type=number(0, 3, lo_open=True), default=None,
                        metavar="MU",
                        help="ground-foot friction coefficient of the simulator (0 < MU <= 3;"
                        " default: the robot preset's)")


# a run whose loop compiled numba kernels for this long says so beside its real-time factor
COMPILE_NOTE_S = 0.5  # s

# the options of Perturbations that --payload/--friction do not cover: flag -> field
PERTURBATION_FLAGS = {"extra_latency": "latency", "motor_strength": "motor_strength",
                      "joint_damping": "joint_damping", "imu_noise": "imu_noise",
                      "encoder_noise": "encoder_noise", "noise_seed": "noise_seed",
                      "terrain_rms": "terrain_rms", "terrain_seed": "terrain_seed"}


def add_more_perturbation_arguments(parser: argparse.ArgumentParser) -> None:
    """The perturbations beyond --payload/--friction, read by :func:`perturbations_from_args`."""
    g = parser.add_argument_group("perturbations (default: none)")
    g.add_argument("--push", action="append", default=None, metavar="T,DV[,DIR]",
                   help="at reference time T s change the base velocity by DV m/s towards DIR"
                   " degrees of the heading (0 forward, 90 left); repeatable")
    g.add_argument("--payload-offset", default=None, metavar="X,Y,Z",
                   help="the payload's offset from the trunk's CoM, base frame, m (MuJoCo)")
    g.add_argument("--extra-latency", type=float, default=None, metavar="S",
                   help="s added to every plan's lag")
    g.add_argument("--motor-strength", type=float, default=None, metavar="SCALE",
                   help="share of the commanded torque the motors deliver (0, 2]")
    g.add_argument("--joint-damping", type=float, default=None, metavar="B",
                   help="viscous damping added to every joint, N m s/rad")
    g.add_argument("--imu-noise", type=float, default=None, metavar="K",
                   help="IMU noise, multiple of the estimator preset's (default: 0 with the"
                   " true state, the preset's default_noise when estimated)")
    g.add_argument("--encoder-noise", type=float, default=None, metavar="K",
                   help="joint encoder noise, multiple of the estimator preset's")
    g.add_argument("--noise-seed", type=int, default=None, metavar="N", help="sensor noise seed")
    g.add_argument("--terrain-rms", type=float, default=None, metavar="M",
                   help="uneven ground: a height field of this RMS height, m (MuJoCo)")
    g.add_argument("--terrain-seed", type=int, default=None, metavar="N", help="terrain seed")


def _numbers(text: str, n: tuple[int, ...], flag: str) -> list[float]:
    try:
        v = [float(x) for x in str(text).split(",")]
    except ValueError:
        v = []
    if len(v) not in n:
        raise QuadretargetError(f"{flag} takes {' or '.join(map(str, n))} comma-separated"
                                f" numbers, got {text!r}")
    return v


def perturbations_from_args(args: argparse.Namespace) -> Perturbations | None:
    """The :class:`Perturbations` of the command line's options beyond --payload and
    --friction; None when none is given."""
    from quadretarget.core.perturb import perturbations_from_dict

    data: dict[str, Any] = {}
    for flag, field in PERTURBATION_FLAGS.items():
        v = getattr(args, flag, None)
        if v is not None:
            data[field] = v
    pushes = getattr(args, "push", None) or []
    if pushes:
        data["pushes"] = [dict(zip(("time", "dv", "direction"), _numbers(p, (2, 3), "--push")))
                          for p in pushes]
    if getattr(args, "payload_offset", None) is not None:
        data["payload_offset"] = _numbers(args.payload_offset, (3,), "--payload-offset")
    return perturbations_from_dict(data, "options") if data else None


def check_perturbations(
    robot: Robot, payload: float | None, friction: float | None
) -> tuple[float | None, float | None]:
    """``--payload`` and ``--friction`` checked with the simulator's own checks
    (:mod:`quadretarget.sim.params`); returns them as floats, None kept."""
    from quadretarget.sim.params import check_friction, check_payload

    if payload is not None:
        payload = check_payload(payload, robot.total_mass, name="--payload")
    return payload, check_friction(friction, name="--friction")


def add_run_arguments(
    parser: argparse.ArgumentParser,
    duration_help: str = "seconds of the reference to track (default: all of it)",
    duration_max_s: float = RUN_MAX_S,
) -> None:
    """The options ``retarget`` and ``demo`` share: --sim, --duration, --preset, --latency,
    --video, --view."""
    parser.add_argument("--sim", choices=("mujoco", "pybullet"), default="mujoco")
    parser.add_argument("--duration", type=number(0, duration_max_s, lo_open=True, unit="s"),
                        default=None, metavar="S", help=duration_help)
    parser.add_argument("--preset", default="control_default", metavar="NAME",
                        help="closed-loop preset (control gains, MPC preset name)")
    parser.add_argument("--latency", type=number(0, LATENCY_MAX_S, unit="s"), default=None,
                        metavar="S", help="fixed policy lag instead of the measured solve time")
    parser.add_argument("--video", action="store_true", help="also write DIR/video.mp4")
    parser.add_argument("--view", action="store_true",
                        help="watch the run live in MuJoCo's viewer (needs a display)")
    parser.add_argument("--state", choices=("true", "estimated"), default=None,
                        help="what the controller reads: the simulator's true state or the"
                        " state estimator's (default: the preset's)")
    add_self_collision_argument(parser)


def add_self_collision_argument(parser: argparse.ArgumentParser) -> None:
    """``--self-collision on|off`` (:func:`settings_with_self_collision`)."""
    parser.add_argument("--self-collision", choices=("on", "off"), default=None,
                        help="the simulated legs collide with each other, as on hardware, and"
                        " the controller keeps them apart (on, the preset's default), or"
                        " neither (off: the paper's simulation)")


# --------------------------------------------------------------------------- input


def load_reference(path: str | Path, robot: Robot, settings: ControlSettings) -> Reference:
    """Read a reference for ``robot`` (``quadretarget.reference.load_reference``: a .npz,
    a roll-out directory or an original CSV directory), check that the motion as given
    can be tracked, and give it the lead-in and lead-out it lacks."""
    from quadretarget.reference import load_reference as read_reference

    return prepare_reference(read_reference(path, robot, lead_in_out=False), robot, settings,
                             str(path))


def prepare_reference(
    ref: Reference, robot: Robot, settings: ControlSettings, where: str = "reference"
) -> Reference:
    """Check that ``robot`` can track the motion as given, then give it the lead-in and
    lead-out it lacks (what ``--reference`` does after reading the file)."""
    from quadretarget.reference.loading import with_lead_in_and_out

    validate_reference(ref, robot, settings, where)
    return with_lead_in_and_out(ref, robot)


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


def write_metrics(path: Path, metrics: Metrics | BaselineMetrics) -> None:
    """``metrics.json`` (NaN and inf as null)."""
    path.write_text(json.dumps(json_safe(metrics.to_json()), indent=2) + "\n")


def write_run_files(folder: Path, log: ClosedLoopLog, title: str) -> None:
    """``folder/log.npz`` and ``folder/tracking.png`` of a run."""
    from quadretarget.eval.plots import plot_tracking

    log.save_npz(str(folder / "log.npz"))
    plot_tracking(log, folder / "tracking.png", title=title)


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
    payload: float | None = None,
    friction: float | None = None,
    view: bool = False,
    perturbations: Perturbations | None = None,
) -> Metrics:
    """Run the closed loop and write the output files into ``out``; returns the metrics.
    ``payload`` (kg on the simulated trunk), ``friction`` (ground coefficient) and the
    other ``perturbations``: see :func:`quadretarget.runtime.experiment.run`; None: not
    given. ``view``: watch it in MuJoCo's viewer (:mod:`quadretarget.eval.view`)."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.video import VideoObserver
    from quadretarget.eval.view import ViewerObserver, check_view
    from quadretarget.runtime import warmup
    from quadretarget.runtime.experiment import run
    from quadretarget.runtime.observers import ProgressBar

    settings = settings or load_control_settings()
    out = check_out_dir(out)
    check_duration(duration)
    latency = check_latency(latency)
    payload, friction = check_perturbations(robot, payload, friction)
    check_view(view, sim_kind)
    if video:
        require("video", "--video")
    if duration is not None:
        duration = min(float(duration), float(reference.duration))
    recorder = None
    bar = None
    viewer = ViewerObserver(reference, settings.control_dt) if view else None
    try:
        with staged_dir(out) as tmp:  # renamed onto out at the end, removed on failure
            if video:
                recorder = VideoObserver(tmp / "video.mp4", settings.control_dt)
            warmup.wait()  # its lines before the bar's
            bar = ProgressBar(f"{robot.name} {sim_kind}", every=50, leave=True,
                              disable=not progress)
            observers = [o for o in (recorder, bar, viewer) if o is not None]
            log = run(robot, reference, settings, sim_kind=sim_kind, duration=duration,
                      latency=latency, observers=observers, payload=payload,
                      friction=friction, perturbations=perturbations)
            if recorder is not None:
                recorder.close()
                recorder = None
            labels = RunLabels(target=robot.name, sim=sim_kind,
                               reference=str(getattr(reference, "source", "")),
                               latency_s=latency, payload_kg=payload, friction=friction,
                               state=settings.state, perturbations=None if perturbations is None
                               else perturbations.label(),
                               self_collision=settings.self_collision)
            metrics = dataclasses.replace(Metrics.from_log(log), run=labels)
            write_metrics(tmp / "metrics.json", metrics)
            write_run_files(tmp, log, title or f"{robot.name} ({sim_kind})")
        return metrics
    finally:
        if recorder is not None:
            recorder.close()
        if bar is not None:
            bar.close()
        if viewer is not None:
            viewer.close()


def run(args: argparse.Namespace) -> int:
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.view import check_view
    from quadretarget.robots import get_robot

    robot = get_robot(args.target)
    check_latency(args.latency)
    payload, friction = check_perturbations(robot, args.payload, args.friction)
    perturbations = perturbations_from_args(args)
    if perturbations is not None and args.sim != "mujoco" and (
            perturbations.terrain_rms > 0 or any(perturbations.payload_offset)):
        raise QuadretargetError("--terrain-rms and --payload-offset need --sim mujoco")
    settings = settings_with_self_collision(
        settings_with_state(load_control_settings(args.preset), args.state), args.self_collision)
    check_view(args.view, args.sim)
    if args.video:
        require("video", "--video")
    check_out_dir(args.out)
    run_opts = dict(sim_kind=args.sim, duration=args.duration, settings=settings,
                    latency=args.latency, video=args.video, payload=payload,
                    friction=friction, view=args.view, perturbations=perturbations)
    if args.policy is not None:
        start_warmup((args.sim,), str(args.target))  # while the policy rolls out
        metrics = retarget_policy(args, robot, settings, run_opts)
    else:
        _refuse_policy_options(args)
        reference = load_reference(args.reference, robot, settings)
        check_run_length(reference.duration, args.duration, args.allow_long, str(args.reference))
        start_warmup((args.sim,), str(args.target))  # the input is good: two processes compile
        metrics = execute(robot, reference, args.out, **run_opts)
    print_summary(metrics, args.out)
    return 0


def _refuse_policy_options(args: argparse.Namespace) -> None:
    """With --reference: the roll-out and reference options (--policy's) are errors."""
    from quadretarget.reference.commands import options_from_args
    from quadretarget.reference.from_rollout import reference_options
    from quadretarget.source.commands import ROLLOUT_STEPS

    given = [o for o, v in (("--motion", args.motion), ("--source", args.source),
                            ("--policy-config", args.policy_config), ("--commands", args.commands))
             if v is not None]
    if args.steps != ROLLOUT_STEPS:
        given.append("--steps")
    if options_from_args(args) != reference_options():
        given.append("reference options")
    if given:
        raise QuadretargetError(f"{', '.join(given)}: only with --policy (--reference is a"
                                " reference already made)")


def retarget_policy(
    args: argparse.Namespace, robot: Robot, settings: ControlSettings, run_opts: dict
) -> Metrics:
    """``retarget --policy``: roll-out (``rollout``), reference (``reference``), closed loop
    (``retarget --reference``) in one go; ``--out`` also gets ``rollout/`` (rollout.npz,
    summary.json) and ``reference.npz``, and gets nothing unless every stage succeeds."""
    from quadretarget.reference.commands import options_from_args
    from quadretarget.reference.from_rollout import from_rollout_info
    from quadretarget.source.commands import policy_mode, roll_out_from_args
    from quadretarget.source.rollout import write_rollout_dir

    policy_mode(args, "--source")  # the options of one kind of policy
    opts = reference_options_for(settings, options_from_args(args))
    check_out_dir(args.out)
    ro, tracking = roll_out_from_args(args, "--source")  # inputs checked first
    if ro.fell:
        print(f"note: the policy fell on its own robot at step {ro.fell_step} ({ro.fell_reason})",
              file=sys.stderr)
    ref, _ = from_rollout_info(ro, robot, opts)
    reference = prepare_reference(ref, robot, settings, f"the reference from {args.policy}")
    check_run_length(reference.duration, args.duration, args.allow_long,
                     f"the reference from {args.policy}")
    with staged_dir(args.out) as stage:  # renamed onto --out at the end, removed on failure
        write_rollout_dir(ro, stage / "rollout",
                          extra=None if tracking is None else {"command_tracking": tracking})
        ref.save_npz(stage / "reference.npz")
        metrics = execute(robot, reference, stage, **run_opts)
    return metrics


def start_warmup(sims: tuple[str, ...], robot: str, say=None) -> None:
    """Begin compiling the closed loop's kernels ahead (:mod:`quadretarget.runtime.warmup`:
    nothing where they are compiled already); ``say``: its progress lines (default: on
    stderr, ``quadretarget: ...``)."""
    from quadretarget.runtime import warmup

    warmup.start(sims, robot, say or (lambda m: print(f"quadretarget: {m}", file=sys.stderr,
                                                      flush=True)))


def settings_with_state(settings: ControlSettings, state: str | None) -> ControlSettings:
    """``settings`` with ``--state`` (None: the preset's)."""
    return settings if state is None else dataclasses.replace(settings, state=state)


def reference_options_for(settings: ControlSettings, opts: Any) -> Any:
    """The roll-out reference options ``opts``
    (:class:`~quadretarget.reference.from_rollout.RolloutReferenceOptions`) for a closed
    loop of ``settings``: without the controller's leg avoidance (``--self-collision off``,
    the paper's setting) the reference is the paper's too, its legs as the source did them
    and its yaw not held where the source's feet slip (slips are still reported)."""
    import dataclasses as dc

    if settings.leg_avoidance.enabled:
        return opts
    return dc.replace(opts, leg_gap=None, slip_yaw_rate=None)


def settings_with_self_collision(settings: ControlSettings, value: str | None) -> ControlSettings:
    """``settings`` with ``--self-collision`` (None: the preset's): ``on`` the simulated
    legs collide with each other and the controller keeps them apart
    (``leg_avoidance``); ``off`` they pass through each other and the controller is the
    paper's (the closed loop exactly as before self-collision existed)."""
    if value is None:
        return settings
    if value not in ("on", "off"):
        raise QuadretargetError(f"--self-collision must be on or off, got {value!r}")
    on = value == "on"
    return dataclasses.replace(settings, self_collision=on, leg_avoidance=dataclasses.replace(
        settings.leg_avoidance, enabled=on))


def leg_contact_line(m: Metrics) -> str:
    """``leg-leg contact: none`` or ``leg-leg contact in 111 ticks (FR-FL 111)``, and
    whether the simulated legs could touch at all."""
    ticks = m.leg_contact_ticks
    off = m.run is not None and m.run.self_collision is False
    if off:
        return "leg-leg contact: not simulated (--self-collision off)"
    if not ticks.get("total"):
        return "leg-leg contact: none"
    pairs = ", ".join(f"{k} {v}" for k, v in ticks.items() if k != "total" and v)
    return f"leg-leg contact in {ticks['total']} ticks ({pairs})"


def print_summary(m: Metrics, out: str | Path) -> None:
    """The run's outcome on stdout, four lines."""
    rms = m.rms.as_dict()
    parts = " ".join(f"{k}={v:.3f}" for k, v in rms.items() if v is not None)
    state = f"FELL at {m.survived_s:.2f} s ({m.fall_reason})" if m.fell else "no fall"
    print(f"{state}; survived {m.survived_s:.2f}/{m.duration_s:.2f} s; rms {parts}")
    compiling = (f" (of the loop's {m.wall_s:.1f} s, {m.compile_s:.1f} s compiled numba kernels:"
                 " a machine's first run; the next runs load them)"
                 if m.compile_s >= COMPILE_NOTE_S else "")
    print(leg_contact_line(m))
    print(f"solve ms median {m.solve_ms.median:.2f} p90 {m.solve_ms.p90:.2f}"
          f" max {m.solve_ms.max:.2f}; realtime factor {m.realtime_factor:.2f}{compiling}")
    print(f"wrote {out}")
