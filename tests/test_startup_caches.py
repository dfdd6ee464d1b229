"""The start-up caches hold exactly what they replace: the robot registry's Pinocchio
numbers (:mod:`quadretarget.robots.pincache`) and the compiled MuJoCo model
(:func:`quadretarget.sim.mjcf.cached_mujoco_model`), each written on a first call and read
back on the second, equal to the computed ones in every number."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.robots import get_robot, pincache, registry


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADRETARGET_CACHE", str(tmp_path))
    return tmp_path


def _same(a, b, where: str) -> None:
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert type(a) is type(b) and a == b, where


@pytest.mark.parametrize("name", registry.robot_names())
def test_cached_robot_is_the_built_one(cache, name):
    from quadretarget.robots.build import build_robot
    from quadretarget.robots.description import load_description

    desc = load_description(registry.catalogue()[name], name)
    built = build_robot(desc, name)
    first = registry._cached_build(desc, name)  # computed and written
    assert len(list((cache / pincache.CACHE_SUBDIR).glob("robot-*.json"))) == 1
    again = registry._cached_build(desc, name)  # read back
    _same(built, first, name)
    _same(built, again, name)


def test_cache_key_follows_urdf_inputs_and_code(tmp_path):
    urdf = tmp_path / "r.urdf"
    urdf.write_text("<robot name='r'/>")
    key = pincache.cache_key("robot", urdf, [1.0], (pincache,))
    assert pincache.cache_key("robot", urdf, [1.0], (pincache,)) == key
    assert pincache.cache_key("robot", urdf, [1.0 + 1e-15], (pincache,)) != key
    assert pincache.cache_key("robot", urdf, [1.0], (pincache, registry)) != key
    urdf.write_text("<robot name='s'/>")
    assert pincache.cache_key("robot", urdf, [1.0], (pincache,)) != key


def test_damaged_entry_is_computed_again(cache, tmp_path):
    urdf = tmp_path / "r.urdf"
    urdf.write_text("<robot name='r'/>")
    calls = []

    def compute():
        calls.append(1)
        return {"a": np.arange(3.0), "t": ("x", 2), "inf": np.array([np.inf])}

    v1 = pincache.cached("thing", urdf, [], (pincache,), compute)
    v2 = pincache.cached("thing", urdf, [], (pincache,), compute)
    assert len(calls) == 1
    np.testing.assert_array_equal(v1["a"], v2["a"])
    assert v2["t"] == ("x", 2) and np.isinf(v2["inf"][0])
    (entry,) = (cache / pincache.CACHE_SUBDIR).glob("thing-*.json")
    entry.write_text("{not json")
    v3 = pincache.cached("thing", urdf, [], (pincache,), compute)
    assert len(calls) == 2
    np.testing.assert_array_equal(v3["a"], v1["a"])


def test_wholebody_numbers_from_the_cache_are_pinocchios(cache):
    from quadretarget.control.wholebody import WholeBody, _pinocchio_numbers

    robot = get_robot("mini_cheetah")
    want = _pinocchio_numbers(robot)
    for _ in range(2):  # computed, then read back
        body = WholeBody(robot)
        for k in ("iq", "iv", "continuous"):
            np.testing.assert_array_equal(getattr(body, k), want[k])
        np.testing.assert_array_equal(body._axis, want["axis"])
        np.testing.assert_array_equal(body._inertia, want["inertia"])
        np.testing.assert_array_equal(body._lever, want["lever"])
        assert body._base_mass == want["base_mass"]
    assert body.model.nv == 18  # Pinocchio's model, built on first use


def test_articulated_inertia_from_the_cache_is_pinocchios(cache):
    from quadretarget.robots.inertia import _articulated, articulated_inertia

    robot = get_robot("a1")
    angles = robot.to_urdf(robot.nominal_q)
    for rotors in (False, True):
        want = _articulated(robot, angles, np.asarray(robot.armature, float), rotors)
        for _ in range(2):
            np.testing.assert_array_equal(articulated_inertia(robot, rotors=rotors), want)


def _model_arrays(model) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name)
        if isinstance(value, np.ndarray):
            out[name] = value
    return out


def test_cached_mujoco_model_is_the_compiled_one(cache):
    import mujoco

    from quadretarget.sim.mjcf import build_mujoco_model, cached_mujoco_model
    from quadretarget.sim.params import sim_params

    robot = get_robot("mini_cheetah")
    params = sim_params(robot)
    compiled, info = build_mujoco_model(robot, 0.001, params, payload=1.5)
    cached_mujoco_model(robot, 0.001, params, payload=1.5)  # compiled and written
    assert len(list((cache / "mujoco").glob("*.mjb"))) == 1
    loaded, info2 = cached_mujoco_model(robot, 0.001, params, payload=1.5)  # read back
    _same(info, info2, "info")
    want, got = _model_arrays(compiled), _model_arrays(loaded)
    assert set(want) == set(got) and len(want) > 100
    for k, a in want.items():
        np.testing.assert_array_equal(got[k], a, err_msg=k)
    assert loaded.opt.timestep == compiled.opt.timestep
    assert loaded.opt.cone == compiled.opt.cone and loaded.opt.integrator == compiled.opt.integrator
    # another payload is another model
    other, _ = cached_mujoco_model(robot, 0.001, params, payload=0.0)
    assert len(list((cache / "mujoco").glob("*.mjb"))) == 2
    assert other.body_mass.sum() == pytest.approx(compiled.body_mass.sum() - 1.5)
    # both step alike
    d1, d2 = mujoco.MjData(compiled), mujoco.MjData(loaded)
    for d in (d1, d2):
        d.qpos[2] = 0.4
        mujoco.mj_step(compiled if d is d1 else loaded, d, nstep=50)
    np.testing.assert_array_equal(d1.qpos, d2.qpos)


_FRESH = r"""
import sys
import numpy as np
import numba
from quadretarget.core import jit
from quadretarget.core.reftable import interp_row  # loads a kernel: numba's target set up

interp_row(0.5, 0.0, 1.0, np.arange(6.0).reshape(3, 2), np.empty(2))
assert "numba.np.arraymath" in sys.modules
assert all(f"scipy.linalg.{m}" in sys.modules for m in jit.MODULES)
assert "scipy.linalg" not in sys.modules


@numba.njit
def solve(a, b):
    return np.linalg.solve(a, b), a @ b


a = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
b = np.array([1.0, -2.0, 0.5])
x, ab = solve(a, b)
np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-14)
np.testing.assert_allclose(ab, a @ b, rtol=1e-14)
assert "scipy.linalg" not in sys.modules  # numba's BLAS and LAPACK calls did not need it
import scipy.linalg  # a later import of the package as usual, with its submodules
assert scipy.linalg.cython_blas is sys.modules["scipy.linalg.cython_blas"]
assert scipy.linalg.cython_lapack is sys.modules["scipy.linalg.cython_lapack"]
np.testing.assert_allclose(scipy.linalg.solve(a, b), x, rtol=1e-14)
from scipy.spatial import ConvexHull
assert ConvexHull(np.eye(3).tolist() + [[0.0, 0.0, 0.0]]).volume > 0
print("ok")
"""


def test_numba_starts_without_scipy_linalg_and_scipy_still_imports():
    """In a fresh process: numba's target set up and its BLAS/LAPACK calls work with the
    two Cython modules that :mod:`quadretarget.core.jit` preloads, scipy.linalg unimported;
    importing it afterwards gives the usual package (its submodules as attributes)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


def test_cached_hull_copy_is_a_fresh_one(cache, monkeypatch):
    """The PyBullet hull copy in the cache folder: written once, then found; its URDF and
    hull files are those of a fresh temporary copy, byte for byte."""
    import shutil

    from quadretarget.sim import collision

    urdf = get_robot("mini_cheetah").urdf_path
    first = collision.cached_hull_urdf(urdf)
    assert first is not None and first.is_file()
    assert cache / collision.HULL_CACHE_SUBDIR in first.parents

    def no_hulls(*args, **kwargs):
        raise AssertionError("computed again")

    monkeypatch.setattr(collision, "hull_urdf", no_hulls)
    assert collision.cached_hull_urdf(urdf) == first
    monkeypatch.undo()
    fresh, tmp = collision.hull_urdf(urdf)
    try:
        assert fresh.read_bytes() == first.read_bytes()
        names = sorted(p.name for p in tmp.iterdir())
        assert names == sorted(p.name for p in first.parent.iterdir()) and len(names) > 1
        for name in names:
            assert (tmp / name).read_bytes() == (first.parent / name).read_bytes(), name
    finally:
        shutil.rmtree(tmp)
