"""Compile C once into a cached shared library (the HKD model, the DDP backward pass).

A library is named by the caller's ``name`` and a hash of its source text, the compiler
flags, the ``-D`` defines and the CPU (:func:`cpu_tag`, since ``-march=native``), so one
path is one build. Libraries live in :func:`quadretarget.fileio.user_cache_dir`; each is
compiled into a temporary file and renamed into place atomically, so parallel processes
are safe. Needs ``gcc``.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import user_cache_dir

CFLAGS = ("-O3", "-march=native", "-fPIC", "-shared", "-fno-math-errno")


def address(a: np.ndarray, what: str) -> int | None:
    """Data address of the C-contiguous array ``a`` for compiled code (None, a NULL
    pointer, for an empty one); ValueError naming ``what`` if it is not contiguous."""
    if not a.flags.c_contiguous:
        raise ValueError(f"{what} must be C-contiguous")
    return a.ctypes.data if a.size else None


def cpu_tag() -> str:
    """A short tag of this CPU (model or flags line, machine): part of every library key."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") or line.startswith("flags"):
                return hashlib.sha1(line.encode()).hexdigest()[:8] + platform.machine()
    except OSError:
        pass
    return platform.machine()


def library_path(name: str, key: str) -> Path:
    """Where the library ``name`` with hash ``key`` lives in the cache."""
    return user_cache_dir() / f"{name}_{key}.so"


def compiled_library(name: str, source: str | Callable[[], str], key: str,
                     defines: Mapping[str, int] | None = None) -> Path:
    """Path of the shared library built from ``source`` (C text, or a callable that makes
    it: called only when the library is not cached yet); ``key`` names the build (the
    caller hashes what the source depends on; the flags and ``defines`` are added here)."""
    defs = tuple(f"-D{k}={int(v)}" for k, v in sorted((defines or {}).items()))
    full = hashlib.sha256("|".join((key, *CFLAGS, *defs, cpu_tag())).encode()).hexdigest()
    lib = library_path(name, full[:16])
    if lib.exists():
        return lib
    text = source() if callable(source) else source
    out_dir = lib.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, c_path = tempfile.mkstemp(suffix=".c", prefix=f"{name}_", dir=out_dir)
    os.close(fd)
    so_tmp = c_path[:-2] + ".so.tmp"
    try:
        Path(c_path).write_text(text)
        proc = subprocess.run(["gcc", *CFLAGS, *defs, "-o", so_tmp, c_path, "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
            raise QuadretargetError(f"compiling {name} failed (gcc exit {proc.returncode}): "
                                    f"{last}")
        os.replace(so_tmp, lib)
    except FileNotFoundError:
        raise QuadretargetError(f"gcc not found: it is needed to compile {name}") from None
    finally:
        for p in (c_path, so_tmp):
            if os.path.exists(p):
                os.remove(p)
    return lib
