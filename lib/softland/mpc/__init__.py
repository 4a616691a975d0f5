"""The soft-landing MPC (11): a condensed QP solved online by DAQP or OSQP.

One module per object:

- :mod:`~softland.mpc.tuning`: :class:`Tuning`, the weights of (11a) and the horizon N;
- :mod:`~softland.mpc.condensed`: :class:`CondensedQP`, (11) as the QP
  min 1/2 z'Hz + (F x_0)'z s.t. G z <= g + S x_0 with its named row blocks (X, U, C_xu);
- :mod:`~softland.mpc.working_set`: :class:`WorkingSetSolver`, exact constraint
  generation on DAQP with the working set remembered between steps and every answer
  checked (rows and KKT conditions);
- :mod:`~softland.mpc.osqp_backend`: :class:`OSQPSolver`, the alternative backend;
- :mod:`~softland.mpc.recovery`: the infeasibility certificates, the projection on the
  admissible inputs, the soft fallback;
- :mod:`~softland.mpc.status`: :class:`Status` (optimal, corrected, fallback, held),
  :class:`StepResult` and the errors;
- :mod:`~softland.mpc.controller`: :class:`QuantizedMPC`, which puts them together.

cvxpy with Clarabel solves the same QP as the reference in the tests and the benchmark.
"""

from softland.mpc.condensed import INF, CondensedQP
from softland.mpc.controller import QuantizedMPC, SoftLandingMPC
from softland.mpc.osqp_backend import OSQPSolver
from softland.mpc.status import (
    FALLBACK_STATUSES,
    InfeasibleStateError,
    SolverError,
    Status,
    StepResult,
)
from softland.mpc.tuning import Tuning
from softland.mpc.working_set import DAQP_EXIT_FLAGS, WorkingSetSolver, daqp_failure

__all__ = [
    "DAQP_EXIT_FLAGS",
    "FALLBACK_STATUSES",
    "INF",
    "CondensedQP",
    "InfeasibleStateError",
    "OSQPSolver",
    "QuantizedMPC",
    "SoftLandingMPC",
    "SolverError",
    "Status",
    "StepResult",
    "Tuning",
    "WorkingSetSolver",
    "daqp_failure",
]
