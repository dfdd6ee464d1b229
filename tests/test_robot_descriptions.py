"""Robots from a user's own URDF: description files, the Go2 built in, robots not in the
package (renamed, heavier and lighter, knees bending forward, mesh collisions behind
``package://`` paths), bad files, and the size rules of the one preset."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import robot_variants as rv
from quadretarget.cli import main
from quadretarget.control.settings import load_control_settings
from quadretarget.errors import QuadretargetError
from quadretarget.mpc.settings import load_mpc_settings
from quadretarget.robots import get_robot, kinematics, robot_names
from quadretarget.robots.registry import ROBOTS_ENV
from quadretarget.robots.size import leg_length


def test_go2_is_built_in():
    r = get_robot("go2")
    assert "go2" in robot_names()
    assert r.total_mass == pytest.approx(15.019, abs=1e-9)  # the URDF's links
    assert r.foot_links == ("FR_foot", "FL_foot", "RR_foot", "RL_foot")
    assert r.mjcf_path is not None and r.mjcf_path.name == "go2.xml" and r.mjcf_path.is_file()
    assert np.allclose(r.torque_limits[:3], [23.7, 23.7, 35.55])
    # derived standing pose: feet level and under the hips, at 0.70 of the leg
    feet = kinematics.foot_positions(r, r.nominal_q)
    assert np.ptp(feet[:, 2]) < 1e-9
    assert np.allclose(feet[:, 0], r.hip_positions[:, 0], atol=1e-9)
    assert any("nominal_q derived" in n for n in r.notes)
    # the foot sphere's centre, 2 mm behind the foot link's origin as the URDF has it
    assert np.allclose(r.legs[0].foot, [-0.002, 0.0, -0.213])


def test_a_copy_by_path_and_by_folder(tmp_path, monkeypatch):
    desc = rv.write_robot(tmp_path / "robots", "mygo2")
    r = get_robot(str(desc))
    go2 = get_robot("go2")
    assert r.name == "mygo2" and r.spec == str(desc.resolve())
    assert r.total_mass == go2.total_mass
    assert np.array_equal(r.nominal_q, go2.nominal_q)
    assert get_robot(r.spec) is r  # what the robot says reloads it
    monkeypatch.setenv(ROBOTS_ENV, str(tmp_path / "robots"))
    get_robot.cache_clear()
    try:
        assert "mygo2" in robot_names()
        assert get_robot("mygo2").total_mass == go2.total_mass
    finally:
        get_robot.cache_clear()


def test_a_folder_robot_cannot_take_a_built_in_name(tmp_path, monkeypatch):
    rv.write_robot(tmp_path, "go2")
    monkeypatch.setenv(ROBOTS_ENV, str(tmp_path))
    with pytest.raises(QuadretargetError, match="name of a built-in robot"):
        robot_names()


def test_feet_in_any_order_give_the_same_legs(tmp_path):
    desc = rv.write_robot(tmp_path, "shuffled", description=(
        "urdf: urdf/shuffled.urdf\nfoot_links: [RL_foot, FR_foot, RR_foot, FL_foot]\n"))
    assert get_robot(str(desc)).foot_links == get_robot("go2").foot_links


def test_a_scaled_robot_scales_its_numbers(tmp_path):
    heavy = get_robot(str(rv.write_robot(tmp_path, "go2x15", rv.scaled(1.5))))
    go2 = get_robot("go2")
    assert heavy.total_mass == pytest.approx(go2.total_mass * 1.5**3, rel=1e-6)
    assert 45 < heavy.total_mass < 55
    assert leg_length(heavy) == pytest.approx(1.5 * leg_length(go2), rel=1e-6)
    assert np.allclose(heavy.torque_limits, go2.torque_limits * 1.5**4, rtol=1e-6)
    assert np.allclose(heavy.nominal_q, go2.nominal_q, atol=1e-6)  # the same shape


def test_knees_that_bend_forward_are_read_from_the_limits(tmp_path):
    r = get_robot(str(rv.write_robot(tmp_path, "go2x", rv.hind_knees_forward())))
    knees = r.nominal_q[2::3]
    assert np.all(knees[:2] > 0.5) and np.all(knees[2:] < -0.5)  # front back, hind forward
    feet = kinematics.foot_positions(r, r.nominal_q)
    assert np.allclose(feet[:, 0], r.hip_positions[:, 0], atol=1e-9)
    # the size rules' poses keep each knee's bend: the stand-up's crouch, the MPC's swing
    start = np.asarray(load_control_settings().sized(r).stand.start_q).reshape(4, 3)
    swing = np.asarray(load_mpc_settings().sized(r).q_default).reshape(4, 3)
    for pose in (start, swing):
        assert np.all(pose[:2, 2] > 0) and np.all(pose[2:, 2] < 0)
        assert np.all(pose >= r.joint_lower.reshape(4, 3) - 1e-12)
        assert np.all(pose <= r.joint_upper.reshape(4, 3) + 1e-12)


@pytest.mark.parametrize("kind", ["mujoco", "pybullet"])
def test_mesh_collisions_behind_package_paths_load(tmp_path, kind):
    from quadretarget.sim import make_simulator

    ws = tmp_path / "ws"
    desc = rv.write_robot(ws / "go2_pkg", "go2mesh", rv.with_mesh_collisions(ws))
    r = get_robot(str(desc))
    sim = make_simulator(kind, r)
    try:
        assert sim.total_mass() == pytest.approx(r.total_mass, rel=1e-9)
    finally:
        sim.close()


def test_links_without_inertial_are_massless_in_pybullet():
    """The Go2's eight lower-calf links have no <inertial>: PyBullet would weigh them 1 kg."""
    from quadretarget.sim import make_simulator

    sim = make_simulator("pybullet", get_robot("go2"))
    try:
        assert sim.total_mass() == pytest.approx(15.019, abs=1e-9)
    finally:
        sim.close()


def _desc(tmp_path, name, tree=None, text=None):
    return rv.write_robot(tmp_path, name, tree, text)


BAD = {
    "urdf missing": lambda p: _desc(p, "r", text="urdf: nothere.urdf\nfoot_links: [a, b, c, d]\n"),
    "three feet": lambda p: _desc(p, "r", text="urdf: urdf/r.urdf\nfoot_links: [FR_foot, FL_foot,"
                                  " RR_foot]\n"),
    "foot not in URDF": lambda p: _desc(p, "r", text="urdf: urdf/r.urdf\nfoot_links: [FR_foot,"
                                        " FL_foot, RR_foot, RL_toe]\n"),
    "leg with 2 joints": lambda p: _desc(p, "r", rv.edited(rv.fix_joint("FL_calf_joint"))),
    "NaN mass": lambda p: _desc(p, "r", rv.edited(rv.set_mass("FL_thigh", "nan"))),
    "negative mass": lambda p: _desc(p, "r", rv.edited(rv.set_mass("base", "-1"))),
    "pose outside limits": lambda p: _desc(p, "r", text="urdf: urdf/r.urdf\nfoot_links: [FR_foot,"
                                           " FL_foot, RR_foot, RL_foot]\n"
                                           "nominal_q: {canonical: [0.0, -0.8, -1.6]}\n"),
    "unknown key": lambda p: _desc(p, "r", text="urdf: urdf/r.urdf\nfoot_links: [FR_foot, FL_foot,"
                                   " RR_foot, RL_foot]\nfeet: 4\n"),
    "torque limits of 2": lambda p: _desc(p, "r", text="urdf: urdf/r.urdf\nfoot_links: [FR_foot,"
                                          " FL_foot, RR_foot, RL_foot]\ntorque_limits: [1, 2]\n"),
    "not YAML": lambda p: _desc(p, "r", text="urdf: [unclosed\n"),
}
MESSAGES = {
    "urdf missing": "urdf file not found", "three feet": "foot_links needs 4",
    "foot not in URDF": "no foot link 'RL_toe'", "leg with 2 joints": "2 movable joints",
    "NaN mass": "has mass 'nan'", "negative mass": "has mass '-1'",
    "pose outside limits": "outside its limits", "unknown key": "unknown key",
    "torque limits of 2": "torque_limits needs 3", "not YAML": "not valid YAML",
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_robot_file_is_one_line_and_writes_nothing(tmp_path, capsys, case):
    desc = BAD[case](tmp_path)
    out = tmp_path / "out"
    assert main(["robots", "check", str(desc), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and MESSAGES[case] in err[0], err
    assert not out.exists()
    assert main(["robots", str(desc)]) == 2  # every command that loads it says the same
    assert MESSAGES[case] in capsys.readouterr().err


def test_the_size_rules_are_the_identity_on_the_reference_robot():
    mc = get_robot("mini_cheetah")
    control, mpc = load_control_settings(), load_mpc_settings()
    sized = control.sized(mc)
    # only the pose is tiled over the legs; the mass ratio 8.852 / 8.9 is as before
    assert sized.stand.start_q == tuple(np.tile(control.stand.start_q, 4))
    scale = mc.total_mass / control.size.mass
    assert sized.stand.kp == tuple(k * scale for k in control.stand.kp)
    assert mpc.sized(mc).q_default == tuple(np.tile(mpc.q_default, 4))
    assert dataclasses.replace(mpc.sized(mc), q_default=mpc.q_default) == mpc


def test_the_size_rules_scale_by_mass_and_leg():
    go2, mc = get_robot("go2"), get_robot("mini_cheetah")
    control = load_control_settings()
    m = go2.total_mass / control.size.mass
    length = leg_length(go2) / leg_length(mc)
    sized = control.sized(go2)
    for path, rule in control.size.rules.items():
        if rule == "pose":
            continue
        obj, new = control, sized
        for part in path.split("."):
            obj, new = getattr(obj, part), getattr(new, part)
        factor = m ** rule[0] * length ** rule[1]
        assert np.allclose(np.asarray(new, float), np.asarray(obj, float) * factor), path


def test_a_rule_naming_no_setting_is_an_error():
    from quadretarget.robots.size import SizeRules, sized

    control = load_control_settings()
    bad = SizeRules(robot="mini_cheetah", rules={"swing.stiffness": [1, 0]})
    with pytest.raises(QuadretargetError, match="no setting 'stiffness'"):
        sized(control, bad, get_robot("go2"))
    with pytest.raises(ValueError, match="mass exponent"):
        SizeRules(robot="mini_cheetah", rules={"swing.kp": [1]})


@pytest.mark.slow
def test_robots_check_on_a_copy_outside_the_package(tmp_path, capsys):
    desc = rv.write_robot(tmp_path / "elsewhere", "my_go2")
    out = tmp_path / "check"
    assert main(["robots", "check", str(desc), "--latency", "0.003", "--out", str(out),
                 "--json", "--quiet"]) == 0
    rows = json.loads(capsys.readouterr().out)
    summary = json.loads((out / "summary.json").read_text())
    assert rows == summary and rows[0]["robot"] == "my_go2"
    for sim in ("mujoco", "pybullet"):
        trot = rows[0]["trot"][sim]
        assert not trot["fell"] and trot["rms"]["vx"] < 0.1
        assert (out / "my_go2" / sim / "metrics.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["heavy", "knees forward", "mesh"])
def test_robots_not_in_the_package_trot(tmp_path, variant):
    from quadretarget.core.metrics import Metrics
    from quadretarget.reference.gait import make_gait
    from quadretarget.runtime.experiment import run

    if variant == "mesh":
        desc = rv.write_robot(tmp_path / "ws" / "pkg", "go2mesh", rv.with_mesh_collisions(tmp_path / "ws"))
    else:
        tree = {"heavy": rv.scaled(1.5),
                "knees forward": rv.hind_knees_forward()}[variant]
        desc = rv.write_robot(tmp_path, "variant", tree)
    robot = get_robot(str(desc))
    ref = make_gait(robot, "trot", speed=0.5, duration=4.0)
    m = Metrics.from_log(run(robot, ref, load_control_settings(), latency=0.003))
    assert not m.fell, m.fall_reason
    assert m.rms.vx < 0.1 and m.rms.roll < 0.06 and m.rms.pitch < 0.06  # the fidelity bars


GO2_GAITS = {  # the built-in gaits the Go2 holds for 10 s with the one preset
    "trot 0.5": dict(gait="trot", speed=0.5), "trot 1.0": dict(gait="trot", speed=1.0),
    "trot 1.5": dict(gait="trot", speed=1.5), "backwards 0.5": dict(gait="trot", speed=-0.5),
    "sideways 0.3": dict(gait="trot", speed=0.0, lateral_speed=0.3),
    "pace 0.5": dict(gait="pace", speed=0.5), "bound 1.0": dict(gait="bound", speed=1.0),
    "turn +1": dict(gait="turn", speed=0.5, yaw_rate=1.0),
    "turn -1": dict(gait="turn", speed=0.5, yaw_rate=-1.0),
    "spin 2": dict(gait="turn", speed=0.0, yaw_rate=2.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(GO2_GAITS))
def test_go2_holds_the_built_in_gaits(name):
    from quadretarget.core.metrics import Metrics
    from quadretarget.reference.gait import make_gait
    from quadretarget.runtime.experiment import run

    robot = get_robot("go2")
    ref = make_gait(robot, duration=10.0, **GO2_GAITS[name])
    m = Metrics.from_log(run(robot, ref, load_control_settings(), latency=0.003))
    assert not m.fell, m.fall_reason
    assert m.survived_s == pytest.approx(10.0, abs=0.02)
    assert m.rms.vx < 0.1 and m.rms.roll < 0.06 and m.rms.pitch < 0.12
