"""The simulators' two perturbations, in both back ends: a trunk ``payload`` (kg at the
base's CoM) and the ground ``friction`` coefficient; and ``retarget --payload/--friction``.

- payload P: the model's total mass (read from the engine) is the robot's + P, the base's
  CoM stays where it was, its inertia grows by the payload sphere's; a robot standing under
  joint PD with the nominal robot's gravity torques (it does not know the payload) sinks a
  little more and still stands.
- friction mu: the model's robot-floor coefficient is mu (MuJoCo: the floor's and every
  robot geom's, and the active contacts'; PyBullet: the robot's links x the plane's 1);
  with mu 0.05 feet pushed sideways (abad torques splaying the legs) slide several cm in
  0.5 s, with mu 1 they hold (MuJoCo's soft contacts creep a few mm).
- without either option the model is the preset's, unchanged.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.errors import QuadretargetError
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_jacobian
from quadretarget.sim import make_simulator
from quadretarget.sim.params import sim_params
from quadretarget.sim.physics import payload_inertia

SIMS = ["mujoco", "pybullet"]
PAYLOAD = 2.66  # kg, +30 % of the Mini Cheetah's 8.85 kg
KP, KD = 100.0, 1.0  # joint PD, as in test_sim_stand


def _engine_mass(sim) -> float:
    """Total mass read from the engine's own model, not through the interface."""
    if sim.kind == "mujoco":
        return float(sim.model.body_mass.sum())
    c, rid = sim._client, sim._robot_id
    return float(sum(c.getDynamicsInfo(rid, i)[0] for i in range(-1, c.getNumJoints(rid))))


def _base_dynamics(sim) -> tuple[float, np.ndarray, np.ndarray]:
    """Base mass, principal moments (sorted), CoM in the base frame."""
    if sim.kind == "mujoco":
        b = sim.info.base_body
        m = sim.model
        return float(m.body_mass[b]), np.sort(m.body_inertia[b]), m.body_ipos[b].copy()
    info = sim._client.getDynamicsInfo(sim._robot_id, -1)
    return float(info[0]), np.sort(np.array(info[2])), np.array(info[3])


def _gravity_torque(robot, q0: np.ndarray) -> np.ndarray:
    """Joint torques holding a quarter of the nominal robot's weight at each foot."""
    fz = np.array([0.0, 0.0, robot.total_mass * 9.81 / 4.0])
    return np.concatenate(
        [-foot_jacobian(robot, leg, q0[3 * leg : 3 * leg + 3]).T @ fz for leg in range(4)]
    )


# --------------------------------------------------------------------------- payload


@pytest.mark.parametrize("kind", SIMS)
@pytest.mark.parametrize("name", ["mini_cheetah", "a1"])
def test_payload_adds_mass_at_the_base_com(kind: str, name: str) -> None:
    robot = get_robot(name)
    with make_simulator(kind, robot) as plain, make_simulator(kind, robot, payload=PAYLOAD) as sim:
        assert plain.payload == 0.0 and sim.payload == PAYLOAD
        assert _engine_mass(plain) == pytest.approx(robot.total_mass, abs=1e-9)
        assert _engine_mass(sim) == pytest.approx(robot.total_mass + PAYLOAD, abs=1e-9)
        assert sim.total_mass() == pytest.approx(robot.total_mass + PAYLOAD, abs=1e-9)
        m0, i0, c0 = _base_dynamics(plain)
        m1, i1, c1 = _base_dynamics(sim)
        assert m1 == pytest.approx(m0 + PAYLOAD)
        np.testing.assert_allclose(c1, c0, atol=1e-12)  # at the CoM: it does not move
        np.testing.assert_allclose(i1, i0 + payload_inertia(PAYLOAD), rtol=1e-9, atol=1e-12)
        if kind == "mujoco":  # nothing but the base changed
            others = np.arange(sim.model.nbody) != sim.info.base_body
            np.testing.assert_array_equal(sim.model.body_mass[others],
                                          plain.model.body_mass[others])


@pytest.mark.parametrize("kind", SIMS)
def test_standing_with_payload_sinks_a_little_and_stands(kind: str) -> None:
    robot = get_robot("mini_cheetah")
    q0 = np.asarray(robot.nominal_q, dtype=float)
    ff = _gravity_torque(robot, q0)  # the nominal robot's: the payload is not known
    height = {}
    for payload in (0.0, PAYLOAD):
        with make_simulator(kind, robot, payload=payload) as sim:
            sim.reset(np.array([0.0, 0.0, robot.nominal_height + 0.005]), np.zeros(3), q0)
            for _ in range(500):  # 1 s
                s = sim.state()
                sim.step(ff + KP * (q0 - s.q) - KD * s.qd)
            s = sim.state()
        assert s.foot_contact.all() and not s.body_contact
        assert np.all(np.abs(s.eul[1:]) < 0.03)
        height[payload] = s.base_pos[2]
    sink = height[0.0] - height[PAYLOAD]
    assert 0.5e-3 < sink < 0.03, height


# --------------------------------------------------------------------------- friction


@pytest.mark.parametrize("kind", SIMS)
def test_friction_sets_the_contact_coefficient(kind: str) -> None:
    robot = get_robot("mini_cheetah")
    preset = sim_params(robot).foot_friction
    with make_simulator(kind, robot) as sim:
        assert sim.friction == preset
    with make_simulator(kind, robot, friction=0.37) as sim:
        assert sim.friction == pytest.approx(0.37)
        if kind == "mujoco":
            m = sim.model
            assert m.geom_friction[sim.info.floor_geom, 0] == pytest.approx(0.37)
            np.testing.assert_allclose(m.geom_friction[sim.info.foot_geoms, 0], 0.37)
            # every robot geom, so that a calf or the trunk touching the floor gets it too
            np.testing.assert_allclose(m.geom_friction[:, 0], 0.37)
            q0 = np.asarray(robot.nominal_q, dtype=float)
            sim.reset(np.array([0.0, 0.0, robot.nominal_height]), np.zeros(3), q0)
            sim.step(_gravity_torque(robot, q0))
            floor = [c for c in sim.data.contact[: sim.data.ncon]
                     if sim.info.floor_geom in c.geom]
            assert floor
            for c in floor:  # what MuJoCo's solver uses for the pair
                assert c.friction[0] == pytest.approx(0.37)
                assert c.friction[1] == pytest.approx(0.37)
        else:
            c, rid = sim._client, sim._robot_id
            plane = c.getDynamicsInfo(sim._plane, -1)[1]
            for link in sim._feet:  # PyBullet multiplies the two bodies' coefficients
                assert c.getDynamicsInfo(rid, link)[1] * plane == pytest.approx(0.37)


@pytest.mark.parametrize("kind", SIMS)
def test_low_friction_feet_slide_sideways(kind: str) -> None:
    """Stand 0.3 s, then splay the legs with 3 N m outward abad torques (about 10 N
    sideways at each foot, half the 22 N that mu 1 can hold, 9x what mu 0.05 can) for
    0.5 s: the feet's outward travel."""
    robot = get_robot("mini_cheetah")
    q0 = np.asarray(robot.nominal_q, dtype=float)
    ff = _gravity_torque(robot, q0)
    outward = np.array([-1.0, 1.0, -1.0, 1.0])  # FR, FL, HR, HL: the side of each leg, y
    push = np.zeros(12)
    push[0::3] = 3.0 * outward
    kp = np.full(12, KP)
    kp[0::3] = 30.0  # softer abad PD while pushing
    travel = {}
    for mu in (0.05, 1.0):
        with make_simulator(kind, robot, friction=mu) as sim:
            sim.reset(np.array([0.0, 0.0, robot.nominal_height + 0.005]), np.zeros(3), q0)
            for _ in range(150):
                s = sim.state()
                sim.step(ff + KP * (q0 - s.q) - KD * s.qd)
            y0 = sim.state().foot_pos[:, 1].copy()
            for _ in range(250):
                s = sim.state()
                sim.step(ff + kp * (q0 - s.q) - KD * s.qd + push)
            s = sim.state()
        assert s.foot_contact.all() and not s.body_contact
        travel[mu] = float(np.mean(outward * (s.foot_pos[:, 1] - y0)))
    assert travel[0.05] > 0.015, travel  # slides (about 2.5 cm in both engines)
    assert abs(travel[1.0]) < 0.0075, travel  # holds (MuJoCo creeps about 5 mm)


# --------------------------------------------------------------------------- checks


@pytest.mark.parametrize("kind", SIMS)
@pytest.mark.parametrize(
    "options", [{"payload": -1.0}, {"payload": float("nan")}, {"payload": 100.0},
                {"friction": 0.0}, {"friction": -0.5}, {"friction": float("inf")},
                {"friction": 3.5}],
)
def test_make_simulator_refuses_bad_values(kind: str, options: dict) -> None:
    with pytest.raises(QuadretargetError, match="payload|friction"):
        make_simulator(kind, get_robot("mini_cheetah"), **options)




@pytest.mark.parametrize(
    "argv, word",
    [(["--payload", "-1"], "--payload"), (["--payload", "nan"], "--payload"),
     (["--payload", "30"], "--payload"), (["--friction", "0"], "--friction"),
     (["--friction", "inf"], "--friction"), (["--friction", "4"], "--friction")],
)
def test_retarget_refuses_bad_perturbations(tmp_path, capsys, trot_npz, argv, word) -> None:
    out = tmp_path / "out"
    rc = main(["retarget", "--reference", str(trot_npz), *argv, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith(f"quadretarget: error: {word}") and "\n" not in err, err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary folder left either


@pytest.mark.slow
def test_retarget_records_the_perturbations(tmp_path, capsys, trot_npz) -> None:
    out = tmp_path / "run"
    argv = ["retarget", "--reference", str(trot_npz), "--duration", "0.6", "--latency",
            "0.003", "--payload", "1.5", "--friction", "0.8", "--out", str(out)]
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["payload_kg"] == 1.5 and m["friction"] == 0.8 and m["latency_s"] == 0.003
    assert not m["fell"]
    plain = tmp_path / "plain"
    assert main(["retarget", "--reference", str(trot_npz), "--duration", "0.6",
                 "--out", str(plain)]) == 0
    m = json.loads((plain / "metrics.json").read_text())
    assert m["payload_kg"] is None and m["friction"] is None
    capsys.readouterr()
