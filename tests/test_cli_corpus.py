"""The malformed-input corpus (issue 14): every command, hostile or broken input.

Each case runs ``quadretarget`` in-process and must end with exit code 2, exactly one line
on stderr starting ``quadretarget: error:`` (holding the case's expected words), and
nothing written: no ``--out`` (nor ``--csv``), no ``.quadretarget-*`` temporary, the
case's folder exactly as it was set up. Every case fails in the checks made before any
work starts (the parser, the loaders), so the corpus runs in a few seconds.

Inputs are made in the case's folder (``{tmp}``): broken archives and JSON, arrays whose
header claims far more than they hold, over-deep JSON, paths that cannot be written.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from quadretarget.cli import main

# ------------------------------------------------------------------ hostile files


def _npy_header_only(shape: tuple[int, ...], dtype: str = "<f4") -> bytes:
    """A .npy whose header claims ``shape`` but that holds no data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue()


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=True)
    return buf.getvalue()


ACTOR = ("model/pi_fc0", "model/pi_fc1", "model/pi")


def _policy_zip(path: Path, *, plist: bytes | None = None, params: bytes | None = None,
                arrays: dict[str, bytes] | None = None) -> Path:
    """A stable-baselines-like zip: ``parameter_list`` and a ``parameters`` archive."""
    names = [f"{layer}/{p}:0" for layer in ACTOR for p in ("w", "b")]
    if arrays is None:
        arrays = {}
        sizes = [(160, 4), (4, 4), (4, 12)]
        for layer, (i, o) in zip(ACTOR, sizes, strict=True):
            arrays[f"{layer}/w:0"] = _npy(np.zeros((i, o), np.float32))
            arrays[f"{layer}/b:0"] = _npy(np.zeros(o, np.float32))
    if params is None:
        inner = io.BytesIO()
        with zipfile.ZipFile(inner, "w") as z:
            for n, b in arrays.items():
                z.writestr(n + ".npy", b)
        params = inner.getvalue()
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", "{}")
        z.writestr("parameter_list", plist if plist is not None else json.dumps(names))
        z.writestr("parameters", params)
    return path


def _huge_array_policy(d: Path) -> Path:
    arrays = {f"{layer}/{p}:0": _npy(np.zeros((2, 2), np.float32))
              for layer in ACTOR for p in ("w", "b")}
    arrays["model/pi_fc0/w:0"] = _npy_header_only((10**6, 10**6))
    return _policy_zip(d / "huge.zip", arrays=arrays)


def _lying_array_policy(d: Path) -> Path:
    arrays = {f"{layer}/{p}:0": _npy(np.zeros((2, 2), np.float32))
              for layer in ACTOR for p in ("w", "b")}
    arrays["model/pi_fc0/w:0"] = _npy_header_only((1000, 1000))  # 4 MB claimed, 0 stored
    return _policy_zip(d / "lying.zip", arrays=arrays)


def _pickled_policy(d: Path) -> Path:
    arrays = {f"{layer}/{p}:0": _npy(np.zeros((2, 2), np.float32))
              for layer in ACTOR for p in ("w", "b")}
    arrays["model/pi_fc0/w:0"] = _npy(np.array([{"a": 1}], dtype=object))
    return _policy_zip(d / "objects.zip", arrays=arrays)


def _deep(n: int = 100_000) -> str:
    return "[" * n + "]" * n


def _motion(d: Path, name: str, text: str | bytes) -> Path:
    p = d / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def _npz(d: Path, name: str, **arrays) -> Path:
    p = d / name
    with open(p, "wb") as f:
        np.savez(f, **arrays)
    return p


def _huge_npz(d: Path) -> Path:
    p = d / "huge.npz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("format.npy", _npy(np.array("quadretarget.Reference/1")))
        z.writestr("time.npy", _npy_header_only((10**7, 10**5), "<f8"))
    return p


def _truncated_npz(d: Path, trot: Path) -> Path:
    p = d / "truncated.npz"
    data = trot.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    return p


def _csv_dir(d: Path, contact: str, state: str) -> Path:
    c = d / "csv"
    c.mkdir()
    (c / "contact_post.csv").write_text(contact)
    (c / "state_post.csv").write_text(state)
    return c


def _rollout_dir(d: Path) -> Path:
    r = d / "ro"
    r.mkdir()
    (r / "rollout.npz").write_text("not an archive\n")
    return r


def _long_reference(d: Path) -> Path:
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    p = d / "long.npz"
    make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=601.0).save_npz(p)
    return p


# ------------------------------------------------------------------ the corpus

# name -> (setup(tmp, shared) -> {placeholder: path}, argv with {placeholders}, words)
Setup = Callable[[Path, dict[str, Path]], dict[str, Path]]


def _none(d: Path, s: dict[str, Path]) -> dict[str, Path]:
    return {}


def _text(d: Path, s: dict[str, Path]) -> dict[str, Path]:
    (d / "notes.txt").write_text("just some text\n")
    return {"text": d / "notes.txt"}


def _file_out(d: Path, s: dict[str, Path]) -> dict[str, Path]:
    (d / "taken").write_text("x")
    return {"taken": d / "taken"}


def _folder(name: str) -> Callable[[Path], Path]:
    def make(d: Path) -> Path:
        (d / name).mkdir()
        return d / name
    return make


def _with(**makers: Callable[[Path], Path]) -> Setup:
    return lambda d, s: {k: f(d) for k, f in makers.items()}


ROLLOUT = ["rollout", "--policy", "{policy}", "--motion", "{motion}", "--robot", "a1"]
RETARGET = ["retarget", "--reference", "{trot}"]
REFERENCE = ["reference", "--rollout", "{oracle}"]

CASES: dict[str, tuple[Setup, list[str], str]] = {
    # the command line itself
    "no such command": (_none, ["moonwalk"], "invalid choice"),
    "unknown option": (_none, ["robots", "--colour"], "unrecognized arguments"),
    "rollout without arguments": (_none, ["rollout", "--out", "{tmp}/o"], "required"),
    "unknown robot": (_none, ["robots", "spot"], "spot"),
    "retarget unknown simulator": (_none, [*RETARGET, "--sim", "gazebo", "--out", "{tmp}/o"],
                                   "invalid choice"),
    "retarget unknown target": (_none, [*RETARGET, "--target", "robodog", "--out", "{tmp}/o"],
                                "robodog"),
    "retarget unknown preset": (_none, [*RETARGET, "--preset", "no_such", "--out", "{tmp}/o"],
                                "no_such"),
    # numbers out of range, NaN, inf, not numbers
    "latency negative": (_none, [*RETARGET, "--latency", "-1", "--out", "{tmp}/o"],
                         "--latency must be a finite number in [0, 1] s"),
    "latency nan": (_none, [*RETARGET, "--latency", "nan", "--out", "{tmp}/o"], "'nan'"),
    "latency inf": (_none, [*RETARGET, "--latency", "inf", "--out", "{tmp}/o"], "'inf'"),
    "latency too large": (_none, [*RETARGET, "--latency", "5", "--out", "{tmp}/o"], "[0, 1]"),
    "duration zero": (_none, [*RETARGET, "--duration", "0", "--out", "{tmp}/o"],
                      "--duration must be a finite number in (0, 3600] s"),
    "duration nan": (_none, [*RETARGET, "--duration", "nan", "--out", "{tmp}/o"], "'nan'"),
    "duration huge": (_none, [*RETARGET, "--duration", "1e9", "--out", "{tmp}/o"], "3600"),
    "friction zero": (_none, [*RETARGET, "--friction", "0", "--out", "{tmp}/o"],
                      "--friction must be a finite number in (0, 3]"),
    "friction nan": (_none, [*RETARGET, "--friction", "nan", "--out", "{tmp}/o"], "--friction"),
    "payload negative": (_none, [*RETARGET, "--payload", "-1", "--out", "{tmp}/o"],
                         "--payload must be a finite number >= 0 kg"),
    "payload too heavy": (_none, [*RETARGET, "--payload", "1000", "--out", "{tmp}/o"],
                          "--payload"),
    "demo duration nan": (_none, ["demo", "--duration", "nan", "--out", "{tmp}/o"], "'nan'"),
    "demo latency text": (_none, ["demo", "--latency", "fast", "--out", "{tmp}/o"], "'fast'"),
    "rollout steps one": (_none, [*ROLLOUT, "--steps", "1", "--out", "{tmp}/o"],
                          "--steps must be a whole number in [2, 100000]"),
    "rollout steps fraction": (_none, [*ROLLOUT, "--steps", "2.5", "--out", "{tmp}/o"], "'2.5'"),
    "rollout steps huge": (_none, [*ROLLOUT, "--steps", "1e12", "--out", "{tmp}/o"], "100000"),
    "reference dt zero": (_none, [*REFERENCE, "--dt", "0", "--out", "{tmp}/r.npz"],
                          "--dt must be a finite number in (0, 1] s"),
    "reference velocity scale negative": (
        _none, [*REFERENCE, "--velocity-scale", "-1", "--out", "{tmp}/r.npz"], "'auto'"),
    "reference max height nan": (
        _none, [*REFERENCE, "--max-height", "nan", "--out", "{tmp}/r.npz"], "--max-height"),
    "reference debounce threshold 2": (
        _none, [*REFERENCE, "--debounce-threshold", "2", "--out", "{tmp}/r.npz"], "[0, 1]"),
    "reference stand time inf": (
        _none, [*REFERENCE, "--stand-time", "inf", "--out", "{tmp}/r.npz"], "[0, 60] s"),
    "reproduce duration too long": (
        _none, ["reproduce", "--duration", "601", "--out", "{tmp}/o"], "(0, 600] s"),
    "reproduce latency nan": (_none, ["reproduce", "--latency", "nan", "--out", "{tmp}/o"],
                              "--latency"),
    "bench replans zero": (_none, ["bench", "solver", "--replans", "0"], "--replans"),
    "bench nodes one": (_none, ["bench", "solver", "--nodes", "1"], "--nodes"),
    "bench nodes text": (_none, ["bench", "solver", "--nodes", "x"], "--nodes"),
    "bench start negative": (_none, ["bench", "solver", "--start", "-1"], "--start"),
    # --out that cannot be written
    "retarget out is a file": (_file_out, [*RETARGET, "--out", "{taken}"],
                               "is not a directory"),
    "retarget out parent is a file": (_file_out, [*RETARGET, "--out", "{taken}/o"],
                                      "is not a directory"),
    "retarget out under /proc": (_none, [*RETARGET, "--out", "/proc/quadretarget-out"],
                                 "cannot write in /proc"),
    "retarget out parent missing": (_none, [*RETARGET, "--out", "{tmp}/a/b/o"],
                                    "does not exist"),
    "retarget out empty": (_none, [*RETARGET, "--out", ""], "--out is empty"),
    "rollout out is a file": (_file_out, [*ROLLOUT, "--out", "{taken}"], "is not a directory"),
    "rollout out under /proc": (_none, [*ROLLOUT, "--out", "/proc/quadretarget-out"],
                                "cannot write"),
    "rollout out parent is a file": (_file_out, [*ROLLOUT, "--out", "{taken}/o"],
                                     "is not a directory"),
    "reference out not npz": (_none, [*REFERENCE, "--out", "{tmp}/r.txt"], ".npz"),
    "reference out is a folder": (_with(taken=_folder("r.npz")), [*REFERENCE, "--out", "{taken}"],
                                  "is a directory"),
    "reference out under /proc": (_none, [*REFERENCE, "--out", "/proc/r.npz"], "cannot write"),
    "reference csv parent is a file": (
        _file_out, [*REFERENCE, "--out", "{tmp}/r.npz", "--csv", "{taken}/csv"],
        "is not a directory"),
    "demo out is a file": (_file_out, ["demo", "--out", "{taken}"], "is not a directory"),
    "demo out under /proc": (_none, ["demo", "--out", "/proc/demo"], "cannot write"),
    "reproduce out is a file": (_file_out, ["reproduce", "--out", "{taken}"],
                                "is not a directory"),
    "reproduce out under /proc": (_none, ["reproduce", "--out", "/proc/rep"], "cannot write"),
    "reproduce readme missing": (_none, ["reproduce", "--readme", "{tmp}/README.md",
                                         "--out", "{tmp}/o"], "not found"),
    # inputs that are missing or of the wrong kind
    "retarget reference missing": (_none, ["retarget", "--reference", "{tmp}/nope.npz",
                                           "--out", "{tmp}/o"], "not found"),
    "rollout policy missing": (_none, ["rollout", "--policy", "{tmp}/p.zip", "--motion",
                                       "{motion}", "--robot", "a1", "--out", "{tmp}/o"],
                               "not found"),
    "rollout policy is a folder": (_none, ["rollout", "--policy", "{tmp}", "--motion",
                                           "{motion}", "--robot", "a1", "--out", "{tmp}/o"],
                                   "is not a file"),
    "rollout motion is /dev/zero": (_none, ["rollout", "--policy", "{policy}", "--motion",
                                            "/dev/zero", "--robot", "a1", "--out", "{tmp}/o"],
                                    "is not a file"),
    "bench reference missing": (_none, ["bench", "solver", "--reference", "{tmp}/no.npz"],
                                "not found"),
    # broken and hostile files
    "reference npz is a text file": (_text, ["retarget", "--reference", "{text}",
                                             "--out", "{tmp}/o"], "not a zip archive"),
    "reference npz truncated": (_with(bad=lambda d: _truncated_npz(d, TROT[0])),
                                ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"],
                                "cannot read reference file"),
    "reference npz claims a huge array": (_with(bad=_huge_npz),
                                          ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"],
                                          "more than the limit"),
    "reference npz with a pickle": (
        _with(bad=lambda d: _npz(d, "obj.npz", format=np.array([{"x": 1}], dtype=object))),
        ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"], "Python objects"),
    "reference npz of something else": (
        _with(bad=lambda d: _npz(d, "other.npz", a=np.zeros(3))),
        ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"], "not a quadretarget reference"),
    "reference npz field of wrong shape": (
        _with(bad=lambda d: _doctored(d, time=np.zeros((2, 2)))),
        ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"], "reference file"),
    "reference too long": (_with(long=_long_reference),
                           ["retarget", "--reference", "{long}", "--latency", "0.003",
                            "--out", "{tmp}/o"], "over the limit of 10 min"),
    "csv reference not numbers": (
        _with(bad=lambda d: _csv_dir(d, "FR,RL,HR,HL,startTime,endTime,horizon,\n1,1,1,1,0,1,2\n",
                                     "0,a,b,c\n")),
        ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"], "not a number"),
    "rollout dir with a broken rollout.npz": (
        _with(bad=_rollout_dir), ["retarget", "--reference", "{bad}", "--out", "{tmp}/o"],
        "not a zip archive"),
    "reference from a text rollout": (_text, ["reference", "--rollout", "{text}", "--out",
                                              "{tmp}/r.npz"], "not a zip archive"),
    "policy is a text file": (_text, ["rollout", "--policy", "{text}", "--motion", "{motion}",
                                      "--robot", "a1", "--out", "{tmp}/o"], "not a zip archive"),
    "policy claims a huge array": (_with(bad=_huge_array_policy),
                                   ["rollout", "--policy", "{bad}", "--motion", "{motion}",
                                    "--robot", "a1", "--out", "{tmp}/o"], "more than the limit"),
    "policy array header lies": (_with(bad=_lying_array_policy),
                                 ["rollout", "--policy", "{bad}", "--motion", "{motion}",
                                  "--robot", "a1", "--out", "{tmp}/o"], "the entry holds"),
    "policy array is a pickle": (_with(bad=_pickled_policy),
                                 ["rollout", "--policy", "{bad}", "--motion", "{motion}",
                                  "--robot", "a1", "--out", "{tmp}/o"], "Python objects"),
    "policy parameter list nested deep": (
        _with(bad=lambda d: _policy_zip(d / "deep.zip", plist=_deep().encode())),
        ["rollout", "--policy", "{bad}", "--motion", "{motion}", "--robot", "a1",
         "--out", "{tmp}/o"], "nested 100000 levels deep"),
    "policy parameters not an archive": (
        _with(bad=lambda d: _policy_zip(d / "flat.zip", params=b"plain bytes")),
        ["rollout", "--policy", "{bad}", "--motion", "{motion}", "--robot", "a1",
         "--out", "{tmp}/o"], "not a zip archive"),
    "motion nested deep": (_with(bad=lambda d: _motion(d, "deep.txt", _deep())),
                           ["rollout", "--policy", "{policy}", "--motion", "{bad}", "--robot",
                            "a1", "--out", "{tmp}/o"], "nested 100000 levels deep"),
    "motion not JSON": (_text, ["rollout", "--policy", "{policy}", "--motion", "{text}",
                                "--robot", "a1", "--out", "{tmp}/o"], "not valid JSON"),
    "motion binary": (_with(bad=lambda d: _motion(d, "bin.txt", bytes(range(256)) * 4)),
                      ["rollout", "--policy", "{policy}", "--motion", "{bad}", "--robot",
                       "a1", "--out", "{tmp}/o"], "motion file"),
    "motion frames wrong width": (
        _with(bad=lambda d: _motion(d, "w.txt", json.dumps({"Frames": [[0.0] * 5] * 3,
                                                           "FrameDuration": 0.01}))),
        ["rollout", "--policy", "{policy}", "--motion", "{bad}", "--robot", "a1",
         "--out", "{tmp}/o"], "N x 19"),
    "motion of another robot": (
        _none, ["rollout", "--policy", "{policy}", "--motion", "{laikago_motion}", "--robot",
                "a1", "--out", "{tmp}/o"], "does not fit robot"),
}

TROT: list[Path] = []  # the session's trot reference (for the truncated copy)


def _doctored(d: Path, **changes) -> Path:
    with np.load(TROT[0], allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    return _npz(d, "doctored.npz", **data)


def _snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def test_the_corpus_is_large():
    assert len(CASES) >= 40


@pytest.mark.parametrize("name", list(CASES))
def test_malformed_input(name, tmp_path, capsys, shared_dir, trot_npz):
    TROT[:] = [trot_npz]
    setup, argv, words = CASES[name]
    case = tmp_path / "case"
    case.mkdir()
    data = shared_dir / "data"
    paths = {"tmp": case, "trot": trot_npz, "policy": data / "policies/A1/trot02.zip",
             "motion": data / "motions/A1/trot.txt",
             "laikago_motion": data / "motions/Laikago/dog_pace.txt",
             "oracle": data / "oracle/a1_trot02.npz", **setup(case, {})}
    before = _snapshot(case)
    cwd_before = set(os.listdir(Path.cwd()))
    code = main([a.format(**{k: str(v) for k, v in paths.items()}) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (name, err)
    assert len(err) == 1 and err[0].startswith("quadretarget: error:"), err
    assert "Traceback" not in err[0] and "pickle" not in err[0].lower()
    assert words in err[0], (words, err[0])
    assert _snapshot(case) == before, "files written"
    assert not list(Path("/proc").glob("quadretarget*"))
    assert set(os.listdir(Path.cwd())) == cwd_before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_in_a_read_only_folder(tmp_path, capsys, trot_npz):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code = main(["retarget", "--reference", str(trot_npz), "--out", str(ro / "o")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "cannot write in" in err[0]
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)
