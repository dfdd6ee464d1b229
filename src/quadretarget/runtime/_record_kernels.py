"""``python -m quadretarget.runtime._record_kernels``: rewrite ``kernels.json`` from real runs.

In a child process with an empty numba cache (``NUMBA_CACHE_DIR`` a new temporary folder)
it runs short closed loops on the built-in trot (MuJoCo and PyBullet, the estimated state
and the true one) and their metrics, and records every kernel whose compile began outside
any other (a kernel called from Python) with its argument types and the CPU time its
compile took (callees included)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

LOOPS = (("mujoco", "estimated"), ("mujoco", "true"), ("pybullet", "estimated"),
         ("pybullet", "true"))
TRACK_S = 0.6  # s of tracking per loop: the stand-up, the first replans and swings
SIM_MODULES = {"quadretarget.sim.mujoco_sim": "mujoco", "quadretarget.sim.pybullet_sim": "pybullet"}


def _runs(out: str) -> None:  # pragma: no cover (the child)
    from numba.core import event

    from quadretarget.control.settings import load_control_settings
    from quadretarget.core.metrics import Metrics
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot
    from quadretarget.runtime import experiment

    stack: list[float] = []
    found: dict[str, dict[str, Any]] = {}

    class Listener(event.Listener):  # type: ignore[misc]
        def on_start(self, ev: Any) -> None:
            stack.append(time.process_time())

        def on_end(self, ev: Any) -> None:
            t0 = stack.pop()
            if stack:
                return
            d = ev.data["dispatcher"]
            name = f"{d.py_func.__module__}.{d.py_func.__name__}"
            k = found.setdefault(name, {"name": name, "sim": SIM_MODULES.get(d.py_func.__module__),
                                        "seconds": 0.0, "signatures": []})
            k["seconds"] = round(k["seconds"] + time.process_time() - t0, 2)
            sig = repr(tuple(ev.data["args"]))
            if sig not in k["signatures"]:
                k["signatures"].append(sig)

    event.register("numba:compile", Listener())
    robot = get_robot("mini_cheetah")
    reference = make_gait(robot, "trot", speed=0.5, duration=TRACK_S + 1.0)
    for sim, state in LOOPS:
        settings = dataclasses.replace(load_control_settings(), state=state)
        for latency in (0.003, None):
            log = experiment.run(robot, reference, settings, sim_kind=sim, duration=TRACK_S,
                                 latency=latency)
            Metrics.from_log(log)
    Path(out).write_text(json.dumps(sorted(found.values(), key=lambda k: k["name"])))


def record() -> int:
    """Rewrite ``kernels.json`` beside this module; returns 0."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp, QUADRETARGET_WARMUP="0")
        out = os.path.join(tmp, "kernels.json")
        subprocess.run([sys.executable, "-c", "import sys; from quadretarget.runtime."
                        "_record_kernels import _runs; _runs(sys.argv[1])", out],
                       env=env, check=True)
        kernels = json.loads(Path(out).read_text())
    text = json.dumps({"about": "kernels the closed loop calls from Python, with the argument"
                       " types it calls them with: written by `python -m"
                       " quadretarget.runtime._record_kernels`", "kernels": kernels}, indent=1)
    path = Path(__file__).with_name("kernels.json")
    path.write_text(text + "\n")
    print(f"wrote {path}: {len(kernels)} kernels, "
          f"{sum(k['seconds'] for k in kernels):.1f} s of compiling")
    return 0


if __name__ == "__main__":
    raise SystemExit(record())
