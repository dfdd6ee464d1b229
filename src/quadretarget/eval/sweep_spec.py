"""Sweep specs: a YAML file of axes whose product (or an explicit list) is the cases.

A spec (every key checked on load; a bad one is one :class:`QuadretargetError` line)::

    name: robustness            # optional, a title for summary.md
    duration: 8.0               # s tracked per case (at most the reference's length)
    latency: 0.003              # fixed policy lag, s; null: each solve's measured time
    mode: product               # product of the axes (default), or list: the cases below
    axes:                       # every axis optional; its default in brackets
      reference: [trot]         # [trot] built-in gaits (trot, pace, bound, turn; "trot:0.8"
                                # for another speed, m/s) or paths (.npz, roll-out or CSV
                                # directory), relative to the spec's folder
      target: [mini_cheetah]    # [mini_cheetah] registry robots
      sim: [mujoco]             # [mujoco] mujoco, pybullet
      preset: [control_default] # [control_default] closed-loop presets
      state: [true]             # [the preset's] true or estimated
      self_collision: [on, off] # [the preset's] on: the legs collide, the controller keeps
                                # them apart; off: neither (the paper's simulation)
      seed: [0]                 # [0] noise and terrain seeds
      perturbation:             # [none] Perturbations mappings (core.perturb); a list
        - none                  # value of a field expands into one entry per value
        - {push: {time: 2.0, dv: [0.25, 0.5], direction: [0, 90, 180, 270]}}
        - {payload_kg: [1.0, 2.0], name: payload}
    cases:                      # mode: list only: each a mapping of axis values
      - {reference: trot, perturbation: {friction: 0.5}}

A perturbation entry may carry ``name`` (its label in the tables; default: the values it
sets) and ``group`` (the family it belongs to in summary.md; default: the first field it
sets). Each case has a stable ``case_id`` (a hash of its axis values), which ``--resume``
uses to skip the cases already in the results.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any

from quadretarget.core.perturb import Perturbations, perturbations_from_dict
from quadretarget.errors import QuadretargetError

AXES = ("reference", "target", "sim", "preset", "state", "self_collision", "seed", "perturbation")
SPEC_KEYS = ("name", "duration", "latency", "mode", "axes", "cases")
BUILTIN_GAITS = ("trot", "pace", "bound", "turn")
DEFAULT_SPEED = 0.5  # m/s, a built-in gait named without a speed (the demo's)


@dataclasses.dataclass(frozen=True)
class PerturbationEntry:
    """One value of the perturbation axis: its label, family and the perturbations."""

    name: str
    group: str
    perturbations: Perturbations
    spec: str  # the mapping it was made from, JSON


@dataclasses.dataclass(frozen=True)
class Case:
    """One closed-loop run of a sweep: the axis values, the run's settings."""

    case_id: str
    reference: str
    target: str
    sim: str
    preset: str
    state: str  # "true", "estimated" or "" (the preset's)
    seed: int
    perturbation: PerturbationEntry
    duration: float
    latency: float | None
    base_dir: str  # relative reference paths are relative to it
    self_collision: str = ""  # "on", "off" or "" (the preset's)

    def axes(self) -> dict[str, Any]:
        """The axis columns of the results (the perturbation by its name and group)."""
        return {"case_id": self.case_id, "reference": self.reference, "target": self.target,
                "sim": self.sim, "preset": self.preset, "state": self.state,
                "self_collision": self.self_collision,
                "seed": self.seed, "perturbation": self.perturbation.name,
                "group": self.perturbation.group, "perturbation_spec": self.perturbation.spec}


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    name: str
    duration: float
    latency: float | None
    cases: tuple[Case, ...]


def _fail(where: str, msg: str) -> QuadretargetError:
    return QuadretargetError(f"{where}: {msg}")


def _expand(value: Any) -> list[Any]:
    """Every combination of a mapping's list-valued leaves (lists inside ``pushes`` or
    ``payload_offset`` are values, not choices)."""
    if isinstance(value, dict):
        keys = list(value)
        options = [
            [value[k]] if k in ("pushes", "payload_offset") else _expand(value[k]) for k in keys
        ]
        return [dict(zip(keys, combo)) for combo in itertools.product(*options)]
    if isinstance(value, list):
        return [x for v in value for x in _expand(v)]
    return [value]


def _perturbation_entries(raw: Any, where: str) -> list[PerturbationEntry]:
    items = raw if isinstance(raw, list) else [raw]
    out: list[PerturbationEntry] = []
    for i, item in enumerate(items):
        w = f"{where}[{i}]"
        if item is None or item == "none":
            out.append(PerturbationEntry("none", "none", Perturbations(), "{}"))
            continue
        if not isinstance(item, dict):
            raise _fail(w, f"a perturbation is 'none' or a mapping, got {item!r}")
        item = dict(item)
        name = item.pop("name", None)
        group = item.pop("group", None)
        for combo in _expand(item):
            p = perturbations_from_dict(combo, w)
            label = p.label()
            if name is not None and len(_expand(item)) > 1:
                label = f"{name} {label}"
            elif name is not None:
                label = str(name)
            fam = str(group) if group is not None else (
                next(iter(combo)) if combo else "none")
            fam = "pushes" if fam == "push" else fam
            out.append(PerturbationEntry(label, fam, p, json.dumps(combo, sort_keys=True)))
    return out


def _axis(axes: dict[str, Any], key: str, default: list[Any], where: str) -> list[Any]:
    v = axes.get(key, default)
    v = v if isinstance(v, list) else [v]
    if not v:
        raise _fail(where, f"axis {key} is empty")
    return v


def _check_value(key: str, v: Any, where: str) -> Any:
    from quadretarget.sim.base import SIM_KINDS

    if key == "state":
        s = "true" if v is True else str(v)
        if s not in ("true", "estimated", ""):
            raise _fail(where, f"state must be true or estimated, got {v!r}")
        return s
    if key == "self_collision":
        s = ("on" if v else "off") if isinstance(v, bool) else str(v)
        if s not in ("on", "off", ""):
            raise _fail(where, f"self_collision must be on or off, got {v!r}")
        return s
    if key == "seed":
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise _fail(where, f"seed must be an integer >= 0, got {v!r}")
        return v
    if not isinstance(v, str) or not v:
        raise _fail(where, f"{key} must be a non-empty string, got {v!r}")
    if key == "sim" and v not in SIM_KINDS:
        raise _fail(where, f"unknown simulator {v!r} (known: {', '.join(SIM_KINDS)})")
    return v


def _check_names(values: dict[str, list[Any]], base_dir: Path, where: str) -> None:
    """Targets, presets and reference paths exist (cheap checks before anything runs)."""
    from quadretarget.config import preset_path
    from quadretarget.robots.registry import check_robot_spec

    for i, t in enumerate(values["target"]):
        try:  # a description file's path is taken from the spec's folder
            values["target"][i] = check_robot_spec(t, base_dir)
        except QuadretargetError as exc:
            raise _fail(where, str(exc)) from None
    for p in values["preset"]:
        preset_path(p)
    for r in values["reference"]:
        if builtin_gait(r) is None and not (base_dir / r).exists():
            raise _fail(where, f"reference {r!r} is neither a built-in gait"
                        f" ({', '.join(BUILTIN_GAITS)}) nor a path (from {base_dir})")


def builtin_gait(reference: str) -> tuple[str, float] | None:
    """(gait, speed) of a built-in reference name (``trot``, ``trot:0.8``), else None."""
    gait, _, speed = reference.partition(":")
    if gait not in BUILTIN_GAITS:
        return None
    try:
        v = float(speed) if speed else DEFAULT_SPEED
    except ValueError:
        return None
    return (gait, v) if math.isfinite(v) else None


def case_id(values: dict[str, Any], duration: float, latency: float | None) -> str:
    """A case's stable id: the hash of its axis values (an axis at its default, the
    preset's self-collision, left out: the ids of the specs made before it stay)."""
    values = {k: v for k, v in values.items() if not (k == "self_collision" and v == "")}
    text = json.dumps({**values, "duration": duration, "latency": latency}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _number(v: Any, key: str, where: str, allow_none: bool = False) -> float | None:
    if v is None and allow_none:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(v, bool) or not math.isfinite(x) or x < 0 or (key == "duration" and x <= 0):
        raise _fail(where, f"{key} must be a {'positive' if key == 'duration' else 'non-negative'}"
                    f" number of seconds{' or null' if allow_none else ''}, got {v!r}")
    return x


def _rows(data: dict[str, Any], values: dict[str, list[Any]], mode: str, override: bool,
          where: str) -> list[dict[str, Any]]:
    """The cases' raw axis values: the product of the axes, or the explicit list."""
    if mode == "product":
        if "cases" in data:
            raise _fail(where, "cases are given with mode: list only")
        keys = [k for k in AXES if k != "perturbation"]
        return [dict(zip(keys, combo), perturbation=p)
                for combo in itertools.product(*(values[k] for k in keys))
                for p in values["perturbation"]]
    raw = data.get("cases")
    if not isinstance(raw, list) or not raw:
        raise _fail(where, "mode: list needs a non-empty list of cases")
    rows = []
    for i, c in enumerate(raw):
        if not isinstance(c, dict) or set(c) - set(AXES):
            raise _fail(f"{where} cases[{i}]", f"a case is a mapping of {', '.join(AXES)}")
        rows.append({k: c.get(k, values[k][0] if k != "perturbation" else "none")
                     for k in AXES})
        if override:
            rows[-1]["reference"] = values["reference"][0]
    return rows


def _header(data: Any, where: str) -> tuple[float, float | None, str, dict[str, Any]]:
    """(duration, latency, mode, axes) of a spec, checked."""
    if not isinstance(data, dict):
        raise _fail(where, "a sweep spec is a mapping (name, duration, latency, mode, axes, cases)")
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise _fail(where, f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(SPEC_KEYS)})")
    duration = _number(data.get("duration"), "duration", where)
    assert duration is not None
    latency = _number(data.get("latency"), "latency", where, allow_none=True)
    mode = data.get("mode", "product")
    if mode not in ("product", "list"):
        raise _fail(where, f"mode must be product or list, got {mode!r}")
    axes = data.get("axes", {}) or {}
    if not isinstance(axes, dict):
        raise _fail(where, "axes must be a mapping of axis -> list of values")
    bad = sorted(set(axes) - set(AXES))
    if bad:
        raise _fail(where, f"unknown axis {', '.join(bad)} (known: {', '.join(AXES)})")
    return duration, latency, str(mode), axes


def parse_spec(data: Any, where: str, base_dir: Path,
               reference_override: str | None = None) -> SweepSpec:
    """A checked :class:`SweepSpec` from a spec's mapping (see the module docstring).
    ``reference_override``: one reference replacing the spec's reference axis (a path
    relative to the current folder, or a built-in gait)."""
    duration, latency, mode, axes = _header(data, where)
    defaults: dict[str, list[Any]] = {"reference": ["trot"], "target": ["mini_cheetah"],
                                      "sim": ["mujoco"], "preset": ["control_default"],
                                      "state": [""], "self_collision": [""], "seed": [0],
                                      "perturbation": ["none"]}
    values = {k: _axis(axes, k, defaults[k], where) for k in AXES}
    if reference_override is not None:
        values["reference"] = [reference_override]
        if builtin_gait(reference_override) is None:
            values["reference"] = [str(Path(reference_override).resolve())]
    rows = _rows(data, values, mode, reference_override is not None, where)
    checked: dict[str, list[Any]] = {k: [] for k in AXES}
    cases: list[Case] = []
    seen: set[str] = set()
    for i, row in enumerate(rows):
        w = f"{where} case {i}"
        vals = {k: _check_value(k, row[k], w) for k in AXES if k != "perturbation"}
        for k, v in vals.items():
            checked[k].append(v)
        for entry in _perturbation_entries(row["perturbation"], f"{w} perturbation"):
            ident = case_id({**vals, "perturbation": entry.spec}, duration, latency)
            if ident in seen:
                continue
            seen.add(ident)
            cases.append(Case(case_id=ident, perturbation=entry, duration=duration,
                              latency=latency, base_dir=str(base_dir), **vals))
    _check_names(checked, base_dir, where)
    for c in cases:
        if c.sim != "mujoco" and (c.perturbation.perturbations.terrain_rms > 0
                                  or any(c.perturbation.perturbations.payload_offset)):
            raise _fail(where, f"case {c.perturbation.name}: terrain and payload_offset need sim mujoco")
    return SweepSpec(name=str(data.get("name", Path(where).stem)), duration=duration,
                     latency=latency, cases=tuple(cases))


BUILTIN_SPECS = ("stress",)


def spec_file(name_or_path: str) -> Path:
    """A spec's path: a file, or a built-in campaign's name (``stress``: the packaged
    ``presets/sweep_<name>.yaml``)."""
    from quadretarget.config import PRESET_DIR

    p = Path(name_or_path)
    if p.is_file():
        return p
    if name_or_path in BUILTIN_SPECS:
        return PRESET_DIR / f"sweep_{name_or_path}.yaml"
    raise QuadretargetError(
        f"sweep spec {name_or_path!r} is neither a file nor a built-in campaign"
        f" ({', '.join(BUILTIN_SPECS)})")


def load_spec(name_or_path: str, reference: str | None = None) -> SweepSpec:
    """Read and check a spec file or built-in campaign (:func:`parse_spec`)."""
    from quadretarget.config import read_yaml

    path = spec_file(name_or_path)
    base = Path.cwd() if path.parent.name == "presets" else path.resolve().parent
    return parse_spec(read_yaml(path), str(path), base, reference)
