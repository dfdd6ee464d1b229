"""``quadretarget reproduce``: the paper's simulation results, end to end.

From the policies in a data folder (``--data DIR``; default ``../shared/data`` relative to
the current directory, else the ``shared/data`` next to this repository):

1. ``a1_trot``: the A1 trot policy rolled out on the A1 in PyBullet, its roll-out turned
   into a reference for the Mini Cheetah (:func:`quadretarget.reference.from_rollout`),
   tracked by HKD-MPC on the Mini Cheetah in MuJoCo (:func:`track_reference`);
2. ``laikago_pace``: the Laikago pace policy, the same;
3. ``a1_left_turn``: the A1 left-turn policy, the same;
4. ``a1_pace``: the A1 pace_03 policy, the same (the stretch case: a hop on one
   diagonal);
5. ``baseline``: the paper's Fig. 4, the A1 trot policy executed directly on the Mini
   Cheetah in PyBullet (:func:`quadretarget.source.baseline.run_baseline`).

The cases, their policies, scales, the two threshold sets and the margins are the catalogue
``presets/reproduce_cases.yaml`` (:mod:`quadretarget.eval.catalogue`); the report is
:mod:`quadretarget.eval.report`, the README section :mod:`quadretarget.eval.readme`. Every
retargeted case's ``velocity_scale`` and ``max_height`` are ``auto`` by default (the
automatic size adaptation of :mod:`quadretarget.reference.scaling`); the report prints the
numbers chosen next to the paper's hand-set ones. Each retargeted case is one
:func:`quadretarget.runtime.experiment.run` with observers for progress, snapshots and
video; ``--latency S`` fixes the policy lag of every closed loop (reproducible runs), else
each solve's measured time is used.

Timeline of a retargeted case: the policy is rolled out for its warm-up (the reference
options' ``start_time``) plus ``--duration`` s (default 20) of source motion; the
reference made from it opens with the lead-in (a stand, then the source motion blended in),
carries the source motion and ends with the lead-out (the motion blended out to a held
four-leg stand, :mod:`quadretarget.reference.leadout`). The closed loop tracks the WHOLE
reference, lead-in and lead-out included (about ``--duration`` + 2 s); "survived" and
the RMS are over all of it. Reference time 0 is the start of the lead-in; the source motion
starts at the roll-out's time ``source_start`` (>= ``start_time``), shown at reference time
``lead_time``.

``--margins``: per retargeted case, three more closed loops on the same reference, each
with one perturbation alone (the catalogue's ``margins``): a fixed policy lag of 0.04 s,
a trunk payload of +30 % of the target's total mass, ground friction 0.5 (the other two
keep ``--latency``'s lag). They record metrics only (no pictures):
``<case>/margins/<name>/{metrics.json, log.npz}``; ``summary.json`` gets per case
``margins`` {name: {``fell``, ``survived_s``}} and the report's table a "holds" column each.

Output (``--out DIR``, default ``./quadretarget-reproduce``): ``report.md`` (one table of
every case, then per case its details and figures), ``summary.json`` (case name ->
``fell``, ``survived_s``, ``duration_s`` (the reference's length), ``rms`` {vx, vy, z,
roll, pitch, yaw}, ``solve_ms`` {median, p90}, ``realtime_factor`` and a few more), per
case a folder with ``tracking.png`` (solid retargeted, dashed roll-out reference),
``snapshots.png`` (source in PyBullet above target in MuJoCo, at the same reference times;
the source is held at its last pose during the lead-out), ``metrics.json``, ``log.npz``,
``reference.npz`` and, with ``--video``, ``video.mp4`` (source and target side by side);
``baseline/fall.png``, ``baseline/snapshots.png`` (and ``baseline/video.mp4``).

Real-time factors exclude the time spent rendering pictures. Nothing is cached between
runs (the HKD model's compiled C library aside). Everything is validated (data folder,
every policy and motion file) before anything runs; output is written into a temporary
folder and moved into ``DIR`` at the end, so a failure leaves nothing behind.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time as _time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.checks import input_file, number, out_dir
from quadretarget.control.settings import load_control_settings
from quadretarget.core.metrics import BaselineMetrics, CaseInfo, Metrics, RunLabels
from quadretarget.errors import QuadretargetError
from quadretarget.eval.catalogue import (
    BaselineCase,
    Case,
    Catalogue,
    Inputs,
    Margin,
    default_data_dir,
    load_catalogue,
    load_inputs,
    resolve_data_dir,
)
from quadretarget.eval.checks import LATENCY_MAX_S, check_duration, check_latency, check_out_dir
from quadretarget.eval.commands import add_self_collision_argument, write_metrics, write_run_files
from quadretarget.eval.readme import README_BEGIN, README_END, check_readme, update_readme
from quadretarget.eval.report import (
    CaseNotes,
    fmt,
    margins_entry,
    summary_entry,
    write_report,
)
from quadretarget.fileio import staged_dir
from quadretarget.runtime.observers import Observer

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.control.settings import ControlSettings
    from quadretarget.core.rollout import Rollout
    from quadretarget.eval.snapshots import PoseReplay
    from quadretarget.eval.video import VideoRecorder
    from quadretarget.reference import Reference
    from quadretarget.robots import Robot
    from quadretarget.sim import SimState, Simulator

__all__ = ["CATALOGUE", "add_arguments", "default_data_dir", "reproduce", "run",
           "track_reference"]

CATALOGUE: Catalogue = load_catalogue()
REPRODUCE_MAX_S = 600.0  # s, the longest --duration of source motion per case


# --------------------------------------------------------------------------- arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    cat = CATALOGUE
    add_source_run_arguments(parser, "quadretarget-reproduce", cat.duration)
    parser.add_argument("--video", action="store_true", help="also write an mp4 per case")
    parser.add_argument("--cases", default=",".join(cat.names), metavar="LIST",
                        help="comma-separated subset of: " + ", ".join(cat.names))
    parser.add_argument("--margins", action="store_true",
                        help="per retargeted case also run the catalogue's margins, each"
                        " perturbation alone on the same reference: "
                        + "; ".join(m.short for m in cat.margins).replace("%", "%%"))
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--readme", default=None, metavar="FILE", type=input_file(),
                        help="also put the report (table and figures, linked into --out) into"
                             f" FILE between the lines {README_BEGIN} and {README_END}")


def add_source_run_arguments(parser: argparse.ArgumentParser, out: str, duration: float) -> None:
    """--out (default ``./out``), --data, --duration (default ``duration``, at most
    :data:`REPRODUCE_MAX_S`), --latency: the options of the commands that roll policies out
    and track what they did (``reproduce``, ``matrix``)."""
    parser.add_argument("--out", default=out, metavar="DIR", type=out_dir(),
                        help="output directory (default: ./%(default)s)")
    parser.add_argument("--data", default=None, metavar="DIR",
                        help="data folder with policies/ and motions/ (default: ../shared/data,"
                        " else the shared/data next to the repository)")
    parser.add_argument("--duration", type=number(0, REPRODUCE_MAX_S, lo_open=True, unit="s"),
                        default=duration, metavar="S",
                        help="seconds of source motion each policy rolls out after its"
                        " warm-up (default: %(default)s); the closed loop tracks the whole"
                        " reference made from it, lead-in and lead-out included")
    parser.add_argument("--latency", type=number(0, LATENCY_MAX_S, unit="s"), default=None,
                        metavar="S",
                        help="fixed policy lag of every closed loop, s (default: each"
                        " solve's measured time); makes runs reproducible")
    add_self_collision_argument(parser)


# --------------------------------------------------------------------------- progress


class Progress:
    """One-line progress messages on stderr (``[elapsed] [i/n] case: text``) and tqdm bars."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet = quiet
        self.total = total
        self.t0 = _time.perf_counter()

    def say(self, i: int, case: str, text: str) -> None:
        if not self.quiet:
            el = _time.perf_counter() - self.t0
            print(f"[{el:6.1f} s] [{i}/{self.total}] {case}: {text}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- cases


def _rollout_steps(duration: float, start_time: float, dt: float) -> int:
    """Policy steps whose samples (at ``k dt``, k = 0..steps-1) reach ``start_time +
    duration``: the warm-up, then ``duration`` s of source motion."""
    return int(math.ceil((start_time + duration) / dt - 1e-9)) + 1


def run_case(
    case: Case, inputs: Inputs, out: Path, duration: float, video: bool, prog: Progress,
    index: int, latency: float | None = None, margins: bool = False, cache: bool = False,
    **track: Any,
) -> tuple[Metrics, CaseNotes]:
    """Roll-out (warm-up + ``duration`` s) -> reference -> closed loop on the target over
    the whole reference (and, with ``margins``, the catalogue's margins); writes
    ``out/<case>/``. Returns the metrics and the report's notes on the case. ``cache``:
    the roll-out through :func:`quadretarget.source.cache.cached_rollout` (``demo``);
    ``track``: :func:`track_reference`'s ``settings``, ``sim``, ``view``."""
    from quadretarget.eval.commands import reference_options_for
    from quadretarget.eval.snapshots import PoseReplay
    from quadretarget.reference.checks import check_reference
    from quadretarget.reference.from_rollout import from_rollout_info, reference_options
    from quadretarget.robots import get_robot
    from quadretarget.source.cache import cached_rollout
    from quadretarget.source.env import env_config
    from quadretarget.source.rollout import run_rollout

    folder = out / case.name
    folder.mkdir(parents=True, exist_ok=True)
    settings = track.get("settings") or load_control_settings()
    opts = reference_options_for(settings, reference_options(
        velocity_scale=case.velocity_scale, height_scale=case.height_scale,
        max_height=case.max_height))
    w0 = _time.perf_counter()
    sim_label = "MuJoCo" if inputs.command is not None else "PyBullet"
    if inputs.command is not None:
        ro = command_rollout(inputs, duration, opts.start_time, not prog.quiet,
                             lambda text: prog.say(index, case.name, text))
    elif cache:
        cfg = env_config(case.source)
        steps = _rollout_steps(duration, opts.start_time, cfg.dt)
        prog.say(index, case.name, f"roll-out of the {case.source} policy ({steps} steps, PyBullet)")
        ro, hit = cached_rollout(inputs.policy_path, inputs.motion_path, case.source, steps,
                                 cfg, progress=not prog.quiet)
        prog.say(index, case.name, "roll-out read from the cache" if hit else
                 f"roll-out done in {_time.perf_counter() - w0:.1f} s, cached for the next run")
    else:
        cfg = env_config(case.source)
        steps = _rollout_steps(duration, opts.start_time, cfg.dt)
        prog.say(index, case.name, f"roll-out of the {case.source} policy ({steps} steps, PyBullet)")
        ro = run_rollout(inputs.policy, inputs.clip, case.source, steps,
                         progress=not prog.quiet, cfg=cfg)
    rollout_wall = _time.perf_counter() - w0
    if ro.fell:
        prog.say(index, case.name, f"note: the source policy fell at step {ro.fell_step}"
                 f" ({ro.fell_reason})")
    target = get_robot(CATALOGUE.target)
    try:
        reference, info = from_rollout_info(ro, target, opts)
    except QuadretargetError as exc:
        raise QuadretargetError(f"{case.name}: no reference from the roll-out: {exc}") from None
    reference.save_npz(folder / "reference.npz")
    if info.size_adaptation:
        prog.say(index, case.name, f"size adaptation: {info.size_adaptation}")
    # roll-out time of reference time t once the lead-in is over (the replay clamps
    # earlier times to the first recorded pose, later ones to the last)
    src_offset = float(info.rollout_time_offset)

    def to_source(t: float) -> float:
        return float(info.source_start + (t - info.lead_time) / info.time_scale)

    n_src = int(ro.fell_step) if ro.fell else int(ro.steps)
    source_end = float(ro.time[max(n_src - 1, 0)])
    notes = CaseNotes(
        reference_s=float(reference.duration),
        lead_time_s=float(info.lead_time),
        blend_in_s=float(opts.blend_time),
        source_start_s=float(info.source_start),
        source_end_s=source_end,
        blend_out_s=float(opts.blend_out_time),
        end_stand_s=float(opts.end_stand_time),
        size_adaptation=str(info.size_adaptation),
        reference_checks=check_reference(reference, target, opts.min_phase).line(),
    )
    replay = PoseReplay.from_rollout(get_robot(case.source), ro)
    try:
        metrics = track_reference(
            reference, folder, case.name, case.title, None, video, prog, index,
            source=(replay, to_source, f"source: {case.source} ({sim_label})"), latency=latency,
            **track,
        )
    finally:
        replay.close()
    metrics = dataclasses.replace(metrics, case=CaseInfo(
        case=case.name, source=case.source,
        policy=str(inputs.policy_path), motion=inputs.motion_label,
        velocity_scale=float(info.velocity_scale), height_scale=float(info.height_scale),
        max_height=None if info.max_height is None else float(info.max_height),
        lead_time_s=float(info.lead_time),
        rollout_steps=int(ro.steps), rollout_fell=bool(ro.fell), rollout_wall_s=rollout_wall,
        source_offset_s=src_offset,
    ))
    write_metrics(folder / "metrics.json", metrics)
    if inputs.command is not None:
        notes.direct_transfer = command_direct_transfer(inputs, target, folder, duration, prog,
                                                        index, case.name)
    if margins:
        for margin in CATALOGUE.margins:
            notes.margins[margin.name] = run_margin(reference, folder, case.name, margin, prog,
                                                    index, latency, settings)
    return metrics, notes


def command_rollout(inputs: Inputs, duration: float, start_time: float, progress: bool = False,
                    say: Callable[[str], None] | None = None) -> Rollout:
    """A command case's roll-out on its own robot (MuJoCo): its schedule, cut to the
    warm-up plus ``duration`` s where that is shorter; ``say`` hears what runs."""
    from quadretarget.source.command_source import roll_out_commands

    src = inputs.command
    if src.schedule.duration > start_time + duration:
        src = dataclasses.replace(src, schedule=src.schedule.with_duration(start_time + duration))
    if say is not None:
        say(f"roll-out of the {src.robot.name} command policy ({src.commands},"
            f" {src.schedule.duration:g} s, MuJoCo)")
    ro = roll_out_commands(src, progress=progress)
    return dataclasses.replace(ro, motion=inputs.motion_label)


def command_direct_transfer(inputs: Inputs, target: Robot, folder: Path, duration: float,
                            prog: Progress, index: int, name: str) -> str:
    """The command policy run directly on ``target`` (its schedule, at most the warm-up
    plus ``duration`` s): ``folder/baseline.json`` and the report's line."""
    import json

    from quadretarget.eval.checks import json_safe
    from quadretarget.source.command_source import run_command_baseline

    src = inputs.command
    res = run_command_baseline(src, target, duration=min(src.schedule.duration, duration + 0.25))
    (folder / "baseline.json").write_text(json.dumps(json_safe(res.summary()), indent=2) + "\n")
    text = (f"falls at {res.survived_s:.2f} s ({res.fell_reason})" if res.fell
            else f"holds {res.duration_s:.2f} s")
    prog.say(index, name, f"direct transfer onto {target.name}: {text}")
    return (f"the {src.robot.name} policy directly on the {target.name} (MuJoCo, joints by leg"
            f" and type): {text}")


def run_margin(
    reference: Reference, folder: Path, name: str, margin: Margin, prog: Progress,
    index: int, latency: float | None = None, settings: ControlSettings | None = None,
) -> Metrics:
    """One ``--margins`` closed loop over the whole ``reference``: the margin's
    perturbation alone (the policy lag otherwise ``latency``; ``settings`` None: the
    preset ``control_default``); metrics only, written to
    ``folder/margins/<margin>/{metrics.json, log.npz}``."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.robots import get_robot
    from quadretarget.runtime.experiment import run
    from quadretarget.runtime.observers import ProgressBar

    cat = CATALOGUE
    target = get_robot(cat.target)
    sub = folder / "margins" / margin.name
    sub.mkdir(parents=True, exist_ok=True)
    lag = margin.latency if margin.latency is not None else latency
    payload = margin.payload_kg(target.total_mass)
    prog.say(index, name, f"margin {margin.name}: {margin.describe(target.total_mass)},"
             f" {float(reference.duration):.2f} s")
    bar = ProgressBar(f"{name} {margin.name}", every=100, leave=False, disable=prog.quiet)
    try:
        settings = settings or load_control_settings()
        log = run(target, reference, settings, sim_kind=cat.sim, duration=None,
                  latency=lag, observers=[bar], payload=payload, friction=margin.friction)
    except QuadretargetError as exc:
        raise QuadretargetError(f"{name}: margin {margin.name}: closed loop failed: {exc}"
                                ) from None
    finally:
        bar.close()
    metrics = dataclasses.replace(
        Metrics.from_log(log),
        run=RunLabels(target=cat.target, sim=cat.sim, reference=str(reference.source),
                      latency_s=lag, payload_kg=payload, friction=margin.friction,
                      self_collision=settings.self_collision),
    )
    log.save_npz(str(sub / "log.npz"))
    write_metrics(sub / "metrics.json", metrics)
    prog.say(index, name, f"margin {margin.name}: fell={metrics.fell}"
             f" survived={metrics.survived_s:.2f} of {metrics.duration_s:.2f} s")
    return metrics


class _CaseFrames(Observer):
    """Target frames for the snapshot sheet (at ``snap_t``, reference time) and, with a
    ``recorder``, the video (every ``stride`` ticks; the source's frame on the left when
    ``source`` is given). ``render_s``: wall time spent rendering, s."""

    def __init__(self, dt: float, snap_t: np.ndarray, recorder: VideoRecorder | None,
                 stride: int, source: tuple[PoseReplay, Callable[[float], float], str] | None,
                 captions: tuple[str, str] = ("", "")) -> None:
        from quadretarget.eval.snapshots import FRAME_SIZE

        self.size = FRAME_SIZE
        self.dt = dt
        self.snap_k = {int(round(t / dt)): j for j, t in enumerate(snap_t)}
        self.recorder, self.stride, self.source = recorder, stride, source
        self.captions = captions  # of the video's source and target halves
        self.frames: dict[int, np.ndarray] = {}
        self.render_s = 0.0
        self.sim: Simulator | None = None
        self.n_stand = 0

    def on_start(self, sim: Simulator, n_stand: int, n_ticks: int) -> None:
        self.sim, self.n_stand = sim, n_stand

    def on_tick(self, k: int, n: int, state: SimState) -> None:
        i = k - self.n_stand  # tick of reference time
        if i < 0 or self.sim is None:
            return
        want_snap = i in self.snap_k
        want_video = self.recorder is not None and i % self.stride == 0
        if not (want_snap or want_video):
            return
        r0 = _time.perf_counter()
        sim: Any = self.sim  # MuJoCo's renderer has the shadow switch
        sim.render_shadows = want_snap  # video frames without: 2.5x faster
        img = sim.render(*self.size)
        if want_snap:
            self.frames[self.snap_k[i]] = img
        if self.recorder is not None and want_video:
            if self.source is not None:
                from quadretarget.eval.video import caption

                t = f"t = {i * self.dt:5.2f} s"
                src = self.source[0].render(self.source[1](i * self.dt), *self.size)
                img = np.concatenate([caption(src, f"{self.captions[0]}   {t}"),
                                      caption(img, f"{self.captions[1]}   {t}")], axis=1)
            self.recorder.add(img)
        self.render_s += _time.perf_counter() - r0


def track_reference(
    reference: Reference,
    folder: Path,
    name: str,
    title: str,
    duration: float | None,
    video: bool,
    prog: Progress,
    index: int = 1,
    source: tuple[PoseReplay, Callable[[float], float], str] | None = None,
    latency: float | None = None,
    settings: ControlSettings | None = None,
    sim: str | None = None,
    view: bool = False,
) -> Metrics:
    """HKD-MPC on the target in MuJoCo along ``reference`` for ``duration`` s (None: the
    whole reference; at most its length); writes ``folder/{metrics.json, log.npz,
    tracking.png, snapshots.png}`` (and ``video.mp4``). ``source``: (a
    :class:`~quadretarget.eval.snapshots.PoseReplay` of the source, the source time of
    reference time 0, its row label) for the snapshot sheet's first row and the video's
    left half (captioned); None draws the target only. ``latency``: fixed policy lag, s.
    ``settings`` (None: the preset ``control_default``), ``sim`` (None: the catalogue's
    simulator), ``view``: watch the run in MuJoCo's viewer (:mod:`quadretarget.eval.view`)."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.snapshots import FRAME_SIZE, compose_snapshots, snapshot_times
    from quadretarget.eval.video import VideoRecorder, frame_stride
    from quadretarget.eval.view import ViewerObserver
    from quadretarget.robots import get_robot
    from quadretarget.runtime import warmup
    from quadretarget.runtime.experiment import run
    from quadretarget.runtime.observers import ProgressBar

    cat = CATALOGUE
    folder.mkdir(parents=True, exist_ok=True)
    target = get_robot(cat.target)
    settings = settings or load_control_settings()
    sim = sim or cat.sim
    whole = float(reference.duration)
    run_s = whole if duration is None else min(float(duration), whole)
    if run_s <= 0:
        raise QuadretargetError(f"{name}: the reference is empty")
    prog.say(index, name, f"HKD-MPC on the {cat.target} in {sim}, {run_s:.2f} s")
    dt = settings.control_dt
    snap_t = snapshot_times(run_s, cat.snapshots)
    recorder = None
    stride = 0
    try:
        if video:
            stride, fps = frame_stride(dt, cat.video_fps)
            width = FRAME_SIZE[0] * (2 if source is not None else 1)
            recorder = VideoRecorder(folder / "video.mp4", fps, width=width, height=FRAME_SIZE[1])
        frames = _CaseFrames(dt, snap_t, recorder, stride, source,
                             (source[2] if source else "", f"target: {cat.target} ({sim})"))
        warmup.wait()  # its lines before the bar's
        bar = ProgressBar(f"{name} closed loop", every=100, leave=False, disable=prog.quiet)
        viewer = ViewerObserver(reference, dt) if view else None
        try:
            log = run(target, reference, settings, sim_kind=sim,
                      duration=None if duration is None else run_s, latency=latency,
                      observers=[o for o in (frames, bar, viewer) if o is not None])
        except QuadretargetError as exc:  # e.g. the simulation became invalid
            raise QuadretargetError(f"{name}: closed loop failed: {exc}") from None
        finally:
            bar.close()
            if viewer is not None:
                viewer.close()
        if recorder is not None:
            recorder.close()
            recorder = None
        metrics = dataclasses.replace(
            Metrics.from_log(log),
            realtime_factor=float(log.sim_s / max(log.wall_s - frames.render_s, 1e-9)),
            run=RunLabels(target=cat.target, sim=sim, reference=str(reference.source),
                          latency_s=latency, self_collision=settings.self_collision),
        )
        write_run_files(folder, log, f"{title}: solid retargeted, dashed roll-out reference")

        prog.say(index, name, "snapshots")
        r0 = _time.perf_counter()
        fell_note = f"fell at {log.survived_s:.2f} s"
        rows: list[tuple[str, list[Any]]] = []
        if source is not None:
            rows.append((source[2], [source[0].render(source[1](float(t)), *FRAME_SIZE)
                                     for t in snap_t]))
        rows.append((f"target: {cat.target} ({sim})",
                     [frames.frames.get(j, fell_note) for j in range(len(snap_t))]))
        compose_snapshots(rows, [float(t) for t in snap_t], folder / "snapshots.png", title=title)
        metrics = dataclasses.replace(
            metrics, render_s=frames.render_s + _time.perf_counter() - r0)
        write_metrics(folder / "metrics.json", metrics)
        return metrics
    finally:
        if recorder is not None:
            recorder.close()


def _baseline_eul(rpy: np.ndarray) -> np.ndarray:
    """(N, 3) [yaw, pitch, roll] from :class:`~quadretarget.source.baseline.BaselineResult`'s
    ``rpy`` (N, 3) [roll, pitch, yaw], yaw unwrapped."""
    eul = np.asarray(rpy, dtype=float)[:, ::-1].copy()
    eul[:, 0] = np.unwrap(eul[:, 0])
    return eul


def run_baseline_case(
    case: BaselineCase, inputs: Inputs, out: Path, duration: float, prog: Progress,
    index: int, video: bool = False,
) -> BaselineMetrics:
    """The A1 policy directly on the target in PyBullet, simulated once; writes
    ``out/baseline/`` (``video.mp4`` too with ``video``: the recorded poses replayed at the
    catalogue's frame rate). The snapshots replay the run's own joint log."""
    from quadretarget.eval.snapshots import (
        FRAME_SIZE,
        PoseReplay,
        compose_snapshots,
        plot_baseline_fall,
        snapshot_times,
    )
    from quadretarget.robots import get_robot
    from quadretarget.source.baseline import run_baseline

    cat = CATALOGUE
    folder = out / case.name
    folder.mkdir(parents=True, exist_ok=True)
    run_s = min(duration, case.max_duration)
    target = get_robot(cat.target)
    prog.say(index, case.name, f"A1 trot policy on the {cat.target} in PyBullet, {run_s:.2f} s")
    w0 = _time.perf_counter()
    res = run_baseline(inputs.policy_path, inputs.motion_path, duration=run_s, target=cat.target,
                       progress=not prog.quiet)
    wall = _time.perf_counter() - w0
    res.save_npz(folder / "log.npz")
    fell_at = res.survived_s if res.fell else None
    plot_baseline_fall(res.time, res.base_height, res.rpy, fell_at, target.nominal_height,
                       folder / "fall.png", title=case.title)

    # poses for the snapshots: the run's own log (body origin, attitude, joints)
    prog.say(index, case.name, "snapshots")
    pos = np.asarray(res.base_pos, dtype=float)
    replay_dev = float(np.max(np.abs(pos[:, 2] - res.base_height[: len(pos)])))
    t_end = min(float(res.time[-1]), (fell_at if fell_at is not None else res.time[-1]) + 0.5)
    snap_t = snapshot_times(t_end, cat.snapshots, margin=0.0)
    replay = PoseReplay(target, np.asarray(res.time, dtype=float), pos, _baseline_eul(res.rpy),
                        np.asarray(res.joint, dtype=float))
    try:
        frames = [replay.render(t, *FRAME_SIZE) for t in snap_t]
        if video:
            from quadretarget.eval.video import VideoRecorder

            recorder = VideoRecorder(folder / "video.mp4", cat.video_fps, *FRAME_SIZE)
            try:
                for t in np.arange(0.0, float(res.time[-1]) + 1e-9, 1.0 / cat.video_fps):
                    recorder.add(replay.render(float(t), *FRAME_SIZE))
            finally:
                recorder.close()
    finally:
        replay.close()
    compose_snapshots([(f"{cat.target} (PyBullet)", frames)], [float(t) for t in snap_t],
                      folder / "snapshots.png",
                      title=case.title + (f"; falls at {fell_at:.2f} s" if fell_at else ""))
    metrics = BaselineMetrics(
        fell=bool(res.fell),
        fall_reason=res.fell_reason,
        survived_s=round(float(res.survived_s), 4),
        duration_s=round(float(res.duration_s), 4),
        realtime_factor=float(res.duration_s / wall) if wall > 0 else None,
        case=case.name, source=case.source, target=cat.target, sim=case.sim,
        policy=str(inputs.policy_path), motion=str(inputs.motion_path),
        max_abs_roll_deg=float(np.degrees(np.abs(res.rpy[:, 0]).max())),
        max_abs_pitch_deg=float(np.degrees(np.abs(res.rpy[:, 1]).max())),
        min_height_m=float(res.base_height.min()),
        snapshot_replay_height_dev_m=replay_dev,
    )
    write_metrics(folder / "metrics.json", metrics)
    return metrics


# --------------------------------------------------------------------------- command


def checked_run_inputs(
    out: str | Path, duration: float, latency: float | None, data: str | Path | None,
    names: list[str],
) -> tuple[Path, float, float | None, Path, dict[str, Inputs]]:
    """What ``reproduce`` and ``matrix`` check before any work: ``--out`` (creatable),
    ``duration`` (s of source motion, at most ``REPRODUCE_MAX_S``), ``latency``, the data
    folder, and the catalogue cases ``names``' policy and motion files loaded from it.
    Returns them checked: (out, duration, latency, data folder, inputs by case name)."""
    out = check_out_dir(out)
    dur = check_duration(duration, max_s=REPRODUCE_MAX_S)
    assert dur is not None
    lag = check_latency(latency)
    data_dir = resolve_data_dir(data)
    return out, dur, lag, data_dir, load_inputs(CATALOGUE, data_dir, names)


def reproduce(
    out: str | Path,
    data: str | Path | None = None,
    duration: float | None = None,
    video: bool = False,
    cases: list[str] | None = None,
    quiet: bool = False,
    latency: float | None = None,
    margins: bool = False,
    settings: ControlSettings | None = None,
) -> dict[str, dict[str, Any]]:
    """Run the chosen cases and write the report; returns the ``summary.json`` dict.
    ``duration``: s of source motion per case (None: the catalogue's); ``latency``: fixed
    policy lag, s; ``margins``: also the catalogue's margins per retargeted case;
    ``settings``: the closed loops' (None: the preset ``control_default``)."""
    import json

    cat = CATALOGUE
    t0 = _time.perf_counter()
    names = list(cases) if cases is not None else list(cat.names)
    cat.parse_cases(",".join(names))
    out, duration, latency, data_dir, inputs = checked_run_inputs(
        out, cat.duration if duration is None else duration, latency, data, names)
    prog = Progress(quiet, len(names))
    with staged_dir(out) as tmp:  # renamed onto out at the end, removed on failure
        metrics: dict[str, Metrics | BaselineMetrics] = {}
        notes: dict[str, CaseNotes] = {}
        entries: dict[str, dict[str, Any]] = {}
        for i, name in enumerate(names, start=1):
            if name == cat.baseline.name:
                metrics[name] = run_baseline_case(cat.baseline, inputs[name], tmp, duration,
                                                  prog, i, video)
            else:
                metrics[name], notes[name] = run_case(cat.case(name), inputs[name], tmp,
                                                      duration, video, prog, i, latency,
                                                      margins, settings=settings)
            e = entries[name] = summary_entry(metrics[name])
            if margins and name in notes:
                e["margins"] = margins_entry(notes[name].margins)
            if name in notes and notes[name].direct_transfer:
                e["direct_transfer"] = notes[name].direct_transfer
            prog.say(i, name, f"fell={e['fell']} survived={e['survived_s']:.2f} s rms="
                     + " ".join(f"{k}:{fmt(v)}" for k, v in e["rms"].items() if v is not None))
        (tmp / "summary.json").write_text(json.dumps(entries, indent=2) + "\n")
        write_report(cat, tmp, entries, metrics, duration, data_dir, video,
                     _time.perf_counter() - t0, latency, notes=notes, margins=margins,
                     self_collision=(settings or load_control_settings()).self_collision)
    if not quiet:
        print(f"[{_time.perf_counter() - t0:6.1f} s] done", file=sys.stderr)
    return entries


def run(args: argparse.Namespace) -> int:
    from quadretarget.eval.commands import settings_with_self_collision

    names = CATALOGUE.parse_cases(args.cases)
    readme = check_readme(args.readme)
    check_latency(args.latency)
    settings = settings_with_self_collision(load_control_settings(), args.self_collision)
    if args.video:
        from quadretarget.extras import require

        require("video", "--video")
    entries = reproduce(args.out, data=args.data, duration=args.duration, video=args.video,
                        cases=names, quiet=args.quiet, latency=args.latency,
                        margins=args.margins, settings=settings)
    for name, e in entries.items():
        state = f"FELL at {e['survived_s']:.2f} s" if e["fell"] else f"ran {e['survived_s']:.2f} s"
        rms = " ".join(f"{k}={v:.3f}" for k, v in e["rms"].items() if v is not None)
        sm = e["solve_ms"]
        solve = (f"; solve median {sm['median']:.2f} ms p90 {sm['p90']:.2f} ms"
                 if sm.get("median") is not None else "")
        rtf = e.get("realtime_factor")
        held = "".join(
            f"; {m} " + (f"FELL at {r['survived_s']:.2f} s" if r["fell"] else "held")
            for m, r in e.get("margins", {}).items())
        print(f"{name}: {state}" + (f"; rms {rms}" if rms else "") + solve
              + (f"; realtime x{rtf:.2f}" if rtf else "") + held)
    print(f"wrote {Path(args.out) / 'report.md'} and {Path(args.out) / 'summary.json'}")
    if readme is not None:
        update_readme(readme, Path(args.out))
        print(f"updated the reproduction section of {readme}")
    return 0
