"""The perturbations of issue 13 (core.perturb.Perturbations) beyond payload and friction:
checked on construction (one-line errors), and acting where they should.

- pushes: the simulator's base velocity changes by dv at once; in a closed loop the push
  comes at its reference time, towards its direction in the heading then;
- motor strength: the applied torque is that share of the commanded one;
- joint damping: the engine's joint damping grows by it;
- an off-centre payload: the model's total mass and CoM move as a point mass there would;
- terrain: a height field of the requested RMS height over its rough part, flat at the
  origin, seeded;
- sensor noise: seeded, and the true-state loop reads the truth itself without it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.core.perturb import Perturbations, Push, perturbations_from_dict
from quadretarget.errors import QuadretargetError
from quadretarget.robots import get_robot
from quadretarget.sim import make_simulator
from quadretarget.sim.terrain import make_terrain, terrain_settings

ROBOT = "mini_cheetah"


def _stand(sim) -> None:
    sim.reset(np.array([0.0, 0.0, 0.35]), np.zeros(3), np.tile([0.0, -0.8, 1.6], 4))


@pytest.mark.parametrize("data, word", [
    ({"motor_strength": 0.0}, "motor_strength"),
    ({"latency": -0.01}, "latency"),
    ({"terrain_rms": float("nan")}, "terrain_rms"),
    ({"push": {"time": 1.0}}, "push"),
    ({"push": {"time": 1.0, "dv": 9.0}}, "push dv"),
    ({"payload_offset": [0.1, 0.0]}, "payload_offset"),
    ({"noise_seed": -1}, "noise_seed"),
    ({"bogus": 1.0}, "unknown perturbation"),
    ({"friction": 0.0}, "friction"),
])
def test_bad_perturbations_are_one_line_errors(data, word) -> None:
    with pytest.raises(QuadretargetError, match=word) as err:
        perturbations_from_dict(data)
    assert "\n" not in str(err.value)


def test_defaults_are_no_perturbation() -> None:
    p = perturbations_from_dict({})
    assert p == Perturbations() and p.label() == "none" and not p.in_simulator
    q = perturbations_from_dict({"push": {"time": 1, "dv": 0.5, "direction": 90}})
    assert q.pushes == (Push(1.0, 0.5, 90.0),) and q.label() == "pushes=0.5m/s@90deg,t=1"


def test_a_push_at_a_stride_phase_comes_after_the_next_touchdown() -> None:
    """``phase`` times a push within the stride after ``time``: from the first stepping
    leg's next touchdown, in shares of the time to its touchdown after that."""
    from quadretarget.core.perturb import stride_after
    from quadretarget.reference.gait import make_gait

    ref = make_gait(get_robot(ROBOT), "trot", speed=0.5, duration=4.0)
    first, second = stride_after(ref.schedule, 3.0)
    c, start = ref.schedule.contacts, ref.schedule.start
    downs = start[1:][c[1:, 0] & ~c[:-1, 0]]  # FR's touchdowns
    later = downs[downs >= 3.0]
    assert (first, second) == (later[0], later[1])
    assert abs((second - first) - 2 * 0.176) < 0.012  # the trot's stride, two half periods
    times = [Push(3.0, 0.5, 90.0, phase=ph).at(ref.schedule) for ph in (0.0, 0.25, 0.5, 0.75)]
    np.testing.assert_allclose(np.diff(times), 0.25 * (second - first))
    assert times[0] == first and Push(3.0, 0.5).at(ref.schedule) == 3.0
    assert Push(3.0, 0.5, phase=0.5).at(None) == 3.0  # no schedule: at its time
    stand = make_gait(get_robot(ROBOT), "trot", duration=1.0, stand_time=0.5)
    assert stride_after(stand.schedule, 0.9) is None
    q = perturbations_from_dict({"push": {"time": 3, "dv": 0.5, "direction": 90, "phase": 0.25}})
    assert q.pushes[0].phase == 0.25 and q.label() == "pushes=0.5m/s@90deg,t=3,phase=0.25"
    for bad in (1.0, -0.1, "x"):
        with pytest.raises(QuadretargetError, match="phase"):
            perturbations_from_dict({"push": {"time": 3, "dv": 0.5, "phase": bad}})


@pytest.mark.parametrize("kind", ["mujoco", "pybullet"])
def test_push_motor_strength_and_damping_in_the_simulator(kind) -> None:
    robot = get_robot(ROBOT)
    p = Perturbations(motor_strength=0.8, joint_damping=0.2)
    with make_simulator(kind, robot, perturbations=p) as sim:
        _stand(sim)
        v0 = sim.state().base_vel
        sim.push(np.array([0.7, -0.2, 0.0]))
        np.testing.assert_allclose(sim.state().base_vel - v0, [0.7, -0.2, 0.0], atol=1e-9)
        tau = np.full(12, 1.0)
        sim.step(tau)
        np.testing.assert_allclose(sim.state().tau, 0.8 * tau)
        assert sim.extra_damping == pytest.approx(0.2)
        if kind == "mujoco":
            np.testing.assert_allclose(sim.model.dof_damping[sim.info.dof_adr],
                                       np.asarray(robot.joint_damping) + 0.2)
    # in the air, the same torques spin the damped joints slower
    speeds = []
    for extra in (0.0, 0.5):
        with make_simulator(kind, robot, perturbations=Perturbations(joint_damping=extra)) as sim:
            sim.reset(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.tile([0.0, -0.8, 1.6], 4))
            for _ in range(20):
                sim.step(np.tile([0.5, 0.5, 0.5], 4))
            speeds.append(np.abs(sim.state().qd).mean())
    assert speeds[1] < 0.9 * speeds[0]


def test_payload_offset_moves_the_centre_of_mass() -> None:
    import mujoco

    robot = get_robot(ROBOT)
    off = (0.1, -0.05, 0.02)
    with make_simulator("mujoco", robot, payload=2.0) as a, make_simulator(
            "mujoco", robot, perturbations=Perturbations(payload_kg=2.0, payload_offset=off)) as b:
        for s in (a, b):
            _stand(s)
            mujoco.mj_forward(s.model, s.data)
        assert b.total_mass() == pytest.approx(a.total_mass())
        root = a.info.base_body
        # subtree CoM of the base (world): moves by m_p / M x the offset (base axes = world)
        shift = b.data.subtree_com[root] - a.data.subtree_com[root]
        np.testing.assert_allclose(shift, 2.0 / b.total_mass() * np.array(off), atol=1e-9)
    with pytest.raises(QuadretargetError, match="mujoco"):
        make_simulator("pybullet", robot, perturbations=Perturbations(payload_kg=1.0,
                                                                       payload_offset=off))


def test_terrain_has_its_rms_flat_centre_and_seed() -> None:
    s = terrain_settings()
    t = make_terrain(0.01, seed=3)
    n = t.heights.shape[0]
    axis = np.linspace(-s.half_size, s.half_size, n)
    r = np.hypot(axis[None, :], axis[:, None])
    rough = r >= s.flat_radius + s.blend
    assert np.sqrt(np.mean(t.heights[rough] ** 2)) == pytest.approx(0.01, rel=1e-3)
    assert np.all(t.heights[r <= s.flat_radius] == 0.0)
    assert np.array_equal(make_terrain(0.01, seed=3).heights, t.heights)
    assert not np.array_equal(make_terrain(0.01, seed=4).heights, t.heights)
    robot = get_robot(ROBOT)
    with make_simulator("mujoco", robot, perturbations=Perturbations(terrain_rms=0.01)) as sim:
        assert sim.model.nhfield == 1
        import mujoco

        _stand(sim)
        # a ray straight down hits the field at its own height, 3 m from the origin
        x, y = 3.0, 1.0
        geomid = np.zeros(1, dtype=np.int32)
        d = mujoco.mj_ray(sim.model, sim.data, np.array([x, y, 1.0]), np.array([0, 0, -1.0]),
                          None, 1, -1, geomid)
        assert 1.0 - d == pytest.approx(make_terrain(0.01, 0).height_at(x, y), abs=2e-3)
        assert abs(make_terrain(0.01, 0).height_at(x, y)) > 1e-4


def test_sensor_noise_is_seeded_and_absent_by_default() -> None:
    from quadretarget.runtime.estimator import Sensing

    robot = get_robot(ROBOT)
    with make_simulator("mujoco", robot) as sim:
        _stand(sim)
        st = sim.state()
        stance = np.ones(4, bool)
        assert Sensing(robot, "true", 0.002).read(st, stance) is st
        p = Perturbations(imu_noise=1.0, encoder_noise=1.0, noise_seed=5)
        a = Sensing(robot, "true", 0.002, p).read(st, stance)
        b = Sensing(robot, "true", 0.002, p).read(st, stance)
        c = Sensing(robot, "true", 0.002, dataclasses.replace(p, noise_seed=6)).read(st, stance)
        assert np.array_equal(a.q, b.q) and not np.array_equal(a.q, c.q)
        assert 0 < np.abs(a.q - st.q).max() < 0.01
        np.testing.assert_array_equal(a.base_pos, st.base_pos)  # truth where no sensor is


@pytest.mark.slow
def test_a_push_in_the_closed_loop_comes_at_its_time(trot_npz) -> None:
    from quadretarget.control.settings import load_control_settings
    from quadretarget.reference import load_reference
    from quadretarget.runtime.experiment import run

    robot = get_robot(ROBOT)
    ref = load_reference(trot_npz, robot)
    settings = load_control_settings()
    base = run(robot, ref, settings, duration=1.0, latency=0.003)
    p = Perturbations(pushes=(Push(time=0.5, dv=0.6, direction=90.0),))
    log = run(robot, ref, settings, duration=1.0, latency=0.003, perturbations=p)
    k = int(round(0.5 / settings.control_dt))
    np.testing.assert_allclose(log.com_vel[:k], base.com_vel[:k], atol=1e-12)
    # the lateral (left, yaw ~ 0) velocity jumps by about dv at the push
    jump = log.com_vel[k + 1, 1] - base.com_vel[k + 1, 1]
    assert 0.4 < jump < 0.8
    assert not log.fell


def test_retarget_refuses_bad_perturbation_flags(tmp_path, capsys, trot_npz) -> None:
    for argv, word in ((["--push", "1.0"], "--push"), (["--motor-strength", "0"], "motor_strength"),
                       (["--terrain-rms", "0.01", "--sim", "pybullet"], "mujoco"),
                       (["--payload-offset", "1,2"], "--payload-offset")):
        out = tmp_path / "o"
        rc = main(["retarget", "--reference", str(trot_npz), *argv, "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and word in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()


@pytest.mark.slow
def test_a_pushed_run_with_flights_recovers_on_support(shared_dir) -> None:
    """The authors' A1 trot (66 ms flights between its pairs) pushed 0.5 m/s left in mid
    stance: with the recovery on the MPC switches to the reference without flights for a
    while and the run holds; with it off, it falls in the next flight."""
    import dataclasses

    from quadretarget.control.settings import load_control_settings
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.reference import load_reference
    from quadretarget.runtime.loop import Runner

    robot = get_robot(ROBOT)
    ref = load_reference(shared_dir / "data/references/hkd_csv/trot_a1", robot)
    p = Perturbations(pushes=(Push(time=3.0, dv=0.5, direction=90.0, phase=0.25),))
    settings = load_control_settings()
    out = {}
    for on in (True, False):
        s = dataclasses.replace(settings, recovery=dataclasses.replace(settings.recovery, enabled=on))
        sim = make_simulator("mujoco", robot, control_dt=s.control_dt, perturbations=p)
        try:
            runner = Runner(robot, ref, sim, HKDMPC(robot, ref, load_mpc_settings(s.mpc_preset)),
                            s, latency=0.003, perturbations=p)
            log = runner.run(4.5)
        finally:
            sim.close()
        out[on] = (log.fell, runner.recoveries)
    assert out[True][0] is False and out[True][1] >= 1
    assert out[False] == (True, 0)
