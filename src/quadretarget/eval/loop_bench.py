"""``quadretarget bench loop``: time the closed loop, part by part, as ``demo`` runs it.

The demo's built-in trot (0.5 m/s on the Mini Cheetah, the demo's reference: ``--duration``
s plus its tail) tracked for ``--duration`` s in ``--sim``, the preset's closed loop with
the measured policy lag (or a fixed one, ``--latency``), timed by a
:class:`~quadretarget.runtime.observers.TickTimer`.

Reported: ``realtime_factor`` (simulated s, stand-up included, per wall s of the loop);
``ms_per_tick`` per part (:data:`~quadretarget.runtime.observers.TICK_PARTS`, the mean
over every tick); ``first_tenth_ms`` and ``last_tenth_ms``, the mean ms per tick of the
first and the last tenth of the tracking ticks (``first_tenth`` / ``last_tenth``: per
part); the same in CPU time of the loop's thread (``cpu_ms_per_tick``,
``first_tenth_cpu_ms``, ``last_tenth_cpu_ms``: less sensitive to the machine's load);
``peak_rss_mb``, the process's peak resident memory; ``first_tick_s``, seconds
from the process's launch to the loop's first tick (imports, model building, compiled
kernels loaded); and the machine's load average (``os.getloadavg``) at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import time

DEFAULT_DURATION = 20.0  # s, the demo's


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION, metavar="S",
                        help="seconds of the built-in trot to track (default: %(default)s,"
                             " the demo; e.g. 600 for a 10-minute run)")
    parser.add_argument("--sim", choices=("mujoco", "pybullet"), default="mujoco")
    parser.add_argument("--preset", default="control_default", metavar="NAME",
                        help="closed-loop preset (control gains, MPC preset name)")
    parser.add_argument("--latency", type=float, default=None, metavar="S",
                        help="fixed policy lag instead of each solve's measured time (the"
                             " demo's default); a fixed lag makes the run independent of the"
                             " machine's load")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    from quadretarget.eval.commands import add_self_collision_argument

    add_self_collision_argument(parser)


def process_age() -> float | None:
    """Seconds since this process was launched (Linux ``/proc``), None where unknown."""
    try:
        with open("/proc/self/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as fh:
            uptime = float(fh.read().split()[0])
        return max(uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK"), 0.0)
    except (OSError, ValueError, IndexError):
        return None


def peak_rss_mb() -> float:
    """Peak resident memory of this process, MB."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_loop(duration: float = DEFAULT_DURATION, sim_kind: str = "mujoco",
               preset: str = "control_default", latency: float | None = None,
               launch: float | None = None, self_collision: str | None = None) -> dict:
    """One timed closed-loop run; ``latency``: fixed policy lag, s (None: measured);
    ``launch``: ``time.perf_counter()`` at the process's launch (None: :func:`process_age`);
    ``self_collision``: ``on``/``off`` (None: the preset's; see
    :func:`~quadretarget.eval.commands.settings_with_self_collision`)."""
    import numpy as np

    from quadretarget.control.settings import load_control_settings
    from quadretarget.eval.checks import check_duration, check_latency
    from quadretarget.eval.commands import settings_with_self_collision
    from quadretarget.eval.demo import DEMO_GAIT, gait_reference, load_demo_settings
    from quadretarget.robots import get_robot
    from quadretarget.runtime import experiment
    from quadretarget.runtime.observers import TICK_PARTS, TickTimer

    check_duration(duration)
    check_latency(latency)
    gait = load_demo_settings().gait
    robot = get_robot(gait.robot)
    settings = settings_with_self_collision(load_control_settings(preset), self_collision)
    reference = gait_reference(robot, DEMO_GAIT, gait, duration)
    timer = TickTimer()
    log = experiment.run(robot, reference, settings, sim_kind=sim_kind, duration=duration,
                         latency=latency, observers=[timer])
    ms = timer.ms[: timer.n]
    track = ms[timer.n_stand:]
    tenth = max(1, len(track) // 10)
    cpu = timer.cpu_ms[timer.n_stand: timer.n]

    def parts(rows: np.ndarray) -> dict[str, float]:
        mean = rows.mean(axis=0, dtype=float) if len(rows) else np.full(len(TICK_PARTS), np.nan)
        return {p: round(float(v), 4) for p, v in zip(TICK_PARTS, mean, strict=True)}

    first, last = parts(track[:tenth]), parts(track[-tenth:])
    if launch is None:
        age = process_age()
        launch = None if age is None else time.perf_counter() - age
    # the process's age is read now; the first tick was timer.first_tick
    first_tick_s = (float(timer.first_tick - launch) if launch is not None else float("nan"))
    return {
        "robot": robot.name, "reference": f"built-in {DEMO_GAIT} {gait.speed} m/s",
        "sim": sim_kind, "self_collision": settings.self_collision,
        "leg_avoidance": settings.leg_avoidance.enabled,
        "duration_s": float(duration), "latency_s": latency, "ticks": int(timer.n),
        "stand_ticks": int(timer.n_stand), "fell": bool(log.fell),
        "survived_s": float(log.survived_s), "wall_s": round(float(log.wall_s), 3),
        "realtime_factor": round(float(log.sim_s / log.wall_s), 3),
        "ms_per_tick": parts(ms),
        "first_tenth_ms": first["total"], "last_tenth_ms": last["total"],
        "first_tenth": first, "last_tenth": last,
        "cpu_ms_per_tick": round(float(timer.cpu_ms[: timer.n].mean(dtype=float)), 4),
        "first_tenth_cpu_ms": round(float(cpu[:tenth].mean(dtype=float)), 4),
        "last_tenth_cpu_ms": round(float(cpu[-tenth:].mean(dtype=float)), 4),
        "solve_ms_median": round(float(np.median(log.solve_ms)), 3),
        "peak_rss_mb": round(peak_rss_mb(), 1),
        "first_tick_s": round(first_tick_s, 3),
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }


def run(args: argparse.Namespace) -> int:
    out = bench_loop(args.duration, args.sim, args.preset, args.latency,
                     self_collision=args.self_collision)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    lag = "measured lag" if out["latency_s"] is None else f"lag {out['latency_s']:g} s"
    legs = "self-collision " + ("on" if out["self_collision"] else "off")
    print(f"{out['robot']}, {out['reference']}, {out['sim']}, {lag}, {legs}:"
          f" {out['duration_s']:g} s tracked"
          f" ({out['ticks']} ticks, {out['stand_ticks']} of them standing up)"
          + (f", fell at {out['survived_s']:.2f} s" if out["fell"] else ""))
    print(f"  real-time factor {out['realtime_factor']:.2f} ({out['wall_s']:.2f} s wall)")
    print("  ms per tick    " + "  ".join(f"{p} {v:.3f}" for p, v in out["ms_per_tick"].items()))
    print("  first tenth    " + "  ".join(f"{p} {v:.3f}" for p, v in out["first_tenth"].items()))
    print("  last tenth     " + "  ".join(f"{p} {v:.3f}" for p, v in out["last_tenth"].items()))
    print(f"  CPU ms per tick {out['cpu_ms_per_tick']:.3f} (first tenth"
          f" {out['first_tenth_cpu_ms']:.3f}, last tenth {out['last_tenth_cpu_ms']:.3f})")
    print(f"  peak RSS {out['peak_rss_mb']:.0f} MB, launch to first tick "
          f"{out['first_tick_s']:.2f} s, median solve {out['solve_ms_median']:.2f} ms")
    load = out["load_average"]
    print(f"load average (1, 5, 15 min): {load[0]} {load[1]} {load[2]}")
    return 0
