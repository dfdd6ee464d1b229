"""The abstract multi-phase optimal-control problem the DDP solver sees.

Notation (fixed for the solver package):

- ``N`` control nodes, ``N + 1`` state nodes; ``nx`` states, ``nu`` controls.
- Node ``k`` may start a new phase (``jump[k]``, 0 < k < N): the state arriving at node k,
  ``x_k^-`` (``xs``), is mapped by the reset map to ``x_k^+ = P_k(x_k^-)`` (``xs_plus``);
  elsewhere ``x_k^+ = x_k^-``. A phase-terminal cost ``phi_k(x_k^-)`` (e.g. an augmented
  Lagrangian of a touchdown equality) may sit on any jump node; the problem folds the one
  on node ``N`` into its terminal cost.
- Running cost ``l_k(x_k^+, u_k)``, dynamics ``x_{k+1}^- = F_k(x_k^+, u_k)``, terminal
  cost ``l_N(x_N^-)``.
- A roll-out applies ``u_k = ubar_k + alpha kff_k + K_k (x_k^+ - xbar_k^+)``.

The problem owns its penalty parameters (augmented Lagrangian multipliers, barrier
weights); :meth:`Problem.update_penalties` is the solver's outer loop hook.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np


@dataclasses.dataclass
class Derivatives:
    """Derivative buffers for one problem, pre-sized once (filled by ``Problem.derivatives``).

    Running node k (0 <= k < N), with respect to ``x_k^+`` and ``u_k``:
      A: (N, nx, nx) dF/dx; B: (N, nx, nu) dF/du;
      lx: (N, nx); lu: (N, nu); lxx: (N, nx, nx); luu: (N, nu, nu); lux: (N, nu, nx).
    Terminal: lxN (nx,), lxxN (nx, nx) with respect to ``x_N^-``.
    Reset node k: jump (N+1,) int8 (1 where a reset map acts), P: (N+1, nx, nx)
      dP/dx at ``x_k^-``; phix (N+1, nx), phixx (N+1, nx, nx): phase-terminal cost at
      ``x_k^-`` (P, phix, phixx are read at jump nodes only; other rows may hold
      anything).
    """

    A: np.ndarray
    B: np.ndarray
    lx: np.ndarray
    lu: np.ndarray
    lxx: np.ndarray
    luu: np.ndarray
    lux: np.ndarray
    lxN: np.ndarray
    lxxN: np.ndarray
    jump: np.ndarray
    P: np.ndarray
    phix: np.ndarray
    phixx: np.ndarray

    @classmethod
    def allocate(cls, n: int, nx: int, nu: int) -> Derivatives:
        z = np.zeros
        return cls(
            A=z((n, nx, nx)), B=z((n, nx, nu)), lx=z((n, nx)), lu=z((n, nu)),
            lxx=z((n, nx, nx)), luu=z((n, nu, nu)), lux=z((n, nu, nx)),
            lxN=z(nx), lxxN=z((nx, nx)), jump=np.zeros(n + 1, dtype=np.int8),
            P=z((n + 1, nx, nx)), phix=z((n + 1, nx)), phixx=z((n + 1, nx, nx)),
        )


class Problem(Protocol):
    """What the DDP solver needs from a problem (see the module docstring for notation)."""

    N: int
    nx: int
    nu: int

    def rollout(
        self, x0: np.ndarray, xbar: np.ndarray, ubar: np.ndarray, K: np.ndarray,
        kff: np.ndarray, alpha: float, xs: np.ndarray, xs_plus: np.ndarray, us: np.ndarray,
    ) -> float:
        """Simulate from ``x0`` (nx,) with the affine policy; fill xs, xs_plus (N+1, nx)
        and us (N, nu); return the total cost (``inf`` if anything became non-finite)."""
        ...

    def derivatives(
        self, xs: np.ndarray, xs_plus: np.ndarray, us: np.ndarray, d: Derivatives
    ) -> bool:
        """Fill ``d`` along the trajectory; return False if any entry is non-finite."""
        ...

    def update_penalties(self, xs: np.ndarray, xs_plus: np.ndarray, us: np.ndarray) -> bool:
        """Outer-loop update of AL/barrier parameters; return True if all constraints hold.

        Called right after a roll-out of the current iterate (xs, xs_plus, us), so a problem
        may use constraint values it recorded during that roll-out."""
        ...
