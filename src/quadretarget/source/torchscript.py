"""TorchScript MLP actors (``policy.pt``, ``motion.pt``) read with numpy, without torch.

A TorchScript archive (``torch.jit.save``) is a zip: ``<name>/data.pkl`` is the module's
pickled state, which names the tensors' storages; ``<name>/data/<key>`` are the raw
storages (little-endian unless ``<name>/byteorder`` says otherwise); ``<name>/code/`` holds
the TorchScript source of every module class, where the modules' constant attributes
(``alpha : Final[float] = 1.``) are written. ``data.pkl`` is unpickled by a restricted
:class:`pickle.Unpickler` that knows only torch's tensor rebuild functions (mapped to numpy
views of the storages), the storage types, ``collections.OrderedDict`` and the archive's
own ``__torch__`` module classes (kept as plain records): nothing else can be loaded, so
reading a file runs none of its code.

What is read (:func:`load_torchscript`): a ``Sequential`` of ``Linear`` layers and
elementwise activations (:data:`ACTIVATIONS`), nested ``Sequential`` flattened, as
legged_gym, unitree_rl_gym and rsl_rl export their actors; or the exporter module of Isaac
Lab and rsl_rl (an ``actor`` ``Sequential`` behind a ``normalizer``, ``Identity`` or an
empirical normalization ``(x - _mean) / (_std + eps)``). Any other layer (a convolution, an
LSTM, ...) is refused, naming it. The forward pass (:class:`TorchMlp`) is float64 numpy
from the archive's float32 tensors; a weight is (out, in) as torch stores it.
"""

from __future__ import annotations

import io
import math
import pickle
import re
import zipfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import open_zip, read_zip_entry

__all__ = ["ACTIVATIONS", "Layer", "TorchMlp", "is_torchscript", "load_torchscript"]

# what the reader reads at most; more is refused before it is read
MAX_PICKLE_BYTES = 4 << 20  # data.pkl (the Go2's: 1009 bytes)
MAX_CODE_BYTES = 1 << 20  # one code/*.py file
MAX_STORAGE_BYTES = 256 << 20  # one tensor storage (a 8192 x 8192 float32 layer)
MAX_TOTAL_BYTES = 1 << 30  # every storage together
MAX_LAYERS = 1000

_STORAGE_DTYPES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "BFloat16Storage": np.uint16,  # widened to float32 in :func:`_bfloat16`
    "LongStorage": np.int64, "IntStorage": np.int32, "ShortStorage": np.int16,
    "CharStorage": np.int8, "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}


def _elu(x: np.ndarray, alpha: float) -> np.ndarray:
    return np.where(x > 0, x, alpha * np.expm1(np.minimum(x, 0.0)))


def _softplus(x: np.ndarray, beta: float, threshold: float) -> np.ndarray:
    bx = beta * x
    return np.where(bx > threshold, x, np.log1p(np.exp(np.minimum(bx, threshold))) / beta)


def _gelu(x: np.ndarray, approximate: str) -> np.ndarray:
    if approximate == "tanh":
        return 0.5 * x * (1.0 + np.tanh(math.sqrt(2.0 / math.pi) * (x + 0.044715 * x ** 3)))
    from scipy.special import erf

    return 0.5 * x * (1.0 + erf(x / math.sqrt(2.0)))


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # = 1 / (1 + exp(-x)), without overflow


_SELU_ALPHA = 1.6732632423543772848170429916717
_SELU_SCALE = 1.0507009873554804934193349852946

# torch.nn elementwise activation -> (its constant attributes with torch's defaults, x -> y)
ACTIVATIONS: dict[str, tuple[dict[str, Any], Callable[..., np.ndarray]]] = {
    "Identity": ({}, lambda x: x),
    "Dropout": ({}, lambda x: x),  # identity at inference
    "ReLU": ({}, lambda x: np.maximum(x, 0.0)),
    "ReLU6": ({}, lambda x: np.clip(x, 0.0, 6.0)),
    "LeakyReLU": ({"negative_slope": 0.01}, lambda x, negative_slope: np.where(
        x >= 0, x, negative_slope * x)),
    "ELU": ({"alpha": 1.0}, _elu),
    "CELU": ({"alpha": 1.0}, lambda x, alpha: _elu(x / alpha, 1.0) * alpha),
    "SELU": ({}, lambda x: _SELU_SCALE * _elu(x, _SELU_ALPHA)),
    "Tanh": ({}, np.tanh),
    "Sigmoid": ({}, _sigmoid),
    "Softsign": ({}, lambda x: x / (1.0 + np.abs(x))),
    "Softplus": ({"beta": 1.0, "threshold": 20.0}, _softplus),
    "SiLU": ({}, lambda x: x * _sigmoid(x)),
    "Mish": ({}, lambda x: x * np.tanh(_softplus(x, 1.0, 20.0))),
    "GELU": ({"approximate": "none"}, _gelu),
    "Hardtanh": ({"min_val": -1.0, "max_val": 1.0}, lambda x, min_val, max_val: np.clip(
        x, min_val, max_val)),
    "Hardsigmoid": ({}, lambda x: np.clip(x / 6.0 + 0.5, 0.0, 1.0)),
    "Hardswish": ({}, lambda x: x * np.clip(x / 6.0 + 0.5, 0.0, 1.0)),
    "Tanhshrink": ({}, lambda x: x - np.tanh(x)),
}


@dataclass(frozen=True)
class Layer:
    """One layer: ``kind`` ``"Linear"`` (``weight`` [out, in], ``bias`` [out] or None) or an
    activation of :data:`ACTIVATIONS` (``params``: its constant attributes)."""

    kind: str
    weight: np.ndarray | None = None
    bias: np.ndarray | None = None
    params: tuple[tuple[str, Any], ...] = ()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.kind == "Linear":
            assert self.weight is not None
            y = x @ self.weight.T
            return y if self.bias is None else y + self.bias
        return ACTIVATIONS[self.kind][1](x, **dict(self.params))


@dataclass(frozen=True)
class TorchMlp:
    """An MLP actor: ``(obs - input_mean) / input_std`` (when given: an exporter's
    normalizer), then the layers in order. ``__call__`` takes one observation [obs_dim] or
    a batch [N, obs_dim] and returns the action [act_dim] (or [N, act_dim]), float64, not
    clipped (the policy description clips)."""

    layers: tuple[Layer, ...]
    source: str = ""
    input_mean: np.ndarray | None = None
    input_std: np.ndarray | None = None

    @property
    def linear(self) -> tuple[Layer, ...]:
        return tuple(layer for layer in self.layers if layer.kind == "Linear")

    @property
    def obs_dim(self) -> int:
        w = self.linear[0].weight
        assert w is not None
        return int(w.shape[1])

    @property
    def act_dim(self) -> int:
        w = self.linear[-1].weight
        assert w is not None
        return int(w.shape[0])

    def describe(self) -> str:
        """The architecture in one line, e.g. ``48 -> 512 ELU -> 12``."""
        parts = [str(self.obs_dim)]
        for layer in self.layers:
            if layer.kind == "Linear":
                assert layer.weight is not None
                parts.append(f"-> {layer.weight.shape[0]}")
            elif layer.kind not in ("Identity", "Dropout"):
                parts.append(layer.kind)
        return " ".join(parts)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=float)
        if x.shape[-1:] != (self.obs_dim,) or x.ndim not in (1, 2):
            raise QuadretargetError(f"policy {self.source} takes observations of size"
                                    f" {self.obs_dim}, got shape {x.shape}")
        if self.input_mean is not None and self.input_std is not None:
            x = (x - self.input_mean) / self.input_std
        for layer in self.layers:
            x = layer(x)
        return x


# --------------------------------------------------------------------------- unpickling


class _Module:
    """A ``__torch__`` module object of the archive: its class' qualified name and its
    pickled attributes (``state``)."""

    qualname = ""

    def __init__(self) -> None:
        self.state: dict[str, Any] = {}

    def __setstate__(self, state: Any) -> None:
        self.state = dict(state) if isinstance(state, dict) else {}

    @property
    def kind(self) -> str:
        return self.qualname.rsplit(".", 1)[-1]


class _StorageType:
    def __init__(self, name: str) -> None:
        self.name = name


class _Unpickler(pickle.Unpickler):
    """Restricted: the torch globals a module's state uses, nothing else (see the module
    docstring); storages are numpy arrays read from the archive."""

    def __init__(self, data: bytes, load_storage: Callable[[str, str, int], np.ndarray],
                 where: str) -> None:
        super().__init__(io.BytesIO(data))
        self._load_storage = load_storage
        self._where = where
        self._classes: dict[str, type] = {}

    def find_class(self, module: str, name: str) -> Any:
        if module.startswith("__torch__"):
            qual = f"{module}.{name}"
            if qual not in self._classes:
                self._classes[qual] = type(name, (_Module,), {"qualname": qual})
            return self._classes[qual]
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return lambda data, requires_grad=False, hooks=None: data
        if module == "torch" and name in _STORAGE_DTYPES:
            return _StorageType(name)
        if module == "collections" and name == "OrderedDict":
            return OrderedDict
        raise QuadretargetError(f"{self._where}: data.pkl names {module}.{name}, which a"
                                " TorchScript MLP does not hold (not read)")

    def persistent_load(self, pid: Any) -> Any:
        if (not isinstance(pid, tuple) or len(pid) != 5 or pid[0] != "storage"
                or not isinstance(pid[1], _StorageType)):
            raise QuadretargetError(f"{self._where}: data.pkl refers to {str(pid)[:80]},"
                                    " not a tensor storage")
        _, stype, key, _location, numel = pid
        return self._load_storage(str(key), stype.name, int(numel))


def _rebuild_tensor(storage: np.ndarray, offset: int, size: tuple, stride: tuple,
                    requires_grad: bool = False, hooks: Any = None, metadata: Any = None
                    ) -> np.ndarray:
    """torch's ``_rebuild_tensor_v2`` on a numpy storage: the strided view, copied."""
    size, stride, offset = tuple(int(s) for s in size), tuple(int(s) for s in stride), int(offset)
    if len(size) != len(stride) or offset < 0 or any(s < 0 for s in size + stride):
        raise ValueError(f"tensor of size {size}, stride {stride}, offset {offset}")
    if math.prod(size) == 0:
        return np.zeros(size, dtype=storage.dtype)
    last = offset + sum((n - 1) * s for n, s in zip(size, stride))
    if last >= storage.size:
        raise ValueError(f"tensor of size {size} reaches element {last} of a storage of"
                         f" {storage.size}")
    item = storage.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=size,
                                           strides=tuple(s * item for s in stride))
    return np.array(view)


def _bfloat16(raw: np.ndarray) -> np.ndarray:
    return (raw.astype(np.uint32) << 16).view(np.float32)


# --------------------------------------------------------------------------- the archive


def _archive_prefix(zf: zipfile.ZipFile, where: str) -> str:
    """``<name>/`` of the archive's ``<name>/data.pkl``."""
    tops = [n[: -len("data.pkl")] for n in zf.namelist()
            if n.endswith("/data.pkl") and n.count("/") == 1]
    if len(tops) != 1:
        raise QuadretargetError(f"{where} is not a TorchScript archive (no <name>/data.pkl"
                                " entry: export the actor with torch.jit.script or"
                                " torch.jit.trace and .save)")
    return tops[0]


def is_torchscript(path: str | Path) -> bool:
    """Whether ``path`` is a zip holding ``<name>/data.pkl`` (a TorchScript archive)."""
    try:
        with zipfile.ZipFile(path) as zf:
            return any(n.endswith("/data.pkl") and n.count("/") == 1 for n in zf.namelist())
    except (OSError, zipfile.BadZipFile, ValueError, EOFError):
        return False


class _Archive:
    """An open TorchScript archive: its storages and code files, read on demand."""

    def __init__(self, zf: zipfile.ZipFile, where: str) -> None:
        self.zf = zf
        self.where = where
        self.prefix = _archive_prefix(zf, where)
        self.total = 0
        order = "little"
        if f"{self.prefix}byteorder" in zf.namelist():
            order = read_zip_entry(zf, f"{self.prefix}byteorder", where, 64).decode(
                errors="replace").strip()
        if order not in ("little", "big"):
            raise QuadretargetError(f"{where}: byteorder {order[:20]!r} is neither little nor big")
        self.big_endian = order == "big"
        self._code: dict[str, str] = {}

    def storage(self, key: str, type_name: str, numel: int) -> np.ndarray:
        dtype = np.dtype(_STORAGE_DTYPES[type_name])
        if dtype.itemsize > 1:
            dtype = dtype.newbyteorder(">" if self.big_endian else "<")
        nbytes = numel * dtype.itemsize
        if numel < 0 or nbytes > MAX_STORAGE_BYTES or self.total + nbytes > MAX_TOTAL_BYTES:
            raise QuadretargetError(f"{self.where}: storage {key!r} of {numel} elements is"
                                    " larger than the limits of the reader")
        raw = read_zip_entry(self.zf, f"{self.prefix}data/{key}", self.where, MAX_STORAGE_BYTES)
        if len(raw) != nbytes:
            raise QuadretargetError(f"{self.where}: storage {key!r} holds {len(raw)} bytes,"
                                    f" not the {nbytes} of {numel} {type_name} elements")
        self.total += nbytes
        arr = np.frombuffer(raw, dtype=dtype)
        return _bfloat16(arr) if type_name == "BFloat16Storage" else arr.astype(dtype.newbyteorder("="))

    def constants(self, module: _Module) -> dict[str, Any]:
        """The ``Final`` attributes of ``module``'s class in ``code/`` (empty if none)."""
        mod, _, cls = module.qualname.rpartition(".")
        entry = f"{self.prefix}code/{mod.replace('.', '/')}.py"
        if entry not in self._code:
            text = ""
            if entry in self.zf.namelist():
                text = read_zip_entry(self.zf, entry, self.where, MAX_CODE_BYTES).decode(
                    "utf-8", errors="replace")
            self._code[entry] = text
        return _class_constants(self._code[entry], cls)


_FINAL = re.compile(r"^\s+(\w+)\s*:\s*Final\[(\w+)\]\s*=\s*(.+?)\s*$")


def _class_constants(code: str, cls: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    inside = False
    for line in code.splitlines():
        if line.startswith("class "):
            inside = line.startswith(f"class {cls}(")
            continue
        if not inside:
            continue
        m = _FINAL.match(line)
        if m:
            out[m.group(1)] = _constant(m.group(2), m.group(3))
    return out


def _constant(kind: str, text: str) -> Any:
    if kind == "bool":
        return text == "True"
    if kind == "str":
        return text.strip("\"'")
    try:
        return float(text)
    except ValueError:
        return text


# --------------------------------------------------------------------------- layers


def _linear(module: _Module, where: str, index: int) -> Layer:
    w, b = module.state.get("weight"), module.state.get("bias")
    if not isinstance(w, np.ndarray) or w.ndim != 2:
        raise QuadretargetError(f"{where}: Linear layer {index} has no 2-D weight")
    if b is not None and (not isinstance(b, np.ndarray) or b.shape != (w.shape[0],)):
        raise QuadretargetError(f"{where}: Linear layer {index} has a bias of shape"
                                f" {getattr(b, 'shape', None)}, not ({w.shape[0]},)")
    for name, a in (("weight", w), ("bias", b)):
        if a is None:
            continue
        if not np.issubdtype(a.dtype, np.floating):
            raise QuadretargetError(f"{where}: Linear layer {index} {name} is {a.dtype},"
                                    " not floating point")
        if not np.all(np.isfinite(a)):
            raise QuadretargetError(f"{where}: Linear layer {index} {name} holds NaN or inf")
    return Layer("Linear", w.astype(float), None if b is None else b.astype(float))


def _activation(module: _Module, archive: _Archive, index: int) -> Layer:
    defaults, _ = ACTIVATIONS[module.kind]
    found = {**archive.constants(module), **module.state}
    params = []
    for name, default in defaults.items():
        value = found.get(name, default)
        if isinstance(default, float):
            try:
                value = float(value)
            except (TypeError, ValueError):
                value = math.nan
            if not math.isfinite(value):
                raise QuadretargetError(f"{archive.where}: {module.kind} layer {index} has"
                                        f" {name} {found.get(name)!r}, not a finite number")
        params.append((name, value))
    if module.kind == "GELU" and dict(params)["approximate"] not in ("none", "tanh"):
        raise QuadretargetError(f"{archive.where}: GELU layer {index} has approximate"
                                f" {dict(params)['approximate']!r}")
    return Layer(module.kind, params=tuple(params))


def _children(module: _Module, where: str) -> list[tuple[str, _Module]]:
    """A Sequential's modules in their order (keys "0", "1", ...)."""
    kids = [(k, v) for k, v in module.state.items() if isinstance(v, _Module)]
    if not all(k.isdigit() for k, _ in kids):
        names = ", ".join(k for k, _ in kids if not k.isdigit())
        raise QuadretargetError(f"{where}: the Sequential holds named modules ({names})")
    return sorted(kids, key=lambda kv: int(kv[0]))


def _sequential(module: _Module, archive: _Archive, out: list[Layer]) -> None:
    for _, child in _children(module, archive.where):
        kind = child.kind
        if len(out) >= MAX_LAYERS:
            raise QuadretargetError(f"{archive.where}: more than {MAX_LAYERS} layers")
        if kind == "Sequential":
            _sequential(child, archive, out)
        elif kind == "Linear":
            out.append(_linear(child, archive.where, len(out)))
        elif kind in ACTIVATIONS:
            out.append(_activation(child, archive, len(out)))
        else:
            raise QuadretargetError(
                f"{archive.where}: layer {len(out)} is a {kind} ({child.qualname.replace('__torch__.', '')});"
                " only Linear layers and elementwise activations"
                f" ({', '.join(ACTIVATIONS)}) are read")


def _normalizer(module: _Module | None, archive: _Archive) -> tuple[np.ndarray | None, np.ndarray | None]:
    """An exporter's input normalizer: Identity (None, None), or the empirical
    normalization's mean and ``_std + eps``."""
    if module is None or module.kind == "Identity":
        return None, None
    found = {**archive.constants(module), **module.state}
    mean, std = found.get("_mean"), found.get("_std")
    eps = found.get("eps", 1e-2)
    if not (isinstance(mean, np.ndarray) and isinstance(std, np.ndarray)):
        raise QuadretargetError(f"{archive.where}: the normalizer is a {module.kind}; only"
                                " Identity and an empirical normalization (_mean, _std) are read")
    mean, std = mean.astype(float).reshape(-1), std.astype(float).reshape(-1) + float(eps)
    if mean.shape != std.shape or not (np.all(np.isfinite(mean)) and np.all(std > 0)):
        raise QuadretargetError(f"{archive.where}: the normalizer's _mean and _std are not"
                                " finite vectors of one size with a positive _std")
    return mean, std


def _build(root: Any, archive: _Archive, name: str) -> TorchMlp:
    where = archive.where
    if not isinstance(root, _Module):
        raise QuadretargetError(f"{where}: data.pkl holds a {type(root).__name__}, not a module")
    layers: list[Layer] = []
    mean = std = None
    if root.kind == "Sequential":
        _sequential(root, archive, layers)
    elif isinstance(root.state.get("actor"), _Module) and root.state["actor"].kind == "Sequential":
        others = [k for k, v in root.state.items()
                  if isinstance(v, _Module) and k not in ("actor", "normalizer")]
        if others:
            kinds = ", ".join(f"{k} ({root.state[k].kind})" for k in others)
            raise QuadretargetError(f"{where}: {root.kind} holds {kinds} beside its actor;"
                                    " only a feed-forward actor behind a normalizer is read")
        mean, std = _normalizer(root.state.get("normalizer"), archive)
        _sequential(root.state["actor"], archive, layers)
    else:
        raise QuadretargetError(f"{where}: the module is a {root.kind}, not a Sequential of"
                                " Linear layers and activations (nor an exporter's actor)")
    linear = [layer for layer in layers if layer.kind == "Linear"]
    if not linear:
        raise QuadretargetError(f"{where}: the Sequential holds no Linear layer")
    for i in range(1, len(linear)):
        wa, wb = linear[i - 1].weight, linear[i].weight
        assert wa is not None and wb is not None
        if wb.shape[1] != wa.shape[0]:
            raise QuadretargetError(f"{where}: Linear layer {i} takes {wb.shape[1]} inputs but"
                                    f" the layer before gives {wa.shape[0]}")
    w0 = linear[0].weight
    assert w0 is not None
    if mean is not None and mean.shape != (w0.shape[1],):
        raise QuadretargetError(f"{where}: the normalizer has {mean.size} entries, the first"
                                f" layer takes {w0.shape[1]} inputs")
    return TorchMlp(tuple(layers), source=name, input_mean=mean,
                    input_std=std)


def load_torchscript(path: str | Path) -> TorchMlp:
    """The MLP actor of the TorchScript archive ``path`` (see the module docstring); a
    one-line :class:`QuadretargetError` for anything else or a damaged file."""
    p = Path(path)
    where = f"policy file {p}"
    with open_zip(p, where) as zf:
        archive = _Archive(zf, where)
        data = read_zip_entry(zf, f"{archive.prefix}data.pkl", where, MAX_PICKLE_BYTES)
        try:
            root = _Unpickler(data, archive.storage, where).load()
        except QuadretargetError:
            raise
        except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError,
                IndexError, KeyError, RecursionError, MemoryError, zipfile.BadZipFile) as exc:
            raise QuadretargetError(f"{where}: data.pkl is corrupt ({type(exc).__name__}:"
                                    f" {str(exc)[:120]})") from None
        return _build(root, archive, p.name)
