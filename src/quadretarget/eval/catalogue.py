"""The ``reproduce`` case catalogue (``presets/reproduce_cases.yaml``), its data folder and
the policies and motions it names, loaded and checked before anything runs.

A case's ``velocity_scale`` and ``max_height`` are a positive number or ``"auto"`` (the
automatic size adaptation of :mod:`quadretarget.reference.scaling`); ``paper`` holds the
paper's hand-set values for comparison. Two named threshold sets (the paper bars and
the stricter fidelity bars) and the ``--margins`` perturbations are catalogue entries too."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from quadretarget.config import from_dict, preset_path, read_yaml
from quadretarget.errors import QuadretargetError

CATALOGUE_PRESET = "reproduce_cases"
AUTO = "auto"  # velocity_scale / max_height: the automatic size adaptation (reference.scaling)


@dataclasses.dataclass(frozen=True)
class PaperScales:
    """The paper's hand-set adjustment of a case: velocity_scale; height_scale (None: the
    robots' nominal CoM height ratio); max_height m (None: no cap)."""

    velocity_scale: float
    height_scale: float | None = None
    max_height: float | None = None


@dataclasses.dataclass(frozen=True)
class Case:
    """One policy retargeted onto the target robot.

    source: the source robot (registry name); policy: path relative to the data folder;
    a motion-imitation policy gives ``motion`` (its clip), a velocity-command policy
    ``policy_config`` (its description) and ``commands`` (a SPEC of
    :mod:`quadretarget.source.command_schedule`; None: ``demo``), paths relative to the
    data folder or, where it lacks them, to the packaged data; velocity_scale (a number or
    ``"auto"``); height_scale (None: target / source nominal CoM height); max_height: CoM
    height cap, m (a number, ``"auto"`` or None: none); paper: the paper's values (None:
    not a case of the paper).
    """

    name: str
    source: str
    policy: str
    title: str
    velocity_scale: float | str
    height_scale: float | None
    max_height: float | str | None
    motion: str | None = None
    policy_config: str | None = None
    commands: str | None = None
    paper: PaperScales | None = None

    @property
    def is_command(self) -> bool:
        """A velocity-command policy (run in MuJoCo on its robot), not a motion-imitation one."""
        return self.policy_config is not None


@dataclasses.dataclass(frozen=True)
class BaselineCase:
    """The source policy run directly on the target in ``sim`` for at most
    ``max_duration`` s; it meets the paper's claim if it falls before ``fall_before`` s."""

    name: str
    source: str
    policy: str
    motion: str
    title: str
    sim: str
    max_duration: float
    fall_before: float


@dataclasses.dataclass(frozen=True)
class Thresholds:
    """Largest RMS tracking errors of a retargeted case: vx, vy m/s; z m; roll, pitch rad;
    yaw rad (None: not bounded). ``key``: the set's key in ``summary.json`` (``meets``);
    ``label``: its name in printed lines and the report."""

    vx: float
    vy: float
    z: float
    roll: float
    pitch: float
    yaw: float | None = None
    key: str = ""
    label: str = ""

    def items(self) -> list[tuple[str, float]]:
        """(RMS key, limit) of every bounded key, in the RMS keys' order."""
        return [(f.name, float(getattr(self, f.name))) for f in dataclasses.fields(self)
                if f.name not in ("key", "label") and getattr(self, f.name) is not None]

    def describe(self) -> str:
        """The bars in words: ``no fall, RMS vx, vy <= 0.15 m/s, z <= 0.03 m, ...``."""
        limits = dict(self.items())
        units = {"vx": "m/s", "vy": "m/s", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}
        parts: list[str] = []
        for group in (("vx", "vy"), ("z",), ("roll", "pitch"), ("yaw",)):
            keys = [k for k in group if k in limits]
            if not keys:
                continue
            if len({limits[k] for k in keys}) == 1:
                parts.append(f"{', '.join(keys)} <= {limits[keys[0]]:g} {units[keys[0]]}")
            else:
                parts += [f"{k} <= {limits[k]:g} {units[k]}" for k in keys]
        return "no fall, RMS " + ", ".join(parts)


# deprecated aliases of the ``meets`` keys, still written for one release (CHANGELOG 0.2.0)
DEPRECATED_MEETS_KEYS = {"paper_bars": "issue 6", "fidelity_bars": "issue 10"}  # deprecated alias
BASELINE_MEETS_KEY = "baseline_falls_within_{s:g}s"  # the baseline's key in ``meets``


@dataclasses.dataclass(frozen=True)
class Margin:
    """One ``--margins`` closed loop: the case's reference with one perturbation alone,
    ``latency`` (fixed policy lag, s), ``payload_fraction`` (a trunk payload of this times
    the target's total mass) or ``friction`` (ground-foot coefficient)."""

    name: str
    latency: float | None = None
    payload_fraction: float | None = None
    friction: float | None = None

    @property
    def column(self) -> str:
        """The report's column heading, e.g. ``holds 40 ms``."""
        if self.latency is not None:
            return f"holds {self.latency * 1000:g} ms"
        if self.payload_fraction is not None:
            return f"holds +{self.payload_fraction * 100:g} %"
        return f"holds mu {self.friction:g}"

    @property
    def short(self) -> str:
        """The perturbation in a few words, e.g. ``fixed latency 0.04 s``."""
        if self.latency is not None:
            return f"fixed latency {self.latency:g} s"
        if self.payload_fraction is not None:
            return f"trunk payload +{self.payload_fraction * 100:g} % of the target's mass"
        return f"ground friction {self.friction:g}"

    def describe(self, target_mass: float) -> str:
        """What the run changes, in words (``target_mass`` kg: the target's total mass)."""
        if self.latency is not None:
            return f"fixed policy lag {self.latency:g} s"
        if self.payload_fraction is not None:
            return (f"trunk payload +{self.payload_fraction * 100:g} % of the target's"
                    f" {target_mass:.2f} kg = {self.payload_kg(target_mass):.2f} kg")
        return f"ground friction {self.friction:g}"

    def payload_kg(self, target_mass: float) -> float | None:
        return None if self.payload_fraction is None else float(self.payload_fraction * target_mass)


@dataclasses.dataclass(frozen=True)
class Catalogue:
    """Every ``reproduce`` case, in report order: ``cases`` then ``baseline``."""

    target: str
    sim: str
    duration: float
    snapshots: int
    video_fps: float
    thresholds: Thresholds
    strict_thresholds: Thresholds
    margins: tuple[Margin, ...]
    cases: tuple[Case, ...]
    baseline: BaselineCase

    @property
    def threshold_sets(self) -> tuple[Thresholds, ...]:
        """Every named threshold set, the report's order: the paper bars, then the fidelity bars."""
        return (self.thresholds, self.strict_thresholds)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cases) + (self.baseline.name,)

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise QuadretargetError(f"no retargeted case {name!r}")

    def entry(self, name: str) -> Case | BaselineCase:
        return self.baseline if name == self.baseline.name else self.case(name)

    def parse_cases(self, text: str) -> list[str]:
        """``--cases``: comma-separated names, returned in catalogue order."""
        names = [s.strip() for s in str(text).split(",") if s.strip()]
        unknown = [n for n in names if n not in self.names]
        if unknown or not names:
            raise QuadretargetError(
                f"unknown case(s) {', '.join(unknown) or '(none given)'};"
                f" known: {', '.join(self.names)}"
            )
        return [n for n in self.names if n in names]


def _is_positive(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v > 0)


def _positive(where: str, **values: Any) -> None:
    for key, v in values.items():
        if v is not None and not _is_positive(v):
            raise QuadretargetError(f"{where}: {key} must be a positive number, got {v!r}")


def _scale(where: str, key: str, v: Any, none_ok: bool) -> float | str | None:
    """A case's ``velocity_scale`` / ``max_height``: a positive number (as float), "auto"
    or, where ``none_ok``, None."""
    if v == AUTO and isinstance(v, str):
        return AUTO
    if v is None and none_ok:
        return None
    if _is_positive(v):
        return float(v)
    raise QuadretargetError(
        f"{where}: {key} must be a positive number or {AUTO!r}"
        + (" or null" if none_ok else "") + f", got {v!r}"
    )


def _thresholds(where: str, raw: Any) -> Thresholds:
    if not isinstance(raw, dict):
        raise QuadretargetError(f"{where} must be a mapping (RMS key -> limit)")
    t = from_dict(Thresholds, raw, where)
    _positive(where, **dict(t.items()))
    return t


def _margins(where: str, raw: Any) -> tuple[Margin, ...]:
    if not isinstance(raw, dict) or not raw:
        raise QuadretargetError(f"{where} must be a mapping (name -> one perturbation)")
    out = []
    for name, m in raw.items():
        if not isinstance(m, dict):
            raise QuadretargetError(f"{where} {name}: must be a mapping")
        margin = from_dict(Margin, {"name": str(name), **m}, f"{where} {name}")
        given = {k: v for k, v in (("latency", margin.latency),
                                   ("payload_fraction", margin.payload_fraction),
                                   ("friction", margin.friction)) if v is not None}
        if len(given) != 1:
            raise QuadretargetError(f"{where} {name}: give exactly one of latency,"
                                    f" payload_fraction, friction (got {', '.join(given) or 'none'})")
        _positive(f"{where} {name}", **given)
        out.append(margin)
    return tuple(out)


def _case(where: str, cname: Any, raw: Any) -> Case:
    if not isinstance(raw, dict):
        raise QuadretargetError(f"{where}: case {cname!r} must be a mapping")
    raw = dict(raw)
    paper_raw = raw.pop("paper", None)
    w = f"{where} case {cname}"
    case = from_dict(Case, {"name": str(cname), **raw}, w)
    paper = None
    if paper_raw is not None:
        if not isinstance(paper_raw, dict):
            raise QuadretargetError(f"{w}: paper must be a mapping or null")
        paper = from_dict(PaperScales, paper_raw, f"{w} paper")
        _positive(f"{w} paper", velocity_scale=paper.velocity_scale,
                  height_scale=paper.height_scale, max_height=paper.max_height)
        if paper.velocity_scale is None:
            raise QuadretargetError(f"{w} paper: velocity_scale must be a positive number")
    if (case.motion is None) == (case.policy_config is None):
        raise QuadretargetError(f"{w}: give motion (a motion-imitation policy) or policy_config"
                                " (a command policy), one of them")
    if case.commands is not None and case.policy_config is None:
        raise QuadretargetError(f"{w}: commands need a policy_config")
    _positive(w, height_scale=case.height_scale)
    velocity_scale = _scale(w, "velocity_scale", case.velocity_scale, none_ok=False)
    assert velocity_scale is not None
    return dataclasses.replace(
        case,
        velocity_scale=velocity_scale,
        max_height=_scale(w, "max_height", case.max_height, none_ok=True),
        height_scale=None if case.height_scale is None else float(case.height_scale),
        paper=paper,
    )


def load_catalogue(name: str | Path = CATALOGUE_PRESET) -> Catalogue:
    """The catalogue preset ``name`` (or a YAML path), validated."""
    path = preset_path(name)
    data = dict(read_yaml(path))
    where = path.name
    cases_raw = data.pop("cases", None)
    baseline_raw = data.pop("baseline", None)
    if not isinstance(cases_raw, dict) or not cases_raw or not isinstance(baseline_raw, dict):
        raise QuadretargetError(f"{where} needs a mapping 'cases' (name -> case) and 'baseline'")
    cases = [_case(where, cname, raw) for cname, raw in cases_raw.items()]
    baseline = from_dict(BaselineCase, baseline_raw, f"{where} baseline")
    _positive(f"{where} baseline", max_duration=baseline.max_duration,
              fall_before=baseline.fall_before)
    if baseline.source != "a1":
        raise QuadretargetError(f"{where} baseline: only the A1 policies run on another body")
    for key in ("thresholds", "strict_thresholds"):
        if key in data:
            data[key] = _thresholds(f"{where} {key}", data[key])
    if "margins" in data:
        data["margins"] = _margins(f"{where} margins", data["margins"])
    cat = from_dict(Catalogue, {**data, "cases": tuple(cases), "baseline": baseline}, where)
    _positive(where, duration=cat.duration, snapshots=cat.snapshots, video_fps=cat.video_fps)
    if len(set(cat.names)) != len(cat.names):
        raise QuadretargetError(f"{where}: case names must be unique, got {', '.join(cat.names)}")
    return cat


# --------------------------------------------------------------------------- data folder


def packaged_data_dir() -> Path:
    """The data folder inside the package (``quadretarget/data``: the A1 trot policy and its
    clip, laid out as ``../shared/data`` is, with their licence notices in ``NOTICE.md``)."""
    from importlib.resources import files

    return Path(str(files("quadretarget") / "data"))


def default_data_dir() -> Path | None:
    """``../shared/data`` from the current directory, else next to the repository."""
    here = Path(__file__).resolve()
    candidates = [Path.cwd().parent / "shared" / "data"]
    if len(here.parents) > 3:  # src/quadretarget/eval/catalogue.py -> repository root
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


@dataclasses.dataclass
class Inputs:
    """A case's loaded policy (callable obs -> action) and motion clip, and their paths;
    a command policy's :class:`~quadretarget.source.command_source.CommandSource` in
    ``command`` (its clip None, its ``motion_path`` the description's)."""

    policy: Any
    clip: Any
    policy_path: Path
    motion_path: Path
    command: Any = None

    @property
    def motion_label(self) -> str:
        """What the policy followed: the clip's path, or ``commands <SPEC>``."""
        return str(self.motion_path) if self.command is None else f"commands {self.command.commands}"


def data_file(data: Path, rel: str) -> Path:
    """``data/rel``, or the packaged data's ``rel`` where ``data`` lacks it (the packaged
    policies' descriptions)."""
    p = data / rel
    if p.exists():
        return p
    packaged = packaged_data_dir() / rel
    return packaged if packaged.exists() else p


def _command_inputs(case: Case, data: Path) -> Inputs:
    from quadretarget.source.command_source import load_command_source

    assert case.policy_config is not None
    pol, cfg = data_file(data, case.policy), data_file(data, case.policy_config)
    for what, p in (("policy", pol), ("policy description", cfg)):
        if not p.is_file():
            raise QuadretargetError(f"{case.name}: {what} file not found: {p}")
    src = load_command_source(pol, cfg, robot=case.source, commands=case.commands)
    return Inputs(src.policy, None, pol, cfg, command=src)


def load_inputs(cat: Catalogue, data: Path, names: list[str]) -> dict[str, Inputs]:
    """Load (and so validate) every policy and motion the chosen cases need."""
    from quadretarget.source.env import OBS_DIM, env_config
    from quadretarget.source.motion import load_motion
    from quadretarget.source.policy import load_ppo_zip
    from quadretarget.source.rollout import check_motion_matches

    out: dict[str, Inputs] = {}
    for name in cat.names:
        if name not in names:
            continue
        case = cat.entry(name)
        if isinstance(case, Case) and case.is_command:
            out[case.name] = _command_inputs(case, data)
            continue
        assert case.motion is not None
        pol, mot = data / case.policy, data / case.motion
        for what, p in (("policy", pol), ("motion", mot)):
            if not p.is_file():
                raise QuadretargetError(f"{case.name}: {what} file not found: {p}")
        cfg = env_config(case.source)
        policy = load_ppo_zip(pol, cfg.action_bound, OBS_DIM)
        clip = load_motion(mot)
        check_motion_matches(clip, cfg, str(mot))
        out[case.name] = Inputs(policy, clip, pol, mot)
    return out
