"""fileio: modes from the umask, staged output folders, loaders that bound what they read."""

from __future__ import annotations

import io
import os
import stat
import zipfile

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import (
    json_depth,
    load_npz_bounded,
    parse_json_bounded,
    save_npz_atomic,
    staged_dir,
    write_text_atomic,
)


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield
    os.umask(old)


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


def test_files_and_folders_follow_the_umask(tmp_path, umask_027):
    assert _mode(write_text_atomic(tmp_path / "a.txt", "x")) == 0o640  # not mkstemp's 0600
    assert _mode(save_npz_atomic(tmp_path / "a.npz", a=np.zeros(2))) == 0o640
    with staged_dir(tmp_path / "out") as tmp:
        (tmp / "f").write_text("x")
    assert _mode(tmp_path / "out") == 0o750  # not mkdtemp's 0700
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "a.txt", "out"]


def test_staged_dir_appears_whole_or_not_at_all(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError), staged_dir(out) as tmp:
        (tmp / "half").write_text("x")
        raise RuntimeError("the run failed")
    assert list(tmp_path.iterdir()) == []
    out.mkdir()
    (out / "keep").write_text("old")
    (out / "metrics.json").write_text("old")
    with staged_dir(out) as tmp:
        (tmp / "metrics.json").write_text("new")
    assert (out / "keep").read_text() == "old" and (out / "metrics.json").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_write_errors_are_one_clean_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(QuadretargetError, match="cannot write"):
        write_text_atomic(tmp_path / "file" / "sub.txt", "x")
    with pytest.raises(QuadretargetError, match="cannot write"):
        write_text_atomic("/proc/quadretarget.txt", "x")


def test_json_depth_and_limits():
    assert json_depth(b'{"a": [[1, 2], [3]], "b": "[[[[["}') == 3  # brackets in strings skipped
    assert json_depth(b'"\\"[["') == 0
    with pytest.raises(QuadretargetError, match="nested 40 levels deep"):
        parse_json_bounded("[" * 40 + "]" * 40, "x")
    with pytest.raises(QuadretargetError, match="larger than the limit"):
        parse_json_bounded("[1]" + " " * 100, "x", max_bytes=50)
    assert parse_json_bounded('{"Frames": [[1, 2]]}', "x") == {"Frames": [[1, 2]]}


def test_npz_limits(tmp_path):
    p = tmp_path / "a.npz"
    np.savez(p, a=np.arange(10.0), b=np.zeros((2, 3), bool))
    d = load_npz_bounded(p, "test file")
    np.testing.assert_array_equal(d["a"], np.arange(10.0))
    assert d["b"].shape == (2, 3) and d["b"].dtype == bool
    with pytest.raises(QuadretargetError, match="more than the limit"):
        load_npz_bounded(p, "test file", max_array_bytes=40)
    with pytest.raises(QuadretargetError, match="more than the limit"):
        load_npz_bounded(p, "test file", max_total_bytes=82)
    # a header that claims more than the entry stores
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False,
                                               "shape": (100,)})
    q = tmp_path / "lie.npz"
    with zipfile.ZipFile(q, "w") as z:
        z.writestr("a.npy", buf.getvalue() + b"\0" * 16)
    with pytest.raises(QuadretargetError, match="claims shape"):
        load_npz_bounded(q, "test file")
    f = np.asfortranarray(np.arange(6.0).reshape(2, 3))
    np.savez(p, f=f)
    np.testing.assert_array_equal(load_npz_bounded(p, "t")["f"], f)
