"""Short closed-loop runs (3 s) of HKD-MPC + the 500 Hz low level in MuJoCo and PyBullet
on the built-in trot and the authors' A1 trot CSV reference; determinism; the CLI's files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.control.settings import load_control_settings
from quadretarget.core.metrics import RMS_KEYS, Metrics
from quadretarget.mpc import HKDMPC, load_mpc_settings
from quadretarget.reference import load_reference
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.runtime.loop import run_closed_loop
from quadretarget.sim import make_simulator

LATENCY = 0.006  # s, fixed policy lag: reproducible runs


def _run(reference, kind, duration):
    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    mpc = HKDMPC(robot, reference, load_mpc_settings(settings.mpc_preset))
    sim = make_simulator(kind, robot, control_dt=settings.control_dt)
    try:
        return run_closed_loop(robot, reference, sim, mpc, settings, duration=duration,
                               latency=LATENCY)
    finally:
        sim.close()


def _check_tracking(log, duration):
    m = Metrics.from_log(log)
    assert not m.fell, m.fall_reason
    assert m.survived_s == pytest.approx(duration, abs=0.003)
    assert m.rms.vx <= 0.15 and m.rms.z <= 0.03
    assert m.rms.roll <= 0.08 and m.rms.pitch <= 0.08
    assert np.all(np.isfinite(log.tau))
    n = len(log.time)
    assert n == round(duration / 0.002)
    assert len(log.solve_ms) >= n // 11 - 1  # a replan every 11 ticks (some skipped in flight)
    assert log.plan_age.max() < 0.022 + LATENCY + 1e-9
    return m


@pytest.mark.parametrize("kind", ["mujoco", "pybullet"])
@pytest.mark.slow
def test_builtin_trot_short(kind):
    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=4.0)
    _check_tracking(_run(ref, kind, 3.0), 3.0)


@pytest.mark.parametrize("kind", ["mujoco", "pybullet"])
@pytest.mark.slow
def test_authors_a1_trot_short(shared_dir, kind):
    ref = load_reference(shared_dir / "data/references/hkd_csv/trot_a1", "mini_cheetah")
    _check_tracking(_run(ref, kind, 3.0), 3.0)


@pytest.mark.slow
def test_fixed_latency_runs_are_deterministic():
    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=1.0)
    a, b = _run(ref, "mujoco", 0.6), _run(ref, "mujoco", 0.6)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.com, b.com)


@pytest.mark.slow
def test_retarget_cli_writes_its_files(tmp_path, capsys):
    ref_path = tmp_path / "trot.npz"
    make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=2.0).save_npz(ref_path)
    out = tmp_path / "out"
    rc = main(["retarget", "--reference", str(ref_path), "--target", "mini_cheetah",
               "--duration", "1.0", "--latency", str(LATENCY), "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    m = json.loads((out / "metrics.json").read_text())
    for key in ("fell", "survived_s", "duration_s", "rms", "solve_ms", "realtime_factor"):
        assert key in m
    assert set(RMS_KEYS) <= set(m["rms"]) and {"median", "p90", "max"} <= set(m["solve_ms"])
    assert m["duration_s"] == 1.0 and not m["fell"]
    assert (out / "tracking.png").stat().st_size > 10_000
    with np.load(out / "log.npz") as log:
        assert log["tau"].shape == (500, 12) and log["ref_state"].shape == (500, 24)
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "metrics.json", "tracking.png"]
