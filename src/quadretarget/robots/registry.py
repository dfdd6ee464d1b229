"""Which robots there are, and :func:`get_robot`.

A robot is a description file (:mod:`quadretarget.robots.description`) and its URDF. The
package's own robots are the descriptions in ``quadretarget/data/robots/`` (the Mini
Cheetah, A1, Laikago and Aliengo on the URDFs of ``pybullet_data``; the Go2 with its own
URDF); a folder named by ``$QUADRETARGET_ROBOTS`` adds its ``*.yaml`` files by their stems;
and everywhere a robot is named, a path to a description file works as well.

The built description is cached on disk (:mod:`quadretarget.robots.pincache`): a run whose
URDF, description and the builder's code are unchanged reads it without Pinocchio.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.robots.description import RobotDescription, load_description
from quadretarget.robots.model import LegChain, Robot

BUILTIN_DIR = Path(__file__).resolve().parents[1] / "data" / "robots"
ROBOTS_ENV = "QUADRETARGET_ROBOTS"
_SUFFIXES = (".yaml", ".yml")


def _folder_entries(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.iterdir()) if p.suffix in _SUFFIXES and p.is_file()}


def catalogue() -> dict[str, Path]:
    """Robot name -> description file: the built-in robots, then those of
    ``$QUADRETARGET_ROBOTS`` (a name of both is an error)."""
    names = _folder_entries(BUILTIN_DIR)
    extra = os.environ.get(ROBOTS_ENV)
    if extra:
        folder = Path(extra).expanduser()
        if not folder.is_dir():
            raise QuadretargetError(f"${ROBOTS_ENV} is not a folder: {folder}")
        for name, path in _folder_entries(folder).items():
            if name in names:
                raise QuadretargetError(f"robot {name!r} of ${ROBOTS_ENV} ({path}) has the name"
                                        " of a built-in robot: rename its file")
            names[name] = path
    return names


def robot_names() -> list[str]:
    """Names of the known robots (built in, then ``$QUADRETARGET_ROBOTS``'s)."""
    return list(catalogue())


def is_robot_path(spec: str | Path) -> bool:
    """True where ``spec`` names a description file rather than a registry name."""
    s = str(spec)
    return s.endswith(_SUFFIXES) or os.sep in s or "/" in s


def check_robot_spec(spec: str | Path, base_dir: Path | None = None) -> str:
    """``spec`` as :func:`get_robot` takes it, checked cheaply (nothing is built): a known
    name, or the absolute path of an existing description file (a relative one taken from
    ``base_dir``, default the working folder). Raises :class:`QuadretargetError`."""
    if isinstance(spec, Path) or is_robot_path(spec):
        path = Path(spec).expanduser()
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        if not path.is_file():
            raise QuadretargetError(f"robot description not found: {path}")
        return str(path.resolve())
    known = catalogue()
    if spec not in known:
        raise QuadretargetError(f"unknown robot {spec!r} (known: {', '.join(known)};"
                                " or give a robot description file's path)")
    return str(spec)


def get_robot(spec: str | Path) -> Robot:
    """The robot ``spec``: a registry name (:func:`robot_names`) or a description file's path.

    Cached: every caller gets the same :class:`Robot`, so its arrays are read-only (copy
    one to change it, or build a variant with ``dataclasses.replace``)."""
    checked = check_robot_spec(spec)
    if isinstance(spec, Path) or is_robot_path(spec):
        return _robot_from_file(checked)
    return _robot_by_name(checked)


@functools.lru_cache(maxsize=None)
def _robot_by_name(name: str) -> Robot:
    desc = load_description(catalogue()[name], name)
    return _read_only(_cached_build(desc, name))


@functools.lru_cache(maxsize=None)
def _robot_from_file(path: str) -> Robot:
    return _read_only(_cached_build(load_description(path), path))


def _cache_clear() -> None:
    """Forget the robots loaded so far (tests that change the catalogue)."""
    _robot_by_name.cache_clear()
    _robot_from_file.cache_clear()


get_robot.cache_clear = _cache_clear  # type: ignore[attr-defined]


def _cached_build(desc: RobotDescription, spec: str) -> Robot:
    """:func:`quadretarget.robots.build.build_robot`, through the disk cache of
    Pinocchio's numbers."""
    from quadretarget import spatial
    from quadretarget.robots import build, description, kinematics, model, pincache, urdf

    def compute() -> dict:
        robot = build.build_robot(desc, spec)
        data = {f.name: getattr(robot, f.name) for f in dataclasses.fields(robot)}
        data["legs"] = tuple({f.name: getattr(leg, f.name) for f in dataclasses.fields(leg)}
                             for leg in robot.legs)
        return data

    code = (sys.modules[__name__], build, description, urdf, model, kinematics, spatial)
    inputs = [spec, desc.cache_inputs(), _preset_bytes("robot_defaults")]
    data = pincache.cached("robot", desc.urdf, inputs, code, compute)
    data["legs"] = tuple(LegChain(**leg) for leg in data["legs"])
    data["notes"] = tuple(data.get("notes", ()))
    return Robot(**data)


def _preset_bytes(name: str) -> str:
    from quadretarget.config import preset_path

    return preset_path(name).read_text(encoding="utf-8")


def _read_only(robot: Robot) -> Robot:
    """``robot`` with every numpy array (its legs' chains included) made read-only."""
    parts: tuple[Robot | LegChain, ...] = (robot, *robot.legs)
    for obj in parts:
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    return robot
