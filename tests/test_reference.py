"""Reference type, the original CSV format and the built-in gaits."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.reference import ContactSchedule, Reference
from quadretarget.reference.gait import make_gait
from quadretarget.robots import get_robot
from quadretarget.robots.kinematics import foot_position


@pytest.fixture(scope="module")
def trot():
    return make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=3.0)


def test_schedule_from_samples_round_trip():
    t = np.arange(10) * 0.1
    c = np.array([[1, 1, 1, 1]] * 3 + [[1, 0, 0, 1]] * 4 + [[0, 1, 1, 0]] * 3, bool)
    s = ContactSchedule.from_samples(t, c)
    assert s.n_phases == 3
    np.testing.assert_allclose(s.start, [0, 0.3, 0.7])
    np.testing.assert_allclose(s.end, [0.3, 0.7, 1.0])
    np.testing.assert_array_equal(s.contact_at(t), c)


def test_schedule_one_time_is_the_array_lookup():
    """contact_at of one float (bisect, the closed loop's) is the searchsorted row of the
    same time: at, between and beyond the phase ends, before the start, and NaN."""
    contact = np.array([[1, 0, 0, 1], [1, 1, 1, 1], [0, 1, 1, 0], [1, 1, 1, 1]], bool)
    s = ContactSchedule(contact, np.array([0.0, 0.1, 0.35, 0.6]), np.array([0.1, 0.35, 0.6, 1.0]))
    times = [-1.0, 0.0, 0.05, 0.1, 0.1 - 1e-15, 0.35, 0.5999, 0.6, 1.0, 2.0, float("nan")]
    times += np.random.default_rng(2).uniform(-0.2, 1.2, 200).tolist()
    for t in times:
        np.testing.assert_array_equal(s.contact_at(t), s.contact_at(np.array([t]))[0])


def test_schedule_rejects_no_stance_and_gaps():
    with pytest.raises(QuadretargetError, match="no stance"):
        ContactSchedule(np.zeros((2, 4), bool), np.array([0, 1.0]), np.array([1.0, 2.0]))
    with pytest.raises(QuadretargetError, match="contiguous"):
        ContactSchedule(np.ones((2, 4), bool), np.array([0, 1.5]), np.array([1.0, 2.0]))


@pytest.mark.parametrize("gait, pairs", [("trot", [(0, 3), (1, 2)]), ("pace", [(0, 2), (1, 3)]),
                                          ("bound", [(0, 1), (2, 3)])])
def test_gait_patterns(gait, pairs):
    ref = make_gait(get_robot("a1"), gait, speed=0.4, duration=2.0)
    walking = ref.schedule.contacts[1:]
    for a, b in pairs:
        np.testing.assert_array_equal(walking[:, a], walking[:, b])
    assert np.all(walking.sum(axis=1) == 2)


def test_gait_kinematics_consistent(trot):
    # stance footholds fixed in the world and on the ground; CoM moves at the reference velocity
    feet = trot.pos[:, None, :] + trot.foot_rel
    for leg in range(4):
        st = trot.contact[:, leg]
        runs = np.split(np.flatnonzero(st), np.flatnonzero(np.diff(np.flatnonzero(st)) > 1) + 1)
        for run in runs:
            assert np.ptp(feet[run, leg], axis=0).max() < 1e-9
    np.testing.assert_allclose(feet[trot.contact][:, 2], get_robot("mini_cheetah").foot_radius)
    np.testing.assert_allclose(np.diff(trot.pos[:, 0]) / trot.dt,
                               0.5 * (trot.vel[1:, 0] + trot.vel[:-1, 0]), atol=1e-9)
    assert trot.vel[-1, 0] == pytest.approx(0.5)


def test_state24_uses_feet_in_stance_and_joints_in_swing(trot):
    t = 1.0
    x = trot.state24_at(t)
    c = trot.contact_at(t)
    r = trot.interp(t)
    for leg in range(4):
        expect = r["pos"][0] + r["foot_rel"][0, leg] if c[leg] else r["joint"][0, 3 * leg:3 * leg + 3]
        np.testing.assert_allclose(x[12 + 3 * leg: 15 + 3 * leg], expect)
    assert trot.state24_at(np.array([0.5, 1.0])).shape == (2, 24)


def test_npz_round_trip_and_errors(tmp_path, trot):
    path = trot.save_npz(tmp_path / "ref.npz")
    back = Reference.load_npz(path)
    for name in ("time", "eul", "pos", "omega", "vel", "joint", "foot_rel", "contact"):
        np.testing.assert_array_equal(getattr(back, name), getattr(trot, name))
    with pytest.raises(QuadretargetError, match="not found"):
        Reference.load_npz(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(QuadretargetError, match="cannot read"):
        Reference.load_npz(tmp_path / "bad.npz")


def test_nan_and_short_reference_rejected(trot):
    pos = trot.pos.copy()
    pos[3, 2] = np.nan
    with pytest.raises(QuadretargetError, match="NaN"):
        Reference(trot.robot, trot.time, trot.eul, pos, trot.omega, trot.vel, trot.joint,
                  trot.foot_rel, trot.contact, trot.schedule)
    with pytest.raises(QuadretargetError, match="shorter than one MPC horizon"):
        trot.require_duration(42 * 0.011 * 10)


def test_authors_csv_reference(shared_dir, tmp_path):
    ref = Reference.from_csv(shared_dir / "data/references/hkd_csv/trot_a1")
    # facts: 148 phases, 19.6 s, vx up to 0.5 (mean 0.37), z 0.264-0.28
    assert ref.schedule.n_phases == 148
    assert ref.duration == pytest.approx(19.602, abs=1e-6)
    assert ref.vel[:, 0].max() == pytest.approx(0.5, abs=1e-6)
    assert ref.vel[:, 0].mean() == pytest.approx(0.37, abs=0.01)
    assert 0.26 < ref.pos[:, 2].min() < ref.pos[:, 2].max() <= 0.2800001
    # swing legs: foot_rel is the FK of the joint angles
    robot = get_robot("mini_cheetah")
    k, leg = np.argwhere(~ref.contact)[50]
    from scipy.spatial.transform import Rotation
    rot = Rotation.from_euler("ZYX", ref.eul[k]).as_matrix()
    np.testing.assert_allclose(
        ref.foot_rel[k, leg],
        rot @ (foot_position(robot, leg, ref.joint[k, 3 * leg:3 * leg + 3]) - robot.com_offset))
    back = Reference.from_csv(ref.to_csv(tmp_path / "csv"))
    np.testing.assert_allclose(back.pos, ref.pos, atol=1e-12)
    np.testing.assert_array_equal(back.contact, ref.contact)


def _to_second_layout(src, dst, shared_rows: bool):
    """Rewrite a layout-1 CSV pair (``horizon`` column, phase-indexed rows) in the second
    layout (``startIdx, endIdx`` columns, bare rows); with ``shared_rows`` a phase starts on
    the row its predecessor ended on (its last row is dropped), else on the next one."""
    dst.mkdir()
    phases = [line.split(",") for line in (src / "contact_post.csv").read_text().splitlines()[1:]]
    states = [line.split(",", 1)[1] for line in (src / "state_post.csv").read_text().splitlines()]
    lines_c, lines_s, row, start = ["FR,RL,HR,HL,startTime,endTime,startIdx, endIdx,"], [], 0, 0
    for p in phases:
        h = int(p[6])
        rows = states[row:row + h + 1]
        row += h + 1
        if shared_rows and lines_s:
            start = len(lines_s) - 1
            lines_s[-1:] = rows
        else:
            start = len(lines_s)
            lines_s += rows
        lines_c.append(",".join(p[:6]) + f",{start},{start + h},")
    (dst / "contact_post.csv").write_text("\n".join(lines_c) + "\n")
    (dst / "state_post.csv").write_text("\n".join(lines_s) + "\n")
    return dst


@pytest.mark.parametrize("shared_rows", [False, True])
def test_second_csv_layout_reads_as_the_first(tmp_path, trot, shared_rows):
    first = trot.to_csv(tmp_path / "first")
    a = Reference.from_csv(first)
    b = Reference.from_csv(_to_second_layout(first, tmp_path / "second", shared_rows))
    for name in ("time", "eul", "pos", "omega", "vel", "joint", "foot_rel", "contact"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    np.testing.assert_array_equal(b.schedule.contacts, a.schedule.contacts)
    np.testing.assert_array_equal(b.schedule.end, a.schedule.end)


def test_authors_trot_in_the_second_layout(shared_dir, tmp_path):
    src = shared_dir / "data/references/hkd_csv/trot_a1"
    a = Reference.from_csv(src)
    b = Reference.from_csv(_to_second_layout(src, tmp_path / "second", shared_rows=False))
    assert b.schedule.n_phases == 148 and b.duration == pytest.approx(a.duration)
    np.testing.assert_array_equal(b.pos, a.pos)
    np.testing.assert_array_equal(b.contact, a.contact)


def test_second_csv_layout_rejects_bad_row_ranges(tmp_path, trot):
    second = _to_second_layout(trot.to_csv(tmp_path / "first"), tmp_path / "second", False)
    text = (second / "contact_post.csv").read_text().splitlines()
    cells = text[2].split(",")
    cells[6] = "100000"
    (second / "contact_post.csv").write_text("\n".join(text[:2] + [",".join(cells)] + text[3:]))
    with pytest.raises(QuadretargetError, match="startIdx"):
        Reference.from_csv(second)


def test_corrupt_csv(tmp_path):
    (tmp_path / "contact_post.csv").write_text("FR,RL,HR,HL,startTime,endTime,horizon,\n1,1,1,1,0,0.1,x\n")
    (tmp_path / "state_post.csv").write_text("0,1,2\n")
    with pytest.raises(QuadretargetError):
        Reference.from_csv(tmp_path)
    with pytest.raises(QuadretargetError, match="not found"):
        Reference.from_csv(tmp_path / "nowhere")


def test_load_reference_dispatch(tmp_path, trot, shared_dir):
    from quadretarget.reference import load_reference

    assert load_reference(trot.save_npz(tmp_path / "r.npz")).robot == "mini_cheetah"
    raw = load_reference(shared_dir / "data/references/hkd_csv/trot_a1", "mini_cheetah",
                         lead_in_out=False)
    assert raw.schedule.n_phases == 148
    # by default from a stand to a stand: the lead-in and the lead-out added
    from quadretarget.reference.from_rollout import reference_options
    from quadretarget.reference.leadout import ends_in_stand, starts_in_stand

    o = reference_options()
    csv = load_reference(shared_dir / "data/references/hkd_csv/trot_a1", "mini_cheetah")
    assert not starts_in_stand(raw, o.stand_time) and starts_in_stand(csv, o.stand_time)
    assert not ends_in_stand(raw, o.end_stand_time) and ends_in_stand(csv, o.end_stand_time)
    assert csv.duration > raw.duration + o.stand_time
    with pytest.raises(QuadretargetError, match="neither"):
        load_reference(tmp_path)
    with pytest.raises(QuadretargetError, match="not for target 'a1'"):
        load_reference(tmp_path / "r.npz", "a1")
    with pytest.raises(QuadretargetError, match="not found"):
        load_reference(tmp_path / "none.npz")


def test_load_reference_from_rollout_dir(tmp_path, shared_dir):
    from quadretarget.cli import main
    from quadretarget.reference import load_reference

    data = shared_dir / "data"
    assert main(["rollout", "--policy", str(data / "policies/A1/trot02.zip"), "--motion",
                 str(data / "motions/A1/trot.txt"), "--robot", "a1", "--steps", "40",
                 "--out", str(tmp_path / "ro")]) == 0
    ref = load_reference(tmp_path / "ro", "mini_cheetah")
    assert ref.robot == "mini_cheetah" and ref.duration > 1.0


def test_state24_at_one_time_is_the_batch_value_exactly():
    """A single time is sampled by index in one kernel (core.reftable): bit for bit the
    interpolation and schedule lookup of the batch call, at sample times, between them,
    on phase boundaries and outside the range."""
    ref = make_gait(get_robot("mini_cheetah"), "trot", speed=0.5, duration=3.0)
    rng = np.random.default_rng(3)
    times = np.concatenate([rng.uniform(-0.5, 3.5, 200), ref.time[::7], ref.schedule.start,
                            ref.schedule.end])
    batch = ref.state24_at(times)
    for t, want in zip(times, batch, strict=True):
        assert np.array_equal(ref.state24_at(float(t)), want)
