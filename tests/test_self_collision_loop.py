"""Leg-leg contact in closed loops: counted per pair in the log, log.npz and metrics.json,
never a fall; the reference's legs kept apart; the `reference` report of slips."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from quadretarget.cli import main
from quadretarget.config import PRESET_DIR
from quadretarget.core.contacts import LEG_PAIR_NAMES


@pytest.fixture(scope="module")
def pace_npz(tmp_path_factory):
    """The built-in pace (0.5 m/s): today's controller crosses its legs in it."""
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    path = tmp_path_factory.mktemp("pace") / "pace.npz"
    make_gait(get_robot("mini_cheetah"), "pace", speed=0.5, duration=3.0).save_npz(path)
    return path


@pytest.fixture(scope="module")
def no_avoidance(tmp_path_factory):
    """The control preset with the legs' self-collision on, the controller's leg
    avoidance off (the paper's controller on legs that collide)."""
    data = yaml.safe_load((PRESET_DIR / "control_default.yaml").read_text())
    data["leg_avoidance"]["enabled"] = False
    path = tmp_path_factory.mktemp("preset") / "control_sim_only.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _retarget(ref, out, *extra):
    rc = main(["retarget", "--reference", str(ref), "--duration", "1.0", "--latency", "0.003",
               "--out", str(out), *extra])
    assert rc == 0
    return json.loads((out / "metrics.json").read_text())


def test_leg_contacts_are_counted_not_falls(pace_npz, no_avoidance, tmp_path, capsys):
    m = _retarget(pace_npz, tmp_path / "on", "--preset", str(no_avoidance))
    ticks = m["leg_contact_ticks"]
    assert list(ticks) == ["total", *LEG_PAIR_NAMES]
    assert ticks["total"] > 0 and ticks["FR-FL"] + ticks["HR-HL"] > 0
    assert "non-foot body" not in m["fall_reason"]
    assert m["self_collision"] is True
    with np.load(tmp_path / "on" / "log.npz") as log:
        lc = log["leg_contact"]
        assert lc.shape == (len(log["time"]), 6) and lc.dtype == bool
        assert int(lc.any(axis=1).sum()) == ticks["total"]
        assert log["leg_contact_ticks"].tolist() == list(ticks.values())
        assert log["leg_contact_names"].tolist() == list(ticks)
    assert f"leg-leg contact in {ticks['total']} ticks" in capsys.readouterr().out
    # the paper's simulation: the same run passes its legs through each other
    off = _retarget(pace_npz, tmp_path / "off", "--self-collision", "off")
    assert off["leg_contact_ticks"]["total"] == 0 and off["self_collision"] is False
    assert "not simulated" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["sideways", ""])
def test_bad_self_collision_value_is_one_line(value, tmp_path, capsys, pace_npz):
    rc = main(["retarget", "--reference", str(pace_npz), "--self-collision", value,
               "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--self-collision" in err[0]
    assert not (tmp_path / "x").exists()


def test_reference_keeps_legs_apart_and_reports_slips(shared_dir, tmp_path, capsys):
    """The A1 left turn roll-out: its swing feet come across the other front foot; the
    reference keeps the pairs apart and reports the roll-out's slides per leg."""
    from quadretarget.reference.apart import pair_gaps
    from quadretarget.reference.from_rollout import from_rollout_info, reference_options
    from quadretarget.robots import get_robot
    from quadretarget.source.rollout import run_rollout, write_rollout_dir

    data = shared_dir / "data"
    ro = run_rollout(data / "policies/A1/left_turn_01.zip", data / "motions/A1/left_turn0.txt",
                     "a1", 75, progress=False)
    target = get_robot("mini_cheetah")
    as_source, _ = from_rollout_info(ro, target, reference_options(leg_gap=None))
    apart, info = from_rollout_info(ro, target, reference_options())
    gap_f, gap_h = pair_gaps(target, reference_options().leg_gap)

    def gaps(ref):
        yaw = ref.eul[:, 0]
        left = np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
        return [np.einsum("kd,kd->k", left, (ref.foot_rel[:, b] - ref.foot_rel[:, a])[:, :2])
                for a, b in ((0, 1), (2, 3))]

    before, after = gaps(as_source), gaps(apart)
    assert before[0].min() < gap_f - 0.02  # the source's front feet come close
    assert info.apart.footholds + info.apart.swing_nodes > 0
    short = (after[0] < gap_f - 1e-3) | (after[1] < gap_h - 1e-3)
    # the motion's nodes (the lead-out made after them blends to a stand of its own)
    opts = reference_options()
    motion = apart.time < apart.time[-1] - opts.blend_out_time - opts.end_stand_time
    assert int(short[motion].sum()) <= info.apart.short_nodes < 0.02 * len(short)
    assert np.array_equal(apart.contact, as_source.contact)  # the schedule is the source's
    assert info.slips and {s.leg for s in info.slips} <= {0, 1, 2, 3}
    # the command prints them and writes them into its JSON
    write_rollout_dir(ro, tmp_path / "ro")
    rc = main(["reference", "--rollout", str(tmp_path / "ro"), "--out", str(tmp_path / "r.npz")])
    assert rc == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out.strip().splitlines()[-1])
    assert doc["slips"] and set(doc["slips"][0]) == {"leg", "start_s", "end_s",
                                                      "peak_speed_mps", "distance_m"}
    assert doc["slip_speed"] == reference_options().slip_speed
    assert doc["legs_apart"]["footholds"] == info.apart.footholds
    assert "stance-foot slip (faster than" in cap.err and "legs kept apart" in cap.err
    rc = main(["reference", "--rollout", str(tmp_path / "ro"), "--out", str(tmp_path / "p.npz"),
               "--leg-gap", "none", "--slip-speed", "none"])
    assert rc == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out.strip().splitlines()[-1])
    assert doc["legs_apart"] is None and doc["slips"] == []
    assert "not looked for" in cap.err
