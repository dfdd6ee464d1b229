"""The PPO zip loader: real policies against the oracle, and files that are not policies."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.source.policy import MlpPolicy, Policy, load_ppo_zip

CASES = [
    ("A1/trot02.zip", "a1_trot02", 0.75),
    ("A1/left_turn_01.zip", "a1_left_turn_01", 0.75),
    ("Laikago/dog_pace.zip", "laikago_dog_pace", 6.2831854820251465),
]


@pytest.mark.parametrize("policy,oracle,bound", CASES)
def test_actor_matches_original_network(shared_dir, policy, oracle, bound):
    pol = load_ppo_zip(shared_dir / "data/policies" / policy, bound, obs_dim=160)
    assert isinstance(pol, Policy)
    assert (pol.obs_dim, pol.act_dim) == (160, 12)
    d = np.load(shared_dir / "data/oracle" / f"{oracle}.npz")
    obs = d["obs"][::7]
    mean = np.array([pol.mean(o) for o in obs])
    act = np.array([pol(o) for o in obs])
    # the original ran the float32 network in TensorFlow: agreement to float32 rounding
    np.testing.assert_allclose(mean, d["action_raw"][::7], atol=2e-6)
    np.testing.assert_allclose(act, d["action"][::7], atol=2e-6)
    assert np.all(np.abs(act) <= bound)


def _tiny_policy(w_in=4, hidden=(5, 3), out=2) -> MlpPolicy:
    rng = np.random.default_rng(0)
    sizes = (w_in, *hidden, out)
    ws = tuple(rng.normal(size=(a, b)) for a, b in zip(sizes[:-1], sizes[1:]))
    bs = tuple(rng.normal(size=b) for b in sizes[1:])
    return MlpPolicy(ws, bs, np.full(out, np.inf))


def test_mlp_is_relu_relu_linear():
    pol = _tiny_policy()
    x = np.array([0.3, -1.0, 2.0, 0.5])
    h0 = np.maximum(x @ pol.weights[0] + pol.biases[0], 0)
    h1 = np.maximum(h0 @ pol.weights[1] + pol.biases[1], 0)
    np.testing.assert_allclose(pol(x), h1 @ pol.weights[2] + pol.biases[2], rtol=1e-14)
    np.testing.assert_array_equal(pol.with_bound(0.1)(x * 100), np.clip(pol(x * 100), -0.1, 0.1))


def test_wrong_observation_size_is_one_line_error():
    pol = _tiny_policy()
    with pytest.raises(QuadretargetError, match=r"expects an observation of shape \(4,\)"):
        pol(np.zeros(5))


def _write_policy_zip(path, arrays: dict, names=None, extra=None):
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w") as z:
        for name, a in arrays.items():
            buf = io.BytesIO()
            np.save(buf, a)
            z.writestr(name + ".npy", buf.getvalue())
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"gamma": 0.95}))
        z.writestr("parameter_list", json.dumps(list(arrays) if names is None else names))
        z.writestr("parameters", inner.getvalue())
        for k, v in (extra or {}).items():
            z.writestr(k, v)


def _arrays(n_in=6, h0=8, h1=4, n_out=3, dtype=np.float32):
    rng = np.random.default_rng(1)
    return {
        "model/pi_fc0/w:0": rng.normal(size=(n_in, h0)).astype(dtype),
        "model/pi_fc0/b:0": np.zeros(h0, dtype),
        "model/vf_fc0/w:0": np.zeros((n_in, 2), dtype),
        "model/pi_fc1/w:0": rng.normal(size=(h0, h1)).astype(dtype),
        "model/pi_fc1/b:0": np.zeros(h1, dtype),
        "model/pi/w:0": rng.normal(size=(h1, n_out)).astype(dtype),
        "model/pi/b:0": np.zeros(n_out, dtype),
    }


def test_synthetic_zip_loads(tmp_path):
    f = tmp_path / "p.zip"
    _write_policy_zip(f, _arrays())
    pol = load_ppo_zip(f, 0.5)
    assert (pol.obs_dim, pol.act_dim) == (6, 3)
    assert np.all(np.abs(pol(np.ones(6) * 10)) <= 0.5)


def test_bad_files(tmp_path):
    missing = tmp_path / "nope.zip"
    with pytest.raises(QuadretargetError, match="not found"):
        load_ppo_zip(missing)
    garbage = tmp_path / "garbage.zip"
    garbage.write_bytes(b"this is not a zip")
    with pytest.raises(QuadretargetError, match="not a zip archive"):
        load_ppo_zip(garbage)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(QuadretargetError, match="not a stable-baselines model"):
        load_ppo_zip(other)
    a = _arrays()
    del a["model/pi/w:0"]
    f = tmp_path / "nopi.zip"
    _write_policy_zip(f, a)
    with pytest.raises(QuadretargetError, match="no parameter 'model/pi/w:0'"):
        load_ppo_zip(f)
    a = _arrays()
    a["model/pi_fc1/w:0"] = a["model/pi_fc1/w:0"][:5]
    f = tmp_path / "shape.zip"
    _write_policy_zip(f, a)
    with pytest.raises(QuadretargetError, match="takes 5 inputs but the previous layer gives 8"):
        load_ppo_zip(f)
    a = _arrays()
    f = tmp_path / "listed.zip"
    _write_policy_zip(f, a, names=[*a, "model/vf/w:0"])
    load_ppo_zip(f)  # value-branch names need not be stored
    f = tmp_path / "lost.zip"
    names = list(a)
    del a["model/pi_fc0/b:0"]
    _write_policy_zip(f, a, names=names)
    with pytest.raises(QuadretargetError, match="listed but not stored"):
        load_ppo_zip(f)
    a = _arrays()
    a["model/pi/b:0"] = np.array([np.nan, 0, 0], np.float32)
    f = tmp_path / "nan.zip"
    _write_policy_zip(f, a)
    with pytest.raises(QuadretargetError, match="NaN"):
        load_ppo_zip(f)
    f = tmp_path / "dim.zip"
    _write_policy_zip(f, _arrays())
    with pytest.raises(QuadretargetError, match="observations of size 6, the environment gives 160"):
        load_ppo_zip(f, obs_dim=160)
    # a truncated copy of a valid file
    good = tmp_path / "good.zip"
    _write_policy_zip(good, _arrays())
    cut = tmp_path / "cut.zip"
    cut.write_bytes(good.read_bytes()[:200])
    with pytest.raises(QuadretargetError):
        load_ppo_zip(cut)
