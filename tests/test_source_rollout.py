"""Roll-outs of the three shared policies: short runs, the whole run against the oracle,
the record's round trip and the CLI's error cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.errors import QuadretargetError
from quadretarget.source.contacts import classify_gait, debounce
from quadretarget.source.rollout import Rollout, run_rollout, write_rollout_dir

CASES = {  # oracle: (robot, policy, motion, facts' speed m/s, height m, gait)
    "a1_trot02": ("a1", "A1/trot02.zip", "A1/trot.txt", 1.24, 0.311, "trot"),
    "a1_left_turn_01": ("a1", "A1/left_turn_01.zip", "A1/left_turn0.txt", 0.67, 0.306, "pace"),
    "laikago_dog_pace": ("laikago", "Laikago/dog_pace.zip", "Laikago/dog_pace.txt", 1.07, 0.444,
                         "pace"),
    "mc_trot_02": ("mini_cheetah", "MC/trot_02.zip", "MC/trot.txt", 1.33, 0.295, "trot"),
}


def _paths(shared_dir, oracle):
    robot, pol, mot, *_ = CASES[oracle]
    return robot, shared_dir / "data/policies" / pol, shared_dir / "data/motions" / mot


@pytest.mark.parametrize("oracle", sorted(CASES))
def test_short_rollout_follows_oracle(shared_dir, oracle):
    robot, pol, mot = _paths(shared_dir, oracle)
    ro = run_rollout(pol, mot, robot, steps=60, progress=False)
    d = np.load(shared_dir / "data/oracle" / f"{oracle}.npz")
    assert ro.steps == 60 and not ro.fell
    # own float64 network vs the original's float32: the trajectories agree closely
    np.testing.assert_allclose(ro.base_pos, d["base_pos"][:60], atol=1e-5)
    np.testing.assert_allclose(ro.obs, d["obs"][:60], atol=1e-4)
    np.testing.assert_allclose(ro.eul[:, ::-1], d["rpy"][:60], atol=1e-5)
    np.testing.assert_allclose(ro.base_vel, d["lin_vel_world"][:60], atol=1e-4)
    assert ro.sub_contact.shape == (60 * 33, 4)
    # project conventions: canonical joints (A1: hip/knee signs flip), com below the base
    if robot == "a1":
        np.testing.assert_allclose(ro.joint[0], np.tile([0.0, -0.9, 1.8], 4), atol=1e-12)
    assert np.all(ro.com[:, 2] < ro.base_pos[:, 2])
    # joints in the project's leg order FR, FL, HR, HL, motors in the robot's own order
    # (the Mini Cheetah's FL, RL, FR, RR); toes in URDF order like the oracle's
    from quadretarget.robots import get_robot
    from quadretarget.source.env import env_config

    cfg = env_config(robot)
    if robot != "laikago":  # the registry's Laikago URDF is another (z-up) file
        q_legs = get_robot(robot).to_urdf(ro.joint)
        np.testing.assert_allclose(q_legs[:, cfg.motor_index], d["q"][:60], atol=1e-4)
    np.testing.assert_allclose(ro.motor_q, d["q"][:60], atol=1e-4)
    # the oracle's toe positions lag by about a sub-step (up to 4 mm in swing on every
    # robot); a leg out of order would be 0.1 m off
    np.testing.assert_allclose(ro.toe_pos, d["toe_pos"][:60], atol=1e-2)
    np.testing.assert_array_equal(ro.contact[:2], d["contacts"][:2])


@pytest.fixture(scope="module")
def full_runs(shared_dir):
    out = {}
    for oracle in CASES:
        robot, pol, mot = _paths(shared_dir, oracle)
        out[oracle] = run_rollout(pol, mot, robot, steps=600, progress=False)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("oracle", sorted(CASES))
def test_whole_rollout_matches_original(shared_dir, full_runs, oracle):
    ro = full_runs[oracle]
    d = np.load(shared_dir / "data/oracle" / f"{oracle}.npz")
    s = ro.summary()
    _, _, _, speed, height, gait = CASES[oracle]
    assert s["steps"] == 600 and not s["fell"]
    assert abs(s["mean_forward_speed"] - speed) < 0.1 * speed
    assert abs(s["mean_height"] - height) < 0.01
    assert s["gait"] == gait
    # against the oracle arrays, same definitions
    yaw = d["rpy"][:, 2]
    fwd = np.mean(d["lin_vel_world"][:, 0] * np.cos(yaw) + d["lin_vel_world"][:, 1] * np.sin(yaw))
    assert abs(s["mean_forward_speed"] - fwd) < 0.01
    assert abs(s["mean_height"] - d["base_pos"][:, 2].mean()) < 0.002
    assert classify_gait(debounce(d["contacts"]))["gait"] == gait
    np.testing.assert_allclose(s["duty_factor"], debounce(d["contacts"]).mean(axis=0), atol=0.03)


def _whole_body_com_z(shared_dir, d) -> np.ndarray:
    """The oracle's whole-body CoM height [T] (it records only the base): its base pose and
    motor angles put into the Mini Cheetah's PyBullet model, masses from the URDF."""
    from quadretarget.source.env import SourceEnv, env_config
    from quadretarget.source.motion import load_motion

    env = SourceEnv(env_config("mini_cheetah"), load_motion(shared_dir / "data/motions/MC/trot.txt"))
    try:
        env.reset()
        p, c, r = env.p, env.cid, env.robot
        links = list(range(p.getNumJoints(r, physicsClientId=c)))
        m = env.link_masses / env.link_masses.sum()
        out = []
        for pos, rpy, q in zip(d["base_pos"], d["rpy"], d["q"], strict=True):
            p.resetBasePositionAndOrientation(r, pos, p.getQuaternionFromEuler(rpy), physicsClientId=c)
            for jid, a in zip(env.motor_ids, q, strict=True):
                p.resetJointState(r, jid, float(a), 0.0, physicsClientId=c)
            lz = np.array([s[0][2] for s in p.getLinkStates(r, links, computeForwardKinematics=1,
                                                             physicsClientId=c)])
            out.append(m[0] * pos[2] + m[1:] @ lz)
        return np.array(out)
    finally:
        env.close()


@pytest.mark.slow
def test_mini_cheetah_rollout_within_two_percent(shared_dir, full_runs):
    """Issue 11: the MC trot_02 roll-out against the original's: same survival, forward
    speed, base height and whole-body CoM height over the roll-out within 2 %."""
    ro = full_runs["mc_trot_02"]
    d = np.load(shared_dir / "data/oracle/mc_trot_02.npz")
    assert ro.steps == len(d["time"]) and not ro.fell  # the original ran all 600 steps
    assert ro.robot == "mini_cheetah"
    yaw = d["rpy"][:, 2]
    v = d["lin_vel_world"]
    fwd = np.mean(v[:, 0] * np.cos(yaw) + v[:, 1] * np.sin(yaw))
    s = ro.summary()
    assert abs(s["mean_forward_speed"] / fwd - 1.0) < 0.02
    assert abs(s["mean_height"] / d["base_pos"][:, 2].mean() - 1.0) < 0.02
    com_z = _whole_body_com_z(shared_dir, d)
    np.testing.assert_allclose(com_z[:5], ro.com[:5, 2], atol=1e-6)  # same CoM definition
    assert abs(ro.com[:, 2].mean() / com_z.mean() - 1.0) < 0.02
    # the facts: FL has the shortest stance (0.24), the others 0.39-0.44
    duty = np.array(s["duty_factor"])
    assert np.argmin(duty) == 1 and duty[1] < 0.3 and np.all(duty[[0, 2, 3]] > 0.35)


@pytest.mark.slow
def test_rollout_file_round_trip(shared_dir, full_runs, tmp_path):
    ro = full_runs["a1_trot02"]
    npz, js = write_rollout_dir(ro, tmp_path / "r")
    back = Rollout.load_npz(tmp_path / "r")
    np.testing.assert_array_equal(back.com, ro.com)
    np.testing.assert_array_equal(back.sub_contact, ro.sub_contact)
    assert back.robot == "a1" and back.fell is False
    summary = json.loads(js.read_text())
    for key in ("steps", "fell", "mean_forward_speed", "mean_height", "duty_factor", "gait"):
        assert key in summary
    assert len(summary["duty_factor"]) == 4


def test_deterministic(shared_dir):
    robot, pol, mot = _paths(shared_dir, "a1_trot02")
    a = run_rollout(pol, mot, robot, steps=20, progress=False)
    b = run_rollout(pol, mot, robot, steps=20, progress=False)
    np.testing.assert_array_equal(a.base_pos, b.base_pos)
    np.testing.assert_array_equal(a.obs, b.obs)


def test_cli_rollout_and_errors(shared_dir, tmp_path, capsys):
    robot, pol, mot = _paths(shared_dir, "a1_trot02")
    out = tmp_path / "ok"
    rc = main(["rollout", "--policy", str(pol), "--motion", str(mot), "--robot", robot,
               "--steps", "10", "--out", str(out), "--quiet"])
    assert rc == 0 and (out / "rollout.npz").is_file() and (out / "summary.json").is_file()
    # a Laikago clip with the A1 policy
    bad = tmp_path / "bad"
    lk = shared_dir / "data/motions/Laikago/dog_pace.txt"
    rc = main(["rollout", "--policy", str(pol), "--motion", str(lk), "--robot", "a1",
               "--steps", "10", "--out", str(bad), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "does not fit robot 'a1'" in err[-1] and not bad.exists()
    # a corrupt zip
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(pol.read_bytes()[:5000])
    rc = main(["rollout", "--policy", str(corrupt), "--motion", str(mot), "--robot", "a1",
               "--steps", "10", "--out", str(bad), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "policy file" in err[0] and not bad.exists()
    # an A1 clip on the Laikago
    rc = main(["rollout", "--policy", str(shared_dir / "data/policies/Laikago/dog_pace.zip"),
               "--motion", str(mot), "--robot", "laikago", "--out", str(bad), "--quiet"])
    assert rc == 2 and not bad.exists()


def test_cli_rollout_mini_cheetah(shared_dir, tmp_path, capsys):
    _, pol, mot = _paths(shared_dir, "mc_trot_02")
    out = tmp_path / "mc"
    rc = main(["rollout", "--policy", str(pol), "--motion", str(mot), "--robot", "mini_cheetah",
               "--steps", "10", "--out", str(out), "--quiet"])
    assert rc == 0
    ro = Rollout.load_npz(out)
    assert ro.robot == "mini_cheetah" and ro.steps == 10 and not ro.fell
    assert ro.contact[0].all()  # starts settled on its toes
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert first["steps"] == 10


@pytest.mark.slow
def test_mini_cheetah_rollout_makes_a_reference(shared_dir):
    """The reference builder takes a Mini Cheetah roll-out (source robot from the
    registry), for the Mini Cheetah itself and for another target."""
    from quadretarget.reference.from_rollout import from_rollout

    robot, pol, mot = _paths(shared_dir, "mc_trot_02")
    ro = run_rollout(pol, mot, robot, steps=90, progress=False)
    for target in ("mini_cheetah", "a1"):
        ref = from_rollout(ro, target)
        assert ref.robot == target and ref.duration > 90 * ro.dt
        assert np.all(np.isfinite(ref.pos)) and np.all(np.isfinite(ref.vel))
        assert "rollout:mini_cheetah" in ref.source


def test_policy_of_wrong_size_refused(shared_dir):
    from quadretarget.source.policy import MlpPolicy

    robot, _, mot = _paths(shared_dir, "a1_trot02")
    small = MlpPolicy((np.zeros((10, 12)),), (np.zeros(12),), np.full(12, 0.75))
    with pytest.raises(QuadretargetError, match="maps 10 observations to 12 actions"):
        run_rollout(small, mot, robot, steps=5, progress=False)
