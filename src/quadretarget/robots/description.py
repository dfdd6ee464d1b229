"""Robot description files: a small YAML beside a robot's URDF.

A robot is its URDF plus the few numbers a URDF may lack. The description names them::

    urdf: urdf/go2.urdf            # path relative to this file (or pybullet_data://a1/a1.urdf)
    foot_links: [FR_foot, FL_foot, RR_foot, RL_foot]
    # optional
    name: go2                      # default: the file's stem
    nominal_q: [...]               # standing pose, the URDF's own joint angles: 12 numbers
                                   # (legs FR FL HR HL x abad hip knee) or {joint: angle},
                                   # or {canonical: [abad, hip, knee]} in the project's
                                   # convention (robots.model); default: derived
    torque_limits: [23.7, 23.7, 35.55]   # N m, per joint (abad hip knee) or 12; default URDF
    armature: [0, 0, 0]            # kg m^2 reflected rotor inertia (3 or 12); default 0
    joint_damping: [0, 0, 0]       # N m s (3 or 12); default 0
    joint_friction: [0, 0, 0]      # N m dry friction (3 or 12); default 0
    foot_radius: 0.022             # m; default: the foot link's collision sphere (or shape)
    mjcf: mjcf/go2.xml             # the robot's own MuJoCo model, where its makers publish one
    sim: {foot_friction: 1.0}      # simulator settings (quadretarget.sim.params.SimParams)

Everything else (masses, inertias, joint placements, axes and signs, limits, which foot is
which leg, the knees' bending direction) is read from the URDF by
:mod:`quadretarget.robots.registry`. The legs are ordered FR, FL, HR, HL by where their
feet stand, so ``foot_links`` may list them in any order. Mesh paths in the URDF
(``package://`` or relative) are resolved against the URDF's folder and its parents
(:func:`resolve_mesh`).

Unknown keys, missing files and values of the wrong size or sign are one-line
:class:`~quadretarget.errors.QuadretargetError` s naming the file.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from quadretarget.errors import QuadretargetError

PYBULLET_DATA = "pybullet_data://"
_PER_JOINT = ("torque_limits", "armature", "joint_damping", "joint_friction")
_KEYS = ("urdf", "foot_links", "name", "nominal_q", *_PER_JOINT, "foot_radius", "mjcf", "sim")


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """A parsed robot description file (module docstring): paths absolute, per-joint
    numbers as 12 values (legs FR FL HR HL x abad hip knee; as given where 3 are given for
    every leg, expanded by :meth:`per_joint`)."""

    name: str
    path: Path | None  # the description file (None: a built-in without a file)
    urdf: Path
    foot_links: tuple[str, ...]
    # standing pose: URDF angles (12, or by joint name), or {"canonical": (3 or 12)}
    nominal_q: tuple[float, ...] | dict[str, Any] | None = None
    torque_limits: tuple[float, ...] | None = None  # N m, 3 or 12
    armature: tuple[float, ...] = (0.0, 0.0, 0.0)  # kg m^2, 3 or 12
    joint_damping: tuple[float, ...] = (0.0, 0.0, 0.0)  # N m s, 3 or 12
    joint_friction: tuple[float, ...] = (0.0, 0.0, 0.0)  # N m, 3 or 12
    foot_radius: float | None = None  # m
    mjcf: Path | None = None
    sim: dict[str, Any] = dataclasses.field(default_factory=dict)

    def per_joint(self, key: str) -> tuple[float, ...] | None:
        """``key``'s values for the 12 joints (3 given: the same for every leg)."""
        v = getattr(self, key)
        if v is None:
            return None
        return tuple(v) * 4 if len(v) == 3 else tuple(v)

    def cache_inputs(self) -> dict[str, Any]:
        """The description's content as plain JSON values (a cache key's input)."""
        d = dataclasses.asdict(self)
        for k in ("path", "urdf", "mjcf"):
            d[k] = None if d[k] is None else str(d[k])
        return d


def load_description(path: str | Path, name: str | None = None) -> RobotDescription:
    """Parse the description file ``path`` (``name``: the robot's name where the file does
    not give one; default its stem)."""
    from quadretarget.config import read_yaml

    path = Path(path).expanduser()
    if not path.is_file():
        raise QuadretargetError(f"robot description not found: {path}")
    try:
        raw = read_yaml(path)
    except QuadretargetError as exc:
        raise QuadretargetError(str(exc).replace("preset file", "robot description")) from None
    return parse_description(raw, path.resolve(), name or path.stem)


def parse_description(raw: dict[str, Any], path: Path, name: str) -> RobotDescription:
    """:class:`RobotDescription` from the mapping ``raw`` read from ``path``."""
    where = path.name
    unknown = sorted(set(raw) - set(_KEYS))
    if unknown:
        raise QuadretargetError(f"{where}: unknown key(s) {', '.join(map(str, unknown))}"
                                f" (allowed: {', '.join(_KEYS)})")
    for key in ("urdf", "foot_links"):
        if key not in raw or raw[key] is None:
            raise QuadretargetError(f"{where}: missing key {key!r}")
    name = str(raw.get("name") or name)
    urdf = _file(path, raw["urdf"], "urdf")
    feet = raw["foot_links"]
    if not isinstance(feet, list) or not all(isinstance(f, str) and f for f in feet):
        raise QuadretargetError(f"{where}: foot_links must be a list of link names")
    if len(feet) != 4 or len(set(feet)) != 4:
        raise QuadretargetError(f"{where}: foot_links needs 4 different links (FR, FL, HR, HL),"
                                f" got {len(feet)}")
    kwargs: dict[str, Any] = {}
    for key in _PER_JOINT:
        if raw.get(key) is not None:
            kwargs[key] = _numbers(where, key, raw[key], nonneg=True, positive=key == "torque_limits")
    if raw.get("nominal_q") is not None:
        kwargs["nominal_q"] = _pose(where, raw["nominal_q"])
    if raw.get("foot_radius") is not None:
        r = _number(where, "foot_radius", raw["foot_radius"])
        if not 0 < r < 1:
            raise QuadretargetError(f"{where}: foot_radius must be in (0, 1) m, got {r}")
        kwargs["foot_radius"] = r
    if raw.get("mjcf") is not None:
        kwargs["mjcf"] = _file(path, raw["mjcf"], "mjcf")
    if raw.get("sim") is not None:
        kwargs["sim"] = _sim(where, raw["sim"])
    return RobotDescription(name=name, path=path, urdf=urdf, foot_links=tuple(feet), **kwargs)


def _file(path: Path, value: Any, key: str) -> Path:
    if not isinstance(value, str) or not value:
        raise QuadretargetError(f"{path.name}: {key} must be a file path")
    if value.startswith(PYBULLET_DATA):
        import pybullet_data

        target = Path(pybullet_data.getDataPath()) / value[len(PYBULLET_DATA):]
    else:
        target = Path(value).expanduser()
        if not target.is_absolute():
            target = path.parent / target
    if not target.is_file():
        raise QuadretargetError(f"{path.name}: {key} file not found: {target}")
    return target.resolve()


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise QuadretargetError(f"{where}: {key} must be a finite number, got {value!r}")
    return float(value)


def _numbers(where: str, key: str, value: Any, nonneg: bool = False,
             positive: bool = False) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) not in (3, 12):
        raise QuadretargetError(f"{where}: {key} needs 3 numbers (abad, hip, knee) or 12"
                                " (legs FR FL HR HL)")
    out = tuple(_number(where, key, v) for v in value)
    if positive and min(out) <= 0:
        raise QuadretargetError(f"{where}: {key} must be positive, got {list(out)}")
    if nonneg and min(out) < 0:
        raise QuadretargetError(f"{where}: {key} must not be negative, got {list(out)}")
    return out


def _pose(where: str, value: Any) -> tuple[float, ...] | dict[str, Any]:
    if isinstance(value, dict) and set(value) == {"canonical"}:
        return {"canonical": _numbers(where, "nominal_q.canonical", value["canonical"])}
    if isinstance(value, dict):
        return {str(k): _number(where, f"nominal_q[{k}]", v) for k, v in value.items()}
    if not isinstance(value, list) or len(value) != 12:
        raise QuadretargetError(f"{where}: nominal_q needs 12 URDF joint angles (legs FR FL HR HL"
                                " x abad hip knee) or a mapping joint name -> angle")
    return tuple(_number(where, "nominal_q", v) for v in value)


def _sim(where: str, value: Any) -> dict[str, Any]:
    """The ``sim:`` mapping (its keys and values are checked by
    :func:`quadretarget.sim.params.sim_params` where a simulator is made)."""
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise QuadretargetError(f"{where}: sim must be a mapping of simulator settings")
    return dict(value)


def resolve_mesh(urdf: Path, filename: str) -> Path | None:
    """The file a URDF mesh ``filename`` names: ``package://pkg/rest`` or a relative path,
    looked for under the URDF's folder and each folder above it (``<dir>/pkg/rest``, then
    ``<dir>/rest``); an absolute path as it is. None where no such file exists."""
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    candidates: list[Path] = []
    if filename.startswith("package://"):
        rel = filename[len("package://"):]
        pkg, _, rest = rel.partition("/")
        for folder in (urdf.parent, *urdf.parent.parents):
            candidates += [folder / pkg / rest, folder / rest]
            if folder.name == pkg:
                candidates.append(folder / rest)
    else:
        p = Path(filename)
        candidates = [p] if p.is_absolute() else [urdf.parent / p]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    return None
