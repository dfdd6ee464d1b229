"""The core data layer: one home per type, the status enum's compatibility, the one
state packing, and core's independence of the stages built on it."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from quadretarget.core import state
from quadretarget.core.plan import Plan
from quadretarget.core.schedule import ContactSchedule
from quadretarget.core.status import SolveStatus

CORE = Path(__file__).resolve().parents[1] / "src" / "quadretarget" / "core"


def _plan(status) -> Plan:
    return Plan(t0=0.0, dt=0.011, states=np.zeros((3, 24)), forces=np.zeros((2, 4, 3)),
                contacts=np.ones((2, 4), bool), footholds=np.zeros((4, 3)), status=status,
                solve_ms=1.0,
                schedule=ContactSchedule(np.ones((1, 4), bool), np.zeros(1), np.ones(1)))


def test_plan_status_is_the_solver_enum_and_still_compares_by_name():
    p = _plan("nonfinite")  # the MPC may pass the value name
    assert p.status is SolveStatus.NONFINITE
    assert p.status == "nonfinite" and str(p.status).lower() == "nonfinite"
    assert _plan(SolveStatus.ITERATION_LIMIT).status in ("converged", "iteration_limit")
    assert {str(s): 0 for s in SolveStatus} == dict.fromkeys(
        ["converged", "iteration_limit", "line_search_failed", "regularization_failed",
         "nonfinite"], 0)
    with pytest.raises(ValueError):
        _plan("exploded")


def test_old_import_paths_are_the_core_types():
    import quadretarget.core.contacts as core_contacts
    import quadretarget.core.measure as measure
    import quadretarget.core.reference as core_ref
    import quadretarget.core.rollout as core_ro
    import quadretarget.mpc as mpc
    import quadretarget.reference as reference
    import quadretarget.solver as solver
    import quadretarget.source.contacts as src_contacts
    import quadretarget.source.rollout as src_ro

    assert reference.Reference is core_ref.Reference
    assert reference.ContactSchedule is core_ref.ContactSchedule
    assert src_ro.Rollout is core_ro.Rollout
    assert mpc.Plan is Plan and solver.SolveStatus is SolveStatus
    assert mpc.measured_state is measure.measured_state
    assert src_contacts.debounce is core_contacts.debounce


def test_state24_at_is_the_named_layout():
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", speed=0.5, duration=1.0)
    t = np.linspace(0.0, 0.9, 7)
    x = ref.state24_at(t)
    v = state.StateView(x)
    r = ref.interp(t)
    c = ref.contact_at(t)
    np.testing.assert_array_equal(v.pos, r["pos"])
    np.testing.assert_array_equal(v.vel, r["vel"])
    np.testing.assert_array_equal(v.eul, r["eul"])
    feet = r["pos"][:, None, :] + r["foot_rel"]
    joints = r["joint"].reshape(-1, 4, 3)
    assert c.any() and (~c).any()
    np.testing.assert_array_equal(v.legs[c], feet[c])
    np.testing.assert_array_equal(v.legs[~c], joints[~c])
    np.testing.assert_array_equal(ref.state24_at(0.3), x[2])


def test_measured_state_packs_feet_for_stance_and_joints_for_swing():
    from quadretarget.core.measure import measured_state
    from quadretarget.robots import get_robot

    robot = get_robot("mini_cheetah")
    rng = np.random.default_rng(0)
    p, e, w, vel = (rng.normal(size=3) for _ in range(4))
    q = robot.nominal_q + 0.1 * rng.normal(size=12)
    feet = rng.normal(size=(4, 3))
    c = np.array([True, False, False, True])
    v = state.StateView(measured_state(robot, p, e, w, vel, q, feet, c))
    np.testing.assert_array_equal(v.pos, p)
    np.testing.assert_array_equal(v.omega, w)
    np.testing.assert_array_equal(v.leg(0), feet[0])
    np.testing.assert_array_equal(v.leg(1), q[3:6])


def test_core_imports_no_stage_built_on_it():
    """core depends on the shared utilities (and robots), never on reference, source, mpc,
    eval or sim, counting imports inside functions."""
    banned = ("reference", "source", "mpc", "eval", "sim", "control", "solver", "hkd")
    bad = []
    for path in sorted(CORE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                parts = name.split(".")
                if parts[0] == "quadretarget" and len(parts) > 1 and parts[1] in banned:
                    bad.append(f"{path.name}: {name}")
    assert not bad, bad


def test_controller_protocol_is_what_the_mpc_offers():
    from quadretarget.core.controller import Controller
    from quadretarget.mpc import HKDMPC

    for name in ("reference", "contact_at", "solve"):
        assert hasattr(Controller, name) and hasattr(HKDMPC, name), name


def test_compile_clock_counts_compiles_once_and_not_calls() -> None:
    """CompileClock: a kernel compiled in the block (its callee compiled inside its
    compile) adds its compile time once, never more than the block's wall time; calling
    compiled kernels adds nothing; outside the block nothing is counted."""
    import time

    import numba

    from quadretarget.core.jit import CompileClock

    @numba.njit(cache=False)
    def inner(x):
        return x * 2.0

    @numba.njit(cache=False)
    def outer(x):
        return inner(x) + 1.0

    t0 = time.perf_counter()
    with CompileClock() as clock:
        assert outer(1.0) == 3.0
    wall = time.perf_counter() - t0
    assert 0.0 < clock.seconds <= wall
    with CompileClock() as again:
        for _ in range(100):
            outer(2.0)
    assert again.seconds == 0.0

    @numba.njit(cache=False)
    def later(x):
        return x - 1.0

    later(1.0)  # compiled after the block: not counted
    assert again.seconds == 0.0
