"""TorchScript (numpy reader) and ONNX (onnxruntime) command policies: the readers agree
with each other and with a hand-written forward pass; anything else is refused in one line."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from policy_files import Module, random_mlp, sequential, write_onnx, write_torchscript
from quadretarget.errors import QuadretargetError
from quadretarget.source.onnx_policy import load_onnx
from quadretarget.source.torchscript import load_torchscript

GO2 = "data/policies/Go2/motion.pt"
GO2_SHAPES = [(512, 48), (512,), (256, 512), (256,), (128, 256), (128,), (12, 128), (12,)]


def _go2_tensors(path: Path) -> list[np.ndarray]:
    """The archive's eight raw storages, W0 b0 ... W3 b3 (the facts' layout), by hand."""
    with zipfile.ZipFile(path) as zf:
        return [np.frombuffer(zf.read(f"policy_1/data/{i}"), dtype="<f4").reshape(s)
                for i, s in enumerate(GO2_SHAPES)]


def _elu(x):
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))


def test_go2_reader_equals_a_hand_written_forward_pass(shared_dir):
    path = shared_dir / GO2
    policy = load_torchscript(path)
    assert policy.describe() == "48 -> 512 ELU -> 256 ELU -> 128 ELU -> 12"
    t = _go2_tensors(path)

    def forward(x):
        for i in range(4):
            x = x @ t[2 * i].astype(float).T + t[2 * i + 1].astype(float)
            if i < 3:
                x = _elu(x)
        return x

    obs = np.random.default_rng(0).normal(0.0, 1.0, (1000, 48))
    np.testing.assert_array_equal(policy(obs), forward(obs))
    np.testing.assert_array_equal(policy(obs[7]), forward(obs[7]))  # one observation


def test_go2_onnx_with_the_same_weights_gives_the_same_actions(shared_dir, tmp_path):
    path = shared_dir / GO2
    t = _go2_tensors(path)
    layers: list[tuple] = []
    for i in range(4):
        layers.append(("Linear", t[2 * i], t[2 * i + 1]))
        if i < 3:
            layers.append(("ELU", {"alpha": 1.0}))
    onnx_policy = load_onnx(write_onnx(tmp_path / "go2.onnx", layers))
    reader = load_torchscript(path)
    obs = np.random.default_rng(1).normal(0.0, 1.0, (1000, 48))
    assert (onnx_policy.obs_dim, onnx_policy.act_dim) == (48, 12)
    assert np.max(np.abs(onnx_policy(obs) - reader(obs))) < 1e-5


@pytest.mark.parametrize("act", [("ELU", {"alpha": 0.7}), ("ReLU", {}), ("Tanh", {}),
                                 ("LeakyReLU", {"negative_slope": 0.2}), ("SELU", {}),
                                 ("Sigmoid", {}), ("Softsign", {}), ("Identity", {})])
def test_synthetic_archives_agree_with_their_onnx_twin(tmp_path, act):
    rng = np.random.default_rng(len(act[0]))
    layers = random_mlp(rng, [45, 64, 32, 12], act)
    ts = load_torchscript(write_torchscript(tmp_path / "p.pt", layers))
    ox = load_onnx(write_onnx(tmp_path / "p.onnx", layers))
    obs = rng.normal(0.0, 2.0, (1000, 45))
    assert np.max(np.abs(ts(obs) - ox(obs))) < 1e-5
    if act[1]:  # the constant came from code/, not the default
        assert dict(ts.layers[1].params) == {k: pytest.approx(v) for k, v in act[1].items()}


def test_onnx_with_a_fixed_batch_of_one_runs_row_by_row(tmp_path):
    layers = random_mlp(np.random.default_rng(3), [10, 8, 4])
    ox = load_onnx(write_onnx(tmp_path / "p.onnx", layers, batch=1))
    ts = load_torchscript(write_torchscript(tmp_path / "p.pt", layers))
    obs = np.random.default_rng(4).normal(size=(5, 10))
    assert not ox.batch_ok
    assert np.max(np.abs(ox(obs) - ts(obs))) < 1e-5


def test_activations_without_an_onnx_twin_match_their_formulas(tmp_path):
    rng = np.random.default_rng(5)
    x = rng.normal(0.0, 3.0, (200, 6))
    eye = ("Linear", np.eye(6, dtype=np.float32), np.zeros(6, np.float32))
    cases = {
        ("Softplus", (("beta", 2.0), ("threshold", 5.0))):
            np.where(2 * x > 5, x, np.log1p(np.exp(2 * x)) / 2),
        ("SiLU", ()): x / (1 + np.exp(-x)),
        ("Hardtanh", (("min_val", -0.5), ("max_val", 2.0))): np.clip(x, -0.5, 2.0),
        ("GELU", (("approximate", "tanh"),)):
            0.5 * x * (1 + np.tanh(np.sqrt(2 / np.pi) * (x + 0.044715 * x ** 3))),
    }
    for (kind, params), want in cases.items():
        pol = load_torchscript(write_torchscript(tmp_path / f"{kind}.pt",
                                                 [eye, (kind, dict(params)), eye]))
        np.testing.assert_allclose(pol(x), want, rtol=1e-12, atol=1e-12, err_msg=kind)


def test_nested_sequential_and_an_exporter_normalizer(tmp_path):
    rng = np.random.default_rng(6)
    layers = random_mlp(rng, [9, 16, 3])
    mean = rng.normal(size=(1, 9)).astype(np.float32)
    std = rng.uniform(0.5, 2.0, (1, 9)).astype(np.float32)
    seq, _ = sequential(layers)
    norm = Module("EmpiricalNormalization", {"_mean": mean, "_std": std, "training": False},
                  module="__torch__.rsl_rl.modules.normalizer")
    norm.constants = {"eps": 0.01}  # type: ignore[attr-defined]
    root = Module("_TorchPolicyExporter", {"actor": seq, "normalizer": norm, "training": False},
                  module="__torch__.exporter")
    pol = load_torchscript(write_torchscript(tmp_path / "p.pt", layers, root=root))
    plain = load_torchscript(write_torchscript(tmp_path / "q.pt", layers))
    obs = rng.normal(size=(50, 9))
    np.testing.assert_allclose(pol(obs), plain((obs - mean.astype(float)) / (std.astype(float) + 0.01)),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind,state,words", [
    ("Conv1d", {"weight": np.ones((4, 2, 3), np.float32)}, "layer 2 is a Conv1d"),
    ("LSTM", {"weight_ih_l0": np.ones((16, 8), np.float32)}, "layer 2 is a LSTM"),
])
def test_other_layers_are_refused_by_name(tmp_path, kind, state, words):
    layers = random_mlp(np.random.default_rng(7), [8, 8, 4])
    layers.insert(2, (kind, state))
    path = write_torchscript(tmp_path / "p.pt", layers)
    with pytest.raises(QuadretargetError, match=words):
        load_torchscript(path)


def _broken(tmp_path: Path, what: str) -> Path:
    path = write_torchscript(tmp_path / "p.pt", random_mlp(np.random.default_rng(8), [6, 5, 2]))
    data = path.read_bytes()
    if what == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif what in ("storage", "pickle", "global"):
        with zipfile.ZipFile(path) as zf:
            entries = {n: zf.read(n) for n in zf.namelist()}
        if what == "storage":
            entries["policy/data/0"] = entries["policy/data/0"][:-4]
        elif what == "pickle":
            entries["policy/data.pkl"] = entries["policy/data.pkl"][:40]
        else:
            entries["policy/data.pkl"] = b"\x80\x02cos\nsystem\nX\x02\x00\x00\x00ls\x85R."
        with zipfile.ZipFile(path, "w") as zf:
            for n, d in entries.items():
                zf.writestr(n, d)
    return path


@pytest.mark.parametrize("what,words", [("truncated", "not a zip archive"),
                                        ("storage", "holds 116 bytes, not the 120"),
                                        ("pickle", "data.pkl is corrupt"),
                                        ("global", "names os.system")])
def test_damaged_archives_are_one_line_errors(tmp_path, what, words):
    with pytest.raises(QuadretargetError, match=words) as err:
        load_torchscript(_broken(tmp_path, what))
    assert "\n" not in str(err.value)


def test_nan_weights_and_mismatched_layers_are_refused(tmp_path):
    rng = np.random.default_rng(9)
    layers = random_mlp(rng, [6, 5, 2])
    layers[0][1][0, 0] = np.nan
    with pytest.raises(QuadretargetError, match="NaN or inf"):
        load_torchscript(write_torchscript(tmp_path / "nan.pt", layers))
    bad = random_mlp(rng, [6, 5, 2])
    bad[2] = ("Linear", np.ones((2, 7), np.float32), np.zeros(2, np.float32))
    with pytest.raises(QuadretargetError, match="takes 7 inputs but the layer before gives 5"):
        load_torchscript(write_torchscript(tmp_path / "shape.pt", bad))


def test_bad_onnx_files_are_refused(tmp_path):
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(QuadretargetError, match="is not a valid ONNX model"):
        load_onnx(junk)
    import onnx
    from onnx import TensorProto, helper

    g = helper.make_graph([helper.make_node("Add", ["obs", "h"], ["y"])], "g",
                          [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 4]),
                           helper.make_tensor_value_info("h", TensorProto.FLOAT, [1, 4])],
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 4])])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)])
    m.ir_version = 8
    onnx.save(m, str(tmp_path / "rnn.onnx"))
    with pytest.raises(QuadretargetError, match="takes 2 inputs"):
        load_onnx(tmp_path / "rnn.onnx")
