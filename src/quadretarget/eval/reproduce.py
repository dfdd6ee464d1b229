"""``quadretarget reproduce``: the paper's simulation results, end to end.

From the policies in a data folder (``--data DIR``; default ``../shared/data`` relative to
the current directory, else the ``shared/data`` next to this repository):

1. ``a1_trot``: the A1 trot policy rolled out on the A1 in PyBullet, its roll-out turned
   into a reference for the Mini Cheetah (:func:`quadretarget.reference.from_rollout`),
   tracked by HKD-MPC on the Mini Cheetah in MuJoCo (:func:`run_closed_loop`);
2. ``laikago_pace``: the Laikago pace policy, the same, with the paper's adjustment
   (velocities x 0.5, CoM height capped at 0.28 m);
3. ``a1_left_turn``: the A1 left-turn policy, the same;
4. ``baseline``: the paper's Fig. 4, the A1 trot policy executed directly on the Mini
   Cheetah in PyBullet (:func:`quadretarget.source.baseline.run_baseline`).

Output (``--out DIR``, default ``./quadretarget-reproduce``): ``report.md`` (one table of
every case, then per case its details and figures), ``summary.json`` (case name ->
``fell``, ``survived_s``, ``rms`` {vx, vy, z, roll, pitch, yaw}, ``solve_ms`` {median, p90},
``realtime_factor`` and a few more), per case a folder with ``tracking.png`` (solid
retargeted, dashed roll-out reference), ``snapshots.png`` (source in PyBullet above target
in MuJoCo, at the same reference times), ``metrics.json``, ``log.npz``,
``reference.npz`` and, with ``--video``, ``video.mp4`` (source and target side by side);
``baseline/fall.png``, ``baseline/snapshots.png`` (and ``baseline/video.mp4``).

Times: reference time 0 is the roll-out's time ``start_time`` (the end of the policy's
warm-up, :class:`RolloutReferenceOptions`); a case runs ``--duration`` s (default 20), the
roll-out is made long enough for that plus one MPC horizon. Real-time factors exclude the
time spent rendering pictures. Nothing is cached between runs (the HKD model's compiled C
library aside). Everything is validated (data folder, every policy and motion file) before
anything runs; output is written into a temporary folder and moved into ``DIR`` at the end,
so a failure leaves nothing behind.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time as _time
from pathlib import Path
from typing import Any

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.eval.checks import check_duration, check_out_dir, json_safe
from quadretarget.fileio import write_text_atomic

TARGET = "mini_cheetah"
TARGET_SIM = "mujoco"
DEFAULT_DURATION = 20.0  # s
BASELINE_MAX_DURATION = 5.0  # s; it falls within a couple of steps
N_SNAPSHOTS = 5
VIDEO_FPS = 20.0

# the "done when" thresholds (against the adjusted roll-out)
THRESHOLDS = {"vx": 0.15, "vy": 0.15, "z": 0.03, "roll": 0.08, "pitch": 0.08}
BASELINE_FALL_BEFORE = 3.0  # s


@dataclasses.dataclass(frozen=True)
class Case:
    """One policy retargeted onto the target robot."""

    name: str
    source: str  # source robot (registry name)
    policy: str  # relative to the data folder
    motion: str
    title: str
    velocity_scale: float = 1.0
    height_scale: float | None = None  # None: target / source nominal CoM height
    max_height: float | None = None


CASES: tuple[Case, ...] = (
    Case("a1_trot", "a1", "policies/A1/trot02.zip", "motions/A1/trot.txt",
         "A1 trot -> Mini Cheetah"),
    Case("laikago_pace", "laikago", "policies/Laikago/dog_pace.zip",
         "motions/Laikago/dog_pace.txt", "Laikago pace -> Mini Cheetah (v x0.5, z <= 0.28 m)",
         velocity_scale=0.5, height_scale=1.0, max_height=0.28),  # the paper's adjustment
    Case("a1_left_turn", "a1", "policies/A1/left_turn_01.zip", "motions/A1/left_turn0.txt",
         "A1 left turn -> Mini Cheetah"),
)
BASELINE = Case("baseline", "a1", "policies/A1/trot02.zip", "motions/A1/trot.txt",
                 "Baseline: A1 trot policy directly on the Mini Cheetah (PyBullet)")
CASE_NAMES = tuple(c.name for c in CASES) + (BASELINE.name,)


# --------------------------------------------------------------------------- arguments


README_BEGIN = "<!-- reproduce:begin -->"
README_END = "<!-- reproduce:end -->"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="quadretarget-reproduce", metavar="DIR",
                        help="output directory (default: ./%(default)s)")
    parser.add_argument("--data", default=None, metavar="DIR",
                        help="data folder with policies/ and motions/ (default: ../shared/data,"
                        " else the shared/data next to the repository)")
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION, metavar="S",
                        help="seconds each case tracks (default: %(default)s)")
    parser.add_argument("--video", action="store_true", help="also write an mp4 per case")
    parser.add_argument("--cases", default=",".join(CASE_NAMES), metavar="LIST",
                        help="comma-separated subset of: " + ", ".join(CASE_NAMES))
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--readme", default=None, metavar="FILE",
                        help="also put the report (table and figures, linked into --out) into"
                             f" FILE between the lines {README_BEGIN} and {README_END}")


def default_data_dir() -> Path | None:
    """``../shared/data`` from the current directory, else next to the repository."""
    here = Path(__file__).resolve()
    candidates = [Path.cwd().parent / "shared" / "data"]
    if len(here.parents) > 3:  # src/quadretarget/eval/reproduce.py -> repository root
        candidates.append(here.parents[3].parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    return None


def resolve_data_dir(data: str | Path | None) -> Path:
    if data is None:
        found = default_data_dir()
        if found is None:
            raise QuadretargetError(
                "data folder not found: no ../shared/data here or next to the repository"
                " (use --data DIR)"
            )
        return found
    p = Path(data)
    if not p.is_dir():
        raise QuadretargetError(f"data folder not found: {p}")
    return p


def parse_cases(text: str) -> list[str]:
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    unknown = [n for n in names if n not in CASE_NAMES]
    if unknown or not names:
        raise QuadretargetError(
            f"unknown case(s) {', '.join(unknown) or '(none given)'}; known: {', '.join(CASE_NAMES)}"
        )
    return [n for n in CASE_NAMES if n in names]






@dataclasses.dataclass
class _Inputs:
    policy: Any
    clip: Any
    policy_path: Path
    motion_path: Path


def load_inputs(data: Path, names: list[str]) -> dict[str, _Inputs]:
    """Load (and so validate) every policy and motion the chosen cases need."""
    from quadretarget.source.env import OBS_DIM, env_config
    from quadretarget.source.motion import load_motion
    from quadretarget.source.policy import load_ppo_zip
    from quadretarget.source.rollout import check_motion_matches

    out: dict[str, _Inputs] = {}
    for case in (*CASES, BASELINE):
        if case.name not in names:
            continue
        pol, mot = data / case.policy, data / case.motion
        for what, p in (("policy", pol), ("motion", mot)):
            if not p.is_file():
                raise QuadretargetError(f"{case.name}: {what} file not found: {p}")
        cfg = env_config(case.source)
        policy = load_ppo_zip(pol, cfg.action_bound, OBS_DIM)
        clip = load_motion(mot)
        check_motion_matches(clip, cfg, str(mot))
        out[case.name] = _Inputs(policy, clip, pol, mot)
    return out


# --------------------------------------------------------------------------- progress


class _Progress:
    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet = quiet
        self.total = total
        self.t0 = _time.perf_counter()

    def say(self, i: int, case: str, text: str) -> None:
        if not self.quiet:
            el = _time.perf_counter() - self.t0
            print(f"[{el:6.1f} s] [{i}/{self.total}] {case}: {text}", file=sys.stderr, flush=True)

    def bar(self, total: int, desc: str):
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit="tick", file=sys.stderr, disable=self.quiet,
                    mininterval=0.5, leave=False)


# --------------------------------------------------------------------------- cases


def _rollout_steps(duration: float, start_time: float, dt: float, horizon: float) -> int:
    return int(math.ceil((start_time + duration + horizon) / dt)) + 2


def run_case(
    case: Case, inputs: _Inputs, out: Path, duration: float, video: bool, prog: _Progress,
    index: int,
) -> dict[str, Any]:
    """Roll-out -> reference -> closed loop on the target; writes ``out/<case>/``."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.snapshots import PoseReplay
    from quadretarget.mpc import load_mpc_settings
    from quadretarget.reference.from_rollout import from_rollout_info, reference_options
    from quadretarget.robots import get_robot
    from quadretarget.source.env import env_config
    from quadretarget.source.rollout import run_rollout

    folder = out / case.name
    folder.mkdir(parents=True, exist_ok=True)
    mpc_settings = load_mpc_settings(load_control_settings().mpc_preset)
    horizon = mpc_settings.nodes * mpc_settings.dt
    opts = reference_options(velocity_scale=case.velocity_scale,
                             height_scale=case.height_scale, max_height=case.max_height)
    cfg = env_config(case.source)
    steps = _rollout_steps(duration, opts.start_time, cfg.dt, horizon)

    prog.say(index, case.name, f"roll-out of the {case.source} policy ({steps} steps, PyBullet)")
    w0 = _time.perf_counter()
    ro = run_rollout(inputs.policy, inputs.clip, case.source, steps, progress=not prog.quiet,
                     cfg=cfg)
    rollout_wall = _time.perf_counter() - w0
    if ro.fell:
        prog.say(index, case.name, f"note: the source policy fell at step {ro.fell_step}"
                 f" ({ro.fell_reason})")
    reference, info = from_rollout_info(ro, get_robot(TARGET), opts)
    reference.save_npz(folder / "reference.npz")
    # roll-out time = reference time + offset once the lead-in is over (the replay clamps
    # earlier times to the first recorded pose)
    src_offset = float(info.rollout_time_offset)
    replay = PoseReplay.from_rollout(get_robot(case.source), ro)
    try:
        metrics = track_reference(
            reference, folder, case.name, case.title, duration, video, prog, index,
            source=(replay, src_offset, f"source: {case.source} (PyBullet)"),
        )
    finally:
        replay.close()
    metrics.update(
        case=case.name, source=case.source,
        policy=str(inputs.policy_path), motion=str(inputs.motion_path),
        velocity_scale=case.velocity_scale, height_scale=case.height_scale,
        max_height=case.max_height, lead_time_s=float(info.lead_time),
        rollout_steps=int(ro.steps), rollout_fell=bool(ro.fell), rollout_wall_s=rollout_wall,
        source_offset_s=src_offset,
    )
    (folder / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2) + "\n")
    return metrics


def track_reference(  # noqa: C901
    reference: Any,
    folder: Path,
    name: str,
    title: str,
    duration: float,
    video: bool,
    prog: _Progress,
    index: int = 1,
    source: tuple[Any, float, str] | None = None,
) -> dict[str, Any]:
    """HKD-MPC on the target in MuJoCo along ``reference`` for ``duration`` s (at most the
    reference's length less one MPC horizon); writes ``folder/{metrics.json, log.npz,
    tracking.png, snapshots.png}`` (and ``video.mp4``). ``source``: (a
    :class:`~quadretarget.eval.snapshots.PoseReplay` of the source, the source time of
    reference time 0, its row label) for the snapshot sheet's first row and the video's
    left half; None draws the target only."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.closed_loop import run_closed_loop
    from quadretarget.eval.metrics import compute_metrics
    from quadretarget.eval.plots import plot_tracking
    from quadretarget.eval.snapshots import FRAME_SIZE, compose_snapshots, snapshot_times
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.robots import get_robot
    from quadretarget.sim import make_simulator

    folder.mkdir(parents=True, exist_ok=True)
    target = get_robot(TARGET)
    settings = load_control_settings()
    mpc_settings = load_mpc_settings(settings.mpc_preset)
    horizon = mpc_settings.nodes * mpc_settings.dt
    run_s = min(float(duration), float(reference.duration) - horizon)
    if run_s <= 0:
        raise QuadretargetError(f"{name}: the reference is shorter than one MPC horizon")
    prog.say(index, name, f"HKD-MPC on the {TARGET} in {TARGET_SIM}, {run_s:.2f} s")
    mpc = HKDMPC(target, reference, mpc_settings)
    sim = make_simulator(TARGET_SIM, target, control_dt=settings.control_dt)
    dt = settings.control_dt
    n_stand = int(round((settings.stand.duration + settings.stand.hold) / dt))
    snap_t = snapshot_times(run_s, N_SNAPSHOTS)
    snap_k = {int(round(t / dt)): j for j, t in enumerate(snap_t)}
    target_frames: dict[int, np.ndarray] = {}
    render_s = [0.0]
    recorder = None
    stride = 0
    try:
        if video:
            from quadretarget.eval.video import VideoRecorder, frame_stride

            stride, fps = frame_stride(dt, VIDEO_FPS)
            width = FRAME_SIZE[0] * (2 if source is not None else 1)
            recorder = VideoRecorder(folder / "video.mp4", fps, width=width, height=FRAME_SIZE[1])

        def on_frame(state: Any) -> None:
            i = int(round(state.time / dt)) - n_stand  # tick of reference time
            if i < 0:
                return
            want_snap = i in snap_k
            want_video = recorder is not None and i % stride == 0
            if not (want_snap or want_video):
                return
            r0 = _time.perf_counter()
            sim.render_shadows = want_snap  # video frames without: 2.5x faster
            img = sim.render(*FRAME_SIZE)
            if want_snap:
                target_frames[snap_k[i]] = img
            if want_video:
                if source is not None:
                    src = source[0].render(i * dt + source[1], *FRAME_SIZE)
                    img = np.concatenate([src, img], axis=1)
                recorder.add(img)
            render_s[0] += _time.perf_counter() - r0

        bar = prog.bar(1, f"{name} closed loop")

        def on_tick(k: int, n: int) -> None:
            if bar.total != n:
                bar.total = n
            if k % 100 == 0 or k == n - 1:
                bar.update(k + 1 - bar.n)

        try:
            log = run_closed_loop(target, reference, sim, mpc, settings, duration=run_s,
                                  on_tick=on_tick, on_frame=on_frame, frame_every=1)
        except QuadretargetError as exc:  # e.g. the simulation became invalid
            raise QuadretargetError(f"{name}: closed loop failed: {exc}") from None
        finally:
            bar.close()
        if recorder is not None:
            recorder.close()
            recorder = None
        metrics = compute_metrics(log)
        metrics["realtime_factor"] = float(log.sim_s / max(log.wall_s - render_s[0], 1e-9))
        metrics.update(target=TARGET, sim=TARGET_SIM, reference=str(reference.source))
        log.save_npz(str(folder / "log.npz"))
        plot_tracking(log, folder / "tracking.png",
                      title=f"{title}: solid retargeted, dashed roll-out reference")

        prog.say(index, name, "snapshots")
        r0 = _time.perf_counter()
        fell_note = f"fell at {log.survived_s:.2f} s"
        rows = []
        if source is not None:
            rows.append((source[2], [source[0].render(t + source[1], *FRAME_SIZE)
                                     for t in snap_t]))
        rows.append((f"target: {TARGET} ({TARGET_SIM})",
                     [target_frames.get(j, fell_note) for j in range(len(snap_t))]))
        compose_snapshots(rows, snap_t, folder / "snapshots.png", title=title)
        metrics["render_s"] = render_s[0] + _time.perf_counter() - r0
        (folder / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2) + "\n")
        return metrics
    finally:
        if recorder is not None:
            recorder.close()
        sim.close()


def run_baseline_case(
    case: Case, inputs: _Inputs, out: Path, duration: float, prog: _Progress, index: int,
    video: bool = False,
) -> dict[str, Any]:
    """The A1 policy directly on the Mini Cheetah in PyBullet; writes ``out/baseline/``
    (``video.mp4`` too with ``video``: the recorded poses replayed at 20 frames/s)."""
    from quadretarget import quat
    from quadretarget.eval.snapshots import (
        FRAME_SIZE,
        PoseReplay,
        compose_snapshots,
        plot_baseline_fall,
        snapshot_times,
    )
    from quadretarget.robots import get_robot
    from quadretarget.source.baseline import baseline_env, run_baseline

    folder = out / case.name
    folder.mkdir(parents=True, exist_ok=True)
    run_s = min(duration, BASELINE_MAX_DURATION)
    target = get_robot(TARGET)
    prog.say(index, case.name, f"A1 trot policy on the {TARGET} in PyBullet, {run_s:.2f} s")
    w0 = _time.perf_counter()
    res = run_baseline(inputs.policy_path, inputs.motion_path, duration=run_s, target=TARGET,
                       progress=not prog.quiet)
    wall = _time.perf_counter() - w0
    res.save_npz(folder / "log.npz")
    fell_at = res.survived_s if res.fell else None
    plot_baseline_fall(res.time, res.base_height, res.rpy, fell_at, target.nominal_height,
                       folder / "fall.png", title=case.title)

    # poses for the snapshots: the same (deterministic) run again, joints recorded
    prog.say(index, case.name, "snapshots (replaying the run for its joint angles)")
    env = baseline_env(inputs.motion_path, TARGET)
    rows_t, rows_p, rows_e, rows_q = [], [], [], []
    try:
        obs = env.reset()
        offset = -env.base_inertial_pos
        for k in range(len(res.time)):
            st = env.state()
            body_q = quat.multiply(st.base_quat, env.init_quat_inv)
            rows_t.append(env.time)
            rows_p.append(st.base_pos + quat.to_matrix(st.base_quat) @ offset)
            rows_e.append(quat.euler_zyx(body_q))
            rows_q.append(target.to_project(env.to_urdf(st.motor_q)))
            if k < len(res.time) - 1:
                obs = env.step(inputs.policy(obs))
    finally:
        env.close()
    pos = np.array(rows_p)
    replay_dev = float(np.max(np.abs(pos[:, 2] - res.base_height[: len(pos)])))
    eul = np.array(rows_e)
    eul[:, 0] = np.unwrap(eul[:, 0])
    t_end = min(float(res.time[-1]), (fell_at if fell_at is not None else res.time[-1]) + 0.5)
    snap_t = snapshot_times(t_end, N_SNAPSHOTS, margin=0.0)
    replay = PoseReplay(target, np.array(rows_t), pos, eul, np.array(rows_q))
    try:
        frames = [replay.render(t, *FRAME_SIZE) for t in snap_t]
        if video:
            from quadretarget.eval.video import VideoRecorder

            recorder = VideoRecorder(folder / "video.mp4", VIDEO_FPS, *FRAME_SIZE)
            try:
                for t in np.arange(0.0, float(res.time[-1]) + 1e-9, 1.0 / VIDEO_FPS):
                    recorder.add(replay.render(float(t), *FRAME_SIZE))
            finally:
                recorder.close()
    finally:
        replay.close()
    compose_snapshots([(f"{TARGET} (PyBullet)", frames)], snap_t, folder / "snapshots.png",
                      title=case.title + (f"; falls at {fell_at:.2f} s" if fell_at else ""))
    metrics = {
        "fell": bool(res.fell),
        "fall_reason": res.fell_reason,
        "survived_s": round(float(res.survived_s), 4),
        "duration_s": round(float(res.duration_s), 4),
        "rms": {k: None for k in ("vx", "vy", "z", "roll", "pitch", "yaw")},
        "solve_ms": {"median": None, "p90": None},
        "realtime_factor": float(res.duration_s / wall) if wall > 0 else None,
        "case": case.name, "source": "a1", "target": TARGET, "sim": "pybullet",
        "policy": str(inputs.policy_path), "motion": str(inputs.motion_path),
        "max_abs_roll_deg": float(np.degrees(np.abs(res.rpy[:, 0]).max())),
        "max_abs_pitch_deg": float(np.degrees(np.abs(res.rpy[:, 1]).max())),
        "min_height_m": float(res.base_height.min()),
        "snapshot_replay_height_dev_m": replay_dev,
    }
    (folder / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2) + "\n")
    return metrics


# --------------------------------------------------------------------------- report




def summary_entry(m: dict[str, Any]) -> dict[str, Any]:
    """The ``summary.json`` entry of one case's metrics."""
    sm = m.get("solve_ms", {})
    return json_safe({
        "fell": bool(m["fell"]),
        "fall_reason": m.get("fall_reason", ""),
        "survived_s": m["survived_s"],
        "duration_s": m.get("duration_s"),
        "rms": dict(m["rms"]),
        "solve_ms": {"median": sm.get("median"), "p90": sm.get("p90")},
        "realtime_factor": m.get("realtime_factor"),
        "sim": m.get("sim"),
    })


def criteria(name: str, e: dict[str, Any], duration: float) -> tuple[bool, str]:
    """Whether a case meets the issue's "done when" thresholds, and why not."""
    if name == BASELINE.name:
        ok = bool(e["fell"]) and e["survived_s"] < BASELINE_FALL_BEFORE
        return ok, "" if ok else f"does not fall within {BASELINE_FALL_BEFORE:.0f} s"
    why = []
    if e["fell"]:
        why.append(f"fell at {e['survived_s']:.2f} s")
    elif e["survived_s"] < duration - 0.05:
        why.append(f"ran {e['survived_s']:.2f} of {duration:.2f} s")
    for k, lim in THRESHOLDS.items():
        v = e["rms"].get(k)
        if v is None or v > lim:
            why.append(f"RMS {k} {_fmt(v)} > {lim}")
    return not why, "; ".join(why)


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{nd}f}"
    return str(v)


def write_report(
    out: Path, entries: dict[str, dict[str, Any]], metrics: dict[str, dict[str, Any]],
    duration: float, data: Path, video: bool, wall_s: float,
) -> None:
    lines = [
        "# Reproducing the paper's simulation results",
        "",
        "Generated by `quadretarget reproduce"
        + (f" --duration {duration:g}" if duration != DEFAULT_DURATION else "")
        + (" --video" if video else "") + "`"
        + f" from the policies in `{os.path.relpath(data)}`; whole command {wall_s:.0f} s"
        " wall time.",
        "",
        "Cases 1-3: policy roll-out on its own robot (PyBullet) -> reference for the Mini"
        " Cheetah -> HKD-MPC closed loop on the Mini Cheetah in MuJoCo. RMS against the"
        " (adjusted) roll-out reference: velocities in the heading frame (m/s), CoM height"
        " (m), angles (rad). Solve time: MPC solves after the first, ms. Real-time factor:"
        " simulated / wall time of the closed loop (rendering excluded). Case 4: the A1"
        " trot policy run directly on the Mini Cheetah in PyBullet (paper Fig. 4).",
        "",
        "| case | fell | survived [s] | RMS vx | RMS vy | RMS z | RMS roll | RMS pitch |"
        " RMS yaw | solve median [ms] | solve p90 [ms] | real-time factor | meets the"
        " issue's thresholds |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in entries.items():
        ok, why = criteria(name, e, duration)
        r, s = e["rms"], e["solve_ms"]
        lines.append(
            f"| {name} | {_fmt(e['fell'])} | {_fmt(e['survived_s'], 2)} | "
            + " | ".join(_fmt(r.get(k)) for k in ("vx", "vy", "z", "roll", "pitch", "yaw"))
            + f" | {_fmt(s.get('median'), 2)} | {_fmt(s.get('p90'), 2)} |"
            f" {_fmt(e.get('realtime_factor'), 2)} | {'yes' if ok else 'no: ' + why} |"
        )
    lines += [
        "",
        "Thresholds (issue 6): no fall over the whole duration, RMS(vx, vy) <= 0.15 m/s,"
        " RMS(z) <= 0.03 m, RMS(roll, pitch) <= 0.08 rad; the baseline falls in under 3 s.",
        "",
    ]
    for i, (name, e) in enumerate(entries.items(), start=1):
        m = metrics[name]
        if name == BASELINE.name:
            lines += [
                f"## {i}. {BASELINE.title}",
                "",
                f"- fell: {_fmt(e['fell'])}"
                + (f" at {e['survived_s']:.2f} s ({e['fall_reason']})" if e["fell"] else ""),
                f"- largest |roll| {m['max_abs_roll_deg']:.0f} deg, |pitch|"
                f" {m['max_abs_pitch_deg']:.0f} deg, lowest base height {m['min_height_m']:.3f} m",
                "",
                f"![baseline fall]({name}/fall.png)",
                "",
                f"![baseline snapshots]({name}/snapshots.png)",
                "",
            ]
            if video:
                lines += [f"Video: [{name}/video.mp4]({name}/video.mp4)", ""]
            continue
        case = next(c for c in CASES if c.name == name)
        sm = m["solve_ms"]
        lines += [
            f"## {i}. {case.title}",
            "",
            f"- policy `{case.policy}`, motion `{case.motion}`; roll-out {m['rollout_steps']}"
            f" steps{' (the source fell)' if m['rollout_fell'] else ''}; velocity scale"
            f" {case.velocity_scale:g}"
            + (f", height scale {case.height_scale:g}" if case.height_scale else "")
            + (f", CoM height capped at {case.max_height:g} m" if case.max_height else "")
            + f"; the reference opens with a {m['lead_time_s']:.2f} s stand and blend-in",
            f"- fell: {_fmt(e['fell'])}"
            + (f" at {e['survived_s']:.2f} s ({e['fall_reason']})" if e["fell"] else "")
            + f"; tracked {e['survived_s']:.2f} of {e['duration_s']:.2f} s",
            f"- MPC solves: {sm.get('count')} ({sm.get('failed')} not accepted); first (cold)"
            f" {_fmt(sm.get('initial'), 1)} ms, then median {_fmt(sm.get('median'), 2)},"
            f" p90 {_fmt(sm.get('p90'), 2)}, max {_fmt(sm.get('max'), 2)} ms",
            "",
            f"![{name} tracking]({name}/tracking.png)",
            "",
            f"![{name} snapshots]({name}/snapshots.png)",
            "",
        ]
        if video:
            lines += [f"Video: [{name}/video.mp4]({name}/video.mp4)", ""]
    (out / "report.md").write_text("\n".join(lines))


def _check_readme(readme: str | Path | None) -> Path | None:
    if readme is None:
        return None
    path = Path(readme)
    if not path.is_file():
        raise QuadretargetError(f"--readme {path}: no such file")
    text = path.read_text(encoding="utf-8")
    if README_BEGIN not in text or README_END not in text.split(README_BEGIN, 1)[1]:
        raise QuadretargetError(f"--readme {path} lacks the lines {README_BEGIN} ... {README_END}")
    return path


def update_readme(readme: Path, out: Path) -> None:
    """Replace the block between the markers of ``readme`` with ``out/report.md``: headings
    one level down, figure and video links made relative to the README."""
    report = (out / "report.md").read_text(encoding="utf-8").splitlines()
    rel = Path(os.path.relpath(out.resolve(), readme.resolve().parent)).as_posix()
    body = []
    for line in report[1:]:  # the report's own title is dropped
        if line.startswith("#"):
            line = "#" + line
        body.append(re.sub(r"\]\((?!https?:|/)([^)]+)\)", lambda m: f"]({rel}/{m.group(1)})", line))
    text = readme.read_text(encoding="utf-8")
    head, rest = text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    new = head + README_BEGIN + "\n" + "\n".join(body).strip() + "\n" + README_END + tail
    write_text_atomic(readme, new)


# --------------------------------------------------------------------------- command


def reproduce(
    out: str | Path,
    data: str | Path | None = None,
    duration: float = DEFAULT_DURATION,
    video: bool = False,
    cases: list[str] | None = None,
    quiet: bool = False,
) -> dict[str, dict[str, Any]]:
    """Run the chosen cases and write the report; returns the ``summary.json`` dict."""
    t0 = _time.perf_counter()
    names = list(cases) if cases is not None else list(CASE_NAMES)
    parse_cases(",".join(names))
    out = check_out_dir(out)
    duration = check_duration(duration, max_s=600.0)
    data_dir = resolve_data_dir(data)
    inputs = load_inputs(data_dir, names)
    prog = _Progress(quiet, len(names))
    tmp = Path(tempfile.mkdtemp(prefix=".quadretarget-reproduce-", dir=out.resolve().parent))
    try:
        metrics: dict[str, dict[str, Any]] = {}
        for i, name in enumerate(names, start=1):
            if name == BASELINE.name:
                metrics[name] = run_baseline_case(BASELINE, inputs[name], tmp, duration, prog, i,
                                                  video)
            else:
                case = next(c for c in CASES if c.name == name)
                metrics[name] = run_case(case, inputs[name], tmp, duration, video, prog, i)
            e = summary_entry(metrics[name])
            prog.say(i, name, f"fell={e['fell']} survived={e['survived_s']:.2f} s rms="
                     + " ".join(f"{k}:{_fmt(v)}" for k, v in e["rms"].items() if v is not None))
        entries = {n: summary_entry(metrics[n]) for n in names}
        (tmp / "summary.json").write_text(json.dumps(entries, indent=2) + "\n")
        write_report(tmp, entries, metrics, duration, data_dir, video, _time.perf_counter() - t0)
        out.mkdir(parents=True, exist_ok=True)
        for f in sorted(tmp.iterdir()):
            dest = out / f.name
            if dest.is_dir() and f.is_dir():
                shutil.rmtree(dest)
            os.replace(f, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if not quiet:
        print(f"[{_time.perf_counter() - t0:6.1f} s] done", file=sys.stderr)
    return entries


def run(args: argparse.Namespace) -> int:
    names = parse_cases(args.cases)
    readme = _check_readme(args.readme)
    entries = reproduce(args.out, data=args.data, duration=args.duration, video=args.video,
                        cases=names, quiet=args.quiet)
    for name, e in entries.items():
        state = f"FELL at {e['survived_s']:.2f} s" if e["fell"] else f"ran {e['survived_s']:.2f} s"
        rms = " ".join(f"{k}={v:.3f}" for k, v in e["rms"].items() if v is not None)
        sm = e["solve_ms"]
        solve = (f"; solve median {sm['median']:.2f} ms p90 {sm['p90']:.2f} ms"
                 if sm.get("median") is not None else "")
        rtf = e.get("realtime_factor")
        print(f"{name}: {state}" + (f"; rms {rms}" if rms else "") + solve
              + (f"; realtime x{rtf:.2f}" if rtf else ""))
    print(f"wrote {Path(args.out) / 'report.md'} and {Path(args.out) / 'summary.json'}")
    if readme is not None:
        update_readme(readme, Path(args.out))
        print(f"updated the reproduction section of {readme}")
    return 0
