"""The extras: a command or option whose optional dependencies are missing stops with a
one-line error naming the pip command (exit 2) before doing any work."""

from __future__ import annotations

import importlib.util

import pytest

from quadretarget import extras
from quadretarget.cli import main


@pytest.fixture
def without(monkeypatch):
    """Make the listed modules look not installed."""
    real = importlib.util.find_spec

    def use(*names):
        monkeypatch.setattr(importlib.util, "find_spec",
                            lambda n, *a, **k: None if n in names else real(n, *a, **k))
    return use


def test_the_test_install_has_every_extra():
    assert extras.missing("sweep") == [] and extras.missing("video") == []


@pytest.mark.parametrize("argv, extra, gone", [
    (["sweep", "stress"], "sweep", "ray"),
    (["sweep", "stress"], "sweep", "pyarrow"),
    (["demo", "--video", "--duration", "1"], "video", "imageio_ffmpeg"),
    (["reproduce", "--video", "--cases", "a1_trot"], "video", "imageio"),
])
def test_a_missing_extra_is_a_one_line_error(argv, extra, gone, without, capsys, tmp_path):
    without(gone)
    rc = main([*argv, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err, err
    assert f"needs the '{extra}' extra ({gone} not installed)" in err
    assert f"pip install 'quadretarget[{extra}]'" in err
    assert not (tmp_path / "out").exists()
