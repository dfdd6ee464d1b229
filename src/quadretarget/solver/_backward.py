"""The DDP backward pass: ``backward.c`` compiled once per problem size (nx, nu).

The C source is generic (it knows nothing of the model; see its header for the
structure it exploits); the sizes are compile-time constants because that makes the
row loops about twice as fast as with run-time sizes. A build is cached by
:func:`quadretarget.native.compiled_library` and loaded once per process and size.
:class:`BoundBackward` holds the addresses of one problem's derivative buffers and one
set of gain buffers, so a pass is one ctypes call with nothing converted.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
from collections.abc import Callable
from importlib import resources

import numpy as np

from quadretarget.native import address, compiled_library
from quadretarget.solver.problem import Derivatives, Gains, Sparsity

_SOURCE = "backward.c"
_dp = ctypes.c_void_p
_int = ctypes.c_int


def _source() -> str:
    return resources.files("quadretarget.solver").joinpath(_SOURCE).read_text()


@functools.lru_cache(maxsize=None)
def _kernel(nx: int, nu: int) -> Callable[..., int]:
    """The compiled ``qr_backward`` for (nx, nu), loaded once per process."""
    text = _source()
    key = hashlib.sha256(text.encode()).hexdigest()
    lib = ctypes.CDLL(str(compiled_library("ddp_backward", text, key, {"NX": nx, "NU": nu})))
    fn = lib.qr_backward
    fn.argtypes = ([_int] + [_dp] * 15 + [_int, _dp] * 3 + [ctypes.c_double] + [_dp] * 3)
    fn.restype = _int
    return fn


def _by_column(sp: Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """A's structural off-diagonals grouped by column: (rows, column starts), int32."""
    r, c = np.divmod(sp.A.astype(np.int64), sp.nx)
    off = r != c
    r, c = r[off], c[off]
    order = np.lexsort((r, c))
    starts = np.zeros(sp.nx + 1, np.int64)
    np.add.at(starts, c + 1, 1)
    return (np.ascontiguousarray(r[order], dtype=np.int32),
            np.cumsum(starts).astype(np.int32))


class BoundBackward:
    """The backward pass of one :class:`Derivatives` into one :class:`Gains`.

    :meth:`__call__` (mu) runs the Riccati recursion on the derivatives' current content
    and fills the gains: K (N, nu, nx), kff (N, nu). Returns (ok, dv1, dv2): ok False when
    Q_uu (+ mu I) is not positive definite at some node; dv1 = sum k^T Q_u,
    dv2 = sum k^T Q_uu k (predicted change alpha dv1 + alpha^2/2 dv2).
    """

    def __init__(self, d: Derivatives, gains: Gains) -> None:
        n, nu, nx = gains.K.shape
        if d.lx.shape != (n, nx) or d.lu.shape != (n, nu):
            raise ValueError("derivatives and gains of different sizes")
        sp = d.sparsity
        if (sp.nx, sp.nu) != (nx, nu):
            raise ValueError(f"sparsity for (nx, nu) = {(sp.nx, sp.nu)}, problem {(nx, nu)}")
        self._fn = _kernel(nx, nu)
        arow, acs = _by_column(sp)
        self._dv = np.zeros(2)
        # everything the call reads or writes stays referenced by this object
        self._keep = (d, gains, arow, acs, sp)
        a = functools.partial(address, what="backward-pass buffers")
        self._head = (n, a(d.A), a(d.B), a(d.lx), a(d.lu), a(d.lxx), a(d.luu), a(d.lux),
                      a(d.lxN), a(d.lxxN), a(d.jump), a(d.P), a(d.phix), a(d.phixx),
                      a(arow), a(acs), sp.B.size, a(sp.B), sp.luu.size, a(sp.luu),
                      sp.lux.size, a(sp.lux))
        self._tail = (a(gains.K), a(gains.kff), a(self._dv))

    def __call__(self, mu: float) -> tuple[bool, float, float]:
        ok = self._fn(*self._head, float(mu), *self._tail)
        return bool(ok), float(self._dv[0]), float(self._dv[1])
