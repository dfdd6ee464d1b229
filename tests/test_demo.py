"""Issue 15: the packaged default policy, ``demo`` on it (and ``demo --gait``), ``retarget
--policy`` in one command, the roll-out cache, ``--view`` and ``--version``."""

from __future__ import annotations

import json
from importlib.resources import files

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.eval.catalogue import DEPRECATED_MEETS_KEYS, load_inputs, packaged_data_dir
from quadretarget.eval.reproduce import CATALOGUE

POLICY = "policies/A1/trot02.zip"
MOTION = "motions/A1/trot.txt"


def _one_line_error(capsys, rc):
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err.startswith("quadretarget: error:") and "\n" not in err, err
    return err


# ------------------------------------------------------------------ packaged data


def test_packaged_data_is_a_package_resource():
    data = files("quadretarget") / "data"
    for name in (POLICY, MOTION, "NOTICE.md", "LICENSE-Apache-2.0"):
        assert (data / name).is_file(), name
    notice = (data / "NOTICE.md").read_text()
    assert "Apache License, Version 2.0" in notice and "CC BY-NC 4.0" in notice
    assert "Apache License" in (data / "LICENSE-Apache-2.0").read_text()
    assert packaged_data_dir().is_dir()


def test_packaged_data_loads_as_the_demo_cases():
    inputs = load_inputs(CATALOGUE, packaged_data_dir(), ["a1_trot", "baseline"])
    pol = inputs["a1_trot"].policy
    assert (pol.obs_dim, pol.act_dim) == (160, 12)
    a = pol(np.zeros(160))
    assert a.shape == (12,) and np.all(np.isfinite(a))
    assert inputs["a1_trot"].clip.frames.shape[1] == 19


def test_packaged_data_are_the_shared_originals(shared_dir):
    for name in (POLICY, MOTION):
        assert (packaged_data_dir() / name).read_bytes() == (shared_dir / "data" / name).read_bytes()


def test_the_demo_preset_names_a_catalogue_case():
    from quadretarget.eval.demo import load_demo_settings

    d = load_demo_settings()
    assert CATALOGUE.case(d.case).policy == POLICY and CATALOGUE.case(d.case).motion == MOTION
    assert d.duration > 0 and d.gait.speed > 0


# ------------------------------------------------------------------ cache


def test_rollout_cache(tmp_path, monkeypatch):
    from quadretarget.source.cache import cache_path, cached_rollout, rollout_key
    from quadretarget.source.env import env_config

    monkeypatch.setenv("QUADRETARGET_CACHE", str(tmp_path / "cache"))
    pol, mot = packaged_data_dir() / POLICY, packaged_data_dir() / MOTION
    first, hit = cached_rollout(pol, mot, "a1", 6, progress=False)
    assert not hit and first.steps == 6
    second, hit = cached_rollout(pol, mot, "a1", 6, progress=False)
    assert hit and second.policy == str(pol)
    np.testing.assert_array_equal(first.com, second.com)
    np.testing.assert_array_equal(first.sub_contact, second.sub_contact)
    cfg = env_config("a1")
    key = rollout_key(pol, mot, "a1", 6, cfg)
    assert cache_path(key).is_file() and cache_path(key).parent.parent == tmp_path / "cache"
    assert rollout_key(pol, mot, "a1", 7, cfg) != key
    import dataclasses

    assert rollout_key(pol, mot, "a1", 6, dataclasses.replace(cfg, kp=(1.0, 1.0, 1.0))) != key
    cache_path(key).write_bytes(b"damaged")  # rolled out again and replaced
    third, hit = cached_rollout(pol, mot, "a1", 6, progress=False)
    assert not hit
    np.testing.assert_array_equal(first.com, third.com)
    assert cached_rollout(pol, mot, "a1", 6, progress=False)[1]


def test_cache_folder_follows_xdg(tmp_path, monkeypatch):
    from quadretarget.fileio import user_cache_dir

    monkeypatch.delenv("QUADRETARGET_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert user_cache_dir() == tmp_path / "quadretarget"


# ------------------------------------------------------------------ --version, --view


def test_version(capsys):
    import quadretarget

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"quadretarget {quadretarget.__version__}"


@pytest.mark.parametrize("command", ["demo", "demo-gait", "retarget"])
def test_view_without_display_is_one_line(command, tmp_path, capsys, monkeypatch, trot_npz):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "out"
    argv = {"demo": ["demo"], "demo-gait": ["demo", "--gait", "trot"],
            "retarget": ["retarget", "--reference", str(trot_npz)]}[command]
    err = _one_line_error(capsys, main([*argv, "--view", "--out", str(out)]))
    assert "--view needs a display" in err
    assert not out.exists()


def test_view_needs_mujoco(tmp_path, capsys, monkeypatch, trot_npz):
    monkeypatch.setenv("DISPLAY", ":99")
    err = _one_line_error(capsys, main(["retarget", "--reference", str(trot_npz), "--view",
                                        "--sim", "pybullet", "--out", str(tmp_path / "o")]))
    assert "--sim mujoco" in err


def test_viewer_draws_footholds_and_planned_path():
    """The viewer's overlay, drawn into a MuJoCo scene (no window needed)."""
    import mujoco

    from quadretarget.core.plan import Plan
    from quadretarget.core.state import NX, POS
    from quadretarget.eval.view import ViewerObserver
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=3.0)
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    scn = mujoco.MjvScene(model, maxgeom=400)
    obs = ViewerObserver(ref, 0.002)
    obs._draw(scn, 1.0)
    n_feet = scn.ngeom
    i = np.searchsorted(ref.time, np.arange(1.0, 2.0 - 1e-9, 0.05))
    assert n_feet == int(ref.contact[np.minimum(i, len(ref.time) - 1)].sum()) > 0
    feet = np.array([scn.geoms[j].pos for j in range(n_feet)])
    assert np.allclose(feet[:, 2], (ref.pos[:, None, 2] + ref.foot_rel[..., 2])[ref.contact].mean(),
                       atol=0.02)
    n = 10
    states = np.zeros((n + 1, NX))
    states[:, POS] = np.linspace([0, 0, 0.25], [0.5, 0, 0.25], n + 1)
    plan = Plan(t0=1.0, dt=0.011, states=states, forces=np.zeros((n, 4, 3)),
                contacts=np.ones((n, 4), bool), footholds=np.zeros((4, 3)), status="converged",
                solve_ms=1.0, schedule=ref.schedule)
    obs.on_plan(1.0, plan, accepted=True)
    obs._draw(scn, 1.0)
    assert scn.ngeom == n_feet + n
    assert scn.geoms[scn.ngeom - 1].type == mujoco.mjtGeom.mjGEOM_LINE


# ------------------------------------------------------------------ retarget --policy


def _files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_retarget_policy_end_to_end(tmp_path, capsys):
    data = packaged_data_dir()
    out = tmp_path / "out"
    rc = main(["retarget", "--policy", str(data / POLICY), "--motion", str(data / MOTION),
               "--source", "a1", "--steps", "40", "--duration", "2", "--latency", "0.003",
               "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert _files(out) == ["log.npz", "metrics.json", "reference.npz", "rollout/rollout.npz",
                           "rollout/summary.json", "tracking.png"]
    m = json.loads((out / "metrics.json").read_text())
    assert m["survived_s"] == pytest.approx(2.0, abs=0.01) and not m["fell"]
    assert json.loads((out / "rollout" / "summary.json").read_text())["steps"] == 40
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".quadretarget")]


@pytest.mark.slow
def test_retarget_policy_equals_the_three_commands(tmp_path, capsys):
    """One command gives the metrics of ``rollout``, ``reference`` and ``retarget``."""
    data = packaged_data_dir()
    pol, mot = str(data / POLICY), str(data / MOTION)
    run = ["--duration", "2.5", "--latency", "0.003"]
    assert main(["rollout", "--policy", pol, "--motion", mot, "--robot", "a1", "--steps", "60",
                 "--quiet", "--out", str(tmp_path / "ro")]) == 0
    assert main(["reference", "--rollout", str(tmp_path / "ro"), "--velocity-scale", "0.9",
                 "--out", str(tmp_path / "ref.npz")]) == 0
    assert main(["retarget", "--reference", str(tmp_path / "ref.npz"), *run,
                 "--out", str(tmp_path / "three")]) == 0
    assert main(["retarget", "--policy", pol, "--motion", mot, "--source", "a1", "--steps", "60",
                 "--velocity-scale", "0.9", *run, "--out", str(tmp_path / "one")]) == 0
    a, b = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("three", "one"))
    for key in ("fell", "survived_s", "duration_s", "rms"):
        assert a[key] == b[key], key
    with np.load(tmp_path / "three" / "log.npz") as x, np.load(tmp_path / "one" / "log.npz") as y:
        np.testing.assert_array_equal(x["time"], y["time"])
        np.testing.assert_allclose(x["com"], y["com"], rtol=0, atol=1e-12)


def test_retarget_policy_bad_options(tmp_path, capsys, trot_npz):
    data = packaged_data_dir()
    out = tmp_path / "out"
    err = _one_line_error(capsys, main(["retarget", "--policy", str(data / POLICY),
                                        "--source", "a1", "--out", str(out)]))
    assert "--policy needs --motion" in err
    err = _one_line_error(capsys, main(["retarget", "--reference", str(trot_npz), "--motion",
                                        str(data / MOTION), "--out", str(out)]))
    assert "only with --policy" in err
    err = _one_line_error(capsys, main(["retarget", "--reference", str(trot_npz),
                                        "--velocity-scale", "0.5", "--out", str(out)]))
    assert "only with --policy" in err
    err = _one_line_error(capsys, main(["retarget", "--policy", str(tmp_path / "none.zip"),
                                        "--motion", str(data / MOTION), "--source", "a1",
                                        "--out", str(out)]))
    assert "none.zip" in err
    err = _one_line_error(capsys, main(["retarget", "--policy", str(data / POLICY), "--motion",
                                        str(data / MOTION), "--source", "laikago", "--out", str(out)]))
    assert "does not fit" in err
    err = _one_line_error(capsys, main(["retarget", "--reference", str(trot_npz), "--policy",
                                        str(data / POLICY), "--out", str(out)]))
    assert "not allowed with" in err
    err = _one_line_error(capsys, main(["retarget", "--out", str(out)]))
    assert "--reference" in err and "--policy" in err
    assert not out.exists()


# ------------------------------------------------------------------ demo


def test_demo_gait_trot(tmp_path, capsys):
    out = tmp_path / "demo"
    rc = main(["demo", "--gait", "trot", "--duration", "1.5", "--latency", "0.003", "--quiet",
               "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert _files(out) == ["log.npz", "metrics.json", "tracking.png"]
    m = json.loads((out / "metrics.json").read_text())
    assert not m["fell"] and m["survived_s"] == pytest.approx(1.5, abs=0.01)


@pytest.mark.slow
def test_demo_on_the_packaged_policy(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("QUADRETARGET_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "demo"
    # 4 s: the direct transfer falls at 3.3 s (source/baseline.py)
    argv = ["demo", "--duration", "4", "--latency", "0.003", "--quiet", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "baseline (the policy directly on the mini_cheetah): FELL at" in text
    assert _files(out) == ["baseline/fall.png", "baseline/log.npz", "baseline/metrics.json",
                           "baseline/snapshots.png", "log.npz", "metrics.json", "reference.npz",
                           "side_by_side.png", "summary.json", "tracking.png"]
    s = json.loads((out / "summary.json").read_text())
    assert not s["a1_trot"]["fell"] and s["a1_trot"]["meets"]["paper_bars"]
    for name in ("a1_trot", "baseline"):  # the deprecated keys beside the new ones, equal
        meets = s[name]["meets"]
        for new, old in DEPRECATED_MEETS_KEYS.items():
            if new in meets:
                assert meets[old] == meets[new]
    assert s["baseline"]["meets"]["baseline_falls_within_3s"] is False  # it falls at 3.33 s
    assert set(s["baseline"]["meets"]) == {"baseline_falls_within_3s", "issue 6"}
    lines = text.splitlines()
    assert ("a1_trot: meets the paper bars (no fall, RMS vx, vy <= 0.15 m/s, z <= 0.03 m,"
            " roll, pitch <= 0.08 rad): yes") in lines
    assert any(x.startswith("a1_trot: meets the fidelity bars (no fall, RMS vx, vy <= 0.1 m/s,")
               for x in lines)
    assert "baseline: falls within 3 s like the paper's baseline: no (does not fall within 3 s)" \
        in lines
    assert s["baseline"]["fell"] and s["baseline"]["survived_s"] < 4.0
    m = json.loads((out / "metrics.json").read_text())
    assert m["case"] == "a1_trot" and m["policy"] == str(packaged_data_dir() / POLICY)
    assert len(list((tmp_path / "cache" / "rollouts").glob("*.npz"))) == 1
    first = (out / "log.npz").read_bytes()
    assert main(argv) == 0  # the cached roll-out: the same run
    with np.load(out / "log.npz") as a:
        import io

        with np.load(io.BytesIO(first)) as b:
            np.testing.assert_array_equal(a["com"], b["com"])


# ------------------------------------------------------------------ README


def _readme():
    from pathlib import Path

    return (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _section(text, heading):
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start: end if end > 0 else None]


def test_readme_first_command_runs_the_demo():
    two = _section(_readme(), "Two commands")
    blocks = [b.split("```", 1)[0] for b in two.split("```bash\n")[1:]]
    assert len(blocks) == 2
    assert "pip install -e ." in blocks[0] and blocks[0].rstrip().endswith("quadretarget demo")
    assert "pytest" in blocks[1]


def test_readme_quick_start_shows_the_demo_figures():
    import re
    from pathlib import Path

    quick = _section(_readme(), "Quick start")
    figures = re.findall(r"!\[[^\]]*\]\((docs/demo/[^)]+\.png)\)", quick)
    assert {"docs/demo/side_by_side.png", "docs/demo/tracking.png"} <= set(figures)
    root = Path(__file__).resolve().parents[1]
    for f in figures:
        assert (root / f).is_file(), f
    summary = json.loads((root / "docs/demo/summary.json").read_text())
    assert not summary["a1_trot"]["fell"] and summary["baseline"]["fell"]


@pytest.mark.slow
def test_readme_python_example_runs(capsys):
    code = _section(_readme(), "Use it from Python").split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) <= 16
    exec(compile(code, "README.md", "exec"), {})
    fell, survived = capsys.readouterr().out.split()[:2]
    assert fell == "False" and float(survived) > 3.0


@pytest.mark.slow
def test_wheel_holds_the_presets_and_the_default_policy(tmp_path):
    """``python -m build --wheel`` (the ``build`` package of the test extra): the wheel has
    every preset, the packaged policy and clip and their licence notices."""
    import subprocess
    import sys
    import zipfile
    from pathlib import Path

    pytest.importorskip("build")
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-m", "build", "--wheel", "--outdir", str(tmp_path),
                           str(root)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    (wheel,) = tmp_path.glob("quadretarget-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    presets = {f"quadretarget/presets/{p.name}" for p in (root / "src/quadretarget/presets").glob("*.yaml")}
    assert presets and presets <= names
    assert {f"quadretarget/data/{n}" for n in (POLICY, MOTION, "NOTICE.md", "LICENSE-Apache-2.0")} <= names
    assert {f"quadretarget/data/policies/Go2/{n}" for n in ("motion.pt", "go2.yaml", "LICENSE",
                                                            "README.md")} <= names
    assert any(n.endswith("licenses/src/quadretarget/data/NOTICE.md") for n in names)
