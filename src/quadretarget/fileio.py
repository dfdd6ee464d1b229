"""Atomic file writes: a file appears whole under its name or not at all (write to a
temporary name in the same folder, then rename)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def _replace_from_temp(path: Path, suffix: str, write) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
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
