"""Convex-hull collision meshes for PyBullet: hull geometry, URDF copy, unchanged contacts."""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from quadretarget.errors import QuadretargetError
from quadretarget.robots import get_robot
from quadretarget.sim.collision import (
    fibonacci_directions,
    hull_error,
    hull_urdf,
    read_mesh_vertices,
    reduced_hull,
    write_hull_obj,
)
from quadretarget.sim.pybullet_sim import PybulletSimulator
from quadretarget.spatial import rot_from_quat


def _collision_meshes(urdf: Path) -> list[Path]:
    out = []
    for coll in ET.parse(urdf).getroot().iter("collision"):
        for mesh in coll.iter("mesh"):
            out.append((urdf.parent / mesh.get("filename")).resolve())
    return sorted(set(out))


def test_exact_hull_has_the_points_support_function() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(400, 3)) * [0.1, 0.05, 0.02]
    hull = reduced_hull(pts, max_vertices=10_000)
    assert len(hull.vertices) == len(ConvexHull(pts).vertices)
    assert hull_error(pts, hull) == pytest.approx(0.0, abs=1e-15)


def test_reduced_hull_is_inner_and_close() -> None:
    rng = np.random.default_rng(1)
    d = rng.normal(size=(5000, 3))
    pts = 0.1 * d / np.linalg.norm(d, axis=1, keepdims=True)  # sphere, radius 0.1
    hull = reduced_hull(pts, max_vertices=96)
    assert len(hull.vertices) <= 96
    # inner: every kept vertex is an input point; support error of a sphere sampled with
    # ~90 directions is r (1 - cos(spacing/2)) with spacing ~ sqrt(4 pi / 90) ~ 0.37 rad
    assert set(map(tuple, hull.points[hull.vertices])) <= set(map(tuple, pts))
    err = hull_error(pts, hull)
    assert 0.0 < err < 0.1 * (1 - np.cos(0.3))
    # the six axis extremes are always kept
    for axis in np.vstack([np.eye(3), -np.eye(3)]):
        assert np.max(hull.points[hull.vertices] @ axis) == np.max(pts @ axis)


def test_fibonacci_directions_are_unit_and_spread() -> None:
    dirs = fibonacci_directions(200)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    assert abs(np.mean(dirs[6:], axis=0)).max() < 0.02


def test_hull_obj_round_trip_faces_outward(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, size=(300, 3)) * [0.2, 0.1, 0.05] + [1.0, 2.0, 3.0]
    hull = reduced_hull(pts, max_vertices=40)
    path = tmp_path / "h.obj"
    write_hull_obj(hull, path)
    verts = read_mesh_vertices(path)
    assert len(verts) == len(hull.vertices)
    centre = verts.mean(axis=0)
    faces = [
        [int(i) - 1 for i in line.split()[1:]]
        for line in path.read_text().splitlines()
        if line.startswith("f ")
    ]
    assert len(faces) == len(hull.simplices)
    for a, b, c in faces:
        normal = np.cross(verts[b] - verts[a], verts[c] - verts[a])
        assert normal @ (verts[a] - centre) > 0


def test_mesh_readers_reject_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "x.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\n")
    with pytest.raises(QuadretargetError, match="fewer than 4"):
        read_mesh_vertices(bad)
    with pytest.raises(QuadretargetError, match="unsupported"):
        read_mesh_vertices(tmp_path / "x.dae")
    with pytest.raises(QuadretargetError, match="cannot read"):
        read_mesh_vertices(tmp_path / "missing.stl")


@pytest.mark.parametrize("name", ["mini_cheetah", "laikago"])
def test_robot_hulls_are_within_a_few_millimetres(name: str) -> None:
    """Every collision mesh (OBJ and STL) of the robot: at most 96 hull vertices, support
    function within 5 mm of the raw mesh's (links are 5-30 cm)."""
    urdf = get_robot(name).urdf_path
    meshes = _collision_meshes(urdf)
    assert meshes
    for mesh in meshes:
        verts = read_mesh_vertices(mesh)
        hull = reduced_hull(verts)
        assert len(hull.vertices) <= 96
        assert 0.0 <= hull_error(verts, hull) < 0.005, mesh.name


def test_hull_urdf_copy_keeps_everything_but_collision_meshes(tmp_path, monkeypatch) -> None:
    # a private temporary folder: other processes' copies in the shared one are not ours
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    robot = get_robot("mini_cheetah")
    before = set(Path(tempfile.gettempdir()).glob("quadretarget-urdf-*"))
    path, tmp = hull_urdf(robot.urdf_path)
    try:
        assert tmp in path.parents and Path(tempfile.gettempdir()) in tmp.parents
        orig = ET.parse(robot.urdf_path).getroot()
        copy = ET.parse(path).getroot()
        assert [j.get("name") for j in orig.iter("joint")] == [
            j.get("name") for j in copy.iter("joint")
        ]
        for a, b in zip(orig.iter("inertial"), copy.iter("inertial")):
            assert ET.tostring(a) == ET.tostring(b)
        def spheres(root):
            return [s.get("radius") for c in root.iter("collision") for s in c.iter("sphere")]

        assert spheres(copy) == spheres(orig) and len(spheres(copy)) == 4
        for coll in copy.iter("collision"):
            for mesh in coll.iter("mesh"):  # beside the copy, named relative to it
                assert not Path(mesh.get("filename")).is_absolute()
                assert (path.parent / mesh.get("filename")).is_file()
                assert (path.parent / mesh.get("filename")).parent == tmp
        for vis in copy.iter("visual"):
            for mesh in vis.iter("mesh"):
                assert Path(mesh.get("filename")).is_file()
    finally:
        import shutil

        shutil.rmtree(tmp)
    # the simulator removes its copy once PyBullet has loaded it
    sim = PybulletSimulator(robot)
    sim.close()
    assert set(Path(tempfile.gettempdir()).glob("quadretarget-urdf-*")) == before


def _min_link_distances(sim: PybulletSimulator) -> np.ndarray:
    c = sim._client
    out = []
    for link in [-1, *sim._links]:
        pts = c.getClosestPoints(sim._robot_id, sim._plane, 0.5, linkIndexA=link)
        out.append(min((p[8] for p in pts), default=np.inf))
    return np.array(out)


@pytest.mark.parametrize("name", ["mini_cheetah", "laikago"])
def test_floor_contacts_match_the_raw_meshes(name: str) -> None:
    """Random poses near the floor: every link's distance to the floor agrees with the raw
    meshes within the hull error, the feet (spheres) exactly, and body/foot contact flags
    agree wherever no link is within 5 mm of the floor's surface."""
    robot = get_robot(name)
    raw = PybulletSimulator(robot, hull_collision=False)
    hull = PybulletSimulator(robot, hull_collision=True)
    assert raw._links == hull._links and raw._feet == hull._feet
    rng = np.random.default_rng(3)
    q0 = np.asarray(robot.nominal_q, dtype=float)
    n_body = n_clear = 0
    feet_rows = [1 + raw._links.index(f) for f in raw._feet]
    for _ in range(40):
        eul = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        q = q0 + rng.uniform(-0.8, 0.8, 12)
        height = rng.uniform(0.02, 0.45)
        for sim in (raw, hull):
            sim.reset(np.array([0.0, 0.0, height]), eul, q)
        d_raw, d_hull = _min_link_distances(raw), _min_link_distances(hull)
        near = d_raw < 0.2
        # inner approximation: the hull is never closer to the floor, and at most 5 mm farther
        assert np.all(d_hull[near] >= d_raw[near] - 1e-4)
        assert np.all(d_hull[near] <= d_raw[near] + 0.005)
        np.testing.assert_allclose(d_hull[feet_rows], d_raw[feet_rows], atol=1e-6)
        s_raw, s_hull = raw.state(), hull.state()
        np.testing.assert_allclose(s_hull.base_pos, s_raw.base_pos, atol=1e-9)
        np.testing.assert_allclose(s_hull.foot_pos, s_raw.foot_pos, atol=1e-9)
        if np.all(np.abs(d_raw) > 0.005):
            n_clear += 1
            assert s_hull.body_contact == s_raw.body_contact
            np.testing.assert_array_equal(s_hull.foot_contact, s_raw.foot_contact)
            n_body += s_raw.body_contact
    raw.close()
    hull.close()
    assert n_clear >= 10 and n_body >= 3  # both outcomes were exercised


def _poses(robot) -> tuple:
    """(base position, Euler angles) of the trajectory tests: standing just above the
    floor, and dropped from 0.3 m turned over (it lands on its body)."""
    return ((np.array([0, 0, robot.nominal_height + 0.005]), np.zeros(3)),
            (np.array([0, 0, 0.3]), np.array([0.0, 0.0, 2.0])))


def _stand_or_drop(sim, base, eul, q0) -> list:
    """300 control steps of joint PD to ``q0`` from the pose; the states, then closed."""
    sim.reset(base, eul, q0)
    states = []
    for _ in range(300):
        s = sim.state()
        states.append(s)
        sim.step(60.0 * (q0 - s.q) - 2.0 * s.qd)
    sim.close()
    return states


@pytest.mark.slow
def test_standing_and_falling_agree_with_the_raw_meshes() -> None:
    """The Mini Cheetah standing under PD and dropped on its back: same trajectory within a
    millimetre / a few millidegrees, same contact flags at every step."""
    robot = get_robot("mini_cheetah")
    q0 = np.asarray(robot.nominal_q, dtype=float)
    for base, eul in _poses(robot):
        traj = []
        for hull in (False, True):
            sim = PybulletSimulator(robot, hull_collision=hull)
            traj.append(_stand_or_drop(sim, base, eul, q0))
        for a, b in zip(*traj):
            assert a.body_contact == b.body_contact
            np.testing.assert_array_equal(a.foot_contact, b.foot_contact)
        a, b = traj[0][-1], traj[1][-1]
        assert abs(a.base_pos[2] - b.base_pos[2]) < 0.002
        Rrel = rot_from_quat(a.base_quat).T @ rot_from_quat(b.base_quat)
        assert np.arccos(np.clip((np.trace(Rrel) - 1) / 2, -1, 1)) < 0.02


def test_dropping_speculative_contacts_leaves_standing_and_falling_unchanged() -> None:
    """Links other than the feet have no speculative contacts (contact processing
    threshold 0, not PyBullet's 1 mm): the Mini Cheetah standing under PD and dropped on
    its back moves as it does with PyBullet's threshold, with the same contact flags at
    every step; within 0.1 mm until a body link hits the floor (a speculative contact
    acts only on a link closing the gap at over 1 m/s), within 2 mm after."""
    robot = get_robot("mini_cheetah")
    q0 = np.asarray(robot.nominal_q, dtype=float)
    touched = []
    for base, eul in _poses(robot):
        traj = []
        for speculative in (0.001, None):
            sim = PybulletSimulator(robot)
            c, rid = sim._client, sim._robot_id
            if speculative is not None:  # PyBullet's own threshold back on
                for link in [-1, *sim._links]:
                    if link not in sim._feet:
                        c.changeDynamics(rid, link, contactProcessingThreshold=speculative)
                sim._initial_state = c.saveState()
            traj.append(_stand_or_drop(sim, base, eul, q0))
        hit = False
        for a, b in zip(*traj):
            assert a.body_contact == b.body_contact
            np.testing.assert_array_equal(a.foot_contact, b.foot_contact)
            hit = hit or a.body_contact
            np.testing.assert_allclose(a.base_pos, b.base_pos, atol=0.002 if hit else 1e-4)
        touched.append(any(s.body_contact for s in traj[0]))
    assert touched == [False, True]  # standing on the feet; the drop lands on the body
