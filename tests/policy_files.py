"""Synthetic command policies for tests: a TorchScript-layout archive writer (our own, no
torch: ``data.pkl`` written opcode by opcode as ``torch.jit.save`` lays it out, raw
little-endian storages, ``code/`` with the classes' ``Final`` constants) and an ONNX writer
(the ``onnx`` package's helpers) of the same layers.

A layer spec is ``("Linear", W [out, in], b [out])``, ``(activation, {constant: value})``
or any other torch module name with a dict of tensors (``("Conv1d", {"weight": ...})``,
``("LSTM", {...})``) to test that it is refused.
"""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

MODULE_OF = {"Linear": "linear", "Sequential": "container", "Conv1d": "conv", "LSTM": "rnn",
             "Identity": "linear"}


class _Pickle:
    """Protocol-2 opcodes, enough for a TorchScript module's state."""

    def __init__(self) -> None:
        self.out = bytearray(b"\x80\x02")
        self.storages: list[tuple[str, np.ndarray]] = []

    def global_(self, module: str, name: str) -> None:
        self.out += b"c" + module.encode() + b"\n" + name.encode() + b"\n"

    def value(self, v: Any) -> None:
        if v is None:
            self.out += b"N"
        elif v is True:
            self.out += b"\x88"
        elif v is False:
            self.out += b"\x89"
        elif isinstance(v, int):
            self.out += b"J" + struct.pack("<i", v)
        elif isinstance(v, float):
            self.out += b"G" + struct.pack(">d", v)
        elif isinstance(v, str):
            raw = v.encode()
            self.out += b"X" + struct.pack("<I", len(raw)) + raw
        elif isinstance(v, tuple):
            self.out += b"("
            for x in v:
                self.value(x)
            self.out += b"t"
        elif isinstance(v, np.ndarray):
            self.tensor(v)
        elif isinstance(v, Module):
            self.module(v)
        else:
            raise TypeError(type(v))

    def tensor(self, a: np.ndarray) -> None:
        a = np.ascontiguousarray(a, dtype=np.float32)
        key = str(len(self.storages))
        self.storages.append((key, a))
        self.global_("torch._utils", "_rebuild_tensor_v2")
        self.out += b"("
        self.out += b"("
        self.value("storage")
        self.global_("torch", "FloatStorage")
        self.value(key)
        self.value("cpu")
        self.value(int(a.size))
        self.out += b"tQ"  # the storage's persistent id
        self.value(0)
        self.value(tuple(int(s) for s in a.shape))
        self.value(tuple(int(s) // 4 for s in a.strides))
        self.value(False)
        self.global_("collections", "OrderedDict")
        self.out += b")R"
        self.out += b"tR"

    def module(self, m: Module) -> None:
        self.global_(m.module, m.kind)
        self.out += b")\x81}("
        for k, v in m.state.items():
            self.value(k)
            self.value(v)
        self.out += b"ub"


class Module:
    def __init__(self, kind: str, state: dict[str, Any], module: str | None = None) -> None:
        self.kind = kind
        self.state = state
        self.module = module or f"__torch__.torch.nn.modules.{MODULE_OF.get(kind, 'activation')}"


def _code(modules: list[Module]) -> dict[str, str]:
    """code/ files: one per torch module file, each class with its Final constants."""
    files: dict[str, list[str]] = {}
    for m in modules:
        lines = [f"class {m.kind}(Module):", "  __parameters__ = []", "  training : bool"]
        for k, v in getattr(m, "constants", {}).items():
            kind = "bool" if isinstance(v, bool) else "str" if isinstance(v, str) else "float"
            text = f'"{v}"' if kind == "str" else str(v)
            lines.append(f"  {k} : Final[{kind}] = {text}")
        lines.append("  def forward(self, input: Tensor) -> Tensor:")
        lines.append("    return input")
        path = m.module.replace(".", "/") + ".py"
        files.setdefault(path, []).extend(lines + [""])
    return {k: "\n".join(v) for k, v in files.items()}


def sequential(layers: list[tuple]) -> tuple[Module, list[Module]]:
    """The Sequential module of ``layers`` and every module in it."""
    mods: list[Module] = []
    for spec in layers:
        kind, *rest = spec
        if kind == "Linear":
            w, b = rest
            m = Module("Linear", {"weight": np.asarray(w), "bias": np.asarray(b), "training": False})
        elif rest and any(isinstance(v, np.ndarray) for v in rest[0].values()):
            m = Module(kind, {**rest[0], "training": False})
        else:
            m = Module(kind, {"training": False})
            m.constants = dict(rest[0]) if rest else {}  # type: ignore[attr-defined]
        mods.append(m)
    seq = Module("Sequential", {"training": False, **{str(i): m for i, m in enumerate(mods)}})
    return seq, [seq, *mods]


def write_torchscript(path: Path, layers: list[tuple], root: Module | None = None,
                      name: str = "policy") -> Path:
    """A TorchScript-layout archive of ``layers`` (or of the module ``root``)."""
    seq, mods = sequential(layers)
    top = root or seq
    if root is not None:
        mods = [root, *mods]
    p = _Pickle()
    p.module(top)
    p.out += b"."
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr(f"{name}/data.pkl", bytes(p.out))
        for key, a in p.storages:
            zf.writestr(f"{name}/data/{key}", a.astype("<f4").tobytes())
        for file, text in _code(mods).items():
            zf.writestr(f"{name}/code/{file}", text)
        zf.writestr(f"{name}/version", "3\n")
        zf.writestr(f"{name}/byteorder", "little")
        zf.writestr(f"{name}/constants.pkl", b"\x80\x02).")
    return path


def random_mlp(rng: np.random.Generator, sizes: list[int], activation: tuple = ("ELU", {"alpha": 1.0})
               ) -> list[tuple]:
    """Linear layers of ``sizes`` with ``activation`` between them (random weights)."""
    layers: list[tuple] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        w = rng.normal(0.0, 1.0 / np.sqrt(n_in), (n_out, n_in)).astype(np.float32)
        b = rng.normal(0.0, 0.1, n_out).astype(np.float32)
        layers.append(("Linear", w, b))
        if i < len(sizes) - 2:
            layers.append(activation)
    return layers


_ONNX_OPS = {"ELU": ("Elu", "alpha"), "ReLU": ("Relu", None), "Tanh": ("Tanh", None),
             "LeakyReLU": ("LeakyRelu", "negative_slope"), "SELU": ("Selu", None),
             "Sigmoid": ("Sigmoid", None), "Softsign": ("Softsign", None),
             "Identity": ("Identity", None)}


def write_onnx(path: Path, layers: list[tuple], batch: str | int = "batch") -> Path:
    """The same layers as an ONNX graph (Gemm with transB, activation nodes)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    n_in = layers[0][1].shape[1]
    n_out = [spec for spec in layers if spec[0] == "Linear"][-1][1].shape[0]
    nodes, inits = [], []
    x = "obs"
    for i, spec in enumerate(layers):
        y = f"h{i}"
        if spec[0] == "Linear":
            w, b = spec[1], spec[2]
            inits += [numpy_helper.from_array(np.asarray(w, np.float32), f"W{i}"),
                      numpy_helper.from_array(np.asarray(b, np.float32), f"b{i}")]
            nodes.append(helper.make_node("Gemm", [x, f"W{i}", f"b{i}"], [y], transB=1))
        else:
            op, attr = _ONNX_OPS[spec[0]]
            kw = {"alpha": float(spec[1][attr])} if attr else {}
            nodes.append(helper.make_node(op, [x], [y], **kw))
        x = y
    nodes.append(helper.make_node("Identity", [x], ["actions"]))
    graph = helper.make_graph(
        nodes, "policy", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [batch, n_in])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, [batch, n_out])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path
