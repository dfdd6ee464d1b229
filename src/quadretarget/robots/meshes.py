"""Collision mesh files: their vertices (OBJ and STL), for the foot radius of a mesh foot
(:mod:`quadretarget.robots.urdf`) and PyBullet's hull copies (:mod:`quadretarget.sim.collision`)."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError


def read_mesh_vertices(path: str | os.PathLike) -> np.ndarray:
    """(N, 3) vertices of an OBJ (every ``v`` line, all objects) or STL (binary or ASCII)
    file, in the file's own units."""
    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".obj":
            rows = []
            with open(path, encoding="utf-8", errors="replace") as fh:
                for line in fh:
                    if line.startswith("v "):
                        rows.append(line.split()[1:4])
            verts = np.array(rows, dtype=float)
        elif suffix == ".stl":
            verts = _stl_vertices(path.read_bytes())
        else:
            raise QuadretargetError(f"unsupported collision mesh format: {path.name}")
    except (OSError, ValueError) as exc:
        raise QuadretargetError(f"cannot read collision mesh {path}: {exc}") from None
    if verts.ndim != 2 or verts.shape[0] < 4 or verts.shape[1] != 3:
        raise QuadretargetError(f"collision mesh {path} has fewer than 4 vertices")
    if not np.all(np.isfinite(verts)):
        raise QuadretargetError(f"collision mesh {path} has non-finite vertices")
    return verts


def _stl_vertices(data: bytes) -> np.ndarray:
    if len(data) >= 84:
        n = struct.unpack("<I", data[80:84])[0]
        if len(data) == 84 + 50 * n:  # binary
            rec = np.dtype([("n", "<f4", 3), ("v", "<f4", 9), ("a", "<u2")])
            tri = np.frombuffer(data, dtype=rec, count=n, offset=84)
            return tri["v"].reshape(-1, 3).astype(float)
    rows = [
        line.split()[1:4]
        for line in data.decode("ascii", errors="replace").splitlines()
        if line.strip().startswith("vertex")
    ]
    return np.array(rows, dtype=float)
