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
- A roll-out applies ``u_k = ubar_k + alpha kff_k + K_k (x_k^+ - xbar_k^+)``: the
  guess (``xbar^+``, ``ubar``) is a :class:`Trajectory`, (``K``, ``kff``) are
  :class:`Gains`, and it writes another :class:`Trajectory`.

The problem owns its penalty parameters (augmented Lagrangian multipliers, barrier
weights); :meth:`Problem.update_penalties` is the solver's outer loop hook. It also owns
its :class:`Derivatives` (one set per problem, allocated once): a derivative evaluation
fills them and the solver reads them. The solver's own buffers (iterates, gains) live in a
:class:`~quadretarget.solver.ddp.DDPData` the caller creates for the problem.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class Sparsity:
    """Structural non-zeros of the derivative blocks a problem writes, the same at every
    node: row-major flat positions (int32, ascending) into ``A`` (nx, nx), ``B`` (nx, nu),
    ``luu`` (nu, nu) and ``lux`` (nu, nx). Entries outside them are zero at every node (the
    diagonal of ``A`` is always read). The backward pass visits only these positions and
    skips those that are numerically zero at a node, so a pattern may be a superset (e.g.
    the union over contact modes); :meth:`dense` (every position) is always correct.
    The reset map ``P`` is scanned per jump node (few nodes)."""

    nx: int
    nu: int
    A: np.ndarray
    B: np.ndarray
    luu: np.ndarray
    lux: np.ndarray

    def __post_init__(self) -> None:
        for name, size in (("A", self.nx * self.nx), ("B", self.nx * self.nu),
                           ("luu", self.nu * self.nu), ("lux", self.nu * self.nx)):
            pos = np.unique(np.asarray(getattr(self, name), dtype=np.int64))
            if pos.size and (pos[0] < 0 or pos[-1] >= size):
                raise ValueError(f"Sparsity.{name}: positions outside [0, {size})")
            pos = pos.astype(np.int32)
            pos.flags.writeable = False
            object.__setattr__(self, name, pos)

    @classmethod
    def dense(cls, nx: int, nu: int) -> Sparsity:
        """Every position (no structure assumed)."""
        return cls(nx, nu, np.arange(nx * nx), np.arange(nx * nu), np.arange(nu * nu),
                   np.arange(nu * nx))


@dataclasses.dataclass
class Derivatives:
    """Derivative buffers of one problem, pre-sized once and owned by it (filled by
    ``Problem.derivatives``; all zero at allocation, so a problem that writes only the
    structural non-zeros of a block may rely on the rest staying zero).

    Running node k (0 <= k < N), with respect to ``x_k^+`` and ``u_k``:
      A: (N, nx, nx) dF/dx; B: (N, nx, nu) dF/du;
      lx: (N, nx); lu: (N, nu); lxx: (N, nx, nx); luu: (N, nu, nu); lux: (N, nu, nx).
    Terminal: lxN (nx,), lxxN (nx, nx) with respect to ``x_N^-``.
    Reset node k: jump (N+1,) int8 (1 where a reset map acts), P: (N+1, nx, nx)
      dP/dx at ``x_k^-``; phix (N+1, nx), phixx (N+1, nx, nx): phase-terminal cost at
      ``x_k^-`` (P, phix, phixx are read at jump nodes only; other rows may hold
      anything).
    sparsity: the structural non-zeros of A, B, luu, lux (:class:`Sparsity`; dense unless
      the problem declares less).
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
    sparsity: Sparsity

    @classmethod
    def allocate(cls, n: int, nx: int, nu: int) -> Derivatives:
        z = np.zeros
        return cls(
            A=z((n, nx, nx)), B=z((n, nx, nu)), lx=z((n, nx)), lu=z((n, nu)),
            lxx=z((n, nx, nx)), luu=z((n, nu, nu)), lux=z((n, nu, nx)),
            lxN=z(nx), lxxN=z((nx, nx)), jump=np.zeros(n + 1, dtype=np.int8),
            P=z((n + 1, nx, nx)), phix=z((n + 1, nx)), phixx=z((n + 1, nx, nx)),
            sparsity=Sparsity.dense(nx, nu),
        )


def _checked(a: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape != shape:
        raise ValueError(f"{what} must be a C-contiguous float64 array of shape {shape}, "
                         f"got {a.dtype} {a.shape}")
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """States and controls of one iterate (buffers; the arrays are fixed, their content
    is not): xs (N+1, nx) states before each node's reset map, xs_plus (N+1, nx) after
    it, us (N, nu) controls; C-contiguous float64.

    ``addresses`` are the data addresses of (xs, xs_plus, us), taken once, for problems
    evaluated by compiled code."""

    xs: np.ndarray
    xs_plus: np.ndarray
    us: np.ndarray
    addresses: tuple[int, int, int] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        n1, nx = self.xs.shape
        _checked(self.xs, (n1, nx), "xs")
        _checked(self.xs_plus, (n1, nx), "xs_plus")
        _checked(self.us, (n1 - 1, self.us.shape[-1]), "us")
        object.__setattr__(self, "addresses", (self.xs.ctypes.data, self.xs_plus.ctypes.data,
                                               self.us.ctypes.data))

    @classmethod
    def zeros(cls, n: int, nx: int, nu: int) -> Trajectory:
        return cls(np.zeros((n + 1, nx)), np.zeros((n + 1, nx)), np.zeros((n, nu)))

    @classmethod
    def guess(cls, xs_plus: np.ndarray, us: np.ndarray) -> Trajectory:
        """A guess to roll out around: only ``xs_plus`` and ``us`` are read (xs is
        xs_plus); copies only where the input is not C-contiguous float64."""
        xp = np.ascontiguousarray(xs_plus, dtype=float)
        return cls(xp, xp, np.ascontiguousarray(us, dtype=float))


@dataclasses.dataclass(frozen=True, eq=False)
class Gains:
    """Feedback K (N, nu, nx) on ``x^+`` and feed-forward steps kff (N, nu) (buffers,
    C-contiguous float64); ``addresses`` of (K, kff) as for :class:`Trajectory`."""

    K: np.ndarray
    kff: np.ndarray
    addresses: tuple[int, int] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        n, nu, nx = self.K.shape
        _checked(self.K, (n, nu, nx), "K")
        _checked(self.kff, (n, nu), "kff")
        object.__setattr__(self, "addresses", (self.K.ctypes.data, self.kff.ctypes.data))

    @classmethod
    def zeros(cls, n: int, nx: int, nu: int) -> Gains:
        return cls(np.zeros((n, nu, nx)), np.zeros((n, nu)))


class Problem(Protocol):
    """What the DDP solver needs from a problem (see the module docstring for notation)."""

    N: int
    nx: int
    nu: int

    def rollout(
        self, x0: np.ndarray, guess: Trajectory, gains: Gains, alpha: float, out: Trajectory
    ) -> float:
        """Simulate from ``x0`` (nx,) with ``u_k = guess.us_k + alpha gains.kff_k +
        gains.K_k (x_k^+ - guess.xs_plus_k)``; fill ``out``; return the total cost (``inf``
        if anything became non-finite)."""
        ...

    def derivatives(self, traj: Trajectory) -> float:
        """Fill the problem's :attr:`derivs` along ``traj``; return the total cost of
        ``traj`` with the current penalty parameters (what :meth:`rollout` of the same
        trajectory returns), ``inf`` if it or any derivative is non-finite."""
        ...

    @property
    def derivs(self) -> Derivatives:
        """The problem's own derivative buffers (valid after :meth:`derivatives`)."""
        ...

    def update_penalties(self, traj: Trajectory) -> bool:
        """Outer-loop update of AL/barrier parameters; return True if all constraints hold.

        Called right after a roll-out of the current iterate ``traj``, so a problem may use
        constraint values it recorded during that roll-out."""
        ...
