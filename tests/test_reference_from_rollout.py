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


def test_reference_from_trot(trot):
    mc = get_robot("mini_cheetah")
    ref = from_rollout(trot, mc)
    assert ref.robot == "mini_cheetah"
    assert ref.dt == pytest.approx(0.011)
    # starts after the 0.25 s warm-up, runs to the last sample
    assert ref.duration == pytest.approx(trot.time[-1] - 0.264, abs=0.012)
    # phases are the debounced contacts, held between 30 Hz samples
    keep = trot.time >= 0.25 - 1e-9
    c30 = debounce(trot.contact)[keep]
    k = np.round(np.arange(len(c30)) * trot.dt / ref.dt - 1e-9).astype(int) + 1
    k = k[k < len(ref.time)]
    np.testing.assert_array_equal(ref.contact[k], c30[: len(k)])
    # heights scaled by the nominal CoM heights; horizontal motion unscaled
    hs = nominal_com_height(mc) / nominal_com_height(get_robot("a1"))
    np.testing.assert_allclose(ref.pos[0, 2], hs * trot.com[keep][0, 2], rtol=1e-9)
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
    base = from_rollout(trot, "mini_cheetah")
    half = from_rollout(trot, "mini_cheetah", velocity_scale=0.5, max_height=0.2)
    np.testing.assert_allclose(half.vel[:, :2], 0.5 * base.vel[:, :2], atol=1e-12)
    np.testing.assert_allclose(half.pos[:, :2], 0.5 * base.pos[:, :2], atol=1e-12)
    assert half.pos[:, 2].max() <= 0.2 + 1e-12
    assert np.all(half.vel[half.pos[:, 2] >= 0.2 - 1e-12, 2] == 0)
    np.testing.assert_array_equal(half.contact, base.contact)
    np.testing.assert_allclose(half.eul, base.eul)
    unscaled = from_rollout(trot, "mini_cheetah", height_scale=1.0)
    keep = trot.time >= 0.25 - 1e-9
    assert unscaled.pos[0, 2] == pytest.approx(trot.com[keep][0, 2])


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
