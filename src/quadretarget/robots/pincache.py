"""Numbers read from a robot's URDF with Pinocchio, cached on disk.

Pinocchio costs a run ~50 MB of memory and ~60 ms to import, and each model built from a
URDF a few ms more, although a run only needs a few hundred numbers from it: the robot
registry's description (:func:`quadretarget.robots.get_robot`), the whole-body kernels'
link numbers (:class:`quadretarget.control.WholeBody`) and the articulated inertia
(:func:`quadretarget.robots.inertia.articulated_inertia`). Each is a pure function of the
URDF file, the numbers passed in and the code computing it, so :func:`cached` keeps its
result in ``robots/<what>-<key>.json`` under :func:`quadretarget.fileio.user_cache_dir`:
``key`` hashes ``what``, the URDF's bytes, the inputs, Pinocchio's installed files (path,
size and time of its ``__init__``) and the source of the modules that compute it, so any
change of one of them computes it again. JSON keeps every float exactly (its ``repr``);
arrays are stored with their dtype and shape. A missing or unreadable entry is computed
(Pinocchio imported then) and written atomically; a cache that cannot be written costs
the next run the computation, nothing else.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import parse_json_bounded, user_cache_dir, write_text_atomic

CACHE_SUBDIR = "robots"
T = TypeVar("T")


def encode(value: Any) -> Any:
    """``value`` as JSON: arrays as ``{"array": values, "dtype", "shape"}``, tuples as
    ``{"tuple": items}``, paths as ``{"path": str}``; dicts, lists, str, numbers as they
    are (numpy scalars as Python's)."""
    if isinstance(value, np.ndarray):
        return {"array": value.ravel().tolist(), "dtype": value.dtype.str,
                "shape": list(value.shape)}
    if isinstance(value, tuple):
        return {"tuple": [encode(v) for v in value]}
    if isinstance(value, Path):
        return {"path": str(value)}
    if isinstance(value, dict):
        return {"dict": {str(k): encode(v) for k, v in value.items()}}
    if isinstance(value, list):
        return [encode(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot cache a {type(value).__name__}")


def decode(data: Any) -> Any:
    """The inverse of :func:`encode`."""
    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        return data
    if "array" in data:
        return np.array(data["array"], dtype=np.dtype(data["dtype"])).reshape(data["shape"])
    if "tuple" in data:
        return tuple(decode(v) for v in data["tuple"])
    if "path" in data:
        return Path(data["path"])
    return {k: decode(v) for k, v in data["dict"].items()}


def _pinocchio_tag() -> list[Any]:
    """Where Pinocchio is installed and its ``__init__``'s size and time (an upgrade
    rewrites it), without importing it."""
    try:
        spec = importlib.util.find_spec("pinocchio")
    except (ImportError, ValueError):
        spec = None
    if spec is None or spec.origin is None:
        return ["none"]
    st = os.stat(spec.origin)
    return [spec.origin, st.st_size, st.st_mtime_ns]


def cache_key(what: str, urdf: Path, inputs: Any, code: Sequence[ModuleType]) -> str:
    """The entry's key (hex): see the module docstring. Raises OSError where the URDF or
    a module's source cannot be read."""
    h = hashlib.sha256()
    h.update(what.encode())
    h.update(Path(urdf).read_bytes())
    h.update(json.dumps([encode(inputs), _pinocchio_tag()], sort_keys=True).encode())
    for module in code:
        h.update(Path(str(module.__file__)).read_bytes())
    return h.hexdigest()[:32]


def cached(what: str, urdf: Path, inputs: Any, code: Sequence[ModuleType],
           compute: Callable[[], T]) -> T:
    """``compute()`` (numbers read with Pinocchio from ``urdf``, from ``inputs`` and the
    modules ``code``), from the cache when it holds them (module docstring)."""
    try:
        path = user_cache_dir() / CACHE_SUBDIR / f"{what}-{cache_key(what, urdf, inputs, code)}.json"
    except OSError:
        return compute()  # the computation reports a URDF it cannot read
    if path.is_file():
        try:
            return decode(parse_json_bounded(path.read_bytes(), f"cache entry {path}"))
        except (OSError, QuadretargetError, KeyError, TypeError, ValueError):
            pass  # damaged: computed again and replaced
    value = compute()
    try:
        write_text_atomic(path, json.dumps(encode(value)))
    except (OSError, QuadretargetError):
        pass  # a read-only cache costs the next run the computation
    return value
