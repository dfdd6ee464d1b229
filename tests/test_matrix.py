"""``quadretarget matrix``: sources x targets, the files it writes, its name checks."""

from __future__ import annotations

import json

import pytest

from quadretarget.cli import main
from quadretarget.eval.matrix import SETTINGS, parse_names, source_names

KEYS = {"source", "source_robot", "target", "self_retarget", "fell", "fall_reason",
        "survived_s", "reference_s", "rms", "scales", "solve_ms", "cot", "realtime_factor",
        "leg_contact_ticks",
        "baseline_fell", "baseline_survived_s", "baseline_fall_reason"}


def _check_outputs(out, sources, targets):
    doc = json.loads((out / "matrix.json").read_text())
    assert doc["sources"] == sources and doc["targets"] == targets
    pairs = {(e["source"], e["target"]): e for e in doc["pairs"]}
    assert set(pairs) == {(s, t) for s in sources for t in targets}
    md = (out / "matrix.md").read_text()
    for e in pairs.values():
        assert set(e) == KEYS
        assert 0 < e["survived_s"] <= e["reference_s"] + 0.002  # whole ticks
        assert e["cot"] is None or e["cot"] > 0
        assert e["scales"]["velocity_scale"] > 0 and e["scales"]["time_scale"] > 0
        assert (e["baseline_survived_s"] is None) == e["self_retarget"]
        assert f"| {e['source']} | {e['target']}" in md
        assert (out / f"{e['source']}-{e['target']}" / "metrics.json").is_file()
    assert (out / "matrix.png").stat().st_size > 10_000
    return doc, pairs


def test_one_pair_writes_valid_md_and_json(shared_dir, tmp_path, capsys):
    out = tmp_path / "m"
    rc = main(["matrix", "--sources", "mc_trot", "--targets", "a1", "--duration", "1",
               "--latency", "0.003", "--out", str(out), "--quiet"])
    assert rc == 0
    _, pairs = _check_outputs(out, ["mc_trot"], ["a1"])
    e = pairs["mc_trot", "a1"]
    assert e["source_robot"] == "mini_cheetah" and not e["self_retarget"]
    assert e["baseline_survived_s"] > 0  # the Mini Cheetah's policy directly on the A1
    m = json.loads((out / "mc_trot-a1" / "metrics.json").read_text())
    assert m["cot"] == e["cot"] and m["target"] == "a1"
    assert "mc_trot -> a1" in capsys.readouterr().out


@pytest.mark.slow
def test_two_by_two_matrix_and_native_comparison(shared_dir, tmp_path):
    out = tmp_path / "m"
    rc = main(["matrix", "--sources", "a1_trot", "mc_trot", "--targets", "mini_cheetah,a1",
               "--duration", "2", "--latency", "0.003", "--out", str(out), "--quiet"])
    assert rc == 0
    doc, pairs = _check_outputs(out, ["a1_trot", "mc_trot"], ["mini_cheetah", "a1"])
    assert pairs["a1_trot", "a1"]["self_retarget"] and pairs["mc_trot", "mini_cheetah"]["self_retarget"]
    rows = doc["native"]
    assert len(rows) == 3 and "native" in rows[0]["run"]
    for r in rows:  # each trot moves forward at about the Mini Cheetah's height
        assert r["forward_speed"] > 0.5 and 0.2 < r["com_height"] < 0.32
        assert len(r["duty_factor"]) == 4 and all(0.1 < d < 0.9 for d in r["duty_factor"])
        assert 0.1 < r["cot"] < 3.0
    assert "## Native comparison" in (out / "matrix.md").read_text()


def test_bad_names_rejected(tmp_path, capsys):
    out = tmp_path / "never"
    for args, valid in ((["--sources", "a1_trot", "nope"], ("valid:", *source_names())),
                        (["--targets", "mini_cheetah", "spot"], ("known:", "a1", "go2")),
                        (["--targets", str(tmp_path / "nope.yaml")], ("not found",))):
        rc = main(["matrix", *args, "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1
        assert all(v in err[0] for v in valid)
        assert not out.exists()
    assert parse_names(None, source_names(), "source(s)", SETTINGS.sources) == list(SETTINGS.sources)
    assert parse_names(["a1,mini_cheetah", "a1"], ("a1", "mini_cheetah"), "t", ()) == [
        "a1", "mini_cheetah"]
