"""The simulator interface: torque clip, NaN guard, determinism, state conventions, errors."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.robots import get_robot
from quadretarget.sim import SimulationError, make_simulator
from quadretarget.sim.base import compute_n_substeps
from quadretarget.spatial import eul_from_rot, quat_from_eul, rot_from_quat

SIMS = ["mujoco", "pybullet"]


@pytest.fixture(scope="module")
def cheetah():
    return get_robot("mini_cheetah")


@pytest.fixture(scope="module")
def a1():
    return get_robot("a1")


def _roll_out(sim, robot, n: int, seed: int = 0, scale: float = 1.0) -> list:
    """PD about nominal_q plus seeded random torques; returns the states."""
    rng = np.random.default_rng(seed)
    q0 = np.asarray(robot.nominal_q, dtype=float)
    sim.reset(np.array([0.0, 0.0, robot.nominal_height + 0.02]), np.array([0.1, 0.02, -0.03]), q0)
    states = []
    for _ in range(n):
        s = sim.state()
        states.append(s)
        noise = scale * rng.normal(0.0, 0.3, 12) * robot.torque_limits
        sim.step(60.0 * (q0 - s.q) - 1.0 * s.qd + noise)
    states.append(sim.state())
    return states


def _run_without_gl_env(code: str) -> str:
    """stdout of ``python -c code`` in a fresh process with MUJOCO_GL and DISPLAY unset."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    ).stdout


def _same(a, b) -> bool:
    fields = ("base_pos", "base_quat", "base_vel", "omega", "q", "qd", "foot_pos", "tau")
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields) and (
        np.array_equal(a.foot_contact, b.foot_contact) and a.body_contact == b.body_contact
    )


def test_rotation_helpers_roundtrip() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        eul = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
        R = rot_from_quat(quat_from_eul(eul))
        y, p, r = eul
        Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
        Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
        Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-12)
        np.testing.assert_allclose(eul_from_rot(R), eul, atol=1e-9)


def test_substeps_checked_once() -> None:
    assert compute_n_substeps(0.002, 0.001) == 2
    assert compute_n_substeps(0.002, 0.0005) == 4
    with pytest.raises(QuadretargetError, match="integer multiple"):
        compute_n_substeps(0.002, 0.0015)


@pytest.mark.parametrize("kind", SIMS)
def test_bad_arguments_raise_one_line_errors(kind: str, cheetah) -> None:
    with pytest.raises(QuadretargetError, match="integer multiple"):
        make_simulator(kind, cheetah, control_dt=0.002, physics_dt=0.0015)
    with make_simulator(kind, cheetah) as sim:
        assert sim.n_substeps == 2 and sim.control_dt == 0.002 and sim.physics_dt == 0.001
        with pytest.raises(QuadretargetError, match="shape"):
            sim.reset(np.zeros(3), np.zeros(3), np.zeros(11))
        sim.reset(np.array([0, 0, 0.4]), np.zeros(3), cheetah.nominal_q)
        with pytest.raises(QuadretargetError, match="NaN"):
            sim.step(np.full(12, np.nan))
    with pytest.raises(QuadretargetError, match="closed"):
        sim.state()


def test_unknown_simulator(cheetah) -> None:
    with pytest.raises(QuadretargetError, match="unknown simulator"):
        make_simulator("gazebo", cheetah)


@pytest.mark.parametrize("kind", SIMS)
def test_torque_is_clipped_to_limits(kind: str, cheetah) -> None:
    """Commanding 5x the limit gives exactly the same motion as commanding the limit."""
    lim = cheetah.torque_limits
    signs = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1], dtype=float)
    runs = []
    for factor in (5.0, 1.0):
        with make_simulator(kind, cheetah) as sim:
            sim.reset(np.array([0, 0, 1.0]), np.zeros(3), cheetah.nominal_q)
            for _ in range(20):
                sim.step(factor * signs * lim)
            runs.append(sim.state())
    assert _same(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0].tau, signs * lim)
    # and a torque below the limit is applied as given (the motion differs)
    with make_simulator(kind, cheetah) as sim:
        sim.reset(np.array([0, 0, 1.0]), np.zeros(3), cheetah.nominal_q)
        for _ in range(20):
            sim.step(0.5 * signs * lim)
        assert not np.allclose(sim.state().q, runs[1].q, atol=1e-3)


def test_mujoco_actuator_force_is_urdf_signed_clipped_torque(a1) -> None:
    """A1 hip/knee signs flip between project and URDF convention: check the mapping."""
    with make_simulator("mujoco", a1) as sim:
        sim.reset(np.array([0, 0, 1.0]), np.zeros(3), a1.nominal_q)
        tau = np.linspace(-1, 1, 12) * a1.torque_limits * 1.5
        sim.step(tau)
        applied = sim.data.actuator_force[sim.info.actuator_ids]
        expected = a1.joint_sign * np.clip(tau, -a1.torque_limits, a1.torque_limits)
        np.testing.assert_allclose(applied, expected)


@pytest.mark.parametrize("kind", SIMS)
def test_project_torque_sign_moves_joint_positive(kind: str, a1) -> None:
    """A positive project-convention torque accelerates the joint positively (legs in air)."""
    for j in (0, 1, 2):
        with make_simulator(kind, a1) as sim:
            sim.reset(np.array([0, 0, 1.0]), np.zeros(3), a1.nominal_q)
            tau = np.zeros(12)
            tau[j] = 2.0
            for _ in range(5):
                sim.step(tau)
            assert sim.state().qd[j] > 0.0


@pytest.mark.parametrize("kind", SIMS)
def test_nan_guard(kind: str, cheetah, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to ./MUJOCO_LOG.TXT
    with make_simulator(kind, cheetah) as sim:
        sim.reset(np.array([0, 0, 0.4]), np.zeros(3), cheetah.nominal_q)
        sim.step(np.zeros(12))
        if kind == "mujoco":
            sim.data.qvel[7] = np.nan  # corrupt the engine's state
        else:
            sim._client.resetJointState(sim._robot_id, sim._joints[1], 0.0, float("nan"))
        with pytest.raises(SimulationError, match="invalid"):
            sim.step(np.zeros(12))
        # a reset makes the simulator usable again
        sim.reset(np.array([0, 0, 0.4]), np.zeros(3), cheetah.nominal_q)
        sim.step(np.zeros(12))
        assert np.all(np.isfinite(sim.state().q))


@pytest.mark.parametrize("kind", SIMS)
def test_determinism_two_runs_bit_identical(kind: str, cheetah) -> None:
    with make_simulator(kind, cheetah) as sim:
        first = _roll_out(sim, cheetah, 150, seed=3)
    with make_simulator(kind, cheetah) as sim:
        second = _roll_out(sim, cheetah, 150, seed=3)
        # the same simulator after reset repeats itself too
        third = _roll_out(sim, cheetah, 150, seed=3)
    assert any(s.foot_contact.any() for s in first)  # the run did touch the ground
    assert all(_same(a, b) for a, b in zip(first, second))
    assert all(_same(a, b) for a, b in zip(first, third))


@pytest.mark.parametrize("kind", SIMS)
def test_state_velocities_match_finite_differences(kind: str, a1) -> None:
    """base_vel (world, base-link origin) and omega (body frame) agree with the motion of
    base_pos and R; A1's trunk CoM is off the link origin, which PyBullet must account for."""
    with make_simulator(kind, a1, control_dt=0.001) as sim:
        rng = np.random.default_rng(5)
        amp = rng.uniform(-0.5, 0.5, 12) * a1.torque_limits
        phase = rng.uniform(0, 2 * np.pi, 12)
        sim.reset(np.array([0, 0, 1.5]), np.array([0.3, 0.2, -0.4]), a1.nominal_q)
        states = []
        for k in range(150):  # free flight with the legs swinging: the base tumbles
            sim.step(amp * np.sin(2 * np.pi * 4.0 * k * sim.control_dt + phase))
            states.append(sim.state())
    dt = sim.control_dt
    # both engines integrate semi-implicitly (position from the new velocity), so the
    # backward difference over one physics step is the velocity the state reports
    for prev, s in zip(states[:-1], states[1:]):
        v_fd = (s.base_pos - prev.base_pos) / dt
        np.testing.assert_allclose(s.base_vel, v_fd, atol=1e-3 + 1e-2 * np.abs(v_fd).max())
        dR = prev.R.T @ s.R  # = exp(skew(omega) dt)
        w_fd = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2 * dt)
        np.testing.assert_allclose(s.omega, w_fd, atol=1e-3 + 1e-2 * np.abs(w_fd).max())
    assert max(np.abs(s.omega).max() for s in states) > 0.5  # it did rotate


@pytest.mark.parametrize("kind", SIMS)
def test_body_contact_when_lying_on_the_ground(kind: str, cheetah) -> None:
    with make_simulator(kind, cheetah) as sim:
        # upside down, a little above the floor: the body lands on its back
        sim.reset(np.array([0, 0, 0.12]), np.array([0.0, 0.0, np.pi]), cheetah.nominal_q)
        for _ in range(200):
            sim.step(np.zeros(12))
        s = sim.state()
    assert s.body_contact


@pytest.mark.parametrize("kind", SIMS)
def test_render_rgb(kind: str, cheetah) -> None:
    with make_simulator(kind, cheetah) as sim:
        sim.reset(np.array([0, 0, cheetah.nominal_height]), np.zeros(3), cheetah.nominal_q)
        try:
            img = sim.render(width=160, height=120)
        except QuadretargetError as exc:  # no OpenGL back end on this machine
            pytest.skip(str(exc))
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 5.0  # not a blank frame


@pytest.mark.slow
def test_mujoco_renders_after_a_pybullet_simulator_was_made() -> None:
    """MUJOCO_GL is chosen before anything imports mujoco, even when the PyBullet simulator
    (whose module uses mujoco's helpers) is made first; fresh process, MUJOCO_GL unset."""
    code = (
        "import numpy as np\n"
        "from quadretarget.robots import get_robot\n"
        "from quadretarget.sim import make_simulator\n"
        "from quadretarget.errors import QuadretargetError\n"
        "r = get_robot('mini_cheetah')\n"
        "pb = make_simulator('pybullet', r)\n"
        "mj = make_simulator('mujoco', r)\n"
        "mj.reset(np.array([0, 0, r.nominal_height]), np.zeros(3), r.nominal_q)\n"
        "try:\n"
        "    print('std', mj.render(160, 120).std())\n"
        "except QuadretargetError as exc:\n"
        "    print('ERR', exc)\n"
    )
    out = _run_without_gl_env(code)
    if "ERR" in out and "platform library has not been loaded" not in out:
        pytest.skip(f"no OpenGL back end on this machine: {out.strip()}")
    assert out.startswith("std") and float(out.split()[1]) > 5.0, out


def test_importing_sim_and_pybullet_back_end_loads_no_mujoco_and_sets_no_env() -> None:
    """Importing the package (and the PyBullet back end) neither imports mujoco nor writes
    MUJOCO_GL; making a MuJoCo simulator chooses it (fresh process, MUJOCO_GL unset)."""
    code = (
        "import os, sys\n"
        "import quadretarget.sim, quadretarget.sim.factory, quadretarget.sim.pybullet_sim\n"
        "print('before', 'MUJOCO_GL' in os.environ, 'mujoco' in sys.modules)\n"
        "from quadretarget.robots import get_robot\n"
        "quadretarget.sim.make_simulator('mujoco', get_robot('mini_cheetah')).close()\n"
        "print('after', os.environ.get('MUJOCO_GL', ''))\n"
    )
    out = _run_without_gl_env(code)
    assert "before False False" in out, out
    assert any(line in ("after egl", "after osmesa") for line in out.splitlines()), out


def test_mujoco_render_without_shadows_differs_only_in_the_shadow(cheetah) -> None:
    with make_simulator("mujoco", cheetah) as sim:
        sim.reset(np.array([0, 0, cheetah.nominal_height]), np.zeros(3), cheetah.nominal_q)
        try:
            lit = sim.render(width=160, height=120)
        except QuadretargetError as exc:
            pytest.skip(str(exc))
        sim.render_shadows = False
        flat = sim.render(width=160, height=120)
        sim.render_shadows = True
        again = sim.render(width=160, height=120)
    assert np.abs(lit.astype(int) - again.astype(int)).max() <= 3  # GL rounding only
    diff = np.abs(lit.astype(int) - flat.astype(int)).sum(axis=2) > 30
    # the shadow lies under the robot: some pixels, darker with shadows, not most of them
    assert 0.002 < diff.mean() < 0.3
    assert lit[diff].mean() < flat[diff].mean()
