"""ONNX policies (``policy.onnx``, as Isaac Lab and rsl_rl export them) run by onnxruntime.

The model must have one input (the observation, ``[obs_dim]`` or ``[batch, obs_dim]`` with
a fixed ``obs_dim``) and gives the action as its first output; a model with more inputs
(a recurrent policy's hidden state) is refused, naming them. Evaluation is float32, as
the model's own graph; the action comes back as float64, not clipped (the policy
description clips).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import read_bytes_bounded

__all__ = ["OnnxPolicy", "load_onnx"]

MAX_ONNX_BYTES = 1 << 30  # an ONNX file read at most


def _dims(shape: Any) -> list[int | None]:
    return [d if isinstance(d, int) and d > 0 else None for d in (shape or [])]


@dataclass(frozen=True)
class OnnxPolicy:
    """An ONNX actor: ``__call__(obs [obs_dim] or [N, obs_dim]) -> action [act_dim] or
    [N, act_dim]``; ``batch_ok``: the model takes N rows at once (else one at a time)."""

    engine: Any = field(repr=False)
    input_name: str
    obs_dim: int
    act_dim: int
    rank: int  # the input's rank: 1 ([obs_dim]) or 2 ([batch, obs_dim])
    batch_ok: bool
    source: str = ""

    def _run(self, x: np.ndarray) -> np.ndarray:
        feed = x if self.rank == 2 else x[0]
        y = np.asarray(self.engine.run(None, {self.input_name: feed})[0], dtype=float)
        return y.reshape(len(x), self.act_dim)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        if x.shape[-1:] != (self.obs_dim,) or x.ndim not in (1, 2):
            raise QuadretargetError(f"policy {self.source} takes observations of size"
                                    f" {self.obs_dim}, got shape {x.shape}")
        rows = x.reshape(-1, self.obs_dim)
        if self.batch_ok and self.rank == 2:
            y = self._run(rows)
        else:
            y = np.concatenate([self._run(rows[i:i + 1]) for i in range(len(rows))])
        return y[0] if x.ndim == 1 else y


def load_onnx(path: str | Path) -> OnnxPolicy:
    """The ONNX actor of ``path``, checked (see the module docstring)."""
    p = Path(path)
    where = f"policy file {p}"
    data = read_bytes_bounded(p, "policy file", MAX_ONNX_BYTES)
    try:
        import onnxruntime as ort
    except ImportError:  # pragma: no cover - a dependency
        raise QuadretargetError("reading an ONNX policy needs onnxruntime (pip install"
                                " onnxruntime)") from None
    opts = ort.SessionOptions()
    opts.log_severity_level = 3  # errors only: no warnings on stderr
    opts.intra_op_num_threads = 1  # one observation at a time: threads cost more than they give
    try:
        engine = ort.InferenceSession(data, sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime's own exception types (InvalidProtobuf, Fail, ...)
        text = " ".join(str(exc).split())[:200]
        raise QuadretargetError(f"{where} is not a valid ONNX model ({text})") from None
    inputs, outputs = engine.get_inputs(), engine.get_outputs()
    if len(inputs) != 1:
        names = ", ".join(f"{i.name} {i.shape}" for i in inputs)
        raise QuadretargetError(f"{where} takes {len(inputs)} inputs ({names}); a policy of"
                                " one observation input is read (no recurrent state)")
    if "float" not in str(inputs[0].type):
        raise QuadretargetError(f"{where}: its input {inputs[0].name} is {inputs[0].type},"
                                " not a float tensor")
    din, dout = _dims(inputs[0].shape), _dims(outputs[0].shape)
    if len(din) not in (1, 2) or din[-1] is None:
        raise QuadretargetError(f"{where}: its input {inputs[0].name} has shape"
                                f" {inputs[0].shape}; [obs_dim] or [batch, obs_dim] with a"
                                " fixed obs_dim is read")
    obs_dim = int(din[-1])
    probe = np.zeros((1, obs_dim) if len(din) == 2 else (obs_dim,), dtype=np.float32)
    try:
        y = np.asarray(engine.run(None, {inputs[0].name: probe})[0])
    except Exception as exc:
        text = " ".join(str(exc).split())[:200]
        raise QuadretargetError(f"{where}: the model does not run on a zero observation"
                                f" ({text})") from None
    act_dim = int(y.size)
    if dout and dout[-1] is not None and dout[-1] != act_dim:
        raise QuadretargetError(f"{where}: output {outputs[0].name} declares {dout[-1]}"
                                f" values but gives {act_dim}")
    batch_ok = len(din) == 2 and din[0] is None
    return OnnxPolicy(engine, inputs[0].name, obs_dim, act_dim, len(din), batch_ok,
                      source=p.name)
