"""``quadretarget bench solver``: JSON keys, several horizon lengths, input errors."""

from __future__ import annotations

import json

import pytest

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
    assert len(out["load_average"]) == 3


def test_bench_statistics_are_those_of_the_timed_replans(monkeypatch):
    """The numbers come from the timed (warm) replans only: the compile solve and the
    first solve after the reset are not in median/p90/max/mean; ``first_ms`` is the latter."""
    import dataclasses

    from quadretarget.mpc.bench import bench_solver
    from quadretarget.mpc.controller import HKDMPC

    # solve_ms per call: compile solve, first (cold) solve, then ten timed replans
    scripted = iter([1000.0, 500.0, 5.0, 1.0, 9.0, 3.0, 7.0, 2.0, 8.0, 4.0, 6.0, 10.0])
    real_solve = HKDMPC.solve

    def solve(self, t, x):
        return dataclasses.replace(real_solve(self, t, x), solve_ms=next(scripted))

    monkeypatch.setattr(HKDMPC, "solve", solve)
    out = bench_solver("mini_cheetah", nodes=21, replans=10, progress=False)
    assert next(scripted, None) is None  # every scripted solve was made, none more
    assert out["replans"] == 10
    assert out["first_ms"] == 500.0
    assert out["median_ms"] == pytest.approx(5.5)
    assert out["p90_ms"] == pytest.approx(9.1)  # linear interpolation between 9 and 10
    assert out["max_ms"] == 10.0
    assert out["mean_ms"] == pytest.approx(5.5)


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
