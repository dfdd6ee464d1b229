"""``quadretarget sweep``: specs checked on load, cases run (in this process, and once on
a local Ray instance), a raising case recorded, ``--resume`` skipping what is done, the
results, summary and figures written.

Cases are 0.6 s of the built-in trot (plus the 1.3 s stand-up), 3 ms fixed lag.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from quadretarget.cli import main
from quadretarget.errors import QuadretargetError
from quadretarget.eval.sweep import RESULTS, SUMMARY, run_sweep
from quadretarget.eval.sweep_spec import load_spec, parse_spec

TINY = {
    "name": "tiny", "duration": 0.6, "latency": 0.003,
    "axes": {"reference": ["trot"],
             "perturbation": ["none", {"push": {"time": 0.3, "dv": 0.3, "direction": [0, 90]}},
                              {"payload_kg": 100.0, "name": "too heavy"}]},
}


def _spec(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("change, word", [
    ({"duration": -1}, "duration"),
    ({"bogus": 1}, "unknown key"),
    ({"axes": {"colour": ["red"]}}, "unknown axis"),
    ({"axes": {"target": ["dog"]}}, "unknown robot"),
    ({"axes": {"target": ["dog.yaml"]}}, "robot description not found"),
    ({"axes": {"sim": ["gazebo"]}}, "unknown simulator"),
    ({"axes": {"reference": ["nowhere.npz"]}}, "neither a built-in gait"),
    ({"axes": {"perturbation": [{"friction": -1}]}}, "friction"),
    ({"axes": {"perturbation": [{"terrain_rms": 0.01}]}, "extra": 1}, "unknown key"),
    ({"axes": {"state": ["maybe"]}}, "state"),
    ({"axes": {"self_collision": ["sometimes"]}}, "self_collision"),
    ({"mode": "list"}, "cases"),
])
def test_bad_specs_are_one_line_errors(tmp_path, capsys, change, word) -> None:
    data = {**TINY, **change}
    rc = main(["sweep", str(_spec(tmp_path, data)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and word in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_product_list_and_expansion(tmp_path) -> None:
    s = parse_spec(TINY, "tiny", tmp_path)
    assert [c.perturbation.name for c in s.cases] == [
        "none", "pushes=0.3m/s@0deg,t=0.3", "pushes=0.3m/s@90deg,t=0.3", "too heavy"]
    assert len({c.case_id for c in s.cases}) == 4
    assert parse_spec(TINY, "tiny", tmp_path).cases == s.cases  # ids are stable
    listed = parse_spec({"duration": 1.0, "mode": "list", "cases": [
        {"reference": "pace:0.3"}, {"perturbation": {"motor_strength": 0.9}}]}, "l", tmp_path)
    assert [(c.reference, c.perturbation.name) for c in listed.cases] == [
        ("pace:0.3", "none"), ("trot", "motor_strength=0.9")]
    stress = load_spec("stress")
    assert len(stress.cases) >= 50 and {c.state for c in stress.cases} == {"estimated"}
    # every push at four phases of one stride; height fields up to 4 cm
    pushes = [c.perturbation.perturbations.pushes for c in stress.cases
              if c.perturbation.perturbations.pushes]
    by_push: dict = {}
    for (p,) in pushes:
        by_push.setdefault((p.time, p.dv, p.direction), set()).add(p.phase)
    assert len(by_push) == 32 and all(v == {0.0, 0.25, 0.5, 0.75} for v in by_push.values())
    rms = {c.perturbation.perturbations.terrain_rms for c in stress.cases}
    assert {0.03, 0.04} <= rms


def test_the_push_table_counts_every_push(tmp_path) -> None:
    """summary.md's push table: per dv and direction, and a last row over all pushes."""
    import json

    import pandas as pd

    from quadretarget.eval.sweep import _push_table

    rows = [{"perturbation_spec": json.dumps({"push": {"time": 3, "dv": dv, "direction": d,
                                                        "phase": ph}}),
             "fell": dv == 1.0 and d == 90 and ph == 0.25}
            for dv in (0.5, 1.0) for d in (0, 90) for ph in (0.0, 0.25)]
    table = _push_table(pd.DataFrame(rows))
    assert "| 1 | 2/2 | 1/2 | 75 % |" in table
    assert table.splitlines()[-1] == "| all up to 1 | 4/4 | 3/4 | 7/8 (87.5 %) |"


def test_self_collision_axis(tmp_path) -> None:
    """on/off (YAML's booleans too) run the closed loop with and without the legs'
    self-collision; a spec without the axis keeps the case ids it had."""
    plain = parse_spec(TINY, "tiny", tmp_path)
    assert {c.self_collision for c in plain.cases} == {""}
    assert plain.cases[0].case_id == "b799f6b6b090"  # as before the axis existed
    both = parse_spec({**TINY, "axes": {**TINY["axes"], "self_collision": [True, "off"]}},
                      "tiny", tmp_path)
    assert len(both.cases) == 2 * len(plain.cases)
    assert {c.self_collision for c in both.cases} == {"on", "off"}
    assert not {c.case_id for c in both.cases} & {c.case_id for c in plain.cases}
    assert both.cases[0].axes()["self_collision"] in ("on", "off")


def test_ray_gets_the_costliest_cases_first(tmp_path) -> None:
    from quadretarget.eval.sweep import costliest_first

    s = parse_spec({**TINY, "axes": {"perturbation": [
        "none", {"terrain_rms": 0.01, "terrain_seed": [0, 1]}, {"friction": 0.5}]}},
        "t", tmp_path)
    longer = parse_spec({**TINY, "duration": 1.0}, "t", tmp_path).cases[0]
    order = costliest_first([*s.cases, longer])
    assert order[0] == longer and [c.perturbation.name for c in order[1:]] == [
        "terrain_rms=0.01", "terrain_rms=0.01 terrain_seed=1", "none", "friction=0.5"]


@pytest.mark.slow
def test_local_sweep_records_a_failing_case_and_resumes(tmp_path) -> None:
    import pandas as pd

    spec = parse_spec(TINY, "tiny", tmp_path)
    out = tmp_path / "out"
    part = parse_spec({**TINY, "axes": {**TINY["axes"], "perturbation": ["none", TINY["axes"][
        "perturbation"][2]]}}, "tiny", tmp_path)
    df = run_sweep(part, out, executor="local", progress=False)
    assert len(df) == 2
    bad = df[df["perturbation"] == "too heavy"].iloc[0]
    assert "payload" in bad["error"] and pd.isna(bad["fell"])
    good = df[df["perturbation"] == "none"].iloc[0]
    assert good["error"] == "" and not good["fell"] and good["survived_s"] == pytest.approx(0.6)
    assert {"rms.vx", "solve_ms.median", "realtime_factor", "cot", "wall_s", "cpu_s"} <= set(
        df.columns)
    assert 0 < good["cpu_s"] and "CPU time" in (out / SUMMARY).read_text()
    with pytest.raises(QuadretargetError, match="--resume"):
        run_sweep(spec, out, executor="local", progress=False)
    before = pd.read_parquet(out / RESULTS)
    df2 = run_sweep(spec, out, executor="local", progress=False, resume=True)
    assert len(df2) == 4
    # the two done cases were not run again: their rows (and wall times) are unchanged
    kept = df2.set_index("case_id").loc[before["case_id"], "wall_s"].to_numpy()
    assert list(kept) == list(before["wall_s"])
    text = (out / SUMMARY).read_text()
    assert "too heavy" in text and "Survival by group" in text
    assert (out / "survival.png").stat().st_size > 0 and (out / "rms.png").stat().st_size > 0


# what depends on the machine's speed; every other column is the same on any worker count
TIMED = ("wall_s", "cpu_s", "realtime_factor", "solve_ms.median", "solve_ms.p90",
         "solve_ms.max")


@pytest.mark.slow
def test_ray_sweep_of_four_cases_with_one_failing(tmp_path, capsys) -> None:
    import pandas as pd

    frames = []
    for workers in ("2", "1"):
        out = tmp_path / f"ray{workers}"
        rc = main(["sweep", str(_spec(tmp_path, TINY)), "--workers", workers, "--out", str(out)])
        assert rc == 0, capsys.readouterr().err
        df = pd.read_parquet(out / RESULTS)
        assert len(df) == 4 and (df["error"] != "").sum() == 1
        assert (~df.loc[df["error"] == "", "fell"].astype(bool)).all()
        assert "4 cases: 3 survived, 0 fell, 1 raised" in capsys.readouterr().out
        frames.append(df.set_index("case_id").sort_index().drop(columns=list(TIMED)))
    # fixed lag and seeds: one worker or two, the same results
    pd.testing.assert_frame_equal(frames[0], frames[1], check_exact=True)


def test_workers_pythonpath(monkeypatch, tmp_path) -> None:
    """This copy's folder first, the user's PYTHONPATH after; an installed copy (in
    site-packages) adds nothing."""
    import os
    import sysconfig

    import quadretarget
    from quadretarget.eval.sweep import _package_path

    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    src = str(Path(quadretarget.__file__).resolve().parents[1])
    assert _package_path() == os.pathsep.join([src, str(tmp_path)])
    installed = Path(sysconfig.get_paths()["purelib"]) / "quadretarget" / "__init__.py"
    monkeypatch.setattr(quadretarget, "__file__", str(installed))
    assert _package_path() == str(tmp_path)


@pytest.mark.slow
def test_local_ray_workers_import_this_copy_at_this_priority(monkeypatch) -> None:
    """A local instance's workers import the driver's quadretarget and run at its
    niceness (Ray's default is 15 levels lower); the environment is restored after."""
    import os

    import ray

    import quadretarget
    from quadretarget.eval.sweep import _init_ray

    monkeypatch.delenv("RAY_worker_niceness", raising=False)
    before = os.environ.get("PYTHONPATH")

    def probe() -> tuple[int, str]:
        import os

        import quadretarget

        return os.nice(0), str(Path(quadretarget.__file__).resolve())

    _init_ray(1, None)
    try:
        nice, path = ray.get(ray.remote(num_cpus=1)(probe).remote())
    finally:
        ray.shutdown()
    assert nice == os.nice(0)
    assert path == str(Path(quadretarget.__file__).resolve())
    assert os.environ.get("PYTHONPATH") == before and "RAY_worker_niceness" not in os.environ


def test_an_interrupted_sweep_leaves_complete_results(tmp_path, monkeypatch) -> None:
    """Ctrl-C after the first case: results.parquet holds that case, whole; --resume runs
    the rest. (The cases here are stand-ins that return at once: this checks the files.)"""
    import pandas as pd

    import quadretarget.eval.sweep as sweep

    calls = []
    stop = [True]

    def fake(case):
        calls.append(case.case_id)
        if len(calls) == 2 and stop[0]:
            raise KeyboardInterrupt
        return {**case.axes(), "fell": False, "fall_reason": "", "survived_s": 0.6,
                "duration_s": 0.6, "rms.vx": 0.01, "error": "", "wall_s": 0.1}

    monkeypatch.setattr(sweep, "run_case", fake)
    spec = parse_spec(TINY, "tiny", tmp_path)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor="local", progress=False)
    df = pd.read_parquet(out / RESULTS)
    assert list(df["case_id"]) == [spec.cases[0].case_id]
    assert not list(out.glob(".*")) and not list(out.glob("tmp*"))
    assert "1 of 4 cases finished" in (out / SUMMARY).read_text()
    calls.clear()
    stop[0] = False
    df = run_sweep(spec, out, executor="local", progress=False, resume=True)
    assert len(df) == 4 and spec.cases[0].case_id not in calls
