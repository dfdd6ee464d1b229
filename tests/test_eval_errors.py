"""Bad input to ``quadretarget retarget`` / ``demo``: one-line error, exit 2, no output files."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot


def _doctored(src, dst, **changes):
    with np.load(src, allow_pickle=False) as d:
        data = {k: d[k] for k in d.files}
    data.update(changes)
    np.savez(dst, **data)
    return dst


def _fails(capsys, out, *argv):
    rc = main(["retarget", *argv, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("quadretarget: error:") and "\n" not in err, err
    assert "Traceback" not in err
    assert not out.exists()
    return err


def test_missing_reference(tmp_path, capsys):
    err = _fails(capsys, tmp_path / "out", "--reference", str(tmp_path / "nope.npz"))
    assert "not found" in err


def test_corrupt_reference(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip file at all")
    _fails(capsys, tmp_path / "out", "--reference", str(bad))


def test_nan_reference(tmp_path, capsys, trot_npz):
    with np.load(trot_npz) as d:
        pos = d["pos"].copy()
    pos[5, 2] = np.nan
    bad = _doctored(trot_npz, tmp_path / "nan.npz", pos=pos)
    err = _fails(capsys, tmp_path / "out", "--reference", str(bad))
    assert "NaN" in err


def test_schedule_without_stance(tmp_path, capsys, trot_npz):
    with np.load(trot_npz) as d:
        phases, contact = d["phase_contacts"], d["contact"]
    bad = _doctored(trot_npz, tmp_path / "air.npz", phase_contacts=np.zeros_like(phases),
                    contact=np.zeros_like(contact))
    err = _fails(capsys, tmp_path / "out", "--reference", str(bad))
    assert "stance" in err


def test_reference_shorter_than_a_horizon(tmp_path, capsys):
    short = tmp_path / "short.npz"
    make_gait(get_robot("mini_cheetah"), "trot", duration=0.3).save_npz(short)
    err = _fails(capsys, tmp_path / "out", "--reference", str(short))
    assert "horizon" in err


def test_unknown_target(tmp_path, capsys, trot_npz):
    _fails(capsys, tmp_path / "out", "--reference", str(trot_npz), "--target", "robodog")


def test_reference_for_another_robot(tmp_path, capsys):
    a1 = tmp_path / "a1.npz"
    make_gait(get_robot("a1"), "trot", duration=1.0).save_npz(a1)
    err = _fails(capsys, tmp_path / "out", "--reference", str(a1))
    assert "a1" in err


def test_csv_dir_incomplete(tmp_path, capsys, shared_dir):
    d = tmp_path / "csv"
    d.mkdir()
    src = shared_dir / "data" / "references" / "hkd_csv" / "trot_a1"
    shutil.copy(src / "contact_post.csv", d / "contact_post.csv")
    _fails(capsys, tmp_path / "out", "--reference", str(d))
    (d / "state_post.csv").write_text("1,2,3\nnot,a,number\n")
    _fails(capsys, tmp_path / "out", "--reference", str(d))


def test_bad_duration_and_preset(tmp_path, capsys, trot_npz):
    _fails(capsys, tmp_path / "out", "--reference", str(trot_npz), "--preset", "no_such")
    _fails(capsys, tmp_path / "out", "--reference", str(trot_npz), "--duration", "-1")


@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_bad_latency_is_refused_before_anything_runs(tmp_path, capsys, trot_npz, value):
    err = _fails(capsys, tmp_path / "out", "--reference", str(trot_npz), "--latency", value)
    assert "--latency must be" in err
    rc = main(["demo", "--latency", value, "--out", str(tmp_path / "demo")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--latency must be" in err and not (tmp_path / "demo").exists()
