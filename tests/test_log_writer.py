"""The closed loop's per-tick log: streamed to disk in chunks it holds, and saves, the
same as in memory (:class:`quadretarget.core.log.LogWriter`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.core.log import TICK_FIELDS, LogWriter

# wall-clock fields: they differ between any two runs
WALL_CLOCK = ("wall_s", "solve_ms")


def _rows(n: int, seed: int = 0) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        row = {}
        for k, (shape, dtype) in TICK_FIELDS.items():
            row[k] = rng.random(shape) > 0.5 if dtype is bool else rng.standard_normal(shape)
        out.append(row)
    return out


def _fill(writer: LogWriter, rows) -> dict[str, np.ndarray]:
    for row in rows:
        writer.add(**row)
    return writer.arrays()


@pytest.mark.parametrize("n_added", [0, 1, 23, 24, 50])
def test_streamed_chunks_hold_what_memory_holds(tmp_path, n_added):
    """Chunks of 6 ticks (a partial last one, an exact fit, none) against the in-memory
    log of the same ticks: same arrays, shapes and dtypes; streamed ones are read-only."""
    rows = _rows(n_added)
    mem = _fill(LogWriter(50), rows)
    streamed_writer = LogWriter(50, chunk=6, spill_dir=str(tmp_path))
    assert streamed_writer.streamed
    got = _fill(streamed_writer, rows)
    assert set(got) == set(mem) == set(TICK_FIELDS)
    for k, want in mem.items():
        assert got[k].shape == want.shape == (n_added, *TICK_FIELDS[k][0])
        assert got[k].dtype == want.dtype
        np.testing.assert_array_equal(got[k], want)
        if n_added:
            assert not got[k].flags.writeable
    assert list(tmp_path.iterdir()) == []  # the spill files have no names


@pytest.mark.parametrize("chunk", [None, 6])
def test_add_row_is_add_by_position(tmp_path, chunk):
    """The closed loop's positional add_row (TICK_FIELDS' order) records what add does."""
    rows = _rows(23, seed=3)
    want = _fill(LogWriter(30, chunk=chunk, spill_dir=str(tmp_path)), rows)
    writer = LogWriter(30, chunk=chunk, spill_dir=str(tmp_path))
    for row in rows:
        writer.add_row(*(row[k] for k in TICK_FIELDS))
    got = writer.arrays()
    for k, w in want.items():
        np.testing.assert_array_equal(got[k], w)
    with pytest.raises(ValueError):  # one value per field, no fewer
        LogWriter(3).add_row(0.0)


def test_chunk_must_be_positive():
    with pytest.raises(ValueError):
        LogWriter(10, chunk=0)


def _closed_loop(settings, duration):
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot
    from quadretarget.runtime.loop import run_closed_loop
    from quadretarget.sim import make_simulator

    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", speed=0.5, duration=duration + 1.0)
    mpc = HKDMPC(robot, ref, load_mpc_settings(settings.mpc_preset))
    sim = make_simulator("mujoco", robot, control_dt=settings.control_dt)
    try:
        return run_closed_loop(robot, ref, sim, mpc, settings, duration=duration,
                               latency=0.003)
    finally:
        sim.close()


def test_streamed_closed_loop_log_npz_is_the_in_memory_one(tmp_path):
    """A 1 s run logged in chunks of 0.1 s (streamed: the run is longer than the 0 s kept
    in memory) writes the log.npz of the same run logged in memory: every key, shape,
    dtype and value (fixed lag: the runs are the same) but the wall-clock ones."""
    from quadretarget.control.settings import load_control_settings

    base = load_control_settings()
    streamed = dataclasses.replace(
        base, log=dataclasses.replace(base.log, in_memory_s=0.0, chunk_s=0.1))
    paths = {}
    for name, settings in (("memory", base), ("streamed", streamed)):
        log = _closed_loop(settings, 1.0)
        paths[name] = tmp_path / f"{name}.npz"
        log.save_npz(str(paths[name]))
        assert log.time.flags.writeable == (name == "memory")
    with np.load(paths["memory"]) as a, np.load(paths["streamed"]) as b:
        assert sorted(a.files) == sorted(b.files)
        assert len(a["time"]) == 500
        for k in a.files:
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            if k not in WALL_CLOCK:
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)
