"""Policies: observation (obs_dim,) -> action (act_dim,), and the stable-baselines loader.

:class:`Policy` is the small interface every policy format implements (the PPO zip here;
TorchScript or ONNX policies can plug in with the same two attributes and ``__call__``).

:func:`load_ppo_zip` reads a stable-baselines 2 PPO1 ``.zip`` without unpickling anything
and without TensorFlow: the archive's ``parameter_list`` (JSON) names the arrays stored as
``.npy`` files inside its ``parameters`` entry (itself a zip). The actor is an MLP
``obs -> relu(W0) -> relu(W1) -> W_pi`` whose linear output is the action mean; it is
evaluated deterministically in float64 from the float32 weights, then clipped to the
action bound (the PPO ``predict`` of the original).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import load_npy_entry, open_zip, parse_json_bounded, read_zip_entry

ACTOR_LAYERS = ("model/pi_fc0", "model/pi_fc1", "model/pi")
# what the loader reads at most (the shared policies: 1.7 MiB of parameters, 312 bytes of
# names, the largest array 0.1 MiB); more is refused before it is read
MAX_PARAMETERS_BYTES = 256 << 20  # the 'parameters' archive inside the zip
MAX_PARAMETER_LIST_BYTES = 1 << 20  # the 'parameter_list' JSON
MAX_ARRAY_BYTES = 64 << 20  # one actor array (a 4096 x 4096 float32 layer)


@runtime_checkable
class Policy(Protocol):
    """A deterministic policy: ``policy(obs (obs_dim,)) -> action (act_dim,)``."""

    @property
    def obs_dim(self) -> int: ...

    @property
    def act_dim(self) -> int: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class MlpPolicy:
    """ReLU MLP actor. ``weights[i]`` (n_in, n_out), ``biases[i]`` (n_out,); the last
    layer is linear. ``action_bound`` (act_dim,) clips the output symmetrically (inf: no
    clip)."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    action_bound: np.ndarray
    source: str = ""

    @property
    def obs_dim(self) -> int:
        return int(self.weights[0].shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.weights[-1].shape[1])

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """Unclipped action mean (act_dim,) for an observation (obs_dim,)."""
        x = np.asarray(obs, dtype=float)
        if x.shape != (self.obs_dim,):
            raise QuadretargetError(
                f"policy {self.source or ''} expects an observation of shape "
                f"({self.obs_dim},), got {x.shape}".replace("policy  ", "policy ")
            )
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w + b
            if i < n - 1:
                np.maximum(x, 0.0, out=x)
        return x

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.mean(obs), -self.action_bound, self.action_bound)

    def with_bound(self, bound: float | np.ndarray) -> MlpPolicy:
        b = np.broadcast_to(np.asarray(bound, dtype=float), (self.act_dim,)).copy()
        return MlpPolicy(self.weights, self.biases, b, self.source)


def _read_zip(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """The parameter names and the actor's arrays; every entry's size and every array's
    header checked before it is read (limits in the module's constants)."""
    where = f"policy file {path}"
    with open_zip(path, where) as outer:
        names = set(outer.namelist())
        missing = [e for e in ("parameter_list", "parameters") if e not in names]
        if missing:
            raise QuadretargetError(
                f"policy file {path} is not a stable-baselines model: no "
                f"{' or '.join(repr(m) for m in missing)} entry"
            )
        plist = parse_json_bounded(
            read_zip_entry(outer, "parameter_list", where, MAX_PARAMETER_LIST_BYTES),
            f"{where}: 'parameter_list'")
        blob = read_zip_entry(outer, "parameters", where, MAX_PARAMETERS_BYTES)
    if not isinstance(plist, list) or not all(isinstance(n, str) for n in plist):
        raise QuadretargetError(f"policy file {path}: 'parameter_list' is not a list of names")
    arrays: dict[str, np.ndarray] = {}
    with open_zip(io.BytesIO(blob), f"{where}: 'parameters'") as inner:
        inner_names = set(inner.namelist())
        for name in plist:
            if name.rsplit("/", 1)[0] not in ACTOR_LAYERS:
                continue  # value branch and other parameters are not needed
            entry = name + ".npy"
            if entry not in inner_names:
                raise QuadretargetError(f"policy file {path}: parameter {name!r} listed but not stored")
            arrays[name] = load_npy_entry(inner, entry, where, MAX_ARRAY_BYTES)
    return plist, arrays


def load_ppo_zip(
    path: str | Path, action_bound: float | np.ndarray = np.inf, obs_dim: int | None = None
) -> MlpPolicy:
    """Load the actor of a stable-baselines PPO zip; checks names, shapes and values.

    ``obs_dim``, when given, is the observation size the caller will feed (160 for the
    motion-imitation environment); a mismatch is an error."""
    p = Path(path)
    plist, arrays = _read_zip(p)
    weights: list[np.ndarray] = []
    biases: list[np.ndarray] = []
    for layer in ACTOR_LAYERS:
        wn, bn = f"{layer}/w:0", f"{layer}/b:0"
        for n in (wn, bn):
            if n not in arrays:
                raise QuadretargetError(
                    f"policy file {p} is not an MLP PPO policy: no parameter {n!r} "
                    f"(has {', '.join(plist[:6])}{', ...' if len(plist) > 6 else ''})"
                )
        w, b = arrays[wn], arrays[bn]
        if w.ndim != 2 or b.shape != (w.shape[1],):
            raise QuadretargetError(
                f"policy file {p}: {layer} has weight shape {w.shape} and bias shape "
                f"{b.shape}, which do not fit a dense layer"
            )
        if weights and weights[-1].shape[1] != w.shape[0]:
            raise QuadretargetError(
                f"policy file {p}: {layer} takes {w.shape[0]} inputs but the previous layer "
                f"gives {weights[-1].shape[1]}"
            )
        if not (np.issubdtype(w.dtype, np.floating) and np.issubdtype(b.dtype, np.floating)):
            raise QuadretargetError(f"policy file {p}: {layer} weights are not floating point")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise QuadretargetError(f"policy file {p}: {layer} weights hold NaN or inf")
        weights.append(w.astype(float))
        biases.append(b.astype(float))
    if obs_dim is not None and weights[0].shape[0] != obs_dim:
        raise QuadretargetError(
            f"policy file {p} takes observations of size {weights[0].shape[0]}, "
            f"the environment gives {obs_dim}"
        )
    pol = MlpPolicy(tuple(weights), tuple(biases), np.zeros(0), source=p.name)
    return pol.with_bound(action_bound)
