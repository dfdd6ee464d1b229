"""A roll-out as a reference for the Mini Cheetah: phases, scaling, footholds, CLI."""

from __future__ import annotations

import numpy as np
import pytest

from quadretarget.cli import main
from quadretarget.errors import QuadretargetError
from quadretarget.reference import Reference
from quadretarget.reference.from_rollout import from_rollout, nominal_com_height
from quadretarget.robots import get_robot
from quadretarget.source.contacts import debounce
from quadretarget.source.rollout import run_rollout, write_rollout_dir


@pytest.fixture(scope="module")
def trot(shared_dir):
    d = shared_dir / "data"
    return run_rollout(d / "policies/A1/trot02.zip", d / "motions/A1/trot.txt", "a1",
                       steps=90, progress=False)


RAW = dict(stand_time=0.0, blend_time=0.0, min_phase=0.0, substep_timing=False, min_support=0,
           velocity_scale=1.0, max_height=None, time_scale=1.0,
           max_single_stance=0.0, max_leg_extension=1.0, level_body=False, blend_out_time=0.0,
           end_stand_time=0.0)


def test_reference_from_trot(trot):
    mc = get_robot("mini_cheetah")
    ref = from_rollout(trot, mc, **RAW)
    assert ref.robot == "mini_cheetah"
    assert ref.dt == pytest.approx(0.011)
    # without a lead-in: starts after the 0.25 s warm-up, runs to the last sample
    assert ref.duration == pytest.approx(trot.time[-1] - 0.264, abs=0.012)
    # phases are the debounced contacts, held between 30 Hz samples
    keep = trot.time >= 0.25 - 1e-9
    c30 = debounce(trot.contact)[keep]
    k = np.round(np.arange(len(c30)) * trot.dt / ref.dt - 1e-9).astype(int) + 1
    k = k[k < len(ref.time)]
    np.testing.assert_array_equal(ref.contact[k], c30[: len(k)])
    # heights scaled by the nominal CoM heights; horizontal motion unscaled
    hs = nominal_com_height(mc) / nominal_com_height(get_robot("a1"))
    np.testing.assert_allclose(ref.pos[1:, 2], hs * np.interp(ref.time[1:] + 0.264, trot.time,
                               trot.com[:, 2]), rtol=1e-9)
    disp = np.linalg.norm(ref.pos[-1, :2] - ref.pos[0, :2])
    assert disp == pytest.approx(np.linalg.norm(trot.com[-1, :2] - trot.com[keep][0, :2]), rel=0.02)
    # stance feet sit on the ground and do not slide
    feet = ref.pos[:, None, :] + ref.foot_rel
    for leg in range(4):
        st = ref.contact[:, leg]
        assert np.allclose(feet[st, leg, 2], mc.foot_radius)
        both = st[1:] & st[:-1]
        assert np.abs(np.diff(feet[:, leg], axis=0))[both].max() < 1e-12
    # swing joints: the source's canonical angles (same convention)
    np.testing.assert_allclose(ref.joint[0], trot.joint[keep][0], atol=1e-12)
    x = ref.state24_at(0.5)
    assert x.shape == (24,) and np.all(np.isfinite(x))


def test_velocity_scale_and_height_cap(trot):
    base = from_rollout(trot, "mini_cheetah", **RAW)
    half = from_rollout(trot, "mini_cheetah", **{**RAW, "velocity_scale": 0.5, "max_height": 0.2})
    np.testing.assert_allclose(half.vel[:, :2], 0.5 * base.vel[:, :2], atol=1e-12)
    np.testing.assert_allclose(half.pos[:, :2], 0.5 * base.pos[:, :2], atol=1e-12)
    assert half.pos[:, 2].max() <= 0.2 + 1e-12
    assert np.all(half.vel[half.pos[:, 2] >= 0.2 - 1e-12, 2] == 0)
    np.testing.assert_array_equal(half.contact, base.contact)
    np.testing.assert_allclose(half.eul, base.eul)
    unscaled = from_rollout(trot, "mini_cheetah", height_scale=1.0, **RAW)
    assert unscaled.pos[1, 2] == pytest.approx(np.interp(0.264 + 0.011, trot.time, trot.com[:, 2]))


def test_options_checked(trot):
    with pytest.raises(QuadretargetError, match="velocity scale"):
        from_rollout(trot, "mini_cheetah", velocity_scale=0.0)
    with pytest.raises(QuadretargetError, match="max height"):
        from_rollout(trot, "mini_cheetah", max_height=-1.0)
    with pytest.raises(QuadretargetError, match="unknown reference option"):
        from_rollout(trot, "mini_cheetah", speed=2.0)
    with pytest.raises(QuadretargetError, match="nothing left"):
        from_rollout(trot, "mini_cheetah", start_time=100.0)


def test_reference_cli(trot, tmp_path, capsys):
    write_rollout_dir(trot, tmp_path / "ro")
    out = tmp_path / "ref.npz"
    rc = main(["reference", "--rollout", str(tmp_path / "ro"), "--target", "mini_cheetah",
               "--velocity-scale", "0.5", "--max-height", "0.28", "--out", str(out)])
    assert rc == 0
    ref = Reference.load_npz(out)
    assert ref.robot == "mini_cheetah" and ref.pos[:, 2].max() <= 0.28
    rc = main(["reference", "--rollout", str(tmp_path / "missing"), "--out", str(tmp_path / "x.npz")])
    assert rc == 2 and not (tmp_path / "x.npz").exists()
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "rollout.npz").write_bytes(b"junk")
    rc = main(["reference", "--rollout", str(bad), "--out", str(tmp_path / "y.npz")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "cannot read roll-out" in err[-1] and not (tmp_path / "y.npz").exists()


def test_default_reference_ends_in_the_lead_out_stand(trot):
    from quadretarget.reference.from_rollout import reference_options
    from quadretarget.reference.leadout import ends_in_stand

    mc = get_robot("mini_cheetah")
    opts = reference_options()
    ref = from_rollout(trot, mc, opts)
    bare = from_rollout(trot, mc, blend_out_time=0.0, end_stand_time=0.0)
    assert opts.end_stand_time > 0 and ends_in_stand(ref, opts.end_stand_time)
    assert not ends_in_stand(bare, opts.end_stand_time)
    # the lead-out changes only the last blend_out_time before its stop node, and after
    k = int(np.flatnonzero(np.any(ref.pos[: len(bare.time)] != bare.pos[: len(ref.time)],
                                  axis=1))[0])
    assert k >= len(bare.time) - round((opts.blend_out_time + 0.5) / bare.dt)
    np.testing.assert_array_equal(ref.contact[:k], bare.contact[:k])


def test_lead_in_stand_then_blend(trot):
    from quadretarget.reference.from_rollout import (
        _flags_at,
        centred_footprint,
        from_rollout_info,
        reference_options,
        stance_intervals,
    )

    mc = get_robot("mini_cheetah")
    # the blend as built (balance_time 0: test_reference_balance checks the balancing)
    opts = reference_options(level_body=False, blend_out_time=0.0, end_stand_time=0.0,
                             velocity_scale=1.0, max_height=None, time_scale=1.0,
                             balance_time=0.0)
    ref, info = from_rollout_info(trot, mc, opts)
    n_lead = int(round(opts.stand_time / ref.dt))
    assert info.lead_time == pytest.approx(n_lead * ref.dt)
    assert info.rollout_time_offset == pytest.approx(info.source_start - info.lead_time)
    # the stand: four feet at the CoM-centred nominal footprint, everything still
    stand = slice(0, n_lead)
    assert ref.contact[stand].all()
    for name in ("vel", "omega", "eul"):
        assert np.abs(getattr(ref, name)[stand]).max() < 1e-12, name
    assert np.abs(ref.pos[stand, :2]).max() < 1e-12
    feet_c = centred_footprint(mc)
    z_stand = -feet_c[:, 2].min() + mc.foot_radius
    np.testing.assert_allclose(ref.pos[stand, 2], z_stand, atol=1e-12)
    np.testing.assert_allclose(ref.foot_rel[0, :, :2], feet_c[:, :2], atol=1e-12)
    np.testing.assert_allclose(ref.foot_rel[0, :, 2], mc.foot_radius - z_stand, atol=1e-12)
    # the source takes over at a phase boundary of its schedule with >= 2 stance legs
    first = ref.contact[n_lead]
    assert first.sum() >= 2
    keep = np.flatnonzero(trot.time >= opts.start_time - 1e-9)
    ivs = stance_intervals(trot, keep, debounce(trot.contact)[keep], substep=True)
    at = _flags_at(ivs, np.array([info.source_start - 1e-6, info.source_start + 1e-6]))
    np.testing.assert_array_equal(first, at[1])
    assert not np.array_equal(at[0], at[1])  # a boundary of the source's schedule
    # legs standing on into the first phase keep the stand's foothold
    feet = ref.pos[:, None, :] + ref.foot_rel
    for leg in np.flatnonzero(first):
        np.testing.assert_allclose(feet[n_lead, leg], feet[0, leg], atol=1e-12)
    # velocities ramp up monotonically in weight: after the blend they are the source's
    n_blend = int(np.ceil(opts.blend_time / ref.dt))
    after = np.arange(n_lead + n_blend + 1, len(ref.time) - 1)
    tau = info.source_start + ref.time[after] - info.lead_time
    yaw0 = np.interp(info.source_start, trot.time, np.unwrap(trot.eul[:, 0]))
    c, s = np.cos(-yaw0), np.sin(-yaw0)
    vx = np.interp(tau, trot.time, trot.com_vel[:, 0])
    vy = np.interp(tau, trot.time, trot.com_vel[:, 1])
    np.testing.assert_allclose(ref.vel[after, 0], c * vx - s * vy, atol=1e-9)
    np.testing.assert_allclose(ref.vel[after, 1], s * vx + c * vy, atol=1e-9)
    blend = slice(n_lead, n_lead + n_blend)
    speed_src = np.hypot(np.interp(info.source_start + ref.time[blend] - info.lead_time, trot.time,
                                   trot.com_vel[:, 0]),
                         np.interp(info.source_start + ref.time[blend] - info.lead_time, trot.time,
                                   trot.com_vel[:, 1]))
    assert np.all(np.linalg.norm(ref.vel[blend, :2], axis=1) <= speed_src + 1e-12)
    # positions are consistent with the velocities (trapezoid integral, source's own sampling)
    fd = np.diff(ref.pos[:, :2], axis=0) / ref.dt
    mid = 0.5 * (ref.vel[1:, :2] + ref.vel[:-1, :2])
    assert np.abs(fd - mid).mean() < 0.03
    assert abs(np.trapezoid(ref.vel[:, 0], ref.time) - ref.pos[-1, 0]) < 0.05 * abs(ref.pos[-1, 0])
    # height blends from the stand to the (scaled) source; vertical velocity matches it as
    # well as the source's own sampled velocity matches its 30 Hz positions
    fdz = np.diff(ref.pos[:, 2]) / ref.dt
    err = np.abs(fdz - 0.5 * (ref.vel[1:, 2] + ref.vel[:-1, 2]))
    hs = nominal_com_height(mc) / nominal_com_height(get_robot("a1"))
    vz = hs * trot.com_vel[:, 2]
    src_err = np.abs(np.diff(hs * trot.com[:, 2]) / trot.dt - 0.5 * (vz[1:] + vz[:-1]))
    assert err.mean() < 1.5 * src_err.mean() + 1e-3
    # no lead-in: starts moving at once
    ref0 = from_rollout(trot, mc, stand_time=0.0, blend_time=0.0, blend_out_time=0.0,
                        end_stand_time=0.0)
    assert np.linalg.norm(ref0.vel[0, :2]) > 0.1 and ref0.duration < ref.duration


def test_clean_schedule_rules():
    from quadretarget.reference.from_rollout import clean_schedule, schedule_stats

    F, T = False, True
    # a double tap (1-node gap inside FR's stance) and a 1-node graze of HR are removed
    c = np.array([[T, F, F, T]] * 4 + [[F, F, F, T]] + [[T, F, F, T]] * 4 + [[F, T, T, F]] * 3
                 + [[F, T, F, F]] + [[F, T, T, F]] * 3 + [[T, F, F, T]] * 3)
    c[5, 2] = True  # HR touches for one node during FR-HL stance
    out = clean_schedule(c, 2)
    assert out[:9, 0].all() and not out[:9, 2].any() and out[9:16, 2].all()
    # two legs' transitions one node apart: the 1-node phase takes the side with more support
    c = np.array([[T, F, F, T]] * 4 + [[T, F, F, F]] + [[F, F, F, F]] * 3 + [[F, T, T, F]] * 4)
    out = clean_schedule(c, 2)
    np.testing.assert_array_equal(out[4], [T, F, F, T])
    c = np.array([[T, F, F, T]] * 4 + [[T, T, F, T]] + [[F, T, T, F]] * 4)
    np.testing.assert_array_equal(clean_schedule(c, 2)[4], [T, F, F, T])  # a tie: the earlier
    # one-leg phases up to max_single nodes join the neighbour with more legs
    c = np.array([[F, T, T, F]] * 6 + [[F, F, T, F]] * 4 + [[F, F, F, F]] * 3 + [[T, F, F, T]] * 6)
    sup = clean_schedule(c, 2, single_nodes=5)
    np.testing.assert_array_equal(sup[6:10], np.tile([F, T, T, F], (4, 1)))
    assert clean_schedule(c, 2, single_nodes=3)[6:10, 1].sum() == 0  # 4 nodes > 3: kept
    # nodes before `first` are left alone, and the stats count what they see
    c = np.array([[T, T, T, T]] * 3 + [[F, T, T, F]] * 1 + [[F, F, F, F]] * 4)
    np.testing.assert_array_equal(clean_schedule(c, 2, first=3)[:3], c[:3])
    st = schedule_stats(c, 0.011, 0.022)
    assert st["phases"] == 3 and st["phases_below_min"] == 1
    assert st["share_stance_legs"] == [0.5, 0.0, 0.125, 0.0, 0.375]


def test_schedule_cleanup_and_reach_on_trot(trot):
    from quadretarget.reference.from_rollout import (
        _reach_ok,
        from_rollout_info,
        reference_options,
        schedule_stats,
    )

    mc = get_robot("mini_cheetah")
    opts = reference_options()
    ref, info = from_rollout_info(trot, mc, opts)
    n_lead = int(round(info.lead_time / ref.dt))  # the stand and the weight shift
    after = schedule_stats(ref.contact[n_lead:], ref.dt, opts.min_phase)
    assert after == info.schedule_after
    d = ref.schedule.end - ref.schedule.start
    assert d[1:-1].min() >= opts.min_phase - 1e-9  # no phase shorter than 2 nodes
    from quadretarget.reference.checks import check_reference

    checks = check_reference(ref, mc, opts.min_phase)
    assert checks.phases_below_min == 0 and checks.out_of_reach == 0
    assert checks.max_extension <= 1.0
    one = ref.schedule.contacts.sum(axis=1) == 1
    assert np.all(d[1:-1][one[1:-1]] > opts.max_single_stance - 1e-9)
    # the 30 Hz flags alone had many one-leg nodes (HR and HL landing or lifting alone)
    assert info.schedule_before["share_stance_legs"][1] > 0.1
    assert after["share_stance_legs"][1] < 0.05
    # every stance foothold is on the ground and within reach at its first and last node
    feet = ref.pos[:, None, :] + ref.foot_rel
    rot = np.array([_rz(e) for e in ref.eul])
    for leg in range(4):
        x = np.concatenate([[0], ref.contact[:, leg].astype(int), [0]])
        edges = np.flatnonzero(np.diff(x))
        for k0, k1 in zip(edges[::2], edges[1::2], strict=True):
            assert np.allclose(feet[k0:k1, leg, 2], mc.foot_radius)
            for k in (k0, k1 - 1):
                p = rot[k].T @ (feet[k, leg] - ref.pos[k]) + mc.com_offset
                assert _reach_ok(mc, leg, p, opts.max_leg_extension + 1e-6), (leg, k)
    assert 0 < info.footholds and 0 <= info.footholds_clipped <= info.footholds


def test_substep_timing(trot):
    from quadretarget.reference.from_rollout import stance_intervals

    keep = np.flatnonzero(trot.time >= 0.25 - 1e-9)
    c30 = debounce(trot.contact)[keep]
    coarse = stance_intervals(trot, keep, c30, substep=False)
    fine = stance_intervals(trot, keep, c30, substep=True)
    moved = 0
    for leg in range(4):
        assert len(coarse[leg]) == len(fine[leg])
        for (a0, a1), (b0, b1) in zip(coarse[leg], fine[leg], strict=True):
            # each change moves back into the policy step before it, where the raw 1 kHz
            # contact changed (the first interval may start at the kept record's start)
            assert a0 - trot.dt - 1e-9 <= b0 <= a0 + 1e-9 and a1 - trot.dt - 1e-9 <= b1 <= a1 + 1e-9
            j = int(round((b0 + 0.5 * trot.sub_dt) / trot.sub_dt)) - 1
            if b0 < a0 - 1e-9:
                assert trot.sub_contact[j, leg] and not trot.sub_contact[j - 1, leg]
            moved += (b0 < a0 - 1e-9) + (b1 < a1 - 1e-9)
    assert moved > 10


def _rz(eul):
    y, p, r = eul
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def test_level_body_is_the_authors_post_processing(trot):
    """level_body: roll and pitch zero, velocity along the heading, one CoM height after
    the blend; positions still integrate the velocities; yaw and the schedule as without."""
    no_out = dict(blend_out_time=0.0, end_stand_time=0.0, balance_time=0.0)  # as blended
    ref = from_rollout(trot, "mini_cheetah", level_body=True, **no_out)
    raw = from_rollout(trot, "mini_cheetah", **no_out)
    assert np.all(ref.eul[:, 1:] == 0) and np.all(ref.omega[:, :2] == 0)
    np.testing.assert_allclose(ref.eul[:, 0], raw.eul[:, 0])
    np.testing.assert_array_equal(ref.contact, raw.contact)
    yaw = ref.eul[:, 0]
    lateral = -np.sin(yaw) * ref.vel[:, 0] + np.cos(yaw) * ref.vel[:, 1]
    np.testing.assert_allclose(lateral, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(ref.pos[:, :2], axis=0),
                               0.5 * (ref.vel[1:, :2] + ref.vel[:-1, :2]) * ref.dt, atol=1e-12)
    after = ref.time >= 0.5 + 0.75 + 1e-9
    assert np.ptp(ref.pos[after, 2]) < 1e-12 and np.all(ref.vel[after, 2] == 0)


def _mid_stance_shifts(a, b):
    """Per stance of reference ``a`` (its contact runs), at its middle node: (leg, forward,
    lateral), ``b``'s foothold minus ``a``'s relative to the CoM, in ``a``'s heading frame."""
    from quadretarget.core.schedule import true_runs

    for leg in range(4):
        for k0, k1 in true_runs(a.contact[:, leg]):
            km = (k0 + k1 - 1) // 2
            c, s = np.cos(a.eul[km, 0]), np.sin(a.eul[km, 0])
            d = b.foot_rel[km, leg] - a.foot_rel[km, leg]
            yield leg, c * d[0] + s * d[1], -s * d[0] + c * d[1]


def test_velocity_scale_shortens_strides_not_the_stance_width(trot):
    """At mid-stance a foothold's lateral offset (heading frame) from the CoM is the same at
    half speed (the stance width is kept), while the fore-aft ones differ (shorter
    strides). Footholds pulled in for reach may move in both: 90 % must agree."""
    full = from_rollout(trot, "mini_cheetah", **RAW)
    half = from_rollout(trot, "mini_cheetah", **{**RAW, "velocity_scale": 0.5})
    same_width, forward_differs, total = 0, 0, 0
    for _leg, forward, lateral in _mid_stance_shifts(full, half):
        same_width += abs(lateral) < 1e-9
        forward_differs += abs(forward) > 1e-6
        total += 1
    assert total > 10
    assert same_width >= 0.9 * total and forward_differs >= 0.5 * total


def test_stance_width_source_is_the_source_s_spread(trot):
    """With stance_width source, a source foothold's lateral offset from the target's CoM
    (heading frame, mid-stance) is the source's spread (x the height scale, here 1); with
    target, the target's nominal spread plus the source's deviation from its own: the two
    differ per leg by the source's nominal half-width minus the target's."""
    from quadretarget.robots.kinematics import centred_footprint

    tgt, src = get_robot("go2"), get_robot("a1")
    opts = {**RAW, "height_scale": 1.0}
    own = from_rollout(trot, tgt, **{**opts, "stance_width": "target"})
    wide = from_rollout(trot, tgt, **{**opts, "stance_width": "source"})
    want = centred_footprint(src)[:, 1] - centred_footprint(tgt)[:, 1]
    agree, total = 0, 0
    for leg, _forward, shift in _mid_stance_shifts(own, wide):
        agree += abs(shift - want[leg]) < 1e-3
        total += 1
    assert total > 10 and agree >= 0.8 * total
    assert np.all(np.abs(want) > 0.005)  # the two robots' spreads differ
    with pytest.raises(QuadretargetError, match="stance width"):
        from_rollout(trot, tgt, **{**opts, "stance_width": "wide"})


def test_reference_options_come_from_the_preset(tmp_path):
    """The preset is the one source of the defaults, checked on load; the dataclass has none."""
    import dataclasses

    import yaml

    from quadretarget.config import PRESET_DIR, load_preset
    from quadretarget.errors import QuadretargetError
    from quadretarget.reference.commands import add_arguments
    from quadretarget.reference.from_rollout import RolloutReferenceOptions, reference_options

    raw = yaml.safe_load((PRESET_DIR / "reference_default.yaml").read_text())
    opts = reference_options()
    # dt and min_phase are null in the preset: the MPC preset's node grid
    assert raw["dt"] is None and raw["min_phase"] is None
    assert dataclasses.asdict(opts) == {**raw, "dt": opts.dt, "min_phase": opts.min_phase}
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(RolloutReferenceOptions))
    assert reference_options(velocity_scale=0.5).velocity_scale == 0.5
    with pytest.raises(QuadretargetError, match="unknown reference option"):
        reference_options(single_stance_merge="flight")  # deleted knob
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**raw, "velocity_scal": 1.0}))
    with pytest.raises(QuadretargetError, match="velocity_scal"):
        load_preset(RolloutReferenceOptions, bad)
    # the CLI's defaults are the preset's
    import argparse

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--rollout", str(tmp_path), "--out", str(tmp_path / "y.npz")])
    assert (args.start_time, args.velocity_scale, args.stand_time,
            args.debounce_window, args.max_height, args.height_scale) == (
        opts.start_time, opts.velocity_scale, opts.stand_time,
        opts.debounce_window, opts.max_height, opts.height_scale)
    # the node grid: None on the command line, the MPC preset's once resolved
    assert args.dt is None and args.min_phase is None
    resolved = reference_options(opts, dt=args.dt, min_phase=args.min_phase)
    assert (resolved.dt, resolved.min_phase) == (opts.dt, opts.min_phase)
    assert not args.level_body and not opts.level_body  # experimental, off


def test_auto_size_adaptation_is_the_default(trot):
    from quadretarget.reference.from_rollout import from_rollout_info, reference_options
    from quadretarget.reference.scaling import HEIGHT_BOUNDS, SCALE_BOUNDS

    opts = reference_options()
    assert opts.velocity_scale == "auto" and opts.max_height == "auto"
    mc = get_robot("mini_cheetah")
    ref, info = from_rollout_info(trot, mc)
    assert SCALE_BOUNDS[0] <= info.velocity_scale <= SCALE_BOUNDS[1]
    assert info.max_height is not None
    z0 = nominal_com_height(mc)
    assert HEIGHT_BOUNDS[0] * z0 - 1e-9 <= info.max_height <= HEIGHT_BOUNDS[1] * z0 + 1e-9
    assert ref.pos[:, 2].max() <= info.max_height + 1e-12
    assert "v x" in info.size_adaptation and f"{info.velocity_scale:g}" in ref.source
    # explicit numbers are kept as given
    _, fixed = from_rollout_info(trot, mc, velocity_scale=0.5, max_height=0.28)
    assert fixed.velocity_scale == 0.5 and fixed.max_height == 0.28 and fixed.size_adaptation == ""
    with pytest.raises(QuadretargetError, match="velocity scale"):
        reference_options(velocity_scale="fast")


def test_time_scale_is_froude_time(trot):
    """time_scale s: the source motion runs s times as long on the target (phases s times
    as long, angular rates / s, displacement per source step s times the velocity's), and
    'auto' is the square root of the leg-length ratio."""
    from quadretarget.reference.from_rollout import from_rollout_info
    from quadretarget.reference.scaling import leg_length

    mc = get_robot("mini_cheetah")
    base = from_rollout(trot, mc, **RAW)
    slow = from_rollout(trot, mc, **{**RAW, "time_scale": 1.25})
    assert slow.duration == pytest.approx(1.25 * base.duration, abs=2 * base.dt)
    b, s = base.schedule, slow.schedule
    inner = slice(1, min(b.n_phases, s.n_phases) - 1)
    np.testing.assert_allclose((s.end - s.start)[inner].sum(), 1.25 * (b.end - b.start)[inner].sum(),
                               rtol=0.05)
    t = np.linspace(0.2, base.duration - 0.2, 50)  # the same source instants
    np.testing.assert_allclose(slow.interp(1.25 * t)["vel"][:, :2], base.interp(t)["vel"][:, :2],
                               atol=2e-2)
    w_slow, w_base = slow.interp(1.25 * t)["omega"], base.interp(t)["omega"] / 1.25
    # sampled on other grids: the same signal to a few % (rms)
    assert np.sqrt(np.mean((w_slow - w_base) ** 2)) < 0.05 * np.sqrt(np.mean(w_base**2))
    _, info = from_rollout_info(trot, mc, time_scale="auto")
    assert info.time_scale == pytest.approx(np.sqrt(leg_length(mc) / leg_length(get_robot("a1"))))


def test_node_grid_comes_from_the_mpc_preset(tmp_path, trot):
    """The reference's step and shortest phase are the MPC preset's dt and
    min_phase_nodes, not copies: another MPC preset gives another grid, and the
    schedule built on it has no phase shorter than its min_phase_nodes nodes."""
    import yaml

    from quadretarget.config import preset_path, read_yaml
    from quadretarget.core.schedule import node_timing
    from quadretarget.mpc import load_mpc_settings
    from quadretarget.reference.from_rollout import from_rollout, reference_options

    mpc = load_mpc_settings()
    opts = reference_options()
    assert opts.dt == mpc.dt and opts.min_phase == mpc.min_phase_nodes * mpc.dt
    data = read_yaml(preset_path("mpc_default"))
    data.update(dt=0.01, min_phase_nodes=4)
    other = tmp_path / "mpc_other.yaml"
    other.write_text(yaml.safe_dump(data))
    assert load_mpc_settings(str(other)).min_phase_nodes == 4  # a valid MPC preset
    timing = node_timing(str(other))
    assert (timing.dt, timing.min_phase) == (0.01, 0.04)
    o2 = reference_options(mpc_preset=str(other), dt=None, min_phase=None)
    assert (o2.dt, o2.min_phase) == (0.01, 0.04)
    ref = from_rollout(trot, get_robot("mini_cheetah"), o2)
    assert np.allclose(np.diff(ref.time), 0.01)
    d = ref.schedule.end - ref.schedule.start
    assert d[1:-1].min() >= 0.04 - 1e-9
    bad = dict(data, min_phase_nodes=0)
    other.write_text(yaml.safe_dump(bad))
    with pytest.raises(QuadretargetError, match="min_phase_nodes"):
        node_timing(str(other))


def test_dropped_stances_come_back_where_fewer_than_two_legs_stand() -> None:
    """The 1 kHz raw contacts held at least min_phase inside a debounced flight or one-foot
    phase are stances again; grazes, and contacts where two legs already stand, are not."""
    from types import SimpleNamespace

    from quadretarget.reference.from_rollout import restore_dropped_stances

    sub_dt, steps, rep = 0.001, 12, 33
    sub_time = (np.arange(steps * rep) + 1) * sub_dt
    raw = np.zeros((steps * rep, 4), dtype=bool)
    raw[50:80, 0] = True  # FR down 30 ms in a debounced flight: a stance
    raw[100:110, 3] = True  # HL grazes 10 ms: chatter
    raw[200:240, 1] = True  # FL down 40 ms while FR and HR stand (debounced): kept out
    ro = SimpleNamespace(dt=rep * sub_dt, sub_dt=sub_dt, steps=steps, sub_time=sub_time,
                         sub_contact=raw)
    debounced = [[[0.19, 0.3]], [], [[0.19, 0.3]], []]
    out, added = restore_dropped_stances(ro, debounced, 0.0, 0.396, 0.022)
    assert added == 1
    np.testing.assert_allclose(out[0], [[0.05, 0.08], [0.19, 0.3]], atol=1e-12)
    assert out[1] == [] and out[2] == [[0.19, 0.3]] and out[3] == []
    # without the 1 kHz record: as they were
    bare = SimpleNamespace(dt=0.033, sub_dt=0.0, steps=steps, sub_time=np.zeros(0),
                           sub_contact=np.zeros((0, 4), dtype=bool))
    assert restore_dropped_stances(bare, debounced, 0.0, 0.396, 0.022) == (debounced, 0)


def test_a_hop_s_one_foot_stance_between_flights_stays() -> None:
    """max_single_stance merges a one-leg phase into a neighbour with more legs only."""
    from quadretarget.reference.from_rollout import clean_schedule

    F, T = False, True
    c = np.array([[T, F, F, T]] * 4 + [[F, F, F, F]] * 4 + [[T, F, F, F]] * 4
                 + [[F, F, F, F]] * 4 + [[T, F, F, T]] * 4)
    np.testing.assert_array_equal(clean_schedule(c, 2, single_nodes=5), c)
