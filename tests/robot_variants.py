"""Robots that are not in the package, made from the packaged Go2's URDF for the tests: a
renamed copy, one scaled in size, one whose hind knees bend forward, one with collision
meshes behind ``package://`` paths, and broken ones. Each writes a URDF and its
description file into a folder and returns the description's path."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np

from quadretarget.robots.registry import BUILTIN_DIR

GO2_URDF = BUILTIN_DIR / "go2" / "urdf" / "go2.urdf"
FEET = ["FR_foot", "FL_foot", "RR_foot", "RL_foot"]


def go2_tree() -> ET.ElementTree:
    return ET.parse(GO2_URDF)


def write_robot(folder: Path, name: str, tree: ET.ElementTree | None = None,
                description: str | None = None) -> Path:
    """``tree`` (default the Go2's) as ``folder/urdf/<name>.urdf`` and its description
    ``folder/<name>.yaml`` (default: the Go2's feet and joint losses)."""
    (folder / "urdf").mkdir(parents=True, exist_ok=True)
    (tree or go2_tree()).write(folder / "urdf" / f"{name}.urdf")
    desc = folder / f"{name}.yaml"
    desc.write_text(description or (
        f"urdf: urdf/{name}.urdf\nfoot_links: [{', '.join(FEET)}]\n"
        "armature: [0.01, 0.01, 0.01]\njoint_damping: [0.001, 0.001, 0.001]\n"
        "joint_friction: [0.1, 0.1, 0.1]\n"))
    return desc


def _floats(text: str) -> np.ndarray:
    return np.array(text.split(), dtype=float)


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def scaled(factor: float) -> ET.ElementTree:
    """The Go2 geometrically scaled by ``factor``: lengths x f, masses x f^3, inertias x
    f^5, torque limits x f^4 (m g l), velocity limits x f^-0.5."""
    tree = go2_tree()
    for el in tree.getroot().iter():
        if el.tag == "origin":
            el.set("xyz", _fmt(_floats(el.get("xyz", "0 0 0")) * factor))
        elif el.tag == "mass":
            el.set("value", f"{float(el.get('value', '0')) * factor**3:.9g}")
        elif el.tag == "inertia":
            for k, v in list(el.attrib.items()):
                el.set(k, f"{float(v) * factor**5:.9g}")
        elif el.tag in ("box",):
            el.set("size", _fmt(_floats(el.get("size", "")) * factor))
        elif el.tag in ("sphere", "cylinder"):
            for k in ("radius", "length"):
                if el.get(k) is not None:
                    el.set(k, f"{float(el.get(k, '0')) * factor:.9g}")
        elif el.tag == "limit":
            if el.get("effort") is not None:
                el.set("effort", f"{float(el.get('effort', '0')) * factor**4:.9g}")
            if el.get("velocity") is not None:
                el.set("velocity", f"{float(el.get('velocity', '0')) * factor**-0.5:.9g}")
    return tree


def hind_knees_forward() -> ET.ElementTree:
    """The Go2 with its hind legs' thigh and knee ranges mirrored (their knees bend
    forward, the front ones back: a robot standing in an X)."""
    tree = go2_tree()
    for joint in tree.getroot().iter("joint"):
        if joint.get("name") in ("RR_calf_joint", "RL_calf_joint", "RR_thigh_joint",
                                 "RL_thigh_joint"):
            lim = joint.find("limit")
            assert lim is not None
            lo, hi = float(lim.get("lower", "0")), float(lim.get("upper", "0"))
            lim.set("lower", f"{-hi:.9g}")
            lim.set("upper", f"{-lo:.9g}")
    return tree


def _box_obj(size: np.ndarray) -> str:
    hx, hy, hz = 0.5 * size
    verts = [(sx * hx, sy * hy, sz * hz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    return "".join(f"v {x} {y} {z}\n" for x, y, z in verts) + \
        "".join("f " + " ".join(map(str, f)) + "\n" for f in faces)


def with_mesh_collisions(folder: Path, package: str = "go2_meshes") -> ET.ElementTree:
    """The Go2 with every collision box (trunk and thighs) replaced by an OBJ mesh of the
    same box, named by ``package://<package>/meshes/...`` (the package folder written
    beside the URDF's folder, as a ROS workspace holds it), and every visual mesh named
    by a ``package://`` path that does not exist."""
    tree = go2_tree()
    meshes = folder / package / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    n = 0
    for link in tree.getroot().iter("link"):
        for coll in link.findall("collision"):
            geom = coll.find("geometry")
            box = None if geom is None else geom.find("box")
            if geom is None or box is None:
                continue
            name = f"box{n}.obj"
            n += 1
            (meshes / name).write_text(_box_obj(_floats(box.get("size", ""))))
            geom.remove(box)
            ET.SubElement(geom, "mesh", filename=f"package://{package}/meshes/{name}")
        for vis in link.findall("visual"):
            for mesh in vis.iter("mesh"):
                mesh.set("filename", f"package://{package}/meshes/visual/missing.dae")
    return tree


def edited(change: Callable[[ET.Element], None]) -> ET.ElementTree:
    """The Go2's URDF with ``change`` applied to its root element."""
    tree = go2_tree()
    change(tree.getroot())
    return tree


def set_mass(link_name: str, value: str) -> Callable[[ET.Element], None]:
    def change(root: ET.Element) -> None:
        for link in root.iter("link"):
            if link.get("name") == link_name:
                mass = link.find("inertial/mass")
                assert mass is not None
                mass.set("value", value)
    return change


def fix_joint(joint_name: str) -> Callable[[ET.Element], None]:
    """Make ``joint_name`` a fixed joint (its leg then has 2 movable joints)."""
    def change(root: ET.Element) -> None:
        for joint in root.iter("joint"):
            if joint.get("name") == joint_name:
                joint.set("type", "fixed")
    return change
