"""``quadretarget reproduce``: bad input, the report machinery, a shortened full run."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.errors import QuadretargetError
from quadretarget.eval import reproduce as rp
from quadretarget.eval.catalogue import default_data_dir, load_catalogue
from quadretarget.eval.report import criteria
from quadretarget.eval.snapshots import (
    FRAME_SIZE,
    PoseReplay,
    compose_snapshots,
    plot_baseline_fall,
    snapshot_times,
)
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_positions
from quadretarget.spatial import quat_from_eul, rot_from_quat

STRETCH = "a1_pace"  # the stretch case (expected to fall, see its test)


def _png(path: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    assert path.is_file(), path
    return mpimg.imread(path)


def _leftovers(parent: Path) -> list[Path]:
    return sorted(parent.glob(".quadretarget-*"))


# --------------------------------------------------------------------------- bad input


def test_missing_data_folder_is_one_line_and_no_output(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rep"
    code = main(["reproduce", "--data", str(tmp_path / "nope"), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "data folder not found" in err[0]
    assert not out.exists() and not _leftovers(tmp_path)


def test_missing_policy_is_one_line_and_no_output(tmp_path: Path, shared_dir: Path, capsys):
    """A data folder like the shared one but without the Laikago policy."""
    src = shared_dir / "data"
    data = tmp_path / "data"
    for rel in ("policies/A1/trot02.zip", "policies/A1/left_turn_01.zip", "motions/A1/trot.txt",
                "motions/A1/left_turn0.txt", "motions/Laikago/dog_pace.txt"):
        (data / rel).parent.mkdir(parents=True, exist_ok=True)
        os.symlink(src / rel, data / rel)
    out = tmp_path / "rep"
    code = main(["reproduce", "--data", str(data), "--out", str(out), "--duration", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "laikago_pace: policy file not found" in err[0]
    assert "dog_pace.zip" in err[0]
    assert not out.exists() and not _leftovers(tmp_path)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--duration", "-1"], "--duration must be a finite number in (0, 600] s"),
        (["--duration", "nan"], "--duration must be a finite number in (0, 600] s"),
        (["--cases", "a1_trot,moonwalk"], "unknown case(s) moonwalk"),
    ],
)
def test_bad_options(tmp_path: Path, args: list[str], message: str, capsys) -> None:
    out = tmp_path / "rep"
    code = main(["reproduce", "--data", str(tmp_path), "--out", str(out), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0]
    assert not out.exists()


def test_out_that_is_a_file(tmp_path: Path, capsys) -> None:
    out = tmp_path / "file"
    out.write_text("x")
    code = main(["reproduce", "--data", str(tmp_path), "--out", str(out)])
    assert code == 2 and "is not a directory" in capsys.readouterr().err
    assert out.read_text() == "x"


def test_default_data_dir_is_shared_next_to_the_repository(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)  # no ../shared/data from here
    found = default_data_dir()
    repo_shared = Path(rp.__file__).resolve().parents[3].parent / "shared" / "data"
    assert found == (repo_shared if repo_shared.is_dir() else None)
    (tmp_path / "work").mkdir()
    (tmp_path / "shared" / "data").mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "work")
    assert default_data_dir() == tmp_path / "shared" / "data"


# --------------------------------------------------------------------------- machinery


def test_snapshot_times() -> None:
    np.testing.assert_allclose(snapshot_times(2.0, 5), [0.1, 0.55, 1.0, 1.45, 1.9])
    np.testing.assert_allclose(snapshot_times(4.0, 3, margin=0.0), [0.0, 2.0, 4.0])
    with pytest.raises(QuadretargetError):
        snapshot_times(0.0)


@pytest.mark.parametrize("name", ["a1", "laikago", "mini_cheetah"])
def test_pose_replay_puts_the_feet_where_kinematics_says(name: str) -> None:
    """Body origin p, Euler angles e, joints q -> world feet p + R(e) FK(q); between two
    samples the pose is the linear interpolation."""
    robot = get_robot(name)
    rng = np.random.default_rng(4)
    q0 = np.asarray(robot.nominal_q, dtype=float)
    time = np.array([0.0, 0.1, 0.3])
    pos = np.array([[0.0, 0.0, 0.5], [0.1, -0.05, 0.55], [0.3, 0.0, 0.5]])
    eul = np.array([[0.0, 0.0, 0.0], [0.4, 0.1, -0.1], [0.8, -0.05, 0.1]])
    joint = q0 + rng.uniform(-0.3, 0.3, (3, 12))
    replay = PoseReplay(robot, time, pos, eul, joint)
    try:
        for t in (0.0, 0.1, 0.2, 0.3, 0.5):
            p, e, q = replay.pose_at(t)
            replay.place(t)
            s = replay.sim.state()
            R = rot_from_quat(quat_from_eul(e))
            want = p + foot_positions(robot, q) @ R.T
            np.testing.assert_allclose(s.foot_pos, want, atol=1e-6)
        p, e, q = replay.pose_at(0.2)
        np.testing.assert_allclose(p, 0.5 * (pos[1] + pos[2]))
        np.testing.assert_allclose(q, 0.5 * (joint[1] + joint[2]))
        np.testing.assert_allclose(replay.pose_at(9.0)[0], pos[-1])  # clamped
        img = replay.render(0.1, 160, 120)
        assert img.shape == (120, 160, 3) and img.std() > 5.0
    finally:
        replay.close()
    with pytest.raises(QuadretargetError):
        PoseReplay(robot, time, pos[:2], eul, joint)


def test_compose_snapshots_grid_and_text_panels(tmp_path: Path) -> None:
    frames = [np.full((FRAME_SIZE[1], FRAME_SIZE[0], 3), v, np.uint8) for v in (20, 120, 240)]
    path = tmp_path / "s.png"
    compose_snapshots([("a", frames), ("b", [frames[0], "fell at 0.5 s", frames[2]])],
                      [0.1, 0.2, 0.3], path, title="t")
    img = _png(path)
    h, w = img.shape[:2]
    assert w > h > 0.4 * w  # 3 columns, 2 rows of 4:3 frames
    with pytest.raises(QuadretargetError, match="has 2 frames"):
        compose_snapshots([("a", frames[:2])], [0.1, 0.2, 0.3], path)


def test_baseline_plot(tmp_path: Path) -> None:
    t = np.linspace(0, 2, 61)
    rpy = np.stack([np.linspace(0, 4, 61), 0.1 * np.sin(t), 0 * t], axis=1)
    rpy[:, 0] = np.angle(np.exp(1j * rpy[:, 0]))  # wrapped, as read from a simulator
    plot_baseline_fall(t, 0.3 - 0.1 * t, rpy, 0.8, 0.28, tmp_path / "f.png", title="x")
    assert _png(tmp_path / "f.png").std() > 0.05


def test_criteria() -> None:
    good = {"fell": False, "survived_s": 20.0,
            "rms": {"vx": 0.1, "vy": 0.1, "z": 0.02, "roll": 0.05, "pitch": 0.05, "yaw": 1.0}}
    cat = rp.CATALOGUE
    assert criteria(cat, "a1_trot", good, 20.0) == (True, "")
    ok, why = criteria(cat, "a1_trot", good, 20.0, cat.strict_thresholds)  # the fidelity bars
    assert not ok and why == "RMS yaw 1.000 > 0.05"
    better = dict(good, rms=dict(good["rms"], vx=0.09, vy=0.1, z=0.015, yaw=0.04))
    assert criteria(cat, "a1_trot", better, 20.0, cat.strict_thresholds) == (True, "")
    ok, why = criteria(cat, "a1_trot", dict(good, survived_s=19.0), 20.0)
    assert not ok and "ran 19.00 of 20.00 s" in why
    bad = dict(good, rms=dict(good["rms"], z=0.05))
    ok, why = criteria(cat, "a1_trot", bad, 20.0)
    assert not ok and "RMS z 0.050 > 0.03" in why
    ok, why = criteria(cat, "a1_trot", dict(good, fell=True, survived_s=3.0), 20.0)
    assert not ok and "fell at 3.00 s" in why
    assert criteria(cat, "baseline", {"fell": True, "survived_s": 1.0}, 20.0)[0]
    assert not criteria(cat, "baseline", {"fell": True, "survived_s": 3.5}, 20.0)[0]
    assert not criteria(cat, "baseline", {"fell": False, "survived_s": 5.0}, 20.0)[0]


@pytest.mark.slow
def test_track_reference_with_a_built_in_gait(tmp_path: Path) -> None:
    """The closed-loop part of a case on the gait generator's trot: files, numbers, video."""
    from quadretarget.reference.gait import make_gait

    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=3.0)
    folder = tmp_path / "trot"
    m = rp.track_reference(ref, folder, "trot", "built-in trot", 1.0, True,
                           rp.Progress(True, 1))
    for f in ("metrics.json", "log.npz", "tracking.png", "snapshots.png", "video.mp4"):
        assert (folder / f).is_file(), f
    assert set(m.rms.as_dict()) == {"vx", "vy", "z", "roll", "pitch", "yaw"}
    assert 0.0 < m.survived_s <= 1.0 + 1e-9 and m.realtime_factor > 0
    saved = json.loads((folder / "metrics.json").read_text())
    assert saved["survived_s"] == m.survived_s
    import imageio.v2 as imageio

    reader = imageio.get_reader(str(folder / "video.mp4"))
    n = sum(1 for _ in reader)
    reader.close()
    expected = int(m.survived_s * rp.CATALOGUE.video_fps)
    assert abs(n - expected) <= 2 and n > 0


# --------------------------------------------------------------------------- full, short


@pytest.mark.slow
def test_reproduce_short_run(tmp_path: Path, shared_dir: Path, capsys) -> None:
    """Every case, 2 s of source motion each: report, summary, figures, videos; the
    retargeted cases track their whole reference (lead-in and lead-out included); the
    baseline runs."""
    out = tmp_path / "rep"
    names = [n for n in rp.CATALOGUE.names if n != STRETCH]  # STRETCH: its own test below
    code = main(["reproduce", "--data", str(shared_dir / "data"), "--out", str(out),
                 "--duration", "2", "--video", "--cases", ",".join(names)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    n = len(names)
    assert f"[{n}/{n}] baseline" in captured.err  # progress
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == names
    for name, e in summary.items():
        assert isinstance(e["fell"], bool)
        assert "margins" not in e  # only with --margins
        assert 0.0 <= e["survived_s"] <= e["duration_s"] + 1e-9
        assert set(e["rms"]) == {"vx", "vy", "z", "roll", "pitch", "yaw"}
        assert set(e["solve_ms"]) == {"median", "p90"}
        if name != "baseline":
            from quadretarget.reference import Reference

            ref = Reference.load_npz(out / name / "reference.npz")
            assert e["duration_s"] == pytest.approx(ref.duration, abs=1e-3)  # the whole of it
            assert ref.duration > 2.0 + 1.0  # lead-in and lead-out around the motion
            assert not e["fell"] and e["survived_s"] >= e["duration_s"] - 0.05, (name, e)
            assert all(v is None or np.isfinite(v) for v in e["rms"].values())
            assert e["rms"]["z"] is not None
            metrics = json.loads((out / name / "metrics.json").read_text())
            assert metrics["rollout_steps"] >= int((2.0 + 0.25) / 0.033)
            assert isinstance(metrics["velocity_scale"], float)  # the number "auto" chose
            for f in ("tracking.png", "snapshots.png", "reference.npz", "log.npz", "video.mp4"):
                assert (out / name / f).is_file()
            assert _png(out / name / "snapshots.png").std() > 0.05
    # the A1 trot on the Mini Cheetah falls at 3.3 s (test_source_baseline): not within 2 s
    assert isinstance(summary["baseline"]["fell"], bool)
    assert 0.0 < summary["baseline"]["survived_s"] <= 2.0 + 0.04
    report = (out / "report.md").read_text()
    for name in names:
        assert re.search(rf"^\| {name} \| (yes|no) \|", report, re.M), name
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report):
        assert (out / link).is_file(), link
    assert _png(out / "baseline" / "fall.png").std() > 0.05
    assert (out / "baseline" / "video.mp4").stat().st_size > 1000
    assert report.count("video.mp4)") == n
    assert "holds 40 ms" not in report
    assert report.count("; the paper's: ") == n - 1
    assert not _leftovers(tmp_path)
    assert "wrote" in captured.out


@pytest.mark.slow
def test_reproduce_stretch_case_short(tmp_path: Path, shared_dir: Path, capsys) -> None:
    """The stretch case builds a reference with lead-in and lead-out and is tracked over
    all of it (it may fall); its row says it is not a case of the paper."""
    out = tmp_path / "rep"
    code = main(["reproduce", "--data", str(shared_dir / "data"), "--out", str(out),
                 "--duration", "2", "--cases", STRETCH, "--latency", "0.003", "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err
    e = json.loads((out / "summary.json").read_text())[STRETCH]
    assert isinstance(e["fell"], bool) and 0.0 < e["survived_s"] <= e["duration_s"] + 1e-9
    report = (out / "report.md").read_text()
    assert re.search(rf"^\| {STRETCH} \| (yes|no) \|", report, re.M)
    assert "not a case of the paper" in report


# --------------------------------------------------------------------------- catalogue


def test_catalogue_holds_the_papers_cases_and_thresholds() -> None:
    cat = load_catalogue()
    assert cat.names == ("a1_trot", "laikago_pace", "a1_left_turn", "a1_pace", "mc_trot",
                         "go2_walk", "baseline")
    for case in cat.cases:  # every case sizes itself by default
        assert (case.velocity_scale, case.height_scale, case.max_height) == ("auto", None, "auto")
    pace = cat.case("laikago_pace").paper  # the paper's Laikago adjustment
    assert pace is not None
    assert (pace.velocity_scale, pace.height_scale, pace.max_height) == (0.5, 1.0, 0.28)
    for name in ("a1_trot", "a1_left_turn"):
        p = cat.case(name).paper
        assert p is not None and (p.velocity_scale, p.height_scale, p.max_height) == (1.0, None,
                                                                                      None)
    a1_pace = cat.case("a1_pace")  # the stretch case, not the paper's
    assert a1_pace.paper is None and a1_pace.policy == "policies/A1/pace_03.zip"
    assert a1_pace.motion == "motions/A1/pace.txt" and a1_pace.source == "a1"
    assert dict(cat.thresholds.items()) == {"vx": 0.15, "vy": 0.15, "z": 0.03, "roll": 0.08,
                                            "pitch": 0.08}
    assert dict(cat.strict_thresholds.items()) == {"vx": 0.10, "vy": 0.10, "z": 0.02,
                                                   "roll": 0.06, "pitch": 0.06, "yaw": 0.05}
    assert [t.label for t in cat.threshold_sets] == ["paper bars", "fidelity bars"]
    assert [t.key for t in cat.threshold_sets] == ["paper_bars", "fidelity_bars"]
    assert cat.strict_thresholds.describe() == ("no fall, RMS vx, vy <= 0.1 m/s, z <= 0.02 m,"
                                                " roll, pitch <= 0.06 rad, yaw <= 0.05 rad")
    margins = {m.name: m for m in cat.margins}
    assert list(margins) == ["latency_40ms", "payload_30pct", "friction_0_5"]
    assert margins["latency_40ms"].latency == 0.04
    assert margins["payload_30pct"].payload_fraction == 0.3
    assert margins["payload_30pct"].payload_kg(10.0) == pytest.approx(3.0)
    assert margins["friction_0_5"].friction == 0.5
    assert [m.column for m in cat.margins] == ["holds 40 ms", "holds +30 %", "holds mu 0.5"]
    assert cat.baseline.fall_before == 3.0 and cat.baseline.sim == "pybullet"
    assert cat.parse_cases("baseline, a1_trot") == ["a1_trot", "baseline"]


def _edited_catalogue(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    from quadretarget.config import preset_path

    text = preset_path("reproduce_cases").read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "cases.yaml"
    path.write_text(text)
    return path


_TROT = "    title: \"A1 trot -> Mini Cheetah\"\n    velocity_scale: auto\n"
_VS = "velocity_scale must be a positive number or 'auto'"


@pytest.mark.parametrize(
    ("velocity", "max_height", "want"),
    [
        ("auto", "auto", ("auto", "auto")),
        ("0.5", "0.28", (0.5, 0.28)),
        ("1", "null", (1.0, None)),
        ("auto", "0.3", ("auto", 0.3)),
    ],
)
def test_catalogue_accepts_auto_and_numbers(tmp_path: Path, velocity, max_height, want) -> None:
    path = _edited_catalogue(
        tmp_path,
        (_TROT + "    height_scale: null\n    max_height: auto\n",
         _TROT.replace("auto", velocity) + f"    height_scale: 0.9\n    max_height: {max_height}\n"),
    )
    case = load_catalogue(path).case("a1_trot")
    assert (case.velocity_scale, case.max_height) == want and case.height_scale == 0.9
    assert all(isinstance(v, (float, str, type(None))) for v in want)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("  a1_trot:\n", "  a1_trot:\n    speed: 2\n"), "unknown key(s) speed"),
        ((_TROT, _TROT.replace("auto", "-0.5")), _VS),
        ((_TROT, _TROT.replace("auto", "fast")), _VS),
        ((_TROT, _TROT.replace("auto", "null")), _VS + ", got None"),
        ((_TROT, _TROT.replace("auto", "true")), _VS),
        ((_TROT, _TROT.replace("auto", "AUTO")), _VS),
        (("    max_height: auto\n", "    max_height: 0\n"),
         "max_height must be a positive number or 'auto' or null"),
        (("    max_height: auto\n", "    max_height: [0.3]\n"), "max_height must be a positive"),
        (("    height_scale: null\n", "    height_scale: auto\n"), "height_scale must be a positive"),
        (("paper: {velocity_scale: 1.0,", "paper: {velocity_scale: -1,"),
         "paper: velocity_scale must be a positive"),
        (("paper: {velocity_scale: 1.0,", "paper: {speed: 1,"), "unknown key(s) speed"),
        (("paper: {velocity_scale: 1.0, height_scale: null, max_height: null}", "paper: 1"),
         "paper must be a mapping or null"),
        (("  max_duration: 5.0", "  max_duration: 5.0\n  colour: red"), "unknown key(s) colour"),
        (("  vx: 0.15", "  vx: 0.15\n  heave: 0.1"), "unknown key(s) heave"),
        (("  yaw: 0.05", "  yaw: -0.05"), "strict_thresholds: yaw must be a positive"),
        (("    latency: 0.04", "    latency: 0.04\n    friction: 0.5"),
         "latency_40ms: give exactly one of latency, payload_fraction, friction"),
        (("    friction: 0.5", "    friction: 0"), "friction_0_5: friction must be a positive"),
        (("strict_thresholds:", "strict_limits:"), "unknown key(s) strict_limits"),
    ],
)
def test_catalogue_rejects_bad_entries(tmp_path: Path, edit, message: str) -> None:
    bad = _edited_catalogue(tmp_path, edit)
    with pytest.raises(QuadretargetError, match=re.escape(message)):
        load_catalogue(bad)


def test_help_names_the_margins(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "--margins" in out and "+30 % of the target's mass" in out and "--duration" in out


def test_bad_latency(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rep"
    code = main(["reproduce", "--data", str(tmp_path), "--out", str(out), "--latency", "-0.1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--latency must be" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_reproduce_with_a_fixed_latency_is_deterministic(tmp_path: Path, shared_dir: Path,
                                                         capsys) -> None:
    """Two short runs with ``--latency``: the same summary.json but for wall-clock keys; the
    baseline is simulated once per run and its snapshots replay that run's own log."""
    summaries = []
    for k in range(2):
        out = tmp_path / f"rep{k}"
        code = main(["reproduce", "--data", str(shared_dir / "data"), "--out", str(out),
                     "--duration", "1.5", "--cases", "a1_trot,baseline", "--latency", "0.003",
                     "--quiet"])
        assert code == 0, capsys.readouterr().err
        summaries.append(json.loads((out / "summary.json").read_text()))
    a, b = summaries
    assert list(a) == ["a1_trot", "baseline"]
    assert a["a1_trot"]["rms"]["vx"] is not None and not a["a1_trot"]["fell"]
    assert "margins" not in a["a1_trot"]
    for e in (a, b):
        for entry in e.values():
            entry.pop("realtime_factor")
            entry.pop("solve_ms")
    assert a == b
    case = json.loads((tmp_path / "rep0" / "a1_trot" / "metrics.json").read_text())
    assert case["latency_s"] == 0.003 and case["case"] == "a1_trot"
    base = json.loads((tmp_path / "rep0" / "baseline" / "metrics.json").read_text())
    assert base["snapshot_replay_height_dev_m"] == 0.0
    assert "--latency 0.003" in (tmp_path / "rep0" / "report.md").read_text()


@pytest.mark.slow
def test_reproduce_margins(tmp_path: Path, shared_dir: Path, capsys) -> None:
    """``--margins``: three more closed loops per retargeted case over the same whole
    reference, each perturbation alone; their metrics in ``margins/<name>/``, their
    outcome in summary.json and as the report's "holds" columns."""
    out = tmp_path / "rep"
    code = main(["reproduce", "--data", str(shared_dir / "data"), "--out", str(out),
                 "--duration", "1.0", "--cases", "a1_trot", "--margins", "--latency", "0.003",
                 "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((out / "summary.json").read_text())
    e = summary["a1_trot"]
    assert not e["fell"] and e["survived_s"] >= e["duration_s"] - 0.05
    assert e["duration_s"] > 1.0 + 1.0  # lead-in and lead-out around 1 s of motion
    assert list(e["margins"]) == ["latency_40ms", "payload_30pct", "friction_0_5"]
    mass = get_robot("mini_cheetah").total_mass
    want = {"latency_40ms": (0.04, None, None), "payload_30pct": (0.003, 0.3 * mass, None),
            "friction_0_5": (0.003, None, 0.5)}
    for name, run in e["margins"].items():
        assert set(run) == {"fell", "survived_s", "leg_contact_ticks"} and isinstance(run["fell"], bool)
        assert 0.0 < run["survived_s"] <= e["duration_s"] + 1e-9
        folder = out / "a1_trot" / "margins" / name
        m = json.loads((folder / "metrics.json").read_text())
        assert (m["fell"], m["survived_s"]) == (run["fell"], run["survived_s"])
        assert run["leg_contact_ticks"] == m["leg_contact_ticks"]
        assert m["duration_s"] == e["duration_s"]  # the same whole reference
        lag, payload, friction = want[name]
        assert m["latency_s"] == lag and m["friction"] == friction
        assert m["payload_kg"] == (None if payload is None else pytest.approx(payload))
        assert (folder / "log.npz").is_file()
        assert not list(folder.glob("*.png")) and not list(folder.glob("*.mp4"))  # no pictures
    report = (out / "report.md").read_text()
    head = next(line for line in report.splitlines() if line.startswith("| case |"))
    assert head.endswith("| meets paper bars | meets fidelity bars | holds 40 ms | holds +30 % |"
                         " holds mu 0.5 |")
    row = next(line for line in report.splitlines() if line.startswith("| a1_trot |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == len(head.strip("|").split("|"))
    for cell in cells[-3:]:
        assert re.fullmatch(r"yes|no \((fell at|ran) \d+\.\d\d s\)", cell), cell
    assert "--margins" in report and "- margins: latency_40ms " in report
    assert "lead-in and lead-out included" in report
    assert "(auto)" in report and "the paper's: velocity scale 1" in report
