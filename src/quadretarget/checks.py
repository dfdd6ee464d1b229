"""Checks of command-line input, in one place, made before any work starts.

Every command builds its options from these: :func:`number` (a finite number in a range;
the range is in the message), :func:`input_file` / :func:`input_path` (exists and can be
read), :func:`out_dir` / :func:`out_file` (can be created and written: the parent exists,
is a folder, and a folder can be made in it; an existing ``--out`` is of the right kind).
Each is an argparse ``type=``: the parser refuses bad input before the command's ``run``
is called (``cli`` prints one line, exit 2). The ``check_*`` functions are the same checks
for library callers; they raise :class:`~quadretarget.errors.QuadretargetError` with
messages that start with the option's name (``--latency must be ...``).

A utility: it imports no stage, so every stage's command may use it.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from quadretarget.errors import QuadretargetError

__all__ = ["auto_or", "check_number", "check_out_path", "check_readable", "input_file",
           "input_path", "number", "out_dir", "out_file", "range_text"]


def range_text(lo: float | None, hi: float | None, lo_open: bool = False,
               hi_open: bool = False, unit: str = "") -> str:
    """``(0, 600] s``, ``>= 0 s``, ``> 0``: the allowed range as the messages show it."""
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}{u}"
    return f"any finite number{u}"


def _number_problem(value: object, lo: float | None, hi: float | None, lo_open: bool,
                    hi_open: bool, unit: str, integer: bool) -> tuple[float | int | None, str]:
    """(the number, "") or (None, what is wrong)."""
    kind = "a whole number" if integer else "a finite number"
    where = range_text(lo, hi, lo_open, hi_open, unit)
    want = f"must be {kind} in {where}" if lo is not None and hi is not None else (
        f"must be {kind} {where}" if lo is not None or hi is not None else f"must be {kind}")
    try:
        if integer:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            v: float | int = int(str(value).strip()) if isinstance(value, str) else int(value)  # type: ignore[call-overload]
        else:
            v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return None, f"{want}, got {value!r}"
    if not math.isfinite(v):
        return None, f"{want}, got {value!r}"
    if lo is not None and (v < lo or (lo_open and v == lo)):
        return None, f"{want}, got {value!r}"
    if hi is not None and (v > hi or (hi_open and v == hi)):
        return None, f"{want}, got {value!r}"
    return v, ""


def check_number(value: object, name: str, lo: float | None = None, hi: float | None = None,
                 *, lo_open: bool = False, hi_open: bool = False, unit: str = "",
                 integer: bool = False) -> float | int:
    """``value`` as a finite float (or int) in the range, else ``QuadretargetError``
    ``"{name} must be a finite number in [lo, hi] unit, got ..."``."""
    v, problem = _number_problem(value, lo, hi, lo_open, hi_open, unit, integer)
    if v is None:
        raise QuadretargetError(f"{name} {problem}")
    return v


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False, unit: str = "", integer: bool = False
           ) -> Callable[[str], float | int]:
    """argparse ``type=``: a finite number (an int with ``integer``) in the range."""

    def parse(text: str) -> float | int:
        v, problem = _number_problem(text, lo, hi, lo_open, hi_open, unit, integer)
        if v is None:
            raise argparse.ArgumentTypeError(problem)
        return v

    parse.__name__ = "integer" if integer else "number"
    return parse


def auto_or(parse: Callable[[str], float | int], *words: str
            ) -> Callable[[str], float | int | str]:
    """argparse ``type=``: one of ``words`` (default ``auto``) as given, else ``parse``."""
    allowed = words or ("auto",)

    def parse_or_word(text: str) -> float | int | str:
        if text in allowed:
            return text
        try:
            return parse(text)
        except argparse.ArgumentTypeError as exc:  # "must be a finite number ..."
            words_text = ", ".join(repr(w) for w in allowed)
            raise argparse.ArgumentTypeError(
                str(exc).replace("must be ", f"must be {words_text} or ", 1)) from None

    parse_or_word.__name__ = parse.__name__
    return parse_or_word


# --------------------------------------------------------------------------- paths


def _exists(p: Path) -> bool:
    try:
        return p.exists() or p.is_symlink()
    except OSError:
        return False


def check_readable(path: str | Path, name: str, kind: str = "any") -> Path:
    """``path`` exists (as a file with ``kind="file"``, a folder with ``"dir"``) and can be
    read, else ``QuadretargetError`` naming ``name`` and the path."""
    p = Path(path)
    if not str(path):
        raise QuadretargetError(f"{name} is empty")
    if not _exists(p):
        raise QuadretargetError(f"{name} {p}: not found")
    if kind == "file" and not p.is_file():
        raise QuadretargetError(f"{name} {p} is not a file")
    if kind == "dir" and not p.is_dir():
        raise QuadretargetError(f"{name} {p} is not a directory")
    if not os.access(p, os.R_OK | (os.X_OK if p.is_dir() else 0)):
        raise QuadretargetError(f"{name} {p}: permission denied")
    return p


def _probe_writable(folder: Path) -> str:
    """"" if a folder can be made (and removed) in ``folder``, else the OS's reason."""
    try:
        tmp = tempfile.mkdtemp(prefix=".quadretarget-probe-", dir=folder)
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    os.rmdir(tmp)
    return ""


def check_out_path(path: str | Path, name: str = "--out", directory: bool = True,
                   suffix: str | None = None) -> Path:
    """``--out``: a folder (``directory``) or file that can be created and written.

    The parent must exist and be a folder in which a folder can be made (the output is
    built beside the destination and renamed onto it); an existing destination must be of
    the right kind (and, for a folder, writable); ``suffix`` (e.g. ``.npz``) is required
    of a file's name."""
    if not str(path):
        raise QuadretargetError(f"{name} is empty")
    p = Path(path)
    if suffix is not None and p.suffix != suffix:
        raise QuadretargetError(f"{name} must name a {suffix} file, got {p}")
    if _exists(p):
        if directory and not p.is_dir():
            raise QuadretargetError(f"{name} {p} exists and is not a directory")
        if not directory and p.is_dir():
            raise QuadretargetError(f"{name} {p} is a directory, not a file")
        if directory:
            why = _probe_writable(p)
            if why:
                raise QuadretargetError(f"{name} {p}: cannot write in it ({why})")
    parent = Path(os.path.abspath(p)).parent
    if not _exists(parent):
        raise QuadretargetError(f"{name} {p}: parent directory {parent} does not exist")
    if not parent.is_dir():
        raise QuadretargetError(f"{name} {p}: parent {parent} is not a directory")
    why = _probe_writable(parent)
    if why:
        raise QuadretargetError(f"{name} {p}: cannot write in {parent} ({why})")
    return p


def _as_type(check: Callable[[str], Path]) -> Callable[[str], Path]:
    """An argparse ``type=`` from a check that raises QuadretargetError("NAME rest"): the
    parser adds the option's name itself, so the message keeps only the rest."""

    def parse(text: str) -> Path:
        try:
            return check(text)
        except QuadretargetError as exc:
            msg = str(exc)
            raise argparse.ArgumentTypeError(msg.split(" ", 1)[1] if " " in msg else msg
                                             ) from None

    parse.__name__ = "path"
    return parse


def input_file(what: str = "file") -> Callable[[str], Path]:
    """argparse ``type=``: an existing, readable file."""
    return _as_type(lambda text: check_readable(text, what.replace(" ", "_"), "file"))


def input_path(what: str = "path") -> Callable[[str], Path]:
    """argparse ``type=``: an existing, readable file or folder."""
    return _as_type(lambda text: check_readable(text, what.replace(" ", "_"), "any"))


def out_dir() -> Callable[[str], Path]:
    """argparse ``type=``: an output folder that can be created or written."""
    return _as_type(lambda text: check_out_path(text, "OUT", directory=True))


def out_file(suffix: str | None = None) -> Callable[[str], Path]:
    """argparse ``type=``: an output file (``suffix`` required) that can be written."""
    return _as_type(lambda text: check_out_path(text, "OUT", directory=False, suffix=suffix))
