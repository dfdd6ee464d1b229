"""Typed presets: small YAML files parsed into frozen dataclasses that reject unknown keys.

Presets shipped with the package live in ``quadretarget/presets/``; ``load_preset(Cls,
"name")`` reads ``presets/name.yaml`` (or a path) and builds ``Cls`` from it, recursing into
nested dataclass fields. A misspelled key is an error, not a silent default; so is a
missing key of a field that has no default (the control and MPC settings have none: their
preset is the only source of their values).
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from quadretarget.errors import QuadretargetError

PRESET_DIR = Path(__file__).resolve().parent / "presets"
T = TypeVar("T")
# libyaml's parser where PyYAML has it (10x faster, the same safe constructor: the same
# data; a run reads six presets before its first tick)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def preset_path(name: str | Path) -> Path:
    """Path of a packaged preset by name (``"mpc_default"``) or an explicit YAML path."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    q = PRESET_DIR / f"{name}.yaml"
    if q.exists():
        return q
    known = sorted(f.stem for f in PRESET_DIR.glob("*.yaml"))
    raise QuadretargetError(f"unknown preset {name!r} (known: {', '.join(known)})")


def read_yaml(path: str | Path) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.load(f, Loader=_LOADER)  # a safe loader either way
    except FileNotFoundError:
        raise QuadretargetError(f"preset file not found: {path}") from None
    except yaml.YAMLError as exc:
        raise QuadretargetError(f"preset file {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise QuadretargetError(f"preset file {path} must hold a mapping at top level")
    return data


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; unknown keys raise, nested dataclasses recurse."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls} is not a dataclass")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise QuadretargetError(
            f"unknown key(s) {', '.join(unknown)} in {where or cls.__name__}"
            f" (allowed: {', '.join(fields)})"
        )
    missing = [n for n, f in fields.items() if n not in data and _required(f)]
    if missing:
        raise QuadretargetError(f"missing key(s) {', '.join(missing)} in {where or cls.__name__}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        ftype = hints[name]
        if isinstance(ftype, type) and dataclasses.is_dataclass(ftype) and isinstance(value, dict):
            value = from_dict(ftype, value, f"{where or cls.__name__}.{name}")
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise QuadretargetError(f"invalid {where or cls.__name__}: {exc}") from None


def _required(f: dataclasses.Field[Any]) -> bool:
    """True if dataclass field ``f`` has neither a default nor a default factory."""
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def load_preset(cls: type[T], name: str | Path) -> T:
    path = preset_path(name)
    return from_dict(cls, read_yaml(path), where=path.name)
