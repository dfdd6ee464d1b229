"""Compiling the closed loop's kernels ahead (``quadretarget.runtime.warmup``): the manifest
names real kernels with parseable argument types, the workers' groups cover it, and once
its kernels are compiled a closed loop compiles nothing (the manifest is current)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from quadretarget.runtime import warmup


def test_the_manifest_names_kernels_and_their_argument_types():
    kernels = warmup.load_manifest()
    assert len(kernels) >= 15
    for k in kernels:
        disp = warmup._function(k.name)
        assert hasattr(disp, "compile") and hasattr(disp, "py_func"), k.name
        assert k.sim in (None, "mujoco", "pybullet")
        assert k.signatures and k.seconds >= 0
        for text in k.signatures:
            sig = warmup.parse_signature(text)
            assert isinstance(sig, tuple) and len(sig) == disp.py_func.__code__.co_argcount


def test_the_groups_cover_the_kernels_once_and_balance():
    kernels = warmup.kernels_for(("mujoco",))
    assert not [k for k in kernels if k.sim == "pybullet"]
    groups = warmup.split(kernels, 2)
    names = [k.name for g in groups for k in g]
    assert sorted(names) == sorted(k.name for k in kernels)
    loads = [sum(k.seconds for k in g) + (warmup.LIBRARIES_S if i == 0 else 0.0)
             for i, g in enumerate(groups)]
    assert max(loads) - min(loads) <= 0.5 * max(loads)
    for g in groups:  # a subpackage's kernels in one group (their shared callees)
        packages = {k.name.split(".")[1] for k in g}
        assert not packages & {k.name.split(".")[1] for h in groups if h is not g for k in h}


def test_nothing_starts_when_disabled_or_already_done(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADRETARGET_CACHE", str(tmp_path))
    monkeypatch.setenv(warmup.ENV, "0")
    assert warmup.start(("mujoco",)) is None
    monkeypatch.delenv(warmup.ENV)
    stamp = warmup._stamp(warmup.kernels_for(("mujoco",)), "mini_cheetah")
    stamp.parent.mkdir(parents=True)
    stamp.write_text("compiled\n")
    assert warmup.start(("mujoco",)) is None
    warmup.wait()  # nothing pending: returns at once


def test_the_stamp_changes_with_the_kernels_sources():
    kernels = warmup.kernels_for(("mujoco",))
    assert warmup.stamp_key(kernels, "mini_cheetah") != warmup.stamp_key(kernels[1:], "mini_cheetah")
    assert warmup.stamp_key(kernels, "mini_cheetah") != warmup.stamp_key(kernels, "a1")


@pytest.mark.slow
def test_the_workers_build_the_libraries_the_mpc_loads(monkeypatch, tmp_path):
    from quadretarget import native
    from quadretarget.mpc import load_mpc_settings
    from quadretarget.mpc.controller import MPCModel
    from quadretarget.robots import get_robot
    from quadretarget.solver._backward import _kernel

    monkeypatch.setenv("QUADRETARGET_CACHE", str(tmp_path))
    _kernel.cache_clear()  # an earlier test in this process may hold it from another cache
    warmup.build_libraries("mini_cheetah")
    built = sorted(p.name for p in tmp_path.glob("*.so"))
    assert len(built) == 2, built

    def no_compiler(*a, **k):
        raise AssertionError("the MPC compiled a library the warm-up had not built")

    monkeypatch.setattr(native.subprocess, "run", no_compiler)
    MPCModel.build(get_robot("mini_cheetah"), load_mpc_settings())
    assert sorted(p.name for p in tmp_path.glob("*.so")) == built


CHILD = """
import dataclasses, sys
from quadretarget.runtime import warmup
from quadretarget.control.settings import load_control_settings
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.runtime import experiment
sim = sys.argv[1]
assert warmup.compile_kernels([k.name for k in warmup.kernels_for((sim,))]) == 0
robot = get_robot("mini_cheetah")
reference = make_gait(robot, "trot", speed=0.5, duration=1.6)
for state in ("estimated", "true"):
    settings = dataclasses.replace(load_control_settings(), state=state)
    log = experiment.run(robot, reference, settings, sim_kind=sim, duration=0.6, latency=None)
    print(state, log.compile_s)
    assert log.compile_s == 0.0, (state, log.compile_s)
"""


@pytest.mark.slow
@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_a_loop_compiles_nothing_once_the_manifest_is_compiled(sim, tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), QUADRETARGET_WARMUP="0")
    proc = subprocess.run([sys.executable, "-c", CHILD, sim], env=env, capture_output=True,
                          text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]


def test_the_progress_bar_says_it_compiles_and_leaves_that_time_out(capsys):
    import time

    from numba.core import event

    from quadretarget.runtime.observers import ProgressBar

    bar = ProgressBar("loop", every=1)
    bar.on_start(None, 0, 100)
    bar.on_tick(0, 100, None)
    with event.trigger_event("numba:compile", data={"dispatcher": None, "args": (),
                                                     "return_type": None}):
        assert "compiling numba kernels" in bar.bar.desc  # said while it compiles
        time.sleep(0.4)
    bar.on_tick(1, 100, None)
    assert bar.compile_s >= 0.4 and bar.bar.desc == "loop"
    # the rate and the estimate left the compile out: elapsed is the ticks' own time
    assert bar.bar.format_dict["elapsed"] < 0.3
    assert "s compiling" in str(bar.bar.postfix)
    bar.close()
    assert "compiling numba kernels" in capsys.readouterr().err
