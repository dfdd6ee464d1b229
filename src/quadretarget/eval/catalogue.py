"""The ``reproduce`` case catalogue (``presets/reproduce_cases.yaml``), its data folder and
the policies and motions it names, loaded and checked before anything runs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from quadretarget.config import from_dict, preset_path, read_yaml
from quadretarget.errors import QuadretargetError

CATALOGUE_PRESET = "reproduce_cases"


@dataclasses.dataclass(frozen=True)
class Case:
    """One policy retargeted onto the target robot.

    source: the source robot (registry name); policy, motion: paths relative to the data
    folder; velocity_scale; height_scale (None: target / source nominal CoM height);
    max_height: CoM height cap, m (None: none).
    """

    name: str
    source: str
    policy: str
    motion: str
    title: str
    velocity_scale: float
    height_scale: float | None
    max_height: float | None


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
    """Largest RMS tracking errors of a retargeted case: vx, vy m/s; z m; roll, pitch rad."""

    vx: float
    vy: float
    z: float
    roll: float
    pitch: float

    def items(self) -> list[tuple[str, float]]:
        return [(f.name, float(getattr(self, f.name))) for f in dataclasses.fields(self)]


@dataclasses.dataclass(frozen=True)
class Catalogue:
    """Every ``reproduce`` case, in report order: ``cases`` then ``baseline``."""

    target: str
    sim: str
    duration: float
    snapshots: int
    video_fps: float
    thresholds: Thresholds
    cases: tuple[Case, ...]
    baseline: BaselineCase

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


def _positive(where: str, **values: Any) -> None:
    for key, v in values.items():
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise QuadretargetError(f"{where}: {key} must be a positive number, got {v!r}")


def load_catalogue(name: str | Path = CATALOGUE_PRESET) -> Catalogue:
    """The catalogue preset ``name`` (or a YAML path), validated."""
    path = preset_path(name)
    data = dict(read_yaml(path))
    where = path.name
    cases_raw = data.pop("cases", None)
    baseline_raw = data.pop("baseline", None)
    if not isinstance(cases_raw, dict) or not cases_raw or not isinstance(baseline_raw, dict):
        raise QuadretargetError(f"{where} needs a mapping 'cases' (name -> case) and 'baseline'")
    cases = []
    for cname, raw in cases_raw.items():
        if not isinstance(raw, dict):
            raise QuadretargetError(f"{where}: case {cname!r} must be a mapping")
        case = from_dict(Case, {"name": str(cname), **raw}, f"{where} case {cname}")
        _positive(f"{where} case {cname}", velocity_scale=case.velocity_scale,
                  height_scale=case.height_scale, max_height=case.max_height)
        cases.append(case)
    baseline = from_dict(BaselineCase, baseline_raw, f"{where} baseline")
    _positive(f"{where} baseline", max_duration=baseline.max_duration,
              fall_before=baseline.fall_before)
    if baseline.source != "a1":
        raise QuadretargetError(f"{where} baseline: only the A1 policies run on another body")
    cat = from_dict(Catalogue, {**data, "cases": tuple(cases), "baseline": baseline}, where)
    _positive(where, duration=cat.duration, snapshots=cat.snapshots, video_fps=cat.video_fps)
    _positive(f"{where} thresholds", **dict(cat.thresholds.items()))
    if len(set(cat.names)) != len(cat.names):
        raise QuadretargetError(f"{where}: case names must be unique, got {', '.join(cat.names)}")
    return cat


# --------------------------------------------------------------------------- data folder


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
    """A case's loaded policy (callable obs -> action) and motion clip, and their paths."""

    policy: Any
    clip: Any
    policy_path: Path
    motion_path: Path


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
