"""``quadretarget matrix``: any source, any target.

Every source policy (a retargeted case of ``reproduce_cases.yaml``: A1 trot02, A1
left_turn_01, Laikago dog_pace, Mini Cheetah trot_02 by default) onto every target robot of
the registry (Mini Cheetah, A1, Laikago, Aliengo by default), self-retargets included (a
motion onto its own robot: the row that should track best). ``reproduce``'s machinery per
pair: the source policy is rolled out once on its own robot in PyBullet (its warm-up plus
``--duration`` s of source motion); per target the roll-out becomes a reference with the
automatic size adaptation (:mod:`quadretarget.reference.scaling`), tracked whole (lead-in,
source motion, lead-out) by HKD-MPC on the target in MuJoCo; per cross pair the source
policy also runs directly on the target's body (:mod:`quadretarget.source.baseline`).

The native comparison (preset ``native``): a policy trained on the target itself (the Mini
Cheetah's trot_02) in its own environment against another robot's policy (the A1 trot)
retargeted onto it, and the self-retarget beside them: forward speed, CoM height, duty
factors and cost of transport, over the source motion proper (the native roll-out after
its warm-up; the closed loop between the end of the blend-in and the start of the
blend-out). The native cost of transport is the environment's own 1 kHz ``|tau qd|``
(``Rollout.joint_work``) over its weight (its gravity, 10 m/s^2) times the CoM's path.

Output (``--out DIR``, default ``./quadretarget-matrix``): ``matrix.md``, ``matrix.json``,
``matrix.png`` (heat maps of survival and RMS per pair) and a folder per pair
``<source>-<target>/`` with ``metrics.json``, ``log.npz``, ``tracking.png``. Names and
options are checked before anything runs; output is written to a temporary folder moved
into ``DIR`` at the end.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time as _time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.config import load_preset
from quadretarget.core.metrics import (
    CaseInfo,
    Metrics,
    RunLabels,
    cost_of_transport,
    heading_velocity,
    joint_work,
    path_length,
)
from quadretarget.errors import QuadretargetError
from quadretarget.eval.catalogue import Case, Inputs
from quadretarget.eval.checks import json_safe
from quadretarget.eval.commands import write_metrics, write_run_files
from quadretarget.eval.report import fmt, leg_contact_cell
from quadretarget.fileio import staged_dir

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.control.settings import ControlSettings
    from quadretarget.core.log import ClosedLoopLog
    from quadretarget.core.rollout import Rollout
    from quadretarget.reference.from_rollout import RolloutReferenceInfo, RolloutReferenceOptions

PRESET = "matrix"


@dataclasses.dataclass(frozen=True)
class NativeSettings:
    """The native comparison: ``source`` (a case whose policy was trained on the robot it
    is compared on) against ``retargeted`` (a case retargeted onto that robot)."""

    source: str
    retargeted: str


@dataclasses.dataclass(frozen=True)
class MatrixSettings:
    """``presets/matrix.yaml``: the default sources (``reproduce`` case names) and targets
    (registry robots), the closed loops' simulator, s of source motion, the longest direct
    transfer, s, and the native comparison."""

    sources: tuple[str, ...]
    targets: tuple[str, ...]
    sim: str
    duration: float
    baseline_duration: float
    native: NativeSettings

    def __post_init__(self) -> None:
        for key in ("duration", "baseline_duration"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"{key} must be a positive number, got {v!r}")
        if self.sim not in ("mujoco", "pybullet"):
            raise ValueError(f"sim must be mujoco or pybullet, got {self.sim!r}")


SETTINGS: MatrixSettings = load_preset(MatrixSettings, PRESET)


# --------------------------------------------------------------------------- names


def source_names() -> tuple[str, ...]:
    """Every valid source: the retargeted cases of the ``reproduce`` catalogue."""
    from quadretarget.eval.reproduce import CATALOGUE

    return tuple(c.name for c in CATALOGUE.cases)


def parse_names(given: list[str] | tuple[str, ...] | None, valid: tuple[str, ...] | list[str],
                what: str, default: tuple[str, ...]) -> list[str]:
    """``--sources`` / ``--targets``: names (comma- or space-separated), in the order given,
    duplicates dropped; an unknown one -> one line listing the valid ones."""
    if given is None:
        names = list(default)
    else:
        names = [n.strip() for g in given for n in str(g).split(",") if n.strip()]
    unknown = [n for n in names if n not in valid]
    if unknown or not names:
        raise QuadretargetError(
            f"unknown {what} {', '.join(repr(n) for n in unknown) or '(none given)'};"
            f" valid: {', '.join(valid)}")
    return list(dict.fromkeys(names))


def parse_targets(targets: list[str] | None) -> list[str]:
    """The target robots (None: the preset's): registry names or robot description
    files, each checked, in order, without repeats."""
    from quadretarget.robots.registry import check_robot_spec

    given = list(SETTINGS.targets) if targets is None else list(targets)
    names = [n for item in given for n in item.split(",") if n]  # "a1,go2" as "a1 go2"
    if not names:
        raise QuadretargetError("no target robot given")
    return list(dict.fromkeys(check_robot_spec(t) for t in names))


# --------------------------------------------------------------------------- arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from quadretarget.eval.reproduce import add_source_run_arguments
    from quadretarget.robots import robot_names

    st = SETTINGS
    parser.add_argument("--sources", nargs="+", default=None, metavar="NAME",
                        help="source policies (reproduce cases; default: "
                        + " ".join(st.sources) + "); valid: " + ", ".join(source_names()))
    parser.add_argument("--targets", nargs="+", default=None, metavar="ROBOT",
                        help="target robots (default: " + " ".join(st.targets)
                        + "): " + ", ".join(robot_names()) + ", or robot description files")
    add_source_run_arguments(parser, "quadretarget-matrix", st.duration)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


# --------------------------------------------------------------------------- one pair


@dataclasses.dataclass(frozen=True)
class PairResult:
    """One (source, target) pair: the closed loop's metrics (with the scales chosen), the
    direct transfer's outcome (None: a self pair, none run) and the pair's reference
    timeline (the source motion proper, reference time s)."""

    source: str
    source_robot: str
    target: str
    metrics: Metrics
    time_scale: float
    size_adaptation: str
    baseline_fell: bool | None
    baseline_survived_s: float | None
    baseline_fall_reason: str | None
    motion_window: tuple[float, float]

    def entry(self) -> dict[str, Any]:
        """The pair's ``matrix.json`` entry."""
        m = self.metrics
        case = m.case
        assert case is not None
        return {
            "source": self.source, "source_robot": self.source_robot, "target": self.target,
            "self_retarget": self.source_robot == self.target,
            "fell": m.fell, "fall_reason": m.fall_reason,
            "survived_s": m.survived_s, "reference_s": m.duration_s,
            "rms": m.rms.as_dict(),
            "scales": {"velocity_scale": case.velocity_scale, "height_scale": case.height_scale,
                       "max_height": case.max_height, "time_scale": self.time_scale,
                       "size_adaptation": self.size_adaptation},
            "solve_ms": {"median": m.solve_ms.median, "p90": m.solve_ms.p90,
                         "max": m.solve_ms.max},
            "cot": m.cot,
            "realtime_factor": m.realtime_factor,
            "leg_contact_ticks": dict(m.leg_contact_ticks),
            "baseline_fell": self.baseline_fell,
            "baseline_survived_s": self.baseline_survived_s,
            "baseline_fall_reason": self.baseline_fall_reason,
        }


def motion_window(info: RolloutReferenceInfo, opts: RolloutReferenceOptions,
                  ro: Rollout) -> tuple[float, float]:
    """Reference times (s) of the source motion proper: after the blend-in, before the
    blend-out (the roll-out's last sample, or its fall, mapped through the time scale)."""
    n_src = int(ro.fell_step) if ro.fell else int(ro.steps)
    source_end = float(ro.time[max(n_src - 1, 0)])
    t0 = float(info.lead_time + opts.blend_time)
    t1 = float(info.lead_time + (source_end - info.source_start) * info.time_scale
               - opts.blend_out_time)
    return t0, max(t0, t1)


def run_pair(case: Case, inputs: Inputs, ro: Rollout, target: str, out: Path,
             latency: float | None, baseline_s: float, rollout_wall: float,
             settings: ControlSettings | None = None,
             ) -> tuple[PairResult, ClosedLoopLog]:
    """Reference (auto scales) -> closed loop on ``target`` over the whole reference, and
    for a cross pair the direct transfer; writes ``out/<source>-<target>/``. Returns the
    pair's result and the closed loop's log. ``settings``: the closed loop's (None: the
    preset ``control_default``)."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.commands import reference_options_for
    from quadretarget.reference.from_rollout import from_rollout_info, reference_options
    from quadretarget.robots import get_robot
    from quadretarget.runtime.experiment import run
    from quadretarget.source.baseline import run_baseline
    from quadretarget.source.command_source import run_command_baseline

    robot = get_robot(target)
    target = robot.name  # a description file's robot by its name from here on
    name = f"{case.name}-{target}"
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    settings = settings or load_control_settings()
    opts = reference_options_for(settings, reference_options(
        velocity_scale=case.velocity_scale, height_scale=case.height_scale,
        max_height=case.max_height))
    try:
        reference, info = from_rollout_info(ro, robot, opts)
    except QuadretargetError as exc:
        raise QuadretargetError(f"{name}: no reference from the roll-out: {exc}") from None
    reference.save_npz(folder / "reference.npz")
    try:
        log = run(robot, reference, settings, sim_kind=SETTINGS.sim, duration=None,
                  latency=latency)
    except QuadretargetError as exc:
        raise QuadretargetError(f"{name}: closed loop failed: {exc}") from None
    metrics = dataclasses.replace(
        Metrics.from_log(log),
        run=RunLabels(target=target, sim=SETTINGS.sim, reference=str(reference.source),
                      latency_s=latency, self_collision=settings.self_collision),
        case=CaseInfo(
            case=case.name, source=case.source, policy=str(inputs.policy_path),
            motion=inputs.motion_label, velocity_scale=float(info.velocity_scale),
            height_scale=float(info.height_scale),
            max_height=None if info.max_height is None else float(info.max_height),
            lead_time_s=float(info.lead_time), rollout_steps=int(ro.steps),
            rollout_fell=bool(ro.fell), rollout_wall_s=rollout_wall,
            source_offset_s=float(info.rollout_time_offset)),
    )
    write_run_files(folder, log, f"{case.title.split(' -> ')[0]} -> {target}:"
                    " solid retargeted, dashed roll-out reference")
    write_metrics(folder / "metrics.json", metrics)
    b_fell: bool | None = None
    b_s: float | None = None
    b_reason: str | None = None
    if case.source != target:
        if inputs.command is not None:  # a command policy: MuJoCo, joints by leg and type
            res = run_command_baseline(inputs.command, robot, duration=baseline_s, stop_on_fall=True)
        else:
            res = run_baseline(inputs.policy_path, inputs.motion_path, duration=baseline_s,
                               target=robot.spec or target, source=case.source, stop_on_fall=True)
        b_fell, b_s, b_reason = bool(res.fell), round(float(res.survived_s), 4), res.fell_reason
        (folder / "baseline.json").write_text(json.dumps(json_safe(res.summary()), indent=2)
                                              + "\n")
    return PairResult(case.name, case.source, target, metrics, float(info.time_scale),
                      str(info.size_adaptation), b_fell, b_s, b_reason,
                      motion_window(info, opts, ro)), log


# --------------------------------------------------------------------------- native


def gait_numbers(time: np.ndarray, com: np.ndarray, com_vel: np.ndarray, yaw: np.ndarray,
                 contact: np.ndarray, work: float, mass: float, gravity: float
                 ) -> dict[str, Any]:
    """Forward speed (mean heading-frame CoM velocity, m/s), mean CoM height (m), duty
    factors (fraction of samples in contact, legs FR, FL, HR, HL) and cost of transport
    (``work`` J over ``mass`` kg x ``gravity`` x the CoM's horizontal path) of samples
    ``time`` (K,), ``com``, ``com_vel`` (K, 3), ``yaw`` (K,), ``contact`` (K, 4)."""
    fwd = heading_velocity(np.asarray(com_vel, float), np.asarray(yaw, float))[:, 0]
    return {
        "window_s": [round(float(time[0]), 3), round(float(time[-1]), 3)],
        "forward_speed": float(fwd.mean()),
        "com_height": float(np.asarray(com)[:, 2].mean()),
        "duty_factor": [round(float(x), 3) for x in np.asarray(contact, bool).mean(axis=0)],
        "cot": cost_of_transport(work, path_length(com), mass, gravity),
    }


def native_rollout_numbers(ro: Rollout, start_time: float) -> dict[str, Any]:
    """:func:`gait_numbers` of the native roll-out after its warm-up (``start_time`` s),
    up to its fall: the environment's own joint work, the robot's mass, its gravity."""
    from quadretarget.robots import get_robot
    from quadretarget.source.env import env_config

    if ro.joint_work is None:
        raise QuadretargetError("the native roll-out carries no joint work")
    n = int(ro.fell_step) if ro.fell else int(ro.steps)
    idx = np.flatnonzero(ro.time[:n] >= start_time - 1e-9)
    i0, i1 = int(idx[0]), int(idx[-1])
    w = ro.joint_work
    out = gait_numbers(ro.time[i0:i1 + 1], ro.com[i0:i1 + 1], ro.com_vel[i0:i1 + 1],
                       ro.eul[i0:i1 + 1, 0], ro.contact[i0:i1 + 1],
                       float(w[i1] - w[i0]), get_robot(ro.robot).total_mass,
                       abs(float(env_config(ro.robot).gravity)))
    return out


def closed_loop_numbers(log: ClosedLoopLog, window: tuple[float, float]) -> dict[str, Any]:
    """:func:`gait_numbers` of the closed loop's ticks in ``window`` (reference time, s):
    the torques the simulator applied, the logged joint velocities, the target's mass,
    :data:`~quadretarget.constants.GRAVITY`."""
    from quadretarget.constants import GRAVITY

    sel = (log.time >= window[0]) & (log.time <= window[1])
    if np.count_nonzero(sel) < 2:
        return {"window_s": None, "forward_speed": None, "com_height": None,
                "duty_factor": None, "cot": None}
    dt = float(np.median(np.diff(log.time)))
    work = joint_work(log.applied_tau[sel], log.qd[sel], dt)
    return gait_numbers(log.time[sel], log.com[sel], log.com_vel[sel], log.eul[sel, 0],
                        log.foot_contact[sel], work, float(log.mass_kg), GRAVITY)


def native_rows(results: list[PairResult], rollouts: dict[str, tuple[Rollout, float]],
                logs: dict[str, ClosedLoopLog]) -> list[dict[str, Any]]:
    """The native comparison's rows (empty unless the native source ran, and with it on
    its own robot as a target): the native roll-out, the retargeted source on that robot
    (if it ran) and the native policy's self-retarget."""
    from quadretarget.eval.reproduce import CATALOGUE

    nat = SETTINGS.native
    robot = CATALOGUE.case(nat.source).source
    if nat.source not in rollouts or nat.source not in logs:
        return []
    ro, start = rollouts[nat.source]
    rows = [{"run": f"{nat.source} native: its policy in its own environment (PyBullet)",
             **native_rollout_numbers(ro, start)}]
    by = {(r.source, r.target): r for r in results}
    for sname, what in ((nat.retargeted, "retargeted by HKD-MPC"),
                        (nat.source, "self-retarget by HKD-MPC")):
        if sname in logs and (sname, robot) in by:
            rows.append({"run": f"{sname} -> {robot}: {what} ({SETTINGS.sim})",
                         **closed_loop_numbers(logs[sname], by[sname, robot].motion_window)})
    return rows


# --------------------------------------------------------------------------- report


def _cell(v: Any, nd: int = 3) -> str:
    return fmt(v, nd) if v is not None else "-"


def write_matrix_md(path: Path, pairs: list[dict[str, Any]], native: list[dict[str, Any]],
                    sources: list[str], targets: list[str], head: dict[str, Any]) -> None:
    """``matrix.md``: the settings, the per-pair table, the grids and the native rows."""
    lines = [
        "# Any source, any target: the retargeting matrix",
        "",
        f"Generated by `{head['command']}` from the policies in `{head['data']}`;"
        f" whole command {head['wall_s']:.0f} s wall time.",
        "",
        f"Per pair: the source policy rolled out on its own robot (PyBullet; its warm-up,"
        f" then {head['duration']:g} s of source motion) -> a reference for the target with"
        " the automatic size adaptation (velocity, time and height scales from the two"
        f" robots' legs) -> HKD-MPC closed loop on the target in {head['sim']} over the"
        " whole reference (lead-in, source motion, lead-out); survived and RMS are over all"
        " of it; policy lag: " + ("each solve's measured time" if head["latency"] is None
                                  else f"fixed {head['latency']:g} s") + "."
        " RMS against the (adjusted) roll-out reference, velocities in the heading frame"
        " (m/s), angles (rad). Solve: MPC solves after the first, ms (with the measured"
        " lag a slow solve is a long lag). CoT: cost of"
        " transport, the sum over joints of |tau qd| integrated over the run, over m g times"
        " the CoM's horizontal path (m the target's total mass). Direct transfer: the"
        " source policy driving the target's joints through the joint convention in"
        f" PyBullet (at most {head['baseline_duration']:g} s; '-' for a self pair).",
        "",
        "| source | target | fell | survived [s] | reference [s] | RMS vx | RMS vy | RMS z |"
        " RMS roll | RMS pitch | RMS yaw | v scale | t scale | z scale | z cap [m] |"
        " solve median [ms] | solve p90 [ms] | solve max [ms] | CoT | leg-leg contact [ticks] |"
        " direct transfer survived [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in pairs:
        r, sc, sm = e["rms"], e["scales"], e["solve_ms"]
        fell = f"yes ({e['fall_reason']})" if e["fell"] else "no"
        if e["baseline_survived_s"] is None:
            base = "-"
        else:
            base = (f"{e['baseline_survived_s']:.2f} (fell)" if e["baseline_fell"]
                    else f"{e['baseline_survived_s']:.2f} (no fall)")
        lines.append(
            f"| {e['source']} | {e['target']}" + (" (self)" if e["self_retarget"] else "")
            + f" | {fell} | {e['survived_s']:.2f} | {e['reference_s']:.2f} | "
            + " | ".join(_cell(r[k]) for k in ("vx", "vy", "z", "roll", "pitch", "yaw"))
            + f" | {_cell(sc['velocity_scale'])} | {_cell(sc['time_scale'])}"
            f" | {_cell(sc['height_scale'])} | {_cell(sc['max_height'])}"
            f" | {_cell(sm['median'], 2)} | {_cell(sm['p90'], 2)} | {_cell(sm['max'], 0)}"
            f" | {_cell(e['cot'], 2)}"
            f" | {leg_contact_cell(e.get('leg_contact_ticks')) if head.get('self_collision', True) else '-'}"
            f" | {base} |")
    held = [e for e in pairs if not e["fell"]]
    cross = [e for e in pairs if e["baseline_survived_s"] is not None]
    lines += [
        "",
        ("Self-collision as on hardware: each target's legs collide with each other, the"
         " controller keeps them apart; leg-leg contact: control ticks with two legs"
         " touching (not a fall)." if head.get("self_collision", True) else
         "`--self-collision off`: the paper's simulation (the legs pass through each other)."),
        "",
        f"Held (no fall over the whole reference): {len(held)} of {len(pairs)} pairs."
        + "".join(f" Fell: {e['source']} -> {e['target']} at {e['survived_s']:.2f} s."
                  for e in pairs if e["fell"]),
        "",
        f"Direct transfer, cross pairs: {sum(1 for e in cross if e['baseline_fell'])} of"
        f" {len(cross)} fall, "
        f"{sum(1 for e in cross if e['baseline_fell'] and e['baseline_survived_s'] < 3.0)}"
        " of them in under 3 s." + "".join(
            f" {e['source']} -> {e['target']}: "
            + (f"fell at {e['baseline_survived_s']:.2f} s" if e["baseline_fell"]
               else f"no fall in {e['baseline_survived_s']:.2f} s")
            + "." for e in cross if not (e["baseline_fell"] and e["baseline_survived_s"] < 3.0)),
        "",
        "Survived [s] of the reference [s] (rows: source, columns: target):",
        "",
        "| source | " + " | ".join(targets) + " |",
        "|---|" + "---|" * len(targets),
    ]
    by = {(e["source"], e["target"]): e for e in pairs}
    for s in sources:
        lines.append(f"| {s} | " + " | ".join(
            f"{by[s, t]['survived_s']:.1f} / {by[s, t]['reference_s']:.1f}"
            if (s, t) in by else "-" for t in targets) + " |")
    lines += ["", "![survival and RMS per pair](matrix.png)", ""]
    if native:
        lines += [
            "## Native comparison",
            "",
            "A policy trained on the target itself, in its own environment (PyBullet, the"
            " motion-imitation environment, g = 10 m/s^2), against another robot's policy"
            " retargeted onto it by HKD-MPC (MuJoCo, g = 9.81 m/s^2), and the native policy's"
            " self-retarget. Over the source motion proper: the native roll-out after its"
            " warm-up; the closed loops between the end of the blend-in and the start of the"
            " blend-out. Forward speed: mean CoM velocity along the heading; height: mean CoM"
            " height; duty factor: fraction of samples with the foot on the ground (raw"
            " contacts: 30 Hz in the roll-out, 500 Hz in the closed loop), legs FR, FL, HR, HL;"
            " CoT: joint work |tau qd| (the roll-out's from its environment's own 1 kHz"
            " torques and velocities) over the weight times the CoM's horizontal path.",
            "",
            "| run | window [s] | forward speed [m/s] | CoM height [m] | duty factor FR FL HR HL"
            " | CoT |",
            "|---|---|---|---|---|---|",
        ]
        for n in native:
            w = n["window_s"]
            df = " ".join(f"{x:.2f}" for x in n["duty_factor"]) if n["duty_factor"] else "-"
            lines.append(
                f"| {n['run']} | " + (f"{w[0]:.2f}-{w[1]:.2f}" if w else "-")
                + f" | {_cell(n['forward_speed'])} | {_cell(n['com_height'])} | {df}"
                f" | {_cell(n['cot'], 2)} |")
        lines.append("")
    path.write_text("\n".join(lines) + "\n")


def plot_matrix(path: Path, pairs: list[dict[str, Any]], sources: list[str],
                targets: list[str]) -> None:
    """``matrix.png``: heat maps per pair of the fraction of the reference survived, RMS
    vx and RMS vy (rows sources, columns targets; numbers in the cells)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import patheffects

    by = {(e["source"], e["target"]): e for e in pairs}
    halo = [patheffects.withStroke(linewidth=2.5, foreground="white")]

    def grid(f: Any) -> np.ndarray:
        g = np.full((len(sources), len(targets)), np.nan)
        for i, s in enumerate(sources):
            for j, t in enumerate(targets):
                e = by.get((s, t))
                v = None if e is None else f(e)
                g[i, j] = np.nan if v is None else float(v)
        return g

    panels = [
        ("survived / reference", grid(lambda e: e["survived_s"] / e["reference_s"]),
         "RdYlGn", (0.0, 1.0), lambda e: f"{e['survived_s']:.1f} s"),
        ("RMS vx [m/s]", grid(lambda e: e["rms"]["vx"]), "viridis_r", (0.0, 0.2),
         lambda e: _cell(e["rms"]["vx"])),
        ("RMS vy [m/s]", grid(lambda e: e["rms"]["vy"]), "viridis_r", (0.0, 0.2),
         lambda e: _cell(e["rms"]["vy"])),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 1.2 + 0.9 * len(sources)))
    for ax, (title, g, cmap, (lo, hi), label) in zip(np.atleast_1d(axes), panels, strict=True):
        im = ax.imshow(g, cmap=cmap, vmin=lo, vmax=hi, aspect="auto")
        ax.set_xticks(range(len(targets)), targets, rotation=30, ha="right")
        ax.set_yticks(range(len(sources)), sources)
        ax.set_title(title)
        for i, s in enumerate(sources):
            for j, t in enumerate(targets):
                e = by.get((s, t))
                if e is not None:
                    ax.text(j, i, label(e) + (" *" if e["fell"] else ""), ha="center",
                            va="center", fontsize=8, path_effects=halo)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    axes[0].set_ylabel("source policy")
    fig.suptitle("HKD-MPC retargeting per (source, target) pair; * fell")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- command


class _Bar:
    """The progress bar over the pairs (tqdm on stderr; nothing when ``quiet``)."""

    def __init__(self, total: int, quiet: bool) -> None:
        from tqdm import tqdm  # type: ignore[import-untyped]

        self.bar = tqdm(total=total, unit="pair", desc="matrix", file=sys.stderr,
                        disable=quiet, mininterval=0.5)

    def doing(self, text: str) -> None:
        self.bar.set_postfix_str(text, refresh=True)

    def done(self) -> None:
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _command_line(sources: list[str], targets: list[str], duration: float,
                  latency: float | None, self_collision: bool = True) -> str:
    parts = ["quadretarget matrix"]
    if not self_collision:
        parts.append("--self-collision off")
    if list(sources) != list(SETTINGS.sources):
        parts.append("--sources " + " ".join(sources))
    if list(targets) != list(SETTINGS.targets):
        parts.append("--targets " + " ".join(targets))
    if duration != SETTINGS.duration:
        parts.append(f"--duration {duration:g}")
    if latency is not None:
        parts.append(f"--latency {latency:g}")
    return " ".join(parts)


def matrix(
    out: str | Path,
    sources: list[str] | None = None,
    targets: list[str] | None = None,
    duration: float | None = None,
    latency: float | None = None,
    data: str | Path | None = None,
    quiet: bool = False,
    settings: ControlSettings | None = None,
) -> dict[str, Any]:
    """Run every (source, target) pair and write the matrix; returns ``matrix.json``'s
    dictionary. ``sources``: ``reproduce`` case names; ``targets``: registry robots
    (None: the preset's); ``duration``: s of source motion; ``latency``: fixed lag, s;
    ``settings``: the closed loops' (None: the preset ``control_default``)."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.reproduce import (
        CATALOGUE,
        _rollout_steps,
        checked_run_inputs,
        command_rollout,
    )
    from quadretarget.reference.from_rollout import reference_options
    from quadretarget.robots import get_robot
    from quadretarget.source.env import env_config
    from quadretarget.source.rollout import run_rollout

    t0 = _time.perf_counter()
    srcs = parse_names(sources, source_names(), "source(s)", SETTINGS.sources)
    specs = parse_targets(targets)
    tgts = [get_robot(t).name for t in specs]  # loaded (and checked) before anything runs
    if len(set(tgts)) != len(tgts):
        raise QuadretargetError(f"two target robots share a name: {', '.join(tgts)}")
    out, dur, latency, data_dir, inputs = checked_run_inputs(
        out, SETTINGS.duration if duration is None else duration, latency, data, srcs)
    nat = SETTINGS.native
    for key in ("source", "retargeted"):
        parse_names([getattr(nat, key)], source_names(), f"matrix.yaml native {key}", ())
    native_robot = CATALOGUE.case(nat.source).source
    settings = settings or load_control_settings()
    bar = _Bar(len(srcs) * len(tgts), quiet)
    try:
        with staged_dir(out) as tmp:  # renamed onto out at the end, removed on failure
            results: list[PairResult] = []
            rollouts: dict[str, tuple[Rollout, float]] = {}
            logs: dict[str, ClosedLoopLog] = {}
            for sname in srcs:
                case = CATALOGUE.case(sname)
                opts = reference_options(velocity_scale=case.velocity_scale,
                                         height_scale=case.height_scale, max_height=case.max_height)
                bar.doing(f"{sname}: roll-out")
                w0 = _time.perf_counter()
                if inputs[sname].command is not None:
                    ro = command_rollout(inputs[sname], dur, opts.start_time)
                else:
                    cfg = env_config(case.source)
                    ro = run_rollout(inputs[sname].policy, inputs[sname].clip, case.source,
                                     _rollout_steps(dur, opts.start_time, cfg.dt), progress=False,
                                     cfg=cfg)
                rollouts[sname] = (ro, opts.start_time)
                wall = _time.perf_counter() - w0
                for tname, spec in zip(tgts, specs):
                    bar.doing(f"{sname} -> {tname}")
                    res, log = run_pair(case, inputs[sname], ro, spec, tmp, latency,
                                        SETTINGS.baseline_duration, wall, settings)
                    results.append(res)
                    if sname in (nat.source, nat.retargeted) and tname == native_robot:
                        logs[sname] = log  # kept for the native comparison
                    bar.done()
            pairs = [r.entry() for r in results]
            native = native_rows(results, rollouts, logs)
            head = {"command": _command_line(srcs, specs, dur, latency, settings.self_collision),
                    "data": os.path.relpath(data_dir),
                    "duration": dur, "latency": latency, "sim": SETTINGS.sim,
                    "self_collision": settings.self_collision,
                    "baseline_duration": SETTINGS.baseline_duration,
                    "wall_s": _time.perf_counter() - t0}
            doc = {**head, "sources": srcs, "targets": tgts, "pairs": pairs, "native": native}
            (tmp / "matrix.json").write_text(json.dumps(json_safe(doc), indent=2) + "\n")
            write_matrix_md(tmp / "matrix.md", pairs, native, srcs, tgts, head)
            plot_matrix(tmp / "matrix.png", pairs, srcs, tgts)
    finally:
        bar.close()
    return doc


def run(args: argparse.Namespace) -> int:
    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.commands import settings_with_self_collision

    settings = settings_with_self_collision(load_control_settings(), args.self_collision)
    doc = matrix(args.out, sources=args.sources, targets=args.targets, duration=args.duration,
                 latency=args.latency, data=args.data, quiet=args.quiet, settings=settings)
    for e in doc["pairs"]:
        state = (f"FELL at {e['survived_s']:.2f} s" if e["fell"]
                 else f"held {e['survived_s']:.2f} s")
        r = e["rms"]
        base = ("" if e["baseline_survived_s"] is None else
                f"; direct transfer {'fell at' if e['baseline_fell'] else 'no fall in'}"
                f" {e['baseline_survived_s']:.2f} s")
        print(f"{e['source']} -> {e['target']}: {state}; rms vx {_cell(r['vx'])}"
              f" vy {_cell(r['vy'])}; cot {_cell(e['cot'], 2)}{base}")
    out = Path(args.out)
    print(f"wrote {out / 'matrix.md'}, {out / 'matrix.json'} and {out / 'matrix.png'}")
    return 0
