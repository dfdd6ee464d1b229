"""Command policies: the policy description (both formats, bad input), the command
schedules, and the MuJoCo PD roll-out (observation layouts, joint orders, action scales,
history), on the Go2's own MJCF from ../shared."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from policy_files import random_mlp, write_onnx, write_torchscript
from quadretarget.errors import QuadretargetError
from quadretarget.eval.catalogue import packaged_data_dir
from quadretarget.source.command_schedule import DEMO_SCHEDULE, parse_commands
from quadretarget.source.policy_config import load_policy_config, policy_config_from_dict

GO2_POLICY = "data/policies/Go2/motion.pt"
GO2_DEPLOY = "data/policies/Go2/deploy_mujoco_go2.yaml"
GO2_SCENE = "data/robots/go2/mjcf/scene.xml"
PACKAGED = packaged_data_dir() / "policies/Go2/go2.yaml"

TYPE_ORDER = [0, 3, 6, 9, 1, 4, 7, 10, 2, 5, 8, 11]  # Isaac Lab: all hips, thighs, calves


def _project_cfg(**over) -> dict:
    """A small valid description in the project's format (a dict, before YAML)."""
    cfg = {
        "robot": "go2", "default_pose": [0.0] * 12, "sim_dt": 0.002, "decimation": 10,
        "action": {"scale": 0.25}, "pd": {"kp": 20.0, "kd": 0.5},
        "observation": {"terms": ["ang_vel", "gravity_vec", "commands", "dof_pos", "dof_vel",
                                  "actions"]},
    }
    cfg.update(over)
    return cfg


# --------------------------------------------------------------------------- descriptions


def test_packaged_go2_is_the_shared_original(shared_dir):
    data = packaged_data_dir() / "policies/Go2"
    assert (data / "motion.pt").read_bytes() == (shared_dir / GO2_POLICY).read_bytes()
    assert (data / "LICENSE").read_text() == (shared_dir / "data/policies/Go2/LICENSE").read_text()
    assert "BSD 3-Clause" in (packaged_data_dir() / "NOTICE.md").read_text()
    assert "a1a6e8d" in (data / "README.md").read_text()


def test_packaged_description_is_the_deploy_yaml(shared_dir):
    mine = load_policy_config(PACKAGED)
    theirs = load_policy_config(shared_dir / GO2_DEPLOY, robot="go2")
    assert theirs.robot == mine.robot == "go2"
    assert theirs.joint_names is None and mine.joint_names is not None  # deploy: actuator order
    assert (mine.obs_dim, mine.policy_dt) == (theirs.obs_dim, theirs.policy_dt) == (48, 0.02)
    for key in ("default_pose", "action_scale", "kp", "kd"):
        np.testing.assert_array_equal(getattr(mine, key), getattr(theirs, key), err_msg=key)
    assert mine.term_names() == theirs.term_names()
    for a, b in zip(mine.terms, theirs.terms):
        np.testing.assert_array_equal(a.scale, b.scale)


def test_description_options():
    cfg = policy_config_from_dict(_project_cfg(
        action={"scale": [0.125, 0.25, 0.25] * 4, "clip": 100.0},
        observation={"terms": [{"name": "base_ang_vel", "scale": 0.25}, "projected_gravity",
                               {"name": "velocity_commands", "scale": [2, 2, 0.25]},
                               "joint_pos", "joint_vel", "last_action"],
                     "history": 3, "history_order": "term", "clip": 100},
        commands={"yaw": "heading", "heading_gain": 1.0}))
    assert cfg.term_names() == ["ang_vel", "gravity_vec", "commands", "dof_pos", "dof_vel", "actions"]
    assert cfg.frame_size == 45 and cfg.obs_dim == 135
    assert cfg.action_scale[0] == 0.125 and cfg.action_clip == 100.0
    assert cfg.yaw_command == "heading" and cfg.history_order == "term"


@pytest.mark.parametrize("change,words", [
    ({"observation": {"terms": ["ang_vel", "height_scan"]}}, "unknown observation term 'height_scan'"),
    ({"observation": {"terms": [{"name": "ang_vel", "scale": float("nan")}]}}, "must be a finite number"),
    ({"action": {"scale": [0.25] * 5}}, "needs 1 or 12 numbers"),
    ({"pd": {"kp": -1.0, "kd": 0.5}}, "kp must be a finite number >= 0"),
    ({"joint_names": ["a"] * 12}, "repeats a name"),
    ({"joint_names": ["a", "b"]}, "joint_names has 2 names"),
    ({"decimation": 2.5}, "decimation must be an integer"),
    ({"sim_dt": 0.0}, "sim_dt must be a finite number > 0"),
    ({"gains": 1}, "unknown key"),
    ({"observation": {"terms": ["ang_vel"], "history_order": "newest"}}, "history_order must be one of"),
])
def test_bad_descriptions_are_one_line_errors(change, words):
    with pytest.raises(QuadretargetError, match=words) as err:
        policy_config_from_dict(_project_cfg(**change))
    assert "\n" not in str(err.value)


def test_bad_deploy_yaml(tmp_path, shared_dir):
    text = (shared_dir / GO2_DEPLOY).read_text()
    for old, new, words in [("num_obs: 48", "num_obs: 47", "num_obs is 47"),
                            ("dof_vel_scale: 0.05", "dof_vel_scale: .nan",
                             "scale of dof_vel must be a finite number"),
                            ("num_actions: 12", "num_actions: 12\nextra_key: 1", "unknown key")]:
        p = tmp_path / "deploy.yaml"
        p.write_text(text.replace(old, new))
        with pytest.raises(QuadretargetError, match=words):
            load_policy_config(p, robot="go2")


# --------------------------------------------------------------------------- schedules


def test_command_specs(tmp_path):
    c = parse_commands("0.5,0,0.2")
    assert c.duration == 8.0 and np.allclose(c.at(3.0), [0.5, 0, 0.2])
    assert parse_commands("1,0,0", duration=3).duration == 3.0
    demo = parse_commands(None)
    assert demo is DEMO_SCHEDULE or demo.segments == DEMO_SCHEDULE.segments
    assert demo.duration == pytest.approx(18.0)
    np.testing.assert_allclose(demo.at(np.array([0.5, 3.0, 7.0, 11.0, 15.0, 17.5])),
                               [[0, 0, 0], [0.5, 0, 0], [1.0, 0, 0], [0.5, 0, 1.0], [0, 0.3, 0],
                                [0, 0, 0]])
    p = tmp_path / "s.yaml"
    p.write_text("segments:\n  - {duration: 1}\n  - {duration: 2, vx: 1.0, ramp: 1.0}\n")
    s = parse_commands(p)
    np.testing.assert_allclose(s.at(np.array([0.5, 1.5, 2.0, 2.9])[:, None].ravel())[:, 0],
                               [0, 0.5, 1.0, 1.0])
    assert parse_commands(p, duration=5).duration == 5.0  # the last command held
    np.testing.assert_allclose(parse_commands(p, duration=5).at(4.5), [1.0, 0, 0])


@pytest.mark.parametrize("text,words", [
    ("- {duration: -1, vx: 0.5}", "duration must be positive"),
    ("- {duration: 1, vx: .nan}", "non-finite speed"),
    ("- {duration: 1, vy: .inf}", "non-finite speed"),
    ("- {duration: 1, ramp: 2}", "ramp 2 s must be within"),
    ("- {duration: 1, speed: 2}", "unknown key"),
    ("[]", "list of segments"),
])
def test_bad_schedules(tmp_path, text, words):
    p = tmp_path / "bad.yaml"
    p.write_text(text + "\n")
    with pytest.raises(QuadretargetError, match=words):
        parse_commands(p)


def test_bad_constant_commands():
    with pytest.raises(QuadretargetError, match="non-finite speed"):
        parse_commands("nan,0,0")
    with pytest.raises(QuadretargetError, match="neither vx,vy,wz"):
        parse_commands("fast")


# --------------------------------------------------------------------------- the roll-out


def _go2(shared_dir: Path):
    from quadretarget.source.command_body import body_from_mjcf
    from quadretarget.source.torchscript import load_torchscript

    cfg = load_policy_config(shared_dir / GO2_DEPLOY)
    body = body_from_mjcf(shared_dir / GO2_SCENE, cfg.sim_dt)
    return load_torchscript(shared_dir / GO2_POLICY), cfg, body


@pytest.mark.slow
def test_go2_tracks_constant_commands_and_holds_the_schedule(shared_dir):
    """8 s roll-outs, the second half averaged (heading frame, the base's CoM)."""
    from quadretarget.source.command_rollout import run_commands

    policy, cfg, body = _go2(shared_dir)
    got = {}
    for spec in ("0.5,0,0", "1.0,0,0", "0,0,1.0", "0,0.3,0"):
        run = run_commands(policy, cfg, body, parse_commands(spec))
        assert not run.fell, spec
        got[spec] = run.tracking(4.0, 8.0)
    assert got["0.5,0,0"]["vx"] == pytest.approx(0.5, rel=0.05)
    assert got["1.0,0,0"]["vx"] == pytest.approx(1.0, rel=0.05)
    assert got["0,0.3,0"]["vy"] == pytest.approx(0.3, rel=0.15)
    # turning in place falls short of the 10 % bar: 0.763 rad/s here (0.88 over 10-20 s)
    assert 0.7 < got["0,0,1.0"]["wz"] < 1.1
    demo = run_commands(policy, cfg, body, parse_commands("demo"))
    assert not demo.fell and demo.time[-1] == pytest.approx(17.98)
    assert demo.tracking(6.5, 9.0)["vx"] == pytest.approx(1.0, rel=0.05)


def _go2_layers(shared_dir: Path) -> list[tuple]:
    from test_source_policy_files import _go2_tensors

    t = _go2_tensors(shared_dir / GO2_POLICY)
    layers: list[tuple] = []
    for i in range(4):
        layers.append(("Linear", t[2 * i].copy(), t[2 * i + 1].copy()))
        if i < 3:
            layers.append(("ELU", {"alpha": 1.0}))
    return layers


def _write_cfg(path: Path, **over) -> Path:
    import yaml

    base = yaml.safe_load(PACKAGED.read_text())
    base.update(over)
    path.write_text(yaml.safe_dump(base))
    return path


def _equivalent_run(shared_dir, tmp_path, layers, cfg_over, seconds=2.0):
    """The Go2 policy's run and the run of an equivalent policy (another layout)."""
    from quadretarget.source.command_body import body_from_mjcf
    from quadretarget.source.command_rollout import run_commands
    from quadretarget.source.torchscript import load_torchscript

    policy, cfg, body = _go2(shared_dir)
    sched = parse_commands("0.6,0,0.3", duration=seconds)
    ref = run_commands(policy, cfg, body, sched)
    cfg2 = load_policy_config(_write_cfg(tmp_path / "cfg.yaml", **cfg_over))
    body2 = body_from_mjcf(shared_dir / GO2_SCENE, cfg2.sim_dt, cfg2.joint_names)
    pol2 = load_torchscript(write_torchscript(tmp_path / "p.pt", layers))
    return ref, run_commands(pol2, cfg2, body2, sched), cfg2


@pytest.mark.slow
def test_isaac_lab_joint_order_and_per_joint_action_scales(shared_dir, tmp_path):
    """The Go2 policy re-laid for joints by type (all hips, thighs, calves) with per-joint
    action scales (hips 0.125): the same network in another layout walks the same."""
    layers = _go2_layers(shared_dir)
    perm = np.array(TYPE_ORDER)  # new joint i is old joint perm[i]
    scale = np.array([0.125 if i < 4 else 0.25 for i in range(12)])  # new order
    w0, w3, b3 = layers[0][1], layers[6][1], layers[6][2]
    cols = np.arange(48)
    for start in (12, 24, 36):  # dof_pos, dof_vel, actions in the input
        cols[start:start + 12] = start + perm
    w0 = w0[:, cols].copy()
    w0[:, 36:48] *= (scale / 0.25)[None, :]  # the new last action is 0.25/scale x the old
    layers[0] = ("Linear", w0, layers[0][2])
    layers[6] = ("Linear", (w3[perm] * (0.25 / scale)[:, None]).astype(np.float32),
                 (b3[perm] * (0.25 / scale)).astype(np.float32))
    pkg = load_policy_config(PACKAGED)
    names = [pkg.joint_names[i] for i in perm]
    ref, run, _ = _equivalent_run(shared_dir, tmp_path, layers, {
        "joint_names": names, "default_pose": pkg.default_pose[perm].tolist(),
        "action": {"scale": scale.tolist(), "clip": None}})
    np.testing.assert_allclose(run.q, ref.q[:, perm], atol=1e-6)
    np.testing.assert_allclose(run.base_pos, ref.base_pos, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("order", ["time", "term"])
def test_history_stacking(shared_dir, tmp_path, order):
    """Three frames of history by time or by term, the network reading only the newest:
    the same run as the Go2 policy's own."""
    layers = _go2_layers(shared_dir)
    w0 = layers[0][1]
    sizes = [3, 3, 3, 3, 12, 12, 12]
    wide = np.zeros((w0.shape[0], 144), np.float32)
    if order == "time":
        wide[:, 96:] = w0  # frames oldest first: the newest is the last 48
    else:
        start_old, start_new = 0, 0
        for n in sizes:  # each term: its 3 frames, oldest first
            wide[:, start_new + 2 * n:start_new + 3 * n] = w0[:, start_old:start_old + n]
            start_old += n
            start_new += 3 * n
    layers[0] = ("Linear", wide, layers[0][2])
    obs = load_policy_config(PACKAGED)
    terms = [{"name": t.name, "scale": t.scale.tolist()} for t in obs.terms]
    ref, run, cfg = _equivalent_run(shared_dir, tmp_path, layers, {"observation": {
        "terms": terms, "history": 3, "history_order": order}})
    assert cfg.obs_dim == 144
    np.testing.assert_allclose(run.q, ref.q, atol=1e-6)
    # the oldest frame trails the newest by two policy steps
    if order == "time":
        np.testing.assert_array_equal(run.obs[10, :48], run.obs[8, 96:])


def test_observation_without_linear_velocity(shared_dir, tmp_path):
    """A synthetic policy (random weights) of 45 observations, no lin_vel: each term where
    the description puts it; its ONNX twin runs the same."""
    from quadretarget.source.command_body import body_from_mjcf
    from quadretarget.source.command_rollout import run_commands
    from quadretarget.source.onnx_policy import load_onnx
    from quadretarget.source.torchscript import load_torchscript

    layers = random_mlp(np.random.default_rng(0), [45, 32, 12], ("Tanh", {}))
    for spec in layers:  # small actions: it stands
        if spec[0] == "Linear" and spec[1].shape[0] == 12:
            spec[1][:] *= 0.01
            spec[2][:] = 0
    pkg = load_policy_config(PACKAGED)
    cfg_path = _write_cfg(tmp_path / "nolin.yaml", observation={"terms": [
        {"name": "ang_vel", "scale": 0.25}, {"name": "gravity_vec"},
        {"name": "commands", "scale": [2.0, 2.0, 0.25]}, {"name": "dof_pos"},
        {"name": "dof_vel", "scale": 0.05}, {"name": "actions"}], "clip": 100.0})
    cfg = load_policy_config(cfg_path)
    body = body_from_mjcf(shared_dir / GO2_SCENE, cfg.sim_dt, pkg.joint_names)
    sched = parse_commands("0.4,0.1,0.2", duration=0.6)
    run = run_commands(load_torchscript(write_torchscript(tmp_path / "p.pt", layers)), cfg, body, sched)
    np.testing.assert_allclose(run.obs[:, 0:3], 0.25 * run.base_omega)
    grav = np.einsum("tji,j->ti", run.base_rot, [0.0, 0.0, -1.0])
    np.testing.assert_allclose(run.obs[:, 3:6], grav)
    np.testing.assert_allclose(run.obs[:, 6:9], run.command * [2.0, 2.0, 0.25])
    np.testing.assert_allclose(run.obs[:, 9:21], run.q - pkg.default_pose)
    np.testing.assert_allclose(run.obs[:, 21:33], 0.05 * run.qd)
    np.testing.assert_allclose(run.obs[1:, 33:45], run.action[:-1])
    assert not run.fell
    twin = run_commands(load_onnx(write_onnx(tmp_path / "p.onnx", layers)), cfg, body, sched)
    np.testing.assert_allclose(twin.q, run.q, atol=1e-4)


def test_observation_size_must_match_the_first_layer(shared_dir, tmp_path):
    from quadretarget.source.command_rollout import run_commands
    from quadretarget.source.torchscript import load_torchscript

    _, cfg, body = _go2(shared_dir)
    small = load_torchscript(write_torchscript(tmp_path / "p.pt", random_mlp(
        np.random.default_rng(1), [45, 8, 12])))
    with pytest.raises(QuadretargetError, match="takes observations of size 45, but .* describes 48"):
        run_commands(small, cfg, body, parse_commands("0,0,0", duration=1))


def test_joint_names_not_in_the_model(shared_dir):
    from quadretarget.source.command_body import body_from_mjcf

    names = tuple(load_policy_config(PACKAGED).joint_names[:11]) + ("FL_knee_joint",)
    with pytest.raises(QuadretargetError, match="FL_knee_joint not in scene.xml"):
        body_from_mjcf(shared_dir / GO2_SCENE, 0.002, names)


def test_schedule_yaml_text_example(tmp_path):
    p = tmp_path / "walk.yaml"
    p.write_text(textwrap.dedent("""\
        - {duration: 1.0}
        - {duration: 3.0, vx: 0.8, ramp: 0.5}
        - {duration: 2.0, wz: -0.5}
    """))
    s = parse_commands(p)
    assert s.duration == 6.0 and s.spec == str(p)


# --------------------------------------------------------------------------- the command line


def _mc_policy(tmp_path: Path, layers=None, **over) -> tuple[Path, Path]:
    """A synthetic command policy for the Mini Cheetah (its URDF's model): a small random
    MLP of 45 observations that stands, and its description."""
    import yaml

    from quadretarget.robots import get_robot

    mc = get_robot("mini_cheetah")
    if layers is None:
        layers = random_mlp(np.random.default_rng(0), [45, 32, 12], ("Tanh", {}))
        layers[-1][1][:] *= 0.01
        layers[-1][2][:] = 0
    cfg = {"robot": "mini_cheetah", "default_pose": mc.to_urdf(mc.nominal_q).round(4).tolist(),
           "sim_dt": 0.002, "decimation": 10, "action": {"scale": 0.25},
           "pd": {"kp": 30.0, "kd": 1.0},
           "observation": {"terms": ["ang_vel", "gravity_vec",
                                     {"name": "commands", "scale": [2.0, 2.0, 0.25]}, "dof_pos",
                                     "dof_vel", "actions"]}}
    cfg.update(over)
    (tmp_path / "mc.yaml").write_text(yaml.safe_dump(cfg))
    return write_torchscript(tmp_path / "p.pt", layers), tmp_path / "mc.yaml"


def _exit2(capsys, argv: list[str], words: str, out: Path) -> None:
    from quadretarget.cli import main

    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err.startswith("quadretarget: error:") and "\n" not in err, err
    assert words in err, err
    assert not out.exists()


def test_command_rollout_of_a_synthetic_policy(tmp_path, capsys):
    import json

    from quadretarget.cli import main
    from quadretarget.core.rollout import Rollout

    pol, cfg = _mc_policy(tmp_path)
    out = tmp_path / "ro"
    assert main(["rollout", "--policy", str(pol), "--policy-config", str(cfg), "--commands",
                 "0.3,0,0", "--duration", "1", "--out", str(out), "--quiet"]) == 0
    ro = Rollout.load_npz(out)
    assert ro.robot == "mini_cheetah" and ro.steps == 50 and ro.dt == pytest.approx(0.02)
    assert ro.commands is not None and np.allclose(ro.commands, [0.3, 0, 0])
    assert ro.sub_contact.shape == (500, 4) and not ro.fell
    summary = json.loads((out / "summary.json").read_text())
    assert summary["command_tracking"]["segments"][0]["command"] == [0.3, 0.0, 0.0]
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["steps"] == 50
    # the same network as ONNX: the same roll-out to float32 rounding
    layers = random_mlp(np.random.default_rng(0), [45, 32, 12], ("Tanh", {}))
    layers[-1][1][:] *= 0.01
    layers[-1][2][:] = 0
    onnx_path = write_onnx(tmp_path / "p.onnx", layers)
    assert main(["rollout", "--policy", str(onnx_path), "--policy-config", str(cfg), "--commands",
                 "0.3,0,0", "--duration", "1", "--out", str(tmp_path / "ro2"), "--quiet"]) == 0
    np.testing.assert_allclose(Rollout.load_npz(tmp_path / "ro2").joint, ro.joint, atol=1e-5)


def _conv_layers():
    layers = random_mlp(np.random.default_rng(2), [45, 16, 12])
    layers.insert(1, ("Conv1d", {"weight": np.ones((4, 2, 3), np.float32)}))
    return layers


@pytest.mark.parametrize("case,words", [
    ("conv", "layer 1 is a Conv1d"),
    ("lstm", "is a LSTM"),
    ("obs size", "takes observations of size 48, but"),
    ("unknown term", "unknown observation term 'foot_contacts'"),
    ("nan scale", "must be a finite number, got nan"),
    ("joint names", "FL_knee not in robot 'mini_cheetah'"),
    ("truncated", "not a zip archive"),
    ("negative duration", "duration must be positive"),
    ("non-finite speed", "non-finite speed"),
    ("motion and config", "--motion"),
])
def test_command_rollout_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, case, words):
    from quadretarget.robots import get_robot

    over: dict = {}
    layers = None
    commands = "0.3,0,0"
    extra: list[str] = []
    if case == "conv":
        layers = _conv_layers()
    elif case == "lstm":
        layers = random_mlp(np.random.default_rng(2), [45, 16, 12])
        layers.insert(2, ("LSTM", {"weight_ih_l0": np.ones((64, 16), np.float32)}))
    elif case == "obs size":
        layers = random_mlp(np.random.default_rng(2), [48, 16, 12])
    elif case == "unknown term":
        over = {"observation": {"terms": ["ang_vel", "foot_contacts"]}}
    elif case == "nan scale":
        over = {"observation": {"terms": [{"name": "ang_vel", "scale": float("nan")}, "gravity_vec",
                                          "commands", "dof_pos", "dof_vel", "actions"]}}
    elif case == "joint names":
        names = list(get_robot("mini_cheetah").joint_names)
        names[5] = "FL_knee"
        over = {"joint_names": names}
    elif case in ("negative duration", "non-finite speed"):
        seg = "{duration: -2, vx: 0.5}" if case == "negative duration" else "{duration: 2, vx: .inf}"
        (tmp_path / "s.yaml").write_text(f"- {seg}\n")
        commands = str(tmp_path / "s.yaml")
    elif case == "motion and config":
        (tmp_path / "clip.txt").write_text("{}")
        extra = ["--motion", str(tmp_path / "clip.txt")]
    pol, cfg = _mc_policy(tmp_path, layers, **over)
    if case == "truncated":
        data = pol.read_bytes()
        pol.write_bytes(data[: len(data) // 3])
    out = tmp_path / "out"
    _exit2(capsys, ["rollout", "--policy", str(pol), "--policy-config", str(cfg), "--commands",
                    commands, "--out", str(out), *extra], words, out)


# --------------------------------------------------------------------------- reproduce, matrix


def test_go2_walk_is_a_command_case(tmp_path):
    import yaml

    from quadretarget.eval.catalogue import data_file, load_catalogue, load_inputs

    cat = load_catalogue()
    case = cat.case("go2_walk")
    assert case.is_command and case.source == "go2" and case.motion is None
    # the description is found in the packaged data where --data lacks it
    assert data_file(tmp_path, case.policy_config) == PACKAGED
    inputs = load_inputs(cat, packaged_data_dir(), ["go2_walk"])["go2_walk"]
    assert inputs.command is not None and inputs.motion_label == "commands demo"
    assert inputs.command.schedule.duration == pytest.approx(18.0)
    raw = yaml.safe_load((Path(__file__).parents[1] / "src/quadretarget/presets/reproduce_cases.yaml"
                          ).read_text())
    bad = dict(raw)
    bad["cases"] = {"both": {**raw["cases"]["go2_walk"], "motion": "motions/A1/trot.txt"}}
    (tmp_path / "cat.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(QuadretargetError, match="give motion .* or policy_config"):
        load_catalogue(tmp_path / "cat.yaml")


@pytest.mark.slow
def test_reproduce_go2_walk_and_its_direct_transfer(shared_dir, tmp_path):
    import json

    from quadretarget.eval.reproduce import reproduce

    entries = reproduce(tmp_path / "rep", data=shared_dir / "data", duration=2.0,
                        cases=["go2_walk"], quiet=True, latency=0.003)
    e = entries["go2_walk"]
    assert e["duration_s"] > 2.0 and not e["fell"]
    assert "directly on the mini_cheetah" in e["direct_transfer"]
    folder = tmp_path / "rep/go2_walk"
    for name in ("metrics.json", "log.npz", "reference.npz", "snapshots.png", "baseline.json"):
        assert (folder / name).is_file(), name
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["case"] == "go2_walk" and metrics["motion"] == "commands demo"
    assert "- direct transfer:" in (tmp_path / "rep/report.md").read_text()


@pytest.mark.slow
def test_matrix_takes_the_go2_policy_as_a_source(shared_dir, tmp_path):
    from quadretarget.eval.matrix import matrix

    doc = matrix(tmp_path / "mx", sources=["go2_walk"], targets=["a1"], duration=2.0,
                 latency=0.003, data=shared_dir / "data", quiet=True)
    (pair,) = doc["pairs"]
    assert pair["source_robot"] == "go2" and pair["target"] == "a1"
    assert pair["baseline_survived_s"] is not None  # the direct transfer ran
    assert (tmp_path / "mx/go2_walk-a1/baseline.json").is_file()


def test_packaged_go2_rollout_is_a_reference_source(tmp_path, capsys):
    """The packaged Go2 policy on the packaged Go2 (its own MJCF): what `reference`,
    `retarget --reference` and a sweep's reference axis read."""
    from quadretarget.cli import main
    from quadretarget.reference import load_reference

    d = packaged_data_dir() / "policies/Go2"
    out = tmp_path / "go2"
    assert main(["rollout", "--policy", str(d / "motion.pt"), "--policy-config", str(d / "go2.yaml"),
                 "--commands", "0.5,0,0", "--duration", "3", "--out", str(out), "--quiet"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert '"fell": false' in line
    ref = load_reference(out, "a1")
    assert ref.robot == "a1" and "rollout:go2" in ref.source and ref.duration > 2.0
    assert main(["reference", "--rollout", str(out), "--target", "mini_cheetah", "--out",
                 str(tmp_path / "ref.npz")]) == 0


def test_heading_commands(tmp_path):
    """``yaw: heading``: the schedule's yaw rate moves a heading target; the policy sees
    clip(gain * wrap(target - yaw), +-max_yaw_rate) as its third command."""
    from quadretarget.robots import get_robot
    from quadretarget.source.command_body import body_for_robot
    from quadretarget.source.command_rollout import run_commands
    from quadretarget.source.torchscript import load_torchscript

    pol, cfg_path = _mc_policy(tmp_path, commands={"yaw": "heading", "heading_gain": 2.0,
                                                   "max_yaw_rate": 0.5})
    cfg = load_policy_config(cfg_path)
    body = body_for_robot(get_robot("mini_cheetah"), cfg.sim_dt, cfg.joint_names)
    run = run_commands(load_torchscript(pol), cfg, body, parse_commands("0,0,0.8", duration=1.0))
    target = np.concatenate([[0.0], np.cumsum(0.8 * cfg.policy_dt * np.ones(run.steps - 1))])
    yaw = np.arctan2(run.base_rot[:, 1, 0], run.base_rot[:, 0, 0])
    want = np.clip(2.0 * ((target - yaw + np.pi) % (2 * np.pi) - np.pi), -0.5, 0.5)
    np.testing.assert_allclose(run.obs_command[:, 2], want, atol=1e-12)
    np.testing.assert_allclose(run.obs[:, 8], 0.25 * want, atol=1e-12)  # commands' third, x0.25
    assert np.all(run.command[:, 2] == 0.8)
