"""The ``reproduce`` report: ``summary.json`` entries, the thresholds check, ``report.md``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from quadretarget.core.metrics import RMS_KEYS, BaselineMetrics, Metrics
from quadretarget.eval.catalogue import Catalogue
from quadretarget.eval.checks import json_safe


def summary_entry(m: Metrics | BaselineMetrics) -> dict[str, Any]:
    """The ``summary.json`` entry of one case's metrics (NaN as null)."""
    return json_safe(m.summary())


def criteria(cat: Catalogue, name: str, e: dict[str, Any], duration: float) -> tuple[bool, str]:
    """Whether summary entry ``e`` of case ``name`` meets the catalogue's thresholds, and
    why not."""
    if name == cat.baseline.name:
        limit = cat.baseline.fall_before
        ok = bool(e["fell"]) and e["survived_s"] < limit
        return ok, "" if ok else f"does not fall within {limit:.0f} s"
    why = []
    if e["fell"]:
        why.append(f"fell at {e['survived_s']:.2f} s")
    elif e["survived_s"] < duration - 0.05:
        why.append(f"ran {e['survived_s']:.2f} of {duration:.2f} s")
    for k, lim in cat.thresholds.items():
        v = e["rms"].get(k)
        if v is None or v > lim:
            why.append(f"RMS {k} {fmt(v)} > {lim}")
    return not why, "; ".join(why)


def fmt(v: Any, nd: int = 3) -> str:
    """A table cell: "-" for None, yes/no for booleans, ``nd`` decimals for numbers."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{nd}f}"
    return str(v)


def _pair(a: str, b: str, va: float, vb: float, unit: str) -> str:
    if va == vb:
        return f"RMS({a}, {b}) <= {va:g} {unit}"
    return f"RMS({a}) <= {va:g} {unit}, RMS({b}) <= {vb:g} {unit}"


def _thresholds_line(cat: Catalogue) -> str:
    t = cat.thresholds
    return (
        "Thresholds (issue 6): no fall over the whole duration, "
        + _pair("vx", "vy", t.vx, t.vy, "m/s") + f", RMS(z) <= {t.z:g} m, "
        + _pair("roll", "pitch", t.roll, t.pitch, "rad")
        + f"; the baseline falls in under {cat.baseline.fall_before:g} s."
    )


def _command(cat: Catalogue, duration: float, video: bool, latency: float | None) -> str:
    return ("`quadretarget reproduce"
            + (f" --duration {duration:g}" if duration != cat.duration else "")
            + (f" --latency {latency:g}" if latency is not None else "")
            + (" --video" if video else "") + "`")


def _baseline_section(cat: Catalogue, i: int, e: dict[str, Any], m: BaselineMetrics,
                      video: bool) -> list[str]:
    name = cat.baseline.name
    lines = [
        f"## {i}. {cat.baseline.title}",
        "",
        f"- fell: {fmt(e['fell'])}"
        + (f" at {e['survived_s']:.2f} s ({e['fall_reason']})" if e["fell"] else ""),
        f"- largest |roll| {m.max_abs_roll_deg:.0f} deg, |pitch|"
        f" {m.max_abs_pitch_deg:.0f} deg, lowest base height {m.min_height_m:.3f} m",
        "",
        f"![baseline fall]({name}/fall.png)",
        "",
        f"![baseline snapshots]({name}/snapshots.png)",
        "",
    ]
    if video:
        lines += [f"Video: [{name}/video.mp4]({name}/video.mp4)", ""]
    return lines


def _case_section(cat: Catalogue, i: int, name: str, e: dict[str, Any], m: Metrics,
                  video: bool) -> list[str]:
    case = cat.case(name)
    info = m.case
    if info is None:
        raise ValueError(f"{name}: the metrics of a reproduce case carry its CaseInfo")
    sm = m.solve_ms.as_dict()
    lines = [
        f"## {i}. {case.title}",
        "",
        f"- policy `{case.policy}`, motion `{case.motion}`; roll-out {info.rollout_steps}"
        f" steps{' (the source fell)' if info.rollout_fell else ''}; velocity scale"
        f" {case.velocity_scale:g}"
        + (f", height scale {case.height_scale:g}" if case.height_scale else "")
        + (f", CoM height capped at {case.max_height:g} m" if case.max_height else "")
        + f"; the reference opens with a {info.lead_time_s:.2f} s stand and blend-in",
        f"- fell: {fmt(e['fell'])}"
        + (f" at {e['survived_s']:.2f} s ({e['fall_reason']})" if e["fell"] else "")
        + f"; tracked {e['survived_s']:.2f} of {e['duration_s']:.2f} s",
        f"- MPC solves: {sm.get('count')} ({sm.get('failed')} not accepted); first (cold)"
        f" {fmt(sm.get('initial'), 1)} ms, then median {fmt(sm.get('median'), 2)},"
        f" p90 {fmt(sm.get('p90'), 2)}, max {fmt(sm.get('max'), 2)} ms",
        "",
        f"![{name} tracking]({name}/tracking.png)",
        "",
        f"![{name} snapshots]({name}/snapshots.png)",
        "",
    ]
    if video:
        lines += [f"Video: [{name}/video.mp4]({name}/video.mp4)", ""]
    return lines


def write_report(
    cat: Catalogue, out: Path, entries: dict[str, dict[str, Any]],
    metrics: dict[str, Metrics | BaselineMetrics], duration: float, data: Path, video: bool,
    wall_s: float, latency: float | None = None,
) -> None:
    """``out/report.md``: the table of every case, then per case its details and figures."""
    lines = [
        "# Reproducing the paper's simulation results",
        "",
        "Generated by " + _command(cat, duration, video, latency)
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
        ok, why = criteria(cat, name, e, duration)
        r, s = e["rms"], e["solve_ms"]
        lines.append(
            f"| {name} | {fmt(e['fell'])} | {fmt(e['survived_s'], 2)} | "
            + " | ".join(fmt(r.get(k)) for k in RMS_KEYS)
            + f" | {fmt(s.get('median'), 2)} | {fmt(s.get('p90'), 2)} |"
            f" {fmt(e.get('realtime_factor'), 2)} | {'yes' if ok else 'no: ' + why} |"
        )
    lines += ["", _thresholds_line(cat), ""]
    for i, (name, e) in enumerate(entries.items(), start=1):
        m = metrics[name]
        if isinstance(m, BaselineMetrics):
            lines += _baseline_section(cat, i, e, m, video)
        else:
            lines += _case_section(cat, i, name, e, m, video)
    (out / "report.md").write_text("\n".join(lines))
