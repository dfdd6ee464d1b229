"""Generic finite-difference checker for model derivatives (used by the tests).

``fd_jacobian(f, x)`` is the central-difference Jacobian of any ``f: (n,) -> (m,)``
(scalars count as m = 1); ``assert_jacobian(f, J, x)`` compares an analytic Jacobian with
it. Central differences have truncation error O(eps^2 |f'''|) and rounding error
O(|f| 1e-16 / eps); eps = 1e-6 balances both for O(1) smooth functions, hence the default
tolerances of about 1e-6 relative.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Func = Callable[[np.ndarray], "np.ndarray | float"]


def fd_jacobian(f: Func, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """(m, n) central-difference Jacobian of f at x (n,)."""
    x = np.asarray(x, dtype=float)
    f0 = np.atleast_1d(np.asarray(f(x), dtype=float)).ravel()
    J = np.zeros((f0.size, x.size))
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        fp = np.atleast_1d(np.asarray(f(x + e), dtype=float)).ravel()
        fm = np.atleast_1d(np.asarray(f(x - e), dtype=float)).ravel()
        J[:, i] = (fp - fm) / (2 * eps)
    return J


def jacobian_error(f: Func, J: np.ndarray, x: np.ndarray, eps: float = 1e-6) -> float:
    """max |J - J_fd| / (1 + max |J_fd|)."""
    Jfd = fd_jacobian(f, x, eps)
    J = np.asarray(J, dtype=float).reshape(Jfd.shape)
    return float(np.abs(J - Jfd).max() / (1.0 + np.abs(Jfd).max()))


def assert_jacobian(f: Func, J: np.ndarray, x: np.ndarray, eps: float = 1e-6, tol: float = 1e-6,
                    what: str = "") -> None:
    """Raise AssertionError if the analytic Jacobian J differs from finite differences."""
    err = jacobian_error(f, J, x, eps)
    if not err <= tol:
        raise AssertionError(f"{what or 'jacobian'}: relative FD error {err:.3e} > {tol:.1e}")
