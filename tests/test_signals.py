"""SIGTERM and Ctrl-C during a run (issue 14): exit 143 / 130, one line on stderr, and
nothing left on disk: no ``--out``, no ``.quadretarget-*`` temporary beside it.

Each command runs in a subprocess; the signal is sent once its staged output folder
exists (the run has started writing), so the clean-up of a real partial output is what
is checked."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _interrupt(argv: list[str], parent: Path, sig: int, settle: float = 1.0):
    env = dict(os.environ, PYTHONPATH=str(SRC))
    proc = subprocess.Popen([sys.executable, "-m", "quadretarget.cli", *argv], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(parent.glob(".quadretarget-*")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run never staged its output"
            time.sleep(0.05)
        time.sleep(settle)
        assert proc.poll() is None, "the run ended before the signal"
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


def _check(parent: Path, out: Path, code: int, err: str, want: int) -> None:
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("quadretarget:")]
    assert code == want, err
    assert lines and lines[-1].startswith("quadretarget: interrupted"), err
    assert "Traceback" not in err
    assert not out.exists()
    assert not list(parent.glob(".quadretarget-*")), list(parent.iterdir())


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "want"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_retarget_interrupted_leaves_nothing(tmp_path, sig, want):
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    # a reference long enough to be still running after the settle on any machine (the
    # 2 s trot fixture ended within it once the loop ran at 5x real time)
    ref_dir = tmp_path / "ref"
    ref_dir.mkdir()
    ref_path = ref_dir / "trot60.npz"
    make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=60.0).save_npz(ref_path)
    out = tmp_path / "run"
    code, err = _interrupt(["retarget", "--reference", str(ref_path), "--latency", "0.003",
                            "--out", str(out)], tmp_path, sig, settle=3.0)
    _check(tmp_path, out, code, err, want)


@pytest.mark.slow
def test_rollout_terminated_leaves_nothing(tmp_path, shared_dir):
    data = shared_dir / "data"
    out = tmp_path / "ro"
    code, err = _interrupt(["rollout", "--policy", str(data / "policies/A1/trot02.zip"),
                            "--motion", str(data / "motions/A1/trot.txt"), "--robot", "a1",
                            "--steps", "3000", "--quiet", "--out", str(out)],
                           tmp_path, signal.SIGTERM, settle=2.0)
    _check(tmp_path, out, code, err, 143)


@pytest.mark.slow
def test_reproduce_terminated_leaves_nothing(tmp_path, shared_dir):
    out = tmp_path / "rep"
    code, err = _interrupt(["reproduce", "--data", str(shared_dir / "data"), "--cases",
                            "a1_trot", "--duration", "2", "--latency", "0.003", "--quiet",
                            "--out", str(out)], tmp_path, signal.SIGTERM, settle=3.0)
    _check(tmp_path, out, code, err, 143)
