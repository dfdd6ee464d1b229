"""``quadretarget bench loop``: its JSON keys, the tick timer's parts, bad input."""

from __future__ import annotations

import json

import numpy as np

from quadretarget.cli import main
from quadretarget.runtime.observers import TICK_PARTS, TickTimer


def test_bench_loop_json_keys(capsys):
    assert main(["bench", "loop", "--duration", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("realtime_factor", "ms_per_tick", "first_tenth_ms", "last_tenth_ms",
                "peak_rss_mb", "first_tick_s", "load_average"):
        assert key in out
    assert set(out["ms_per_tick"]) == {"sim", "state", "lowlevel", "mpc", "log", "total"}
    parts = out["ms_per_tick"]
    assert parts["total"] > 0 and all(parts[p] >= 0 for p in ("sim", "state", "mpc", "log"))
    assert abs(sum(parts[p] for p in TICK_PARTS[:-1]) - parts["total"]) < 1e-3
    assert out["realtime_factor"] > 0 and out["peak_rss_mb"] > 0
    # from this (pytest's) process's launch: more than building the loop took
    assert out["first_tick_s"] > 0 and len(out["load_average"]) == 3
    assert out["ticks"] == out["stand_ticks"] + 150


def test_tick_timer_rows_add_up():
    timer = TickTimer()
    timer.on_start(None, 1, 2)  # type: ignore[arg-type]
    timer.begin()
    timer.add(TickTimer.SIM, 0.001)
    timer.add(TickTimer.MPC, 0.002)
    timer.end(0, 0.005)
    assert timer.n == 1
    assert np.allclose(timer.ms[0], [1.0, 0.0, 2.0, 2.0, 0.0, 5.0])


def test_bench_loop_bad_duration_is_one_line_error(capsys):
    assert main(["bench", "loop", "--duration", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadretarget: error:") and len(err.strip().splitlines()) == 1
