"""File input and output that fails cleanly.

Writing: a file appears whole under its name or not at all (written to a temporary name in
the same folder, then renamed), with the mode a plain ``open`` would give it (``0666``
less the umask; ``mkstemp`` alone gives ``0600``); an output folder is built as a
temporary sibling ``.quadretarget-XXXX`` and renamed onto its name at the end
(:func:`staged_dir`), removed instead when anything fails or the run is interrupted
(``cli`` turns SIGTERM into the same exception as Ctrl-C, so the clean-up runs).
Every write error is a :class:`QuadretargetError` naming the path.

Reading: loaders bound what they read before allocating (limits below, documented in
the README): a ``.npz`` archive's arrays are checked from their ``.npy`` headers (shape,
dtype, size against the limit and against the bytes stored) before any is read; JSON is
checked for size and nesting depth before it is parsed; every failure is one
``QuadretargetError`` naming the file and what is wrong.

Caching: :func:`user_cache_dir` (the compiled HKD and DDP libraries, the demo's roll-outs,
the robots' Pinocchio numbers, the compiled MuJoCo models, PyBullet's hull copies of the
URDFs).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, BinaryIO

import numpy as np

from quadretarget.errors import QuadretargetError

MiB = 1 << 20
# limits of what the loaders read (README, "Limits")
MAX_ARRAY_BYTES = 256 * MiB  # one array of a .npz archive
MAX_NPZ_BYTES = 1024 * MiB  # all arrays of one .npz archive together
MAX_NPZ_ENTRIES = 256  # arrays in one .npz archive
MAX_JSON_BYTES = 16 * MiB  # a JSON file or entry (motion clips, policy parameter lists)
MAX_JSON_DEPTH = 32  # nesting of JSON arrays and objects
MAX_TEXT_BYTES = 64 * MiB  # a text table (the CSV reference files)

STAGE_PREFIX = ".quadretarget-"  # temporary siblings of outputs


def configured_cache_dir() -> Path:
    """The cache folder the environment names: ``$QUADRETARGET_CACHE``, else
    ``$XDG_CACHE_HOME/quadretarget`` (default ``~/.cache/quadretarget``)."""
    env = os.environ.get("QUADRETARGET_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "quadretarget"


_WRITABLE: dict[Path, Path] = {}  # configured folder -> the folder used (itself or a temporary one)
_NOTED: list[str] = []  # what the no-cache note said, once a process


def note_no_cache(what: str) -> None:
    """Say once per process, on stderr, that nothing is cached for the next run (``what``:
    why). A second call says nothing."""
    if _NOTED:
        return
    _NOTED.append(what)
    import sys

    print(f"quadretarget: note: {what}; compiling in memory and in a temporary folder,"
          " nothing is cached for the next run", file=sys.stderr)


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def user_cache_dir() -> Path:
    """The user's cache folder for quadretarget: :func:`configured_cache_dir` where it can
    be created and written; otherwise (a read-only install, no writable home) a private
    temporary folder, removed when the process ends, and a note says once that nothing
    is cached. It holds the compiled libraries (:mod:`quadretarget.native`), the demo's
    policy roll-outs, the robots' Pinocchio numbers (``robots/``), the compiled MuJoCo
    models (``mujoco/``) and PyBullet's hull copies of the URDFs (``hulls/``)."""
    want = configured_cache_dir()
    got = _WRITABLE.get(want)
    if got is not None:
        return got
    if _writable(want):
        got = want
    else:
        import atexit

        got = Path(tempfile.mkdtemp(prefix="quadretarget-cache-"))
        atexit.register(shutil.rmtree, got, True)
        note_no_cache(f"the cache folder {want} cannot be written")
    _WRITABLE[want] = got
    return got


# --------------------------------------------------------------------------- writing


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode new files get: 0666 less the process's umask."""
    return 0o666 & ~_umask()


def dir_mode() -> int:
    """The mode new folders get: 0777 less the process's umask."""
    return 0o777 & ~_umask()


def _write_error(path: Path, exc: OSError) -> QuadretargetError:
    return QuadretargetError(f"cannot write {path}: {exc.strerror or exc}")


def _replace_from_temp(path: Path, suffix: str, write: Callable[[str], Any]) -> Path:
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=STAGE_PREFIX, suffix=suffix, dir=path.parent)
        try:
            os.fchmod(fd, file_mode())
        finally:
            os.close(fd)
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise _write_error(path, exc) from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return path


def save_npz_atomic(path: str | Path, compressed: bool = False, **arrays) -> Path:
    """``np.savez`` (or ``savez_compressed``) of ``arrays`` to ``path``, atomically."""
    save = np.savez_compressed if compressed else np.savez
    return _replace_from_temp(Path(path), ".npz", lambda tmp: save(tmp, **arrays))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """``text`` (UTF-8) to ``path``, atomically."""
    return _replace_from_temp(Path(path), ".tmp",
                              lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_atomic(path: str | Path, suffix: str, write: Callable[[str], Any]) -> Path:
    """``write(tmp)`` writes the file at the temporary path ``tmp`` (ending in ``suffix``,
    in ``path``'s folder), which is then renamed to ``path``."""
    return _replace_from_temp(Path(path), suffix, write)


def _publish(tmp: Path, out: Path) -> None:
    """Move the staged folder's entries onto ``out``: one rename where ``out`` is new,
    else entry by entry (a sub-folder replaces the one of the same name)."""
    if not os.path.lexists(out):
        os.rename(tmp, out)
        return
    for f in sorted(tmp.iterdir()):
        dest = out / f.name
        if f.is_dir() and dest.is_dir() and not dest.is_symlink():
            shutil.rmtree(dest)
        os.replace(f, dest)


@contextmanager
def staged_dir(out: str | Path) -> Iterator[Path]:
    """Build output folder ``out`` in a temporary sibling, yielded; on success it is
    renamed onto ``out`` (an existing ``out`` keeps the entries the run did not write),
    on any exception (Ctrl-C and SIGTERM included) it is removed and ``out`` is untouched."""
    out = Path(out)
    parent = Path(os.path.abspath(out)).parent
    try:
        tmp = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=parent))
        os.chmod(tmp, dir_mode())
    except OSError as exc:
        raise QuadretargetError(f"cannot create a folder beside {out}: "
                                f"{exc.strerror or exc}") from None
    try:
        yield tmp
        try:
            _publish(tmp, out)
        except OSError as exc:
            raise _write_error(out, exc) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------- reading


def _size(n: float) -> str:
    return f"{n / MiB:.1f} MiB" if n >= MiB else f"{int(n)} bytes"


def read_bytes_bounded(path: str | Path, what: str, max_bytes: int) -> bytes:
    """The bytes of file ``path`` (``what`` names it in messages), at most ``max_bytes``."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            data = f.read(max_bytes + 1)
    except FileNotFoundError:
        raise QuadretargetError(f"{what} not found: {p}") from None
    except IsADirectoryError:
        raise QuadretargetError(f"{what} {p} is a folder, not a file") from None
    except OSError as exc:
        raise QuadretargetError(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise QuadretargetError(f"{what} {p} is larger than the limit of {_size(max_bytes)}")
    return data


def read_text_bounded(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """UTF-8 text of ``path``, at most ``max_bytes``."""
    data = read_bytes_bounded(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise QuadretargetError(f"{what} {path} is not UTF-8 text ({exc.reason} at byte "
                                f"{exc.start})") from None


_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = np.frombuffer(b"[]{}", dtype=np.uint8)


def json_depth(data: bytes) -> int:
    """Deepest nesting of arrays and objects in JSON text ``data`` (strings skipped)."""
    b = np.frombuffer(_JSON_STRING.sub(b'""', data), dtype=np.uint8)
    brackets = b[np.isin(b, _BRACKETS)]
    step = np.where((brackets == ord("[")) | (brackets == ord("{")), 1, -1).astype(np.int32)
    return int(np.cumsum(step).max(initial=0))


def parse_json_bounded(data: bytes | str, where: str, max_bytes: int = MAX_JSON_BYTES,
                       max_depth: int = MAX_JSON_DEPTH) -> Any:
    """JSON ``data`` parsed, refused (``where`` names it) above ``max_bytes`` or nested
    deeper than ``max_depth``, or when it is not valid JSON."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    if len(raw) > max_bytes:
        raise QuadretargetError(f"{where} is larger than the limit of {_size(max_bytes)}")
    depth = json_depth(raw)
    if depth > max_depth:
        raise QuadretargetError(f"{where} is nested {depth} levels deep (the limit is"
                                f" {max_depth})")
    try:
        return json.loads(raw)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError and bad UTF-8
        raise QuadretargetError(f"{where} is not valid JSON: {exc}") from None


def read_json_bounded(path: str | Path, what: str, max_bytes: int = MAX_JSON_BYTES,
                      max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The JSON file ``path`` (see :func:`parse_json_bounded`)."""
    data = read_bytes_bounded(path, what, max_bytes)
    return parse_json_bounded(data, f"{what} {path}", max_bytes, max_depth)


# what reading a damaged archive raises (zlib.error: bad deflate data)
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError,
               NotImplementedError)


@contextmanager
def _entry_errors(where: str, what: str) -> Iterator[None]:
    """Errors of reading one archive entry (``what``) as one QuadretargetError."""
    try:
        yield
    except QuadretargetError:
        raise
    except KeyError:
        raise QuadretargetError(f"{where}: no {what}") from None
    except _ZIP_ERRORS as exc:
        raise QuadretargetError(f"{where}: {what} is corrupt ({exc})") from None


def read_zip_entry(zf: zipfile.ZipFile, name: str, where: str, max_bytes: int) -> bytes:
    """Entry ``name`` of an open archive, at most ``max_bytes`` (by its declared and its
    actual size)."""
    with _entry_errors(where, f"entry {name!r}"):
        info = zf.getinfo(name)
        if info.file_size > max_bytes:
            raise QuadretargetError(f"{where}: entry {name!r} holds {_size(info.file_size)},"
                                    f" more than the limit of {_size(max_bytes)}")
        with zf.open(info) as f:
            data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise QuadretargetError(f"{where}: entry {name!r} is larger than the limit of"
                                f" {_size(max_bytes)}")
    return data


def _npy_header(f: IO[bytes], where: str, name: str) -> tuple[tuple[int, ...], np.dtype, bool]:
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, OSError, EOFError, SyntaxError) as exc:
        raise QuadretargetError(f"{where}: array {name!r} has no valid .npy header ({exc})"
                                ) from None
    return tuple(int(s) for s in shape), np.dtype(dtype), bool(fortran)


def load_npy_entry(zf: zipfile.ZipFile, name: str, where: str,
                   max_bytes: int = MAX_ARRAY_BYTES) -> np.ndarray:
    """The ``.npy`` array stored as entry ``name`` of an open archive: its header is read
    first, and an object dtype, a negative shape or more than ``max_bytes`` of data (or
    more than the entry holds) is refused before the array is allocated."""
    label = name.removesuffix(".npy")
    with _entry_errors(where, f"array {label!r}"):
        info = zf.getinfo(name)
        with zf.open(info) as f:
            shape, dtype, fortran = _npy_header(f, where, label)
            if dtype.hasobject:
                raise QuadretargetError(f"{where}: array {label!r} holds Python objects"
                                        " (not read)")
            if any(s < 0 for s in shape):
                raise QuadretargetError(f"{where}: array {label!r} has shape {shape}")
            nbytes = math.prod(shape) * dtype.itemsize
            if nbytes > max_bytes:
                raise QuadretargetError(
                    f"{where}: array {label!r} of shape {shape} ({dtype}) would need"
                    f" {_size(nbytes)}, more than the limit of {_size(max_bytes)}")
            if nbytes > info.file_size:
                raise QuadretargetError(
                    f"{where}: array {label!r} claims shape {shape} ({_size(nbytes)}) but"
                    f" the entry holds {_size(info.file_size)}")
            data = f.read(nbytes)
    if len(data) != nbytes:
        raise QuadretargetError(f"{where}: array {label!r} is truncated")
    arr = np.frombuffer(data, dtype=dtype)
    return arr.reshape(shape, order="F" if fortran else "C").copy()


def open_zip(path: str | Path | BinaryIO, where: str) -> zipfile.ZipFile:
    """An archive opened for reading; not a zip (a text file, say) is one clear error."""
    try:
        return zipfile.ZipFile(path)
    except FileNotFoundError:
        raise QuadretargetError(f"{where}: not found") from None
    except IsADirectoryError:
        raise QuadretargetError(f"{where} is a folder, not a file") from None
    except (zipfile.BadZipFile, EOFError, ValueError):
        raise QuadretargetError(f"cannot read {where}: not a zip archive") from None
    except OSError as exc:
        raise QuadretargetError(f"cannot read {where}: {exc.strerror or exc}") from None


def load_npz_bounded(path: str | Path, what: str, max_array_bytes: int = MAX_ARRAY_BYTES,
                     max_total_bytes: int = MAX_NPZ_BYTES,
                     max_entries: int = MAX_NPZ_ENTRIES) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` file ``path`` (``what`` names it in messages), each
    checked by :func:`load_npy_entry`, their total at most ``max_total_bytes``; no
    pickles are ever loaded."""
    p = Path(path)
    where = f"{what} {p}"
    if not p.is_file():
        raise QuadretargetError(f"{what} not found: {p}" if not os.path.lexists(p)
                                else f"{where} is not a file")
    with open_zip(p, where) as zf:
        names = [n for n in zf.namelist() if not n.endswith("/")]
        if len(names) > max_entries:
            raise QuadretargetError(f"{where} holds {len(names)} entries (the limit is"
                                    f" {max_entries})")
        out: dict[str, np.ndarray] = {}
        total = 0
        for name in names:
            if not name.endswith(".npy"):
                raise QuadretargetError(f"{where}: entry {name!r} is not an array (.npy)")
            arr = load_npy_entry(zf, name, where, min(max_array_bytes,
                                                      max_total_bytes - total))
            total += arr.nbytes
            out[name.removesuffix(".npy")] = arr
    return out
