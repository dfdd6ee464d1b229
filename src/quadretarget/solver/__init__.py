"""Generic multi-phase DDP (Gauss-Newton iLQR, single shooting) with reset maps.

The solver knows nothing of legs: it sees a :class:`~quadretarget.solver.problem.Problem`
(dimensions, which nodes start a new phase, a roll-out and a derivative evaluation) and
returns a :class:`~quadretarget.solver.result.SolveResult`.
"""

from quadretarget.solver.ddp import DDPData, DDPSettings, feedback_gains, solve
from quadretarget.solver.problem import Derivatives, Gains, Problem, Sparsity, Trajectory
from quadretarget.solver.result import SolveResult, SolveStatus

__all__ = [
    "DDPData", "DDPSettings", "Derivatives", "Gains", "Problem", "SolveResult", "SolveStatus",
    "Sparsity", "Trajectory", "feedback_gains", "solve",
]
