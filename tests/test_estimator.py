"""The state estimator (runtime.estimator, control preset ``state: estimated``): its error
against the simulator's ground truth on a recorded run of the built-in trot, and what the
loop gives it.

Measured (MuJoCo, 3 ms lag, seed 0, the preset's IMU and encoder noise): the 20 s
built-in trot at 0.5 m/s holds with it; base velocity RMS error 0.0024 / 0.0013 / 0.0027
m/s (x, y, z), 0.0038 m/s in all (0.010 / 0.001 / 0.029 before the slip gate, preset
kalman.slip_gate); position drift 0.27 m backwards in 20 s (the filter sees no absolute
position), 3 mm sideways. Without the rolling-foot term (preset kalman.rolling_feet) the
forward error was 0.022 m/s and the drift 0.59 m.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.control.settings import load_control_settings
from quadretarget.robots import get_robot
from quadretarget.runtime.estimator import KF_POS, KF_VEL, Sensing, load_estimator_settings

ROBOT = "mini_cheetah"


class _Errors:
    """Observer: the estimate's error from the truth at every tracking tick."""

    def __init__(self) -> None:
        self.runner = None
        self.v: list[np.ndarray] = []
        self.p: list[np.ndarray] = []

    def on_start(self, sim, n_stand, n) -> None:
        self.n_stand = n_stand

    def on_plan(self, t, plan, ok) -> None:
        return None

    def on_end(self, log) -> None:
        return None

    def on_tick(self, k, n, state) -> None:
        est = self.runner.sensing.estimator
        if k >= self.n_stand:
            self.v.append(est.xhat[KF_VEL] - state.base_vel)
            self.p.append(est.xhat[KF_POS] - state.base_pos)


def test_the_preset_reads_and_modes_are_checked() -> None:
    s = load_estimator_settings()
    assert s.default_noise > 0 and s.kalman.swing_scale > 1
    assert load_control_settings().state in ("true", "estimated")
    with pytest.raises(ValueError):
        Sensing(get_robot(ROBOT), "guess", 0.002)


@pytest.mark.slow
def test_estimate_tracks_the_truth_on_a_trot() -> None:
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.reference.gait import make_gait
    from quadretarget.runtime.loop import Runner
    from quadretarget.sim import make_simulator

    robot = get_robot(ROBOT)
    settings = dataclasses.replace(load_control_settings(), state="estimated")
    ref = make_gait(robot, "trot", speed=0.5, duration=3.5)
    obs = _Errors()
    with make_simulator("mujoco", robot) as sim:
        runner = Runner(robot, ref, sim, HKDMPC(robot, ref, load_mpc_settings(settings.mpc_preset)),
                        settings, latency=0.003, observers=[obs])
        obs.runner = runner
        log = runner.run(3.0)
    assert not log.fell
    v, p = np.array(obs.v), np.array(obs.p)
    rms = np.sqrt((v ** 2).mean(axis=0))
    # measured 0.0095 / 0.0012 / 0.026 m/s over 4 s; drift -0.03 / -0.001 / 0.001 m
    assert np.sqrt((v ** 2).sum(axis=1).mean()) < 0.05, rms
    assert abs(p[-1, 0]) < 0.08 and abs(p[-1, 1]) < 0.03 and np.abs(p[:, 2]).max() < 0.01


def _dense_step(xhat, P, since, R, omega, acc, q, qd, feet_b, jac, stance, dt, k, radius):
    """The filter step with the textbook dense formulas (A, B, C, K = P C^T S^-1), the
    reference for the kernel (runtime._kalman)."""
    a = R @ acc - np.array([0.0, 0.0, 9.81])
    rd = np.cross(omega, feet_b) + np.einsum("lij,lj->li", jac, qd.reshape(4, 3))
    c, s = np.cos(q[0::3]), np.sin(q[0::3])
    w = (omega[None, :] + np.outer(qd[0::3], [1.0, 0.0, 0.0])
         + np.stack([0 * c, -c, -s], axis=1) * (qd[1::3] + qd[2::3])[:, None])
    vfoot = -((rd - np.cross(w, [0.0, 0.0, radius])) @ R.T)
    since = np.where(stance, since + dt, 0.0)
    slip = np.linalg.norm(vfoot - (xhat[3:6] + a * dt), axis=1) > k.slip_gate
    since[slip & stance] = 0.0
    trust = np.clip(since / k.trust_time, 0.0, 1.0)
    dist = 1.0 + (1.0 - trust) * k.swing_scale
    A, B, C = np.eye(18), np.zeros((18, 3)), np.zeros((28, 18))
    A[0:3, 3:6] = dt * np.eye(3)
    B[3:6] = dt * np.eye(3)
    for i in range(4):
        C[3 * i:3 * i + 3, 0:3] = np.eye(3)
        C[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = -np.eye(3)
        C[12 + 3 * i:15 + 3 * i, 3:6] = np.eye(3)
        C[24 + i, 8 + 3 * i] = 1.0
    tr = trust[:, None]
    y = np.concatenate([(-(feet_b @ R.T)).ravel(), ((1 - tr) * xhat[3:6] + tr * vfoot).ravel(),
                        (1 - trust) * xhat[8::3] + trust * radius])
    Q = np.concatenate([np.full(3, dt / 20 * k.process_position),
                        np.full(3, dt * 9.8 / 20 * k.process_velocity),
                        dt * k.process_foot * np.repeat(dist, 3)])
    Rm = np.concatenate([np.full(12, k.sensor_foot_position),
                         k.sensor_foot_velocity * np.repeat(dist, 3), k.sensor_foot_height * dist])
    x = A @ xhat + B @ a
    Pp = A @ P @ A.T + np.diag(Q)
    K = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + np.diag(Rm))
    return x + K @ (y - C @ x), Pp - K @ C @ Pp, since


def test_kalman_kernel_matches_the_dense_formulas() -> None:
    """The numba step (sparse C and A applied by index, Cholesky, no gain formed) against
    _dense_step on random states: a stance foot that slips past the gate, one in swing,
    one landing (trust ramping), one standing."""
    from quadretarget.runtime._kalman import PARAMS, kalman_step
    from quadretarget.spatial import rot_zyx

    k = load_estimator_settings().kalman
    assert k.rolling_feet and k.slip_gate > 0 and k.trust_time > 0
    params = np.array([getattr(k, name) for name in PARAMS])
    rng = np.random.default_rng(3)
    for trial in range(5):
        M = rng.normal(size=(18, 18))
        P = M @ M.T * 1e-3 + np.eye(18) * 1e-4
        xhat = rng.normal(size=18) * 0.3
        xhat[3:6] *= 0.1  # near the still leg 3's velocity
        since = np.array([0.5, 0.0, 0.004, 0.3])
        stance = np.array([True, False, True, True])
        eul = rng.normal(size=3) * 0.3
        R = rot_zyx(eul)
        omega = rng.normal(size=3) * 0.05
        acc = R.T @ [0.0, 0.0, 9.81] + rng.normal(size=3)
        q, qd = rng.normal(size=12) * 0.5, rng.normal(size=12)
        feet_b = rng.normal(size=(4, 3)) * 0.2
        jac = rng.normal(size=(4, 3, 3)) * 0.2
        qd[0:3] = 0.0
        qd[9:12] = 0.0  # leg 3 still: no slip; leg 0 moves: a slip past the gate
        qd[0] = 30.0
        xd, Pd, sd = _dense_step(xhat, P, since, R, omega, acc, q, qd, feet_b, jac, stance,
                                 0.002, k, 0.02)
        R_out, feet_w = np.empty((3, 3)), np.empty((4, 3))
        x1, P1, s1 = xhat.copy(), P.copy(), since.copy()
        assert kalman_step(x1, P1, s1, eul, omega, acc, q, qd, feet_b, jac, stance, 0.002,
                           9.81, 0.02, True, params, R_out, feet_w)
        np.testing.assert_allclose(R_out, R, atol=1e-15)
        assert sd[0] == 0.0 and sd[3] > 0.0, trial  # the gate fired on leg 0 only
        np.testing.assert_allclose(s1, sd, atol=1e-15)
        np.testing.assert_allclose(x1, xd, atol=1e-12)
        np.testing.assert_allclose(P1, Pd, atol=1e-12)
        np.testing.assert_allclose(feet_w, x1[0:3] + feet_b @ R.T, atol=1e-15)


def test_one_kernel_tick_is_the_readings_kinematics_and_filter_step() -> None:
    """``estimate_step`` against its parts done apart: the readings by the formulas of
    the module docstring in numpy (R^T a, bias + std * noise, yaw wrapped), the legs'
    kinematics (LegKinematics), ``kalman_step`` and ``quat_from_eul``; the noise drawn
    ahead in blocks is the generator's sequence of 33 draws a tick."""
    from quadretarget.control.legkin import LegKinematics
    from quadretarget.runtime._kalman import PARAMS, estimate_step, kalman_step, readings
    from quadretarget.runtime.estimator import Sensors
    from quadretarget.spatial import quat_from_eul, rot_zyx

    robot = get_robot(ROBOT)
    settings = load_estimator_settings()
    sensors = Sensors(settings, 2.0, 3.0, seed=7, dt=0.002)
    rng = np.random.default_rng(7)
    rng.normal(size=9)  # the biases are drawn first, three by three
    expected = rng.standard_normal((2000, 33))
    drawn = np.array([sensors.next_noise() for _ in range(2000)])  # over a block's end
    np.testing.assert_array_equal(drawn, expected)

    kin = LegKinematics(robot)
    params = np.array([getattr(settings.kalman, name) for name in PARAMS])
    gen = np.random.default_rng(4)
    for first in (True, False):
        eul = np.array([3.1, 0.2, -0.1]) + gen.normal(size=3) * 0.05
        R = rot_zyx(eul)
        omega, v, v_prev = gen.normal(size=3), gen.normal(size=3), gen.normal(size=3)
        q = np.asarray(robot.nominal_q, float) + gen.normal(size=12) * 0.1
        qd = gen.normal(size=12)
        noise = gen.standard_normal(33)
        a = np.zeros(3) if first else (v - v_prev) / 0.002
        a[2] += 9.81
        want = np.concatenate([eul, omega, R.T @ a, q, qd]) + sensors.bias + sensors.std * noise
        want[0] = (want[0] + np.pi) % (2 * np.pi) - np.pi
        z = np.empty(33)
        readings(eul, omega, R, v, v_prev, first, q, qd, sensors.bias, sensors.std, noise,
                 0.002, 9.81, z)
        np.testing.assert_allclose(z, want, rtol=0, atol=1e-12)
        assert -np.pi <= z[0] < np.pi and abs(z[0] - want[0]) < 1e-12

        stance = np.array([True, False, True, True])
        M = gen.normal(size=(18, 18))
        P0, x0 = M @ M.T * 1e-3 + np.eye(18) * 1e-4, gen.normal(size=18) * 0.1
        s0 = np.array([0.5, 0.0, 0.004, 0.3])
        feet_b, jac = kin.fk_jac(z[9:21])
        x1, P1, s1, R1, f1 = x0.copy(), P0.copy(), s0.copy(), np.empty((3, 3)), np.empty((4, 3))
        ok1 = kalman_step(x1, P1, s1, z[0:3], z[3:6], z[6:9], z[9:21], z[21:33], feet_b, jac,
                          stance, 0.002, 9.81, 0.015, True, params, R1, f1)
        x2, P2, s2, R2, f2 = x0.copy(), P0.copy(), s0.copy(), np.empty((3, 3)), np.empty((4, 3))
        z2, quat = np.empty(33), np.empty(4)
        ok2 = estimate_step(x2, P2, s2, eul, omega, R, v, v_prev, first, q, qd, sensors.bias,
                            sensors.std, noise, *kin.args, stance, 0.002, 9.81, 0.015, True,
                            params, z2, R2, f2, quat)
        assert ok1 == ok2
        np.testing.assert_array_equal(z2, z)
        for got, ref in ((x2, x1), (P2, P1), (s2, s1), (R2, R1), (f2, f1)):
            np.testing.assert_array_equal(got, ref)
        np.testing.assert_allclose(quat, quat_from_eul(z[0:3]), rtol=0, atol=1e-15)
