"""A read-only install runs: a user who cannot write the package's folder and has no writable
home or cache folder (a system-wide install, a read-only container) gets every command
working, the kernels compiled in memory and the compiled libraries in a temporary folder,
with one line saying that nothing is cached.

The test runs the CLI as an unprivileged user (uid 65534, through ``setpriv``) on a
read-only copy of the package; it needs root to switch users, as CI has."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import quadretarget

NOBODY = 65534
NOTE = "nothing is cached for the next run"


DROP = ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups"]


def _read_only_copy(tmp: Path) -> Path:
    """The package copied under ``tmp/pkg`` (no caches), every file and folder read-only."""
    root = tmp / "pkg"
    shutil.copytree(Path(quadretarget.__file__).parent, root / "quadretarget",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.pyc"))
    for folder, _dirs, names in os.walk(root):
        for n in names:
            os.chmod(os.path.join(folder, n), 0o444)
        os.chmod(folder, 0o555)
    os.chmod(root, 0o555)
    return root


def _run(args: list[str], pkg: Path, home: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("QUADRETARGET_CACHE", "XDG_CACHE_HOME", "NUMBA_CACHE_DIR", "MPLCONFIGDIR")}
    env.update(HOME=str(home), PYTHONPATH=str(pkg), PYTHONDONTWRITEBYTECODE="1",
               MPLBACKEND="Agg")
    return subprocess.run([*DROP, sys.executable, "-m", "quadretarget.cli", *args], env=env,
                          cwd="/", capture_output=True, text=True, timeout=900)


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("setpriv") is None,
                    reason="switching to an unprivileged user needs root and setpriv")
def test_reference_and_retarget_run_from_a_read_only_install():
    # the user runs this interpreter: its environment must be readable by others (a checkout
    # inside a private folder, such as one `mktemp -d` made, is not)
    probe = subprocess.run([*DROP, sys.executable, "-c", "import numpy"], cwd="/",
                           capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, (
        f"uid {NOBODY} cannot import numpy with {sys.executable}: its virtual environment is"
        " not readable by other users (check out into a world-readable folder)")
    # not pytest's tmp_path: its root is private to root, the user could not reach it
    tmp_path = Path(tempfile.mkdtemp(prefix="quadretarget-readonly-"))
    os.chmod(tmp_path, 0o755)
    try:
        _check_read_only_install(tmp_path)
    finally:
        for folder, _, _ in os.walk(tmp_path):
            os.chmod(folder, 0o755)
        shutil.rmtree(tmp_path)


def _check_read_only_install(tmp_path: Path) -> None:
    pkg = _read_only_copy(tmp_path)
    home = tmp_path / "home"  # exists, not writable by the user
    home.mkdir(mode=0o555)
    out = tmp_path / "out"  # the only folder the user can write
    out.mkdir()
    os.chmod(out, stat.S_IRWXU | stat.S_IRWXG | stat.S_IRWXO)
    data = pkg / "quadretarget" / "data"
    rollout = _run(["rollout", "--policy", str(data / "policies/A1/trot02.zip"), "--motion",
                    str(data / "motions/A1/trot.txt"), "--robot", "a1", "--steps", "60",
                    "--quiet", "--out", str(out / "rollout")], pkg, home)
    assert rollout.returncode == 0, rollout.stderr
    ref = _run(["reference", "--rollout", str(out / "rollout"), "--out", str(out / "ref.npz")],
               pkg, home)
    assert ref.returncode == 0, ref.stderr
    assert (out / "ref.npz").is_file()
    run = _run(["retarget", "--reference", str(out / "ref.npz"), "--duration", "2",
                "--latency", "0.003", "--out", str(out / "run")], pkg, home)
    assert run.returncode == 0, run.stderr
    assert (out / "run" / "metrics.json").is_file()
    # said once per command, on one line; nothing written into the package or the home
    for proc in (ref, run):
        notes = [line for line in proc.stderr.splitlines() if NOTE in line]
        assert len(notes) == 1, proc.stderr
    assert not any(p.name == "__pycache__" for p in pkg.rglob("*"))
    assert list(home.iterdir()) == []
