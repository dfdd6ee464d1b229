"""The project's numba kernels: :func:`njit` (cached where numba can write a cache, else
compiled in memory); numba's start without ``scipy.linalg``: :func:`preload_scipy_blas`,
run on import; and :class:`CompileClock`, the time numba spends compiling inside a block.

The first numba kernel a process loads (from numba's cache or compiled) makes numba set up
its CPU target, and that imports ``scipy.linalg.cython_blas`` to see whether BLAS is there
(``numba.np.arraymath``); a kernel calling ``np.linalg`` imports ``cython_lapack`` on its
first call. Both are standalone Cython modules of function pointers, but importing them
imports their package first, all of ``scipy.linalg`` (and through its array-API layer
``numpy.f2py``, ``numpy.testing``, ``unittest``): ~0.15 s and ~15 MB before a run's first
tick, and the same stall again in the loop at the first swing (the swing feed-forward's
3x3 solve). So the two modules are loaded here from their files on their own, under their
own names, before numba asks for them; numba then takes them from ``sys.modules``.
Nothing else changes: they are the same modules, and if ``scipy.linalg`` is imported
later after all, it gets them as its attributes as usual (:class:`_Attach`). Where that
is not possible (scipy laid out otherwise, ``scipy.linalg`` or numba's target already
loaded) nothing is done and numba imports them as before.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
import sysconfig
from types import ModuleType
from typing import Any

PACKAGE = "scipy.linalg"
NO_LOCATOR = "no locator available"  # numba's RuntimeError when no cache folder is writable
MODULES = ("cython_blas", "cython_lapack")


class _Attach(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``scipy.linalg`` as the other finders do, then sets the preloaded modules
    as its attributes (what importing them through it would have done)."""

    def __init__(self) -> None:
        self._spec: importlib.machinery.ModuleSpec | None = None

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != PACKAGE or self._spec is not None:
            return None
        sys.meta_path.remove(self)  # once: the real spec from the other finders
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        self._spec = spec
        return importlib.util.spec_from_loader(name, self, origin=spec.origin,
                                               is_package=True)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        assert self._spec is not None and self._spec.loader is not None
        return self._spec.loader.create_module(self._spec)

    def exec_module(self, module: ModuleType) -> None:
        assert self._spec is not None and self._spec.loader is not None
        # the package's own spec: its __path__, __file__, loader as a plain import gives
        module.__spec__ = self._spec
        module.__loader__ = self._spec.loader
        module.__path__ = list(self._spec.submodule_search_locations or [])
        module.__file__ = self._spec.origin
        for name in MODULES:
            setattr(module, name, sys.modules[f"{PACKAGE}.{name}"])
        self._spec.loader.exec_module(module)


def preload_scipy_blas() -> bool:
    """Load ``scipy.linalg.cython_blas`` and ``cython_lapack`` without ``scipy.linalg``
    (module docstring); True where they are now loaded that way."""
    if PACKAGE in sys.modules or "numba.np.arraymath" in sys.modules:
        return False
    if all(f"{PACKAGE}.{m}" in sys.modules for m in MODULES):
        return True
    added: list[str] = []
    try:
        import scipy

        folder = os.path.join(os.path.dirname(str(scipy.__file__)), "linalg")
        suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
        for name in MODULES:
            full = f"{PACKAGE}.{name}"
            path = os.path.join(folder, name + suffix)
            if not os.path.isfile(path):
                raise ImportError(path)
            spec = importlib.util.spec_from_file_location(full, path)
            if spec is None or spec.loader is None:
                raise ImportError(path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[full] = module
            added.append(full)
            spec.loader.exec_module(module)
    except Exception:  # any failure: numba imports them itself, as before
        for full in added:
            sys.modules.pop(full, None)
        return False
    sys.meta_path.insert(0, _Attach())
    return True


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)`` where numba has a writable cache location (the
    package's ``__pycache__``, else numba's user-wide cache folder); otherwise (a
    read-only install with no writable home) ``numba.njit(**options)``: the kernel is
    compiled in memory on its first call, and a note says once per process that nothing
    is cached. Used as ``@njit`` or ``@njit(fastmath=False)``."""
    import numba

    def wrap(fn: Any) -> Any:
        try:
            return numba.njit(cache=True, **options)(fn)
        except RuntimeError as exc:
            if NO_LOCATOR not in str(exc):
                raise
            from quadretarget.fileio import note_no_cache

            note_no_cache("numba has no writable cache folder for the package's kernels")
            return numba.njit(**options)(fn)

    if len(args) == 1 and callable(args[0]) and not options:
        return wrap(args[0])
    if args:
        raise TypeError("njit takes keyword options only")
    return wrap


def _probe() -> None:  # pragma: no cover
    """A function of this package for :func:`caching` to ask numba about."""


def caching() -> bool:
    """Whether numba can cache this package's kernels (a writable ``__pycache__`` beside
    the sources, or numba's user-wide cache folder)."""
    try:
        from numba.core.caching import FunctionCache

        FunctionCache(_probe)  # type: ignore[no-untyped-call]
    except RuntimeError as exc:
        if NO_LOCATOR in str(exc):
            return False
        raise
    return True


class CompileClock:
    """Wall time numba spends compiling kernels while the ``with`` block runs: ``seconds``
    (nested compiles, a kernel's callees, counted once). Only compiles count, not kernels
    loaded from numba's cache: a machine's first run, or one after a kernel's source
    changed (a closed loop then compiles the kernels of its first ticks inside the loop)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._depth = 0
        self._t0 = 0.0
        self._listener: Any = None

    def __enter__(self) -> CompileClock:
        import time

        from numba.core import event

        clock = self

        class _Listener(event.Listener):
            def on_start(self, ev: Any) -> None:
                if clock._depth == 0:
                    clock._t0 = time.perf_counter()
                clock._depth += 1

            def on_end(self, ev: Any) -> None:
                clock._depth -= 1
                if clock._depth == 0:
                    clock.seconds += time.perf_counter() - clock._t0

        self._listener = _Listener()
        event.register("numba:compile", self._listener)  # type: ignore[no-untyped-call]
        return self

    def __exit__(self, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compile", self._listener)  # type: ignore[no-untyped-call]


preload_scipy_blas()
