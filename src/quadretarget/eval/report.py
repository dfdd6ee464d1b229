"""The ``reproduce`` report: ``summary.json`` entries, the threshold checks, ``report.md``."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from quadretarget.core.metrics import RMS_KEYS, BaselineMetrics, Metrics
from quadretarget.eval.catalogue import AUTO, Case, Catalogue, Thresholds
from quadretarget.eval.checks import json_safe

FULL_RUN_SLACK = 0.05  # s: a run that tracked this much less than its length still counts


@dataclasses.dataclass
class CaseNotes:
    """What the report says of a retargeted case besides its metrics: the reference's
    timeline (s; reference time unless "roll-out"), the size adaptation's one-line
    explanation ("" if no scale was auto), the reference checks' line
    (:mod:`quadretarget.reference.checks`) and the ``--margins`` runs (name -> metrics).

    reference_s: the whole reference; lead_time_s: its stand (the source motion starts
    there), blended in over blend_in_s; source_start_s, source_end_s: the roll-out times
    carried (the lead-out takes the motion's end); blend_out_s, end_stand_s: the lead-out's
    blend-out and final four-leg stand (the reference's last end_stand_s)."""

    reference_s: float
    lead_time_s: float
    blend_in_s: float
    source_start_s: float
    source_end_s: float
    blend_out_s: float
    end_stand_s: float
    size_adaptation: str = ""
    reference_checks: str = ""
    margins: dict[str, Metrics] = dataclasses.field(default_factory=dict)
    direct_transfer: str = ""


def summary_entry(m: Metrics | BaselineMetrics) -> dict[str, Any]:
    """The ``summary.json`` entry of one case's metrics (NaN as null)."""
    return json_safe(m.summary())


def margins_entry(margins: dict[str, Metrics]) -> dict[str, dict[str, Any]]:
    """``summary.json``'s ``margins`` of a case: name -> {fell, survived_s,
    leg_contact_ticks}."""
    return {n: json_safe({"fell": m.fell, "survived_s": m.survived_s,
                          "leg_contact_ticks": dict(m.leg_contact_ticks)})
            for n, m in margins.items()}


def leg_contact_cell(ticks: dict[str, int] | None) -> str:
    """A report cell of ``leg_contact_ticks``: ``0``, ``111 (FR-FL 111)``, ``-`` (none
    recorded)."""
    if not ticks:
        return "-"
    total = int(ticks.get("total", 0))
    pairs = ", ".join(f"{k} {v}" for k, v in ticks.items() if k != "total" and v)
    return f"{total} ({pairs})" if total else "0"


def holds(run: dict[str, Any], duration: float) -> bool:
    """Whether a run ({fell, survived_s}) held over its ``duration`` s, no fall."""
    return not run["fell"] and run["survived_s"] >= duration - FULL_RUN_SLACK


def criteria(cat: Catalogue, name: str, e: dict[str, Any], duration: float,
             thresholds: Thresholds | None = None) -> tuple[bool, str]:
    """Whether summary entry ``e`` of case ``name`` meets ``thresholds`` (None: the
    catalogue's first set, the paper bars) over a run of ``duration`` s, and why not. The
    baseline's claim (it falls within ``fall_before``) is the same for every set."""
    if name == cat.baseline.name:
        limit = cat.baseline.fall_before
        ok = bool(e["fell"]) and e["survived_s"] < limit
        return ok, "" if ok else f"does not fall within {limit:.0f} s"
    why = []
    if e["fell"]:
        why.append(f"fell at {e['survived_s']:.2f} s")
    elif e["survived_s"] < duration - FULL_RUN_SLACK:
        why.append(f"ran {e['survived_s']:.2f} of {duration:.2f} s")
    for k, lim in (thresholds or cat.thresholds).items():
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


def _thresholds_line(cat: Catalogue, t: Thresholds) -> str:
    first = t is cat.thresholds
    return (
        f"Thresholds ({t.label}): no fall over the whole reference, "
        + _pair("vx", "vy", t.vx, t.vy, "m/s") + f", RMS(z) <= {t.z:g} m, "
        + _pair("roll", "pitch", t.roll, t.pitch, "rad")
        + (f", RMS(yaw) <= {t.yaw:g} rad" if t.yaw is not None else "")
        + (f"; the baseline falls in under {cat.baseline.fall_before:g} s." if first
           else " (the retargeted cases).")
    )


def _margins_line(cat: Catalogue, latency: float | None) -> str:
    from quadretarget.robots import get_robot

    mass = get_robot(cat.target).total_mass
    lag = (f"fixed {latency:g} s" if latency is not None else "each solve's measured time")
    return (
        "Margins (`--margins`): per retargeted case, closed loops over the same"
        " whole reference with one perturbation each, alone: "
        + "; ".join(m.describe(mass) for m in cat.margins)
        + f" (the policy lag otherwise as in the main run: {lag}). The \"holds\" columns:"
        " no fall over the whole reference (metrics only, in `<case>/margins/<name>/`)."
    )


def _command(cat: Catalogue, duration: float, video: bool, latency: float | None,
             margins: bool = False, self_collision: bool = True) -> str:
    return ("`quadretarget reproduce"
            + (f" --duration {duration:g}" if duration != cat.duration else "")
            + (" --margins" if margins else "")
            + ("" if self_collision else " --self-collision off")
            + (f" --latency {latency:g}" if latency is not None else "")
            + (" --video" if video else "") + "`")


def _num(v: float | None, unit: str = "") -> str:
    return "-" if v is None else f"{v:.3g}{unit}"


def _scales_line(case: Case, m: Metrics) -> str:
    """The scales chosen (and whether automatically) next to the paper's."""
    info = m.case
    assert info is not None

    def how(setting: Any) -> str:
        return " (auto)" if setting == AUTO else ""

    chosen = (f"velocity scale {_num(info.velocity_scale)}{how(case.velocity_scale)},"
              f" height scale {_num(info.height_scale)}"
              + (" (the robots' nominal CoM height ratio)" if case.height_scale is None else "")
              + ", CoM height "
              + (f"capped at {_num(info.max_height, ' m')}{how(case.max_height)}"
                 if info.max_height is not None else "not capped"))
    p = case.paper
    if p is None:
        paper = "not a case of the paper"
    else:
        paper = (f"velocity scale {p.velocity_scale:g}, height scale "
                 + (f"{p.height_scale:g}" if p.height_scale is not None
                    else "the robots' height ratio")
                 + (f", CoM height capped at {p.max_height:g} m" if p.max_height is not None
                    else ", no cap"))
    return f"- scales: {chosen}; the paper's: {paper}"


def _timeline_line(n: CaseNotes) -> str:
    return (
        f"- reference {n.reference_s:.2f} s, tracked whole, lead-in and lead-out included:"
        f" a {n.lead_time_s:.2f} s stand, then the source motion (roll-out time"
        f" {n.source_start_s:.2f}-{n.source_end_s:.2f} s) blended in over {n.blend_in_s:g} s;"
        f" the lead-out blends it out over {n.blend_out_s:g} s to a four-leg stand held from"
        f" {n.reference_s - n.end_stand_s:.2f} s to the end"
    )


def _margins_case_line(cat: Catalogue, n: CaseNotes, duration: float) -> str:
    parts = []
    for margin in cat.margins:
        m = n.margins.get(margin.name)
        if m is None:
            continue
        run = {"fell": m.fell, "survived_s": m.survived_s}
        state = ("held" if holds(run, duration) else
                 (f"fell at {m.survived_s:.2f} s ({m.fall_reason})" if m.fell
                  else f"ran {m.survived_s:.2f} s"))
        contact = m.leg_contact_ticks.get("total", 0)
        if contact:
            state += f", leg-leg contact in {contact} ticks"
        parts.append(f"{margin.name} {state}")
    return "- margins: " + "; ".join(parts)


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
                  video: bool, notes: CaseNotes | None = None) -> list[str]:
    case = cat.case(name)
    info = m.case
    if info is None:
        raise ValueError(f"{name}: the metrics of a reproduce case carry its CaseInfo")
    sm = m.solve_ms.as_dict()
    lines = [
        f"## {i}. {case.title}",
        "",
        f"- policy `{case.policy}`, motion `{case.motion}`; roll-out {info.rollout_steps}"
        f" steps{' (the source fell)' if info.rollout_fell else ''}",
        _scales_line(case, m),
    ]
    if notes is not None and notes.size_adaptation:
        lines.append(f"- size adaptation: {notes.size_adaptation}")
    if notes is not None:
        lines.append(_timeline_line(notes))
    if notes is not None and notes.reference_checks:
        lines.append(f"- reference checks: {notes.reference_checks}")
    if notes is not None and notes.direct_transfer:
        lines.append(f"- direct transfer: {notes.direct_transfer}")
    else:
        lines.append(f"- the reference opens with a {info.lead_time_s:.2f} s stand and blend-in")
    lines += [
        f"- fell: {fmt(e['fell'])}"
        + (f" at {e['survived_s']:.2f} s ({e['fall_reason']})" if e["fell"] else "")
        + f"; tracked {e['survived_s']:.2f} of {e['duration_s']:.2f} s"
        + f"; leg-leg contact: {leg_contact_cell(e.get('leg_contact_ticks'))} ticks",
        f"- MPC solves: {sm.get('count')} ({sm.get('failed')} not accepted); first (cold)"
        f" {fmt(sm.get('initial'), 1)} ms, then median {fmt(sm.get('median'), 2)},"
        f" p90 {fmt(sm.get('p90'), 2)}, max {fmt(sm.get('max'), 2)} ms",
    ]
    if notes is not None and notes.margins:
        lines.append(_margins_case_line(cat, notes, float(e["duration_s"])))
    lines += [
        "",
        f"![{name} tracking]({name}/tracking.png)",
        "",
        f"![{name} snapshots]({name}/snapshots.png)",
        "",
    ]
    if video:
        lines += [f"Video: [{name}/video.mp4]({name}/video.mp4)", ""]
    return lines


def _meets(cat: Catalogue, name: str, e: dict[str, Any], t: Thresholds) -> str:
    if name == cat.baseline.name and t is not cat.thresholds:
        return "-"
    ok, why = criteria(cat, name, e, float(e["duration_s"]), t)
    return "yes" if ok else "no: " + why


def _holds_cell(e: dict[str, Any], margin: str) -> str:
    run = e.get("margins", {}).get(margin)
    if run is None:
        return "-"
    contact = (run.get("leg_contact_ticks") or {}).get("total", 0)
    if holds(run, float(e["duration_s"])):
        return "yes" + (f" ({contact} leg-leg contact ticks)" if contact else "")
    return f"no ({'fell at ' if run['fell'] else 'ran '}{run['survived_s']:.2f} s)"


def write_report(
    cat: Catalogue, out: Path, entries: dict[str, dict[str, Any]],
    metrics: dict[str, Metrics | BaselineMetrics], duration: float, data: Path, video: bool,
    wall_s: float, latency: float | None = None, notes: dict[str, CaseNotes] | None = None,
    margins: bool = False, self_collision: bool = True,
) -> None:
    """``out/report.md``: the table of every case, then per case its details and figures.
    ``duration``: the ``--duration`` (s of source motion per case); ``notes``: per
    retargeted case, :class:`CaseNotes`; ``margins``: the ``--margins`` runs were made (the
    table's "holds" columns); ``self_collision``: the target's legs collided with each
    other (else ``--self-collision off``, the paper's simulation)."""
    notes = notes or {}
    n_ret = sum(1 for n in entries if n != cat.baseline.name)
    n_base = n_ret + 1
    from quadretarget.reference.from_rollout import reference_options

    warm_up = reference_options().start_time
    head = (["case", "fell", "survived [s]", "reference [s]"] + [f"RMS {k}" for k in RMS_KEYS]
            + ["solve median [ms]", "solve p90 [ms]", "real-time factor",
               "leg-leg contact [ticks]"]
            + [f"meets {t.label}" for t in cat.threshold_sets]
            + ([m.column for m in cat.margins] if margins else []))
    lines = [
        "# Reproducing the paper's simulation results",
        "",
        "Generated by " + _command(cat, duration, video, latency, margins, self_collision)
        + f" from the policies in `{os.path.relpath(data)}`; whole command {wall_s:.0f} s"
        " wall time.",
        "",
        (f"Cases 1-{n_ret}" if n_ret > 1 else "Case 1") + ": policy roll-out on its own robot"
        f" (PyBullet; its {warm_up:g} s warm-up, then {duration:g} s of source motion) ->"
        " reference for the Mini Cheetah -> HKD-MPC closed loop on the Mini Cheetah in"
        " MuJoCo over the whole reference: the lead-in (a stand, the motion blended in), the"
        " source motion and the lead-out (the motion blended out to a held four-leg stand);"
        " survived and RMS are over all of it. RMS against the (adjusted) roll-out"
        " reference: velocities in the heading frame (m/s), CoM height (m), angles (rad)."
        " Solve time: MPC solves after the first, ms. Real-time factor: simulated / wall"
        " time of the closed loop (rendering excluded). "
        + ("Self-collision as on hardware: the Mini Cheetah's legs collide with each other"
           " in MuJoCo, and the controller keeps them apart; leg-leg contact: control ticks"
           " with two legs touching (not a fall), in all and per pair."
           if self_collision else
           "`--self-collision off`: the paper's simulation, the legs pass through each other"
           " and the controller is the paper's (no leg avoidance).")
        + (f" Case {n_base}: the A1 trot policy run directly on the Mini Cheetah in PyBullet"
           " (paper Fig. 4)." if cat.baseline.name in entries else ""),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for name, e in entries.items():
        r, s = e["rms"], e["solve_ms"]
        retargeted = name != cat.baseline.name
        cells = [name, fmt(e["fell"]), fmt(e["survived_s"], 2),
                 fmt(e["duration_s"], 2) if retargeted else "-"]
        cells += [fmt(r.get(k)) for k in RMS_KEYS]
        cells += [fmt(s.get("median"), 2), fmt(s.get("p90"), 2),
                  fmt(e.get("realtime_factor"), 2),
                  leg_contact_cell(e.get("leg_contact_ticks")) if self_collision else "-"]
        cells += [_meets(cat, name, e, t) for t in cat.threshold_sets]
        if margins:
            cells += [_holds_cell(e, m.name) for m in cat.margins]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [""]
    for t in cat.threshold_sets:
        lines += [_thresholds_line(cat, t), ""]
    if margins:
        lines += [_margins_line(cat, latency), ""]
    for i, (name, e) in enumerate(entries.items(), start=1):
        m = metrics[name]
        if isinstance(m, BaselineMetrics):
            lines += _baseline_section(cat, i, e, m, video)
        else:
            lines += _case_section(cat, i, name, e, m, video, notes.get(name))
    (out / "report.md").write_text("\n".join(lines))
