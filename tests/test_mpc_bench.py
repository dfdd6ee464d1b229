"""``quadretarget bench solver``: JSON keys, several horizon lengths, input errors."""

from __future__ import annotations

import json

from quadretarget.cli import main


def test_bench_json_keys_and_node_list(capsys):
    rc = main(["bench", "solver", "--json", "--replans", "5", "--nodes", "21,42"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("median_ms", "p90_ms", "max_ms", "nodes", "iterations"):
        assert key in out
    assert out["nodes"] == 21 and out["iterations"] == 3
    assert [r["nodes"] for r in out["runs"]] == [21, 42]
    for r in out["runs"]:
        assert r["replans"] == 5 and sum(r["statuses"].values()) == 5
        assert 0 < r["median_ms"] <= r["p90_ms"] <= r["max_ms"]
    assert len(out["load_average"]) == 3


def test_bench_a1_csv_reference(shared_dir, capsys):
    ref = shared_dir / "data/references/hkd_csv/trot_a1"
    assert main(["bench", "solver", "--json", "--replans", "3", "--reference", str(ref)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nodes"] == 42 and out["reference"].startswith("csv:")
    assert out["statuses"].get("iteration_limit", 0) + out["statuses"].get("converged", 0) == 3


def test_bench_bad_input_is_one_line_error(capsys, tmp_path):
    assert main(["bench", "solver", "--nodes", "x"]) == 2
    assert main(["bench", "solver", "--nodes", "1"]) == 2
    assert main(["bench", "solver", "--reference", str(tmp_path / "missing.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("Traceback" not in e for e in err)
