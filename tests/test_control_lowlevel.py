"""Low level in both simulators: stand-up by joint PD, stance by J^T of given forces; swing
windows from a schedule; the model/data split; the fall detector."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.control.fall import detect_fall
from quadretarget.control.lowlevel import LowLevelController, LowLevelModel, swing_intervals
from quadretarget.control.settings import load_control_settings
from quadretarget.core import state as hkd_state
from quadretarget.reference import ContactSchedule
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.runtime.measure import com_state, start_pose, state_from_sim
from quadretarget.sim import make_simulator


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


class _ForcePlan:
    """One-entry plan on ``schedule`` whose stance forces the test sets each tick."""

    def __init__(self, schedule):
        self.schedule = schedule
        self.forces = np.zeros((1, 4, 3))
        self.footholds = np.zeros((4, 3))

    def at(self, t):
        return 0


def _balance_forces(robot, body, state, z_des):
    """World GRFs (4,3) by least-squares wrench distribution: PD on CoM height and attitude."""
    com, vel = com_state(body, state)
    m = robot.total_mass
    force = m * np.array([-20 * vel[0], -20 * vel[1], 9.81 + 100 * (z_des - com[2]) - 10 * vel[2]])
    torque = state.R @ (np.array([-60 * state.eul[2], -60 * state.eul[1], 0.0]) - 5 * state.omega)
    A = np.zeros((6, 12))
    for leg in range(4):
        A[:3, 3 * leg : 3 * leg + 3] = np.eye(3)
        A[3:, 3 * leg : 3 * leg + 3] = _skew(state.foot_pos[leg] - com)
    return np.linalg.lstsq(A, np.r_[force, torque], rcond=None)[0].reshape(4, 3)


@pytest.mark.parametrize("kind", ["mujoco", "pybullet"])
def test_stand_up_then_stance_forces_hold_the_robot(kind):
    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    stand_all = ContactSchedule(np.ones((1, 4), bool), np.array([0.0]), np.array([10.0]))
    low = LowLevelController(robot, settings)
    q0 = np.tile(settings.stand.start_q, 4)
    ref = make_gait(robot, "trot", duration=1.0)
    base, eul = start_pose(robot, ref, q0)
    sim = make_simulator(kind, robot, control_dt=settings.control_dt)
    try:
        sim.reset(base, eul, q0)
        n_stand = round((settings.stand.duration + settings.stand.hold) / settings.control_dt)
        for k in range(n_stand):
            state = sim.state()
            assert detect_fall(state, robot.nominal_height, settings.fall, False) is None
            sim.step(low.stand_torque(k * settings.control_dt, state, q0))
        state = sim.state()
        assert np.allclose(state.q, robot.nominal_q, atol=0.1)  # PD sag under load
        assert abs(state.base_pos[2] - robot.nominal_height) < 0.015
        assert state.foot_contact.all()
        plan, z_des = _ForcePlan(stand_all), 0.25
        for k in range(500):
            state = sim.state()
            plan.forces[0] = _balance_forces(robot, low.body, state, z_des)
            tau = low.track_torque(k * settings.control_dt, state, plan, np.ones(4, bool))
            assert np.all(np.isfinite(tau))
            sim.step(tau)
        state = sim.state()
        com, vel = com_state(low.body, state)
        assert abs(com[2] - z_des) < 0.015
        assert np.all(np.abs(state.eul[1:]) < 0.03) and np.linalg.norm(vel) < 0.05
        assert detect_fall(state, robot.nominal_height, settings.fall) is None
        x = state_from_sim(low.body, state, np.array([True, False, True, False]))
        assert np.allclose(x[hkd_state.leg(0)], state.foot_pos[0])  # stance: the foot
        assert np.allclose(x[hkd_state.leg(1)], state.q.reshape(4, 3)[1])  # swing: the joints
    finally:
        sim.close()


def test_swing_intervals_of_a_trot():
    robot = get_robot("mini_cheetah")
    ref = make_gait(robot, "trot", duration=2.0)
    iv = swing_intervals(ref.schedule)
    for leg in range(4):
        assert len(iv[leg]) > 0
        for t0, t1 in iv[leg]:
            mid = 0.5 * (t0 + t1)
            assert not ref.contact_at(mid)[leg]
            assert ref.contact_at(t0 - 1e-6)[leg] or t0 == 0.0
    # a leg in stance for two phases in a row: one window spans merged swing phases only
    sched = ContactSchedule(
        np.array([[1, 1, 1, 1], [0, 1, 1, 1], [0, 1, 1, 0], [1, 1, 1, 1]], bool),
        np.array([0.0, 0.1, 0.2, 0.3]), np.array([0.1, 0.2, 0.3, 0.4]),
    )
    iv = swing_intervals(sched)
    assert np.allclose(iv[0], [[0.1, 0.3]]) and np.allclose(iv[3], [[0.2, 0.3]])
    assert iv[1].shape == (0, 2)


def test_fall_detector():
    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    sim = make_simulator("mujoco", robot, control_dt=settings.control_dt)
    try:
        sim.reset(np.array([0, 0, robot.nominal_height]), np.zeros(3), robot.nominal_q)
        ok = sim.state()
    finally:
        sim.close()
    f = settings.fall
    assert detect_fall(ok, robot.nominal_height, f) is None
    tilted = dataclasses.replace(ok, eul=np.array([0.0, 0.0, np.radians(41)]))
    assert "roll" in detect_fall(tilted, robot.nominal_height, f)
    pitched = dataclasses.replace(ok, eul=np.array([0.0, np.radians(-45), 0.0]))
    assert "pitch" in detect_fall(pitched, robot.nominal_height, f)
    low = dataclasses.replace(ok, base_pos=np.array([0, 0, 0.4 * robot.nominal_height]))
    assert "height" in detect_fall(low, robot.nominal_height, f)
    assert detect_fall(low, robot.nominal_height, f, check_height=False) is None
    touching = dataclasses.replace(ok, body_contact=True)
    assert "body" in detect_fall(touching, robot.nominal_height, f)
    no_body = dataclasses.replace(f, body_contact=False)
    assert detect_fall(touching, robot.nominal_height, no_body) is None


class _SwingPlan:
    """One-entry plan with given footholds and the static vertical split as forces."""

    def __init__(self, robot, footholds, schedule):
        self.schedule = schedule
        self.forces = np.zeros((1, 4, 3))
        self.forces[0, :, 2] = robot.total_mass * 9.81 / 4
        self.footholds = np.asarray(footholds, dtype=float)

    def at(self, t):
        return 0


def _trot_inputs(robot, n):
    """A standing state, a trot reference, a plan with footholds 5 cm ahead, tick times."""
    sim = make_simulator("mujoco", robot, control_dt=0.002)
    try:
        sim.reset(np.array([0, 0, robot.nominal_height]), np.zeros(3), robot.nominal_q)
        state = sim.state()
    finally:
        sim.close()
    ref = make_gait(robot, "trot", duration=1.0)
    plan = _SwingPlan(robot, state.foot_pos + np.array([0.05, 0.0, 0.0]), ref.schedule)
    times = [0.45 + k * 0.002 for k in range(n)]  # stand, then a swing of each diagonal
    return state, ref, plan, times


def test_one_model_serves_independent_runs():
    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    state, ref, plan, times = _trot_inputs(robot, 150)
    model = LowLevelModel(robot, settings)
    a, b = model.create_data(), model.create_data()
    kp = model.swing_kp.copy()
    # interleaved: run a one tick ahead of b, on the same model
    ta, tb = [], []
    for k, t in enumerate(times):
        ta.append(model.track_torque(a, t, state, plan, ref.contact_at(t)))
        if k:
            tp = times[k - 1]
            tb.append(model.track_torque(b, tp, state, plan, ref.contact_at(tp)))
    # a wrapper of its own (own model and data) gives the same torques, bit for bit
    alone = LowLevelController(robot, settings)
    tc = [alone.track_torque(t, state, plan, ref.contact_at(t)) for t in times]
    assert all(np.array_equal(x, y) for x, y in zip(ta, tc))
    assert all(np.array_equal(x, y) for x, y in zip(tb, tc[:-1]))
    # the run swung legs (some torque differs from stance), its state is in the data only
    swung = ~np.asarray(ref.contact_at(times[-1]), dtype=bool)
    assert swung.any() and np.all(np.isfinite(a.t1[swung]))
    assert np.all(np.isfinite(a.last_swing_target[swung]))
    assert np.allclose(a.last_swing_target[swung, :2], plan.footholds[swung, :2])
    assert np.array_equal(model.swing_kp, kp)
    fresh = model.create_data()
    assert np.all(np.isneginf(fresh.t1)) and np.all(np.isnan(fresh.last_swing_target))


def test_the_model_is_immutable():
    robot = get_robot("mini_cheetah")
    names = ("nominal_q", "joint_friction", "joint_damping")
    before = [getattr(robot, n).flags.writeable for n in names]
    model = LowLevelModel(robot, load_control_settings())
    # the model froze copies: the robot's own arrays keep their flags
    assert [getattr(robot, n).flags.writeable for n in names] == before
    with pytest.raises(AttributeError, match="immutable"):
        model.swing_kp = np.zeros(3)
    with pytest.raises(AttributeError, match="immutable"):
        del model.settings
    for name in ("stand_kp", "stand_kd", "swing_kp", "swing_kd", "stance_kd", "friction",
                 "viscous", "nominal_q"):
        with pytest.raises(ValueError):
            getattr(model, name)[0] = 1.0
    # gains are the preset's, scaled by the size rules (model.settings holds the scaled ones)
    s = model.settings
    a, b = load_control_settings().size.rules["stance.kd"]
    preset = np.array(load_control_settings().stance.kd)
    assert np.allclose(s.stance.kd, preset * (robot.total_mass / s.size.mass) ** a)
    assert np.array_equal(model.stance_kd, np.array(s.stance.kd))
    assert model.n_average == max(1, round(s.swing.foothold_window / s.control_dt))


def test_swing_feedforward_kernel_is_the_mass_block_through_the_jacobian():
    """tau += M J^-1 R^T a (numpy's solve, to 1e-12); a singular J adds nothing."""
    from quadretarget.control.lowlevel import _feedforward
    from quadretarget.spatial import rot_zyx

    rng = np.random.default_rng(5)
    for _ in range(20):
        R = rot_zyx(rng.uniform(-1, 1, 3))
        J, M, a = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=3)
        tau = np.zeros(3)
        _feedforward(R, J, M, a, tau)
        assert np.allclose(tau, M @ np.linalg.solve(J, R.T @ a), rtol=0, atol=1e-12)
    tau = np.ones(3)
    _feedforward(np.eye(3), np.zeros((3, 3)), np.eye(3), np.ones(3), tau)
    assert np.array_equal(tau, np.ones(3))


def test_the_capture_offset_moves_every_swing_target():
    """The runner's capture-point offset (data.capture_offset, world m) moves the swing
    targets horizontally by itself, never their height; zero: the MPC's footholds."""
    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    state, ref, plan, times = _trot_inputs(robot, 150)
    model = LowLevelModel(robot, settings)
    plain, moved = model.create_data(), model.create_data()
    moved.capture_offset[:] = (0.03, -0.02, 0.5)
    for t in times:
        model.track_torque(plain, t, state, plan, ref.contact_at(t))
        model.track_torque(moved, t, state, plan, ref.contact_at(t))
    swung = ~np.asarray(ref.contact_at(times[-1]), dtype=bool)
    d = moved.last_swing_target[swung] - plain.last_swing_target[swung]
    np.testing.assert_allclose(d, np.tile([0.03, -0.02, 0.0], (int(swung.sum()), 1)), atol=1e-12)


def test_the_capture_offset_is_the_velocity_error_s_capture_point():
    """gain x e sqrt(z_ref / g), e = v - v_ref less the dead band, horizontal, its length
    clipped to capture_max."""
    from types import SimpleNamespace

    from quadretarget.core.state import POS_0, VEL_0
    from quadretarget.runtime.loop import Runner

    settings = load_control_settings()
    sw = settings.swing
    off = np.zeros(3)
    gain = 1.0  # the preset has it off (capture_gain 0): the rule itself
    fake = SimpleNamespace(settings=settings, _capture_gain=gain,
                           low=SimpleNamespace(data=SimpleNamespace(capture_offset=off)))
    ref_x = np.zeros(24)
    ref_x[POS_0 + 2] = 0.25
    ref_x[VEL_0] = 0.5
    e = np.array([0.3, -0.4])  # 0.5 m/s off the reference
    Runner._capture(fake, ref_x, np.array([0.5 + e[0], e[1], 0.3]))
    k = gain * np.sqrt(0.25 / 9.81) * (0.5 - sw.capture_deadband) / 0.5
    np.testing.assert_allclose(off, [k * e[0], k * e[1], 0.0], atol=1e-12)
    Runner._capture(fake, ref_x, np.array([0.6, 0.1, 0.0]))  # within the dead band: none
    np.testing.assert_array_equal(off, 0.0)
    Runner._capture(fake, ref_x, np.array([5.5, 0.0, 0.0]))  # a big push: clipped
    np.testing.assert_allclose(off, [sw.capture_max, 0.0, 0.0], atol=1e-12)


def test_the_swing_rises_on_rough_ground_only():
    """Stance feet at one height (flat ground): no extra swing height; feet standing
    centimetres above and below each other: extra height, within rough_max."""
    import math
    from types import SimpleNamespace

    from quadretarget.runtime.loop import ROUGH_TICKS, Runner

    settings = load_control_settings()
    sw = settings.swing

    def strides(heights):
        off = np.zeros(3)
        fake = SimpleNamespace(settings=settings, _rough_gain=sw.rough_gain,
                               _stance_ticks=[0] * 4, _stance_z=[math.nan] * 4, _rough=0.0,
                               low=SimpleNamespace(data=SimpleNamespace(capture_offset=off)))
        for k, z in enumerate(heights):  # trot pairs, ROUGH_TICKS + 5 ticks each
            pair = np.array([1, 0, 0, 1] if k % 2 == 0 else [0, 1, 1, 0], dtype=bool)
            feet = np.zeros((4, 3))
            feet[:, 2] = z
            for _ in range(ROUGH_TICKS + 5):
                Runner._rough_ground(fake, SimpleNamespace(foot_pos=feet), pair)
        return off[2]

    assert strides([0.02] * 12) == 0.0
    rng = np.random.default_rng(0)
    rough = strides(0.02 + 0.03 * rng.standard_normal(12))
    assert 0.0 < rough <= sw.rough_max


def test_a_leg_that_does_not_land_is_held_at_the_plan_s_joints():
    """A swing window longer than LONG_SWING (a leg held up for good): its target is the
    foot of the plan's joints for it (FK, world), not a curve from where it lifted off;
    the other legs' swings are as before."""
    from quadretarget.control.lowlevel import LONG_SWING
    from quadretarget.core.reference import Reference
    from quadretarget.core.schedule import ContactSchedule

    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    state, _ref, plan, times = _trot_inputs(robot, 60)
    ref = make_gait(robot, "trot", duration=3.0)
    contact = ref.contact.copy()
    k0 = int(round(0.45 / ref.dt))
    contact[k0:, 2] = False  # HR lifts at 0.45 s and never lands
    hop = Reference(robot=ref.robot, time=ref.time, eul=ref.eul, pos=ref.pos, omega=ref.omega,
                    vel=ref.vel, joint=ref.joint, foot_rel=ref.foot_rel, contact=contact,
                    schedule=ContactSchedule.from_samples(ref.time, contact), source="hop")
    assert ref.time[-1] - 0.45 > LONG_SWING
    plan.schedule = hop.schedule
    q_up = np.array([0.0, -1.2, 2.4])  # the leg tucked
    plan.states = np.zeros((1, 24))
    plan.states[0, 12 + 6 : 12 + 9] = q_up
    model = LowLevelModel(robot, settings)
    data = model.create_data()
    for t in times:
        model.track_torque(data, t, state, plan, hop.contact_at(t))
    assert data.held[2] and not data.held[[0, 1, 3]].any()
    q12 = state.q.copy()
    q12[6:9] = q_up
    fk, _ = model.kin.fk_jac(q12)
    np.testing.assert_allclose(data.last_swing_target[2], state.base_pos + state.R @ fk[2], atol=1e-12)


def test_the_feedforward_3x3_solve_is_numpys():
    from quadretarget.control.lowlevel import _solve3

    rng = np.random.default_rng(3)
    x = np.empty(3)
    for _ in range(200):
        A = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        b = rng.normal(size=3)
        assert _solve3(A, b, x)
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)
    assert not _solve3(np.ones((3, 3)), np.ones(3), x)  # singular
    bad = np.eye(3)
    bad[1, 2] = np.nan
    assert not _solve3(bad, np.ones(3), x) and not _solve3(np.eye(3), np.array([1, np.inf, 0]), x)
