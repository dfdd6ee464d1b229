"""Light collision geometry for PyBullet: a URDF copy whose collision meshes are convex hulls.

PyBullet turns every (non-concave) collision mesh into a convex shape over *all* its
vertices: the Mini Cheetah's meshes have 2 400-11 000 vertices each, the Laikago's calves
11 000 (STL), and its chassis is a 48-piece convex decomposition. Every physics step runs
GJK/EPA and polyhedral clipping against those shapes wherever a link's bounding box
overlaps the floor's, which made PyBullet several times slower than the robots' dynamics
need.

:func:`hull_urdf` writes, into a fresh temporary directory, a copy of a URDF in which every
collision ``<mesh>`` is replaced by one OBJ holding the convex hull of the mesh's vertices
(all pieces of a multi-piece OBJ together), reduced to at most ``max_vertices`` vertices
when the exact hull has more (the extreme vertices along a fixed, evenly spread set of
directions, always including the six axis directions). Nothing else changes: inertials,
joints, primitives (the feet are spheres already), scale attributes and origins are kept
as written (a link without ``<inertial>`` gets an explicit zero mass, as the other tools
read it), and visual meshes point to the original files; a visual whose mesh file is not
there is dropped (PyBullet refuses a URDF that names one; users' URDFs often name the
visual meshes of a ROS package they do not have). Mesh paths, ``package://`` or relative,
are resolved as :func:`quadretarget.robots.description.resolve_mesh` says.

Why the floor contacts stay the same: a set of points touches or penetrates the half-space
below a plane exactly when its convex hull does, with the same deepest point, because both
have the same support function. The exact hull therefore leaves every link-floor contact
test unchanged (the fall detector's ``body_contact`` included); the reduced hull is an
inner approximation whose support function differs by at most :func:`hull_error`
(reported by the function, checked in the tests to be a few millimetres, well below the
links' sizes). With the legs' self-collision on (the simulators' default) two legs' links
collide as their hulls do: a link's hull contains the link's own (concave) mesh, so legs
touch up to the hull's gaps (the space a concave link encloses) and the same few
millimetres of the reduced hull's inner approximation.

:func:`cached_hull_urdf` keeps that copy in ``hulls/<urdf>-<key>/`` under
:func:`quadretarget.fileio.user_cache_dir` (``key``: the URDF's bytes, its collision
meshes' path, size and time, ``max_vertices`` and this module's source), so a run neither
imports ``scipy.spatial`` (~0.3 s) nor computes the hulls (~0.1 s) once it is there. The
copy names its hull files relative to its own folder, so the folder can be moved into
place whole.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.robots.meshes import read_mesh_vertices

if TYPE_CHECKING:  # pragma: no cover
    from scipy.spatial import ConvexHull

MAX_HULL_VERTICES = 96  # per collision mesh; the Mini Cheetah's exact hulls have 294-672
HULL_CACHE_SUBDIR = "hulls"


def fibonacci_directions(n: int) -> np.ndarray:
    """(n + 6, 3) unit vectors: the six axis directions and ``n`` evenly spread ones."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z * z)
    spread = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    return np.vstack([np.eye(3), -np.eye(3), spread])


def reduced_hull(verts: np.ndarray, max_vertices: int = MAX_HULL_VERTICES) -> ConvexHull:
    """Convex hull of ``verts`` (N, 3); when it has more than ``max_vertices`` vertices,
    the hull of the extreme vertices along evenly spread directions instead (an inner
    approximation with at most ``max_vertices`` vertices)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(verts)
        pts = verts[hull.vertices]
        if len(pts) <= max_vertices:
            return ConvexHull(pts)
        n_dir = max_vertices
        while True:
            dirs = fibonacci_directions(n_dir - 6)
            keep = np.unique(np.argmax(pts @ dirs.T, axis=0))
            if len(keep) <= max_vertices or n_dir <= 12:
                return ConvexHull(pts[keep])
            n_dir -= max(1, (len(keep) - max_vertices) // 2)
    except QhullError as exc:
        raise QuadretargetError(f"degenerate collision mesh: {str(exc).splitlines()[0]}") from None


def hull_error(verts: np.ndarray, hull: ConvexHull, n_dir: int = 2000) -> float:
    """Largest difference, over ``n_dir`` spread directions, between the support functions
    of the point set and of ``hull`` (m in the mesh's units); 0 for the exact hull."""
    dirs = fibonacci_directions(n_dir)
    full = np.max(verts @ dirs.T, axis=0)
    approx = np.max(hull.points[hull.vertices] @ dirs.T, axis=0)
    return float(np.max(full - approx))


def write_hull_obj(hull: ConvexHull, path: Path) -> None:
    """The hull's vertices and outward triangles as a one-object OBJ file."""
    used = hull.vertices
    index = {int(v): i + 1 for i, v in enumerate(used)}
    pts = hull.points
    lines = ["o hull"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in pts[used]]
    for tri, eq in zip(hull.simplices, hull.equations):
        a, b, c = (int(v) for v in tri)
        normal = np.cross(pts[b] - pts[a], pts[c] - pts[a])
        if normal @ eq[:3] < 0:  # orient counter-clockwise seen from outside
            b, c = c, b
        lines.append(f"f {index[a]} {index[b]} {index[c]}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def hull_urdf(
    urdf_path: str | os.PathLike, max_vertices: int = MAX_HULL_VERTICES,
    parent: str | os.PathLike | None = None,
) -> tuple[Path, Path]:
    """Write the hull copy of ``urdf_path`` (see the module docstring) into a new temporary
    directory (in ``parent``, default the system's temporary folder); returns (urdf copy,
    that directory). The caller removes the directory (:func:`shutil.rmtree`) once the URDF
    is loaded: PyBullet reads every file at load."""
    urdf_path = Path(urdf_path)
    try:
        tree = ET.parse(urdf_path)
    except (OSError, ET.ParseError) as exc:
        raise QuadretargetError(f"cannot read URDF {urdf_path}: {exc}") from None
    root = tree.getroot()
    tmp = Path(tempfile.mkdtemp(prefix="quadretarget-urdf-", dir=parent))
    try:
        hulls: dict[str, str] = {}
        for link in root.iter("link"):
            if link.find("inertial") is None:  # massless, as in Pinocchio and MuJoCo
                _massless(link)
            for kind in ("visual", "collision"):
                for elem in link.findall(kind):
                    for mesh in elem.iter("mesh"):
                        src = _resolve(urdf_path, mesh.get("filename", ""), kind == "collision")
                        if src is None:  # a visual mesh that is not there: no visual
                            link.remove(elem)
                            break
                        if kind == "visual":
                            mesh.set("filename", str(src))
                            continue
                        if str(src) not in hulls:
                            verts = read_mesh_vertices(src)
                            out = tmp / f"hull{len(hulls):02d}_{src.stem}.obj"
                            write_hull_obj(reduced_hull(verts, max_vertices), out)
                            hulls[str(src)] = out.name  # beside the copy
                        mesh.set("filename", hulls[str(src)])
        out_urdf = tmp / urdf_path.name
        tree.write(out_urdf, encoding="utf-8", xml_declaration=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_urdf, tmp


def _hull_key(urdf_path: Path, max_vertices: int) -> str | None:
    """The cache key (hex) of the hull copy of ``urdf_path``; None where the URDF, a
    collision mesh or this module cannot be read (:func:`hull_urdf` then reports it)."""
    from quadretarget.robots.description import resolve_mesh

    try:
        data = urdf_path.read_bytes()
        root = ET.fromstring(data)
        meshes = []
        for coll in root.iter("collision"):
            for mesh in coll.iter("mesh"):
                src = resolve_mesh(urdf_path, mesh.get("filename", ""))
                if src is None:
                    return None
                st = os.stat(src)
                meshes.append([str(src), st.st_size, st.st_mtime_ns])
        code = b"".join(Path(str(sys.modules[m].__file__)).read_bytes()
                        for m in (__name__, read_mesh_vertices.__module__))
    except (OSError, ET.ParseError):
        return None
    h = hashlib.sha256(data)
    h.update(code)
    h.update(json.dumps([meshes, int(max_vertices)]).encode())
    return h.hexdigest()[:32]


def cached_hull_urdf(
    urdf_path: str | os.PathLike, max_vertices: int = MAX_HULL_VERTICES
) -> Path | None:
    """The hull copy of ``urdf_path`` kept in the cache folder (module docstring), written
    there by :func:`hull_urdf` on first use; None where the cache cannot hold it (then the
    caller makes a temporary copy)."""
    from quadretarget.fileio import user_cache_dir

    urdf_path = Path(urdf_path)
    key = _hull_key(urdf_path, max_vertices)
    if key is None:
        return None
    root = user_cache_dir() / HULL_CACHE_SUBDIR
    folder = root / f"{urdf_path.stem}-{key}"
    out = folder / urdf_path.name
    if out.is_file():
        return out
    try:
        root.mkdir(parents=True, exist_ok=True)
        _, tmp = hull_urdf(urdf_path, max_vertices, parent=root)
    except OSError:
        return None
    try:
        os.rename(tmp, folder)  # whole, or not at all
    except OSError:  # another process put it there first, or the cache is read-only
        shutil.rmtree(tmp, ignore_errors=True)
    return out if out.is_file() else None


def _massless(link: ET.Element) -> None:
    """Give ``link`` (which has no ``<inertial>``) a zero mass: PyBullet's importer would
    give it 1 kg (the Go2's eight lower-calf collision links: 8 kg on a 15 kg robot)."""
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "mass", value="0")
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")


def _resolve(urdf: Path, filename: str, required: bool = True) -> Path | None:
    """The mesh file ``filename`` of ``urdf`` names
    (:func:`quadretarget.robots.description.resolve_mesh`); a missing one is an error where
    ``required`` (a collision mesh), else None."""
    from quadretarget.robots.description import resolve_mesh

    path = resolve_mesh(urdf, filename)
    if path is None and required:
        raise QuadretargetError(f"{urdf.name}: collision mesh {filename!r} not found")
    return path
