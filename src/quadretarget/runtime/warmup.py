"""The closed loop's numba kernels and C libraries compiled ahead, while a command does what
comes before its loop (rolling a policy out, making the reference).

On a machine's first run the loop's kernels would otherwise compile inside its first
ticks: about 35 s of CPU on the development machine, one kernel after the other, while the
roll-out before it left the other core idle. :func:`start` launches worker processes
(``python -m quadretarget.runtime.warmup``) that compile the kernels listed in
``kernels.json`` (each kernel's module, name and the argument types the loop calls it
with) into numba's cache, the first of them also building the HKD model's and the
backward pass's C libraries (:mod:`quadretarget.native`); :func:`wait`, called before the
loop is built, waits for them, and the loop then loads everything from the caches.

Nothing is started when the kernels are already compiled (a stamp in the cache folder,
keyed by the package's folder, numba's version, the manifest and the kernels' source
files), when numba caches nothing (a read-only install: :func:`quadretarget.core.jit.njit`)
or with ``QUADRETARGET_WARMUP=0``. A worker that fails costs nothing but time: what it did
not compile, the loop compiles itself. ``kernels.json`` is recorded from real runs by
``python -m quadretarget.runtime._record_kernels`` (``tests/test_warmup.py`` checks
that a loop compiles nothing once the listed kernels are compiled).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

MANIFEST = "kernels.json"
ENV = "QUADRETARGET_WARMUP"  # "0": never compile ahead
STAMP_DIR = "warmup"
MAX_WORKERS = 4
LIBRARIES_S = 6.0  # s of CPU the HKD and backward-pass libraries take to build


@dataclass(frozen=True)
class Kernel:
    """One kernel called from Python: ``name`` (module.function), ``sim`` (None: every
    closed loop; "mujoco" / "pybullet": that simulator's), ``seconds`` (CPU time its
    compile took when recorded, callees included: the workers' balance), ``signatures``
    (numba type reprs of the argument tuples)."""

    name: str
    sim: str | None
    seconds: float
    signatures: tuple[str, ...]


def load_manifest() -> list[Kernel]:
    """The kernels of ``kernels.json``."""
    text = resources.files("quadretarget.runtime").joinpath(MANIFEST).read_text()
    return [Kernel(k["name"], k.get("sim"), float(k["seconds"]), tuple(k["signatures"]))
            for k in json.loads(text)["kernels"]]


def kernels_for(sims: Sequence[str], manifest: Sequence[Kernel] | None = None) -> list[Kernel]:
    """The kernels a closed loop on each of ``sims`` calls."""
    return [k for k in (load_manifest() if manifest is None else manifest)
            if k.sim is None or k.sim in sims]


def split(kernels: Sequence[Kernel], n: int) -> list[list[Kernel]]:
    """``kernels`` in ``n`` groups of about equal compile time. The kernels of one
    subpackage stay together (they share callees, which a process compiles once), the
    largest first, each to the lightest group; the first group also builds the C
    libraries, counted as :data:`LIBRARIES_S`."""
    units: dict[str, list[Kernel]] = {}
    for k in kernels:
        units.setdefault(".".join(k.name.split(".")[:2]), []).append(k)
    groups: list[list[Kernel]] = [[] for _ in range(max(1, n))]
    load = [LIBRARIES_S] + [0.0] * (len(groups) - 1)
    for unit in sorted(units.values(), key=lambda u: -sum(k.seconds for k in u)):
        i = load.index(min(load))
        groups[i] += unit
        load[i] += sum(k.seconds for k in unit)
    return [g for i, g in enumerate(groups) if g or i == 0]


def _function(name: str) -> Any:
    module, _, func = name.rpartition(".")
    return getattr(importlib.import_module(module), func)


def stamp_key(kernels: Sequence[Kernel], robot: str) -> str:
    """Hash of what the compiled kernels depend on: the package's folder (numba caches
    beside the sources), Python's and numba's versions, the kernels and their sources."""
    import numba

    import quadretarget

    root = Path(quadretarget.__file__).parent
    h = hashlib.sha256()
    h.update(f"{root}|{sys.version}|{numba.__version__}|{robot}".encode())
    files = set()
    for k in kernels:
        h.update(f"{k.name}{k.signatures}".encode())
        # the module's file, found without importing it (the command has not yet)
        files.add(root.joinpath(*k.name.split(".")[1:-1]).with_suffix(".py"))
    for f in sorted(files):
        h.update(f.read_bytes())
    return h.hexdigest()[:20]


def _stamp(kernels: Sequence[Kernel], robot: str) -> Path:
    from quadretarget.fileio import user_cache_dir

    return user_cache_dir() / STAMP_DIR / stamp_key(kernels, robot)


@dataclass
class Warmup:
    """The running workers (:func:`start`); :meth:`wait` before the loop."""

    procs: list[subprocess.Popen[bytes]]
    stamp: Path
    say: Callable[[str], None]
    started: float = field(default_factory=time.perf_counter)

    def wait(self) -> None:
        """Wait for the workers; on success the stamp says the kernels are compiled."""
        if any(p.poll() is None for p in self.procs):
            self.say(f"compiling the closed loop's kernels in {len(self.procs)} processes"
                     " (a first run on this machine; the next runs load them)")
        t0 = time.perf_counter()
        codes = [p.wait() for p in self.procs]
        now = time.perf_counter()
        if all(c == 0 for c in codes):
            try:
                self.stamp.parent.mkdir(parents=True, exist_ok=True)
                self.stamp.write_text("compiled\n")
            except OSError:
                pass
        self.say(f"kernels compiled ahead in {now - self.started:.1f} s"
                 f" ({now - t0:.1f} s of it waited for here)")


_PENDING: list[Warmup] = []
_AT_EXIT: list[bool] = []  # _stop_pending registered


def start(sims: Sequence[str] = ("mujoco",), robot: str = "mini_cheetah",
          say: Callable[[str], None] | None = None, workers: int | None = None) -> Warmup | None:
    """Start compiling ahead the kernels of closed loops on ``sims`` with the target
    ``robot`` (a registry name or a description file's path; module docstring); None
    where nothing needs it. ``say``: progress lines
    (default: none). :func:`wait` (or the returned handle's) waits for it."""
    from quadretarget.core import jit

    if os.environ.get(ENV, "1") == "0" or not jit.caching():
        return None
    try:
        kernels = kernels_for(sims)
        stamp = _stamp(kernels, robot)
    except Exception:  # a broken manifest or cache folder: the loop compiles as before
        return None
    if stamp.exists():
        return None
    n = workers or max(2, min(MAX_WORKERS, (os.cpu_count() or 2) - 1))
    procs = []
    for i, group in enumerate(split(kernels, n)):
        cmd = [sys.executable, "-m", "quadretarget.runtime.warmup"]
        if i == 0:
            cmd += ["--robot", robot]
        cmd += [k.name for k in group]
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
    handle = Warmup(procs, stamp, say or (lambda _m: None))
    if not _AT_EXIT:
        import atexit

        atexit.register(_stop_pending)
        _AT_EXIT.append(True)
    _PENDING.append(handle)
    return handle


def _stop_pending() -> None:
    """At exit (the command failed or was interrupted before its loop): end the workers
    still running."""
    while _PENDING:
        for p in _PENDING.pop().procs:
            if p.poll() is None:
                p.terminate()


def wait() -> None:
    """Wait for every warm-up :func:`start` began (nothing if none)."""
    while _PENDING:
        _PENDING.pop(0).wait()


# --------------------------------------------------------------------------- the worker


def parse_signature(text: str) -> tuple[Any, ...]:
    """A numba argument-type tuple from its repr (``kernels.json``)."""
    from numba.core import types

    names = {n: getattr(types, n) for n in dir(types) if not n.startswith("_")}
    names["bool"] = types.boolean
    sig = eval(text, {"__builtins__": {}}, names)  # noqa: S307 (the package's own manifest)
    return tuple(sig)


def compile_kernels(names: Sequence[str]) -> int:
    """Compile (or load from numba's cache) every listed signature of the kernels
    ``names``; returns how many failed."""
    by_name = {k.name: k for k in load_manifest()}
    failed = 0
    for name in names:
        disp = _function(name)
        for text in by_name[name].signatures:
            try:
                disp.compile(parse_signature(text))
            except Exception:
                failed += 1
    return failed


def build_libraries(robot_name: str) -> None:
    """The C libraries of the default MPC for the robot: its HKD model's (the rigid body the
    MPC preset makes of the robot, with the legs' distance constraint where the preset has
    it) and the backward pass's for the model's size."""
    from quadretarget.core.state import NU, NX
    from quadretarget.hkd.codegen import build_library
    from quadretarget.mpc import load_mpc_settings
    from quadretarget.mpc.controller import _rigid_body_robot
    from quadretarget.robots import get_robot
    from quadretarget.solver._backward import _kernel

    robot = get_robot(robot_name)
    mpc = load_mpc_settings()
    build_library(_rigid_body_robot(robot, mpc.body_inertia),
                  leg_gap=mpc.constraints.leg_gap.enabled)
    _kernel(NX, NU)


def main(argv: Sequence[str]) -> int:
    """``python -m quadretarget.runtime.warmup [--robot NAME] KERNEL ...``: a worker."""
    args = list(argv)
    failed = 0
    if args[:1] == ["--robot"]:
        try:
            build_libraries(args[1])
        except Exception:
            failed += 1
        args = args[2:]
    failed += compile_kernels(args)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
