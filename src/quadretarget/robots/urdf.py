"""What the robot builder reads from a URDF's XML itself (not through Pinocchio): the root
link's inertial, the foot links' collision shapes, and a check that every link's mass and
inertia are physical. Every failure is a one-line :class:`QuadretargetError` naming the
file and the link.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.spatial import rot_zyx

# a principal moment below -this (kg m^2) is not round-off but a negative inertia
_INERTIA_TOL = 1e-9


def parse_urdf(urdf: Path) -> ET.Element:
    """The URDF's root element; one line where it cannot be read or is not a URDF."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise QuadretargetError(f"cannot read URDF {urdf}: {exc}") from None
    if root.tag != "robot":
        raise QuadretargetError(f"{urdf.name} is not a URDF (its root element is <{root.tag}>)")
    return root


def child(urdf: Path, el: ET.Element, path: str) -> ET.Element:
    """The first element at ``path`` under ``el``; a one-line error where the URDF lacks it."""
    found = el.find(path)
    if found is None:
        raise QuadretargetError(f"{urdf.name}: <{el.tag} name={el.get('name')!r}> has no <{path}>")
    return found


def attr(urdf: Path, el: ET.Element, name: str) -> str:
    """Attribute ``name`` of ``el``; a one-line error where the URDF lacks it."""
    value = el.get(name)
    if value is None:
        raise QuadretargetError(f"{urdf.name}: <{el.tag}> has no attribute {name!r}")
    return value


def _floats(urdf: Path, el: ET.Element, name: str, default: str, n: int) -> np.ndarray:
    text = el.get(name, default)
    try:
        values = np.array(text.split(), dtype=float)
    except ValueError:
        values = np.full(n + 1, np.nan)
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise QuadretargetError(f"{urdf.name}: <{el.tag}> {name}={text!r} is not {n} finite numbers")
    return values


def origin(urdf: Path, el: ET.Element) -> tuple[np.ndarray, np.ndarray]:
    """(xyz [3], R [3,3]) of ``el``'s ``<origin>`` (identity where it has none)."""
    o = el.find("origin")
    if o is None:
        return np.zeros(3), np.eye(3)
    xyz = _floats(urdf, o, "xyz", "0 0 0", 3)
    rpy = _floats(urdf, o, "rpy", "0 0 0", 3)
    return xyz, rot_zyx(rpy[::-1])  # URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)


def link_inertial(urdf: Path, link: ET.Element) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM [3] and inertia [3,3] (about the CoM, link axes) of ``link``; zeros where
    it has no ``<inertial>``. Raises where the numbers are not physical: a mass that is not
    finite or is negative, an inertia with non-finite entries or a negative principal
    moment."""
    inertial = link.find("inertial")
    name = link.get("name")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    text = attr(urdf, child(urdf, inertial, "mass"), "value")
    try:
        mass = float(text)
    except ValueError:
        mass = math.nan
    if not (math.isfinite(mass) and mass >= 0):
        raise QuadretargetError(f"{urdf.name}: link {name!r} has mass {text!r} (must be finite, >= 0)")
    xyz, rot = origin(urdf, inertial)
    el = child(urdf, inertial, "inertia")
    try:
        i = {k: float(el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    except ValueError:
        i = {"ixx": math.nan}
    local = np.array([[i.get("ixx", 0), i.get("ixy", 0), i.get("ixz", 0)],
                      [i.get("ixy", 0), i.get("iyy", 0), i.get("iyz", 0)],
                      [i.get("ixz", 0), i.get("iyz", 0), i.get("izz", 0)]], dtype=float)
    if not np.all(np.isfinite(local)) or np.linalg.eigvalsh(local).min() < -_INERTIA_TOL:
        raise QuadretargetError(f"{urdf.name}: link {name!r} has a non-physical inertia"
                                f" ({', '.join(f'{k}={v:g}' for k, v in i.items())})")
    return mass, xyz, rot @ local @ rot.T


def check_inertials(urdf: Path, root: ET.Element) -> None:
    """Every link's inertial physical (:func:`link_inertial`), the robot's mass positive."""
    total = sum(link_inertial(urdf, link)[0] for link in root.findall("link"))
    if not total > 0:
        raise QuadretargetError(f"{urdf.name}: the links' masses sum to {total:g} kg")


def root_link(urdf: Path, root: ET.Element) -> ET.Element:
    """The link no joint has as its child."""
    children = {attr(urdf, child(urdf, j, "child"), "link") for j in root.findall("joint")}
    roots = [el for el in root.findall("link") if el.get("name") not in children]
    if len(roots) != 1:
        raise QuadretargetError(f"{urdf.name}: {len(roots)} root links (a robot has one)")
    return roots[0]


def base_link_inertia(urdf: Path, root: ET.Element) -> tuple[str, float, np.ndarray, np.ndarray]:
    """Name, mass, CoM [3] and inertia [3,3] (about its CoM, link axes) of the root link."""
    link = root_link(urdf, root)
    mass, com, inertia = link_inertial(urdf, link)
    return attr(urdf, link, "name"), mass, com, inertia


def _mesh_half_extent(urdf: Path, mesh: ET.Element) -> float | None:
    """Half the smallest extent of a collision mesh's vertices (scaled), m; None where the
    mesh cannot be read (a format other than OBJ and STL)."""
    from quadretarget.robots.description import resolve_mesh
    from quadretarget.robots.meshes import read_mesh_vertices

    path = resolve_mesh(urdf, mesh.get("filename", ""))
    if path is None or path.suffix.lower() not in (".obj", ".stl"):
        return None
    scale = _floats(urdf, mesh, "scale", "1 1 1", 3)
    verts = read_mesh_vertices(path) * scale
    return float(0.5 * np.min(verts.max(axis=0) - verts.min(axis=0)))


def _shape_radius(urdf: Path, geom: ET.Element) -> float | None:
    """The contact radius of one collision shape (sphere or cylinder: its radius; box: half
    its smallest side; mesh: half its smallest extent), m."""
    shape = next(iter(geom), None)
    if shape is None:
        return None
    if shape.tag in ("sphere", "cylinder", "capsule"):
        return float(_floats(urdf, shape, "radius", "nan", 1)[0])
    if shape.tag == "box":
        return float(0.5 * _floats(urdf, shape, "size", "nan", 3).min())
    if shape.tag == "mesh":
        return _mesh_half_extent(urdf, shape)
    return None


def foot_shape(urdf: Path, root: ET.Element, link_name: str,
               radius: float | None = None) -> tuple[float, np.ndarray]:
    """The contact sphere of foot link ``link_name``: (radius, centre [3] in the link's
    frame). The link's collision spheres first (the one farthest from the link's origin,
    where a shank carries its foot), else its other shapes; ``radius`` (the description's
    ``foot_radius``) replaces the shape's own."""
    link = next((el for el in root.findall("link") if el.get("name") == link_name), None)
    if link is None:
        raise QuadretargetError(f"{urdf.name}: no foot link {link_name!r}")
    shapes = []
    for coll in link.findall("collision"):
        geom = coll.find("geometry")
        if geom is None:
            continue
        xyz, _ = origin(urdf, coll)
        is_sphere = next(iter(geom), ET.Element("none")).tag == "sphere"
        shapes.append((not is_sphere, -float(np.linalg.norm(xyz)), xyz, geom))
    if not shapes:
        if radius is not None:
            return radius, np.zeros(3)
        raise QuadretargetError(f"{urdf.name}: foot link {link_name!r} has no collision shape"
                                " (give foot_radius in the robot description)")
    shapes.sort(key=lambda s: (s[0], s[1]))
    _, _, centre, geom = shapes[0]
    r = radius if radius is not None else _shape_radius(urdf, geom)
    if r is None or not (math.isfinite(r) and r > 0):
        raise QuadretargetError(f"{urdf.name}: cannot tell the radius of foot link {link_name!r}"
                                " (give foot_radius in the robot description)")
    return float(r), centre
