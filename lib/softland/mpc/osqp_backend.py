"""The OSQP backend of the condensed QP (11): an alternative to the working-set solver.

OSQP (ADMM with polishing) solves the full QP, warm-started from the last step; the
implied rows of (11d) get OSQP's infinite bound. Its answer is checked, not trusted: an
inadmissible u0 is projected (status "corrected") and an infeasibility claim is
certified by :mod:`softland.mpc.recovery`.
"""

from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from softland.mpc import recovery
from softland.mpc.condensed import CondensedQP
from softland.mpc.status import Status, StepResult

OSQP_INF = 1e20  # OSQP's infinite bound
_USABLE = {int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE),
           int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)}


class OSQPSolver:
    """One OSQP workspace set up on a :class:`~softland.mpc.CondensedQP` (every row), with
    ``osqp_eps`` and ``osqp_max_iter`` of its tolerances."""

    def __init__(self, qp: CondensedQP) -> None:
        self.qp, tol = qp, qp.tol
        self._one = np.ones(1)
        self.osqp = osqp.OSQP()
        self.osqp.setup(sp.csc_matrix(np.triu(qp.H)), np.zeros(len(qp.H)),
                        sp.csc_matrix(qp.G), np.full(len(qp.g), -np.inf),
                        qp.g.copy(), verbose=False, eps_abs=tol.osqp_eps,
                        eps_rel=tol.osqp_eps, max_iter=tol.osqp_max_iter,
                        polishing=True, warm_starting=True)
        # Polishing (a KKT solve on OSQP's guess of the active set) makes the answer
        # exact where the guess is right; without it, u0 was seen 0.66 from the optimum
        # (H is ill-conditioned: R = 1e-3), at about the same time per step.

    def reset(self) -> None:
        """Discard OSQP's warm start (the next solve starts from zero)."""
        self.osqp.warm_start(x=np.zeros(len(self.qp.H)), y=np.zeros(len(self.qp.g)))

    def step(self, x0: np.ndarray, xl: list[float], t0: float) -> StepResult:
        """Solve the QP at a checked state x0 (``xl`` unused: the working-set solver's
        signature; ``t0``: the step's start on ``time.perf_counter``).

        Raises
        ------
        InfeasibleStateError
            When (11) has no solution at x0, certified by :mod:`softland.mpc.recovery`.
        """
        qp = self.qp
        f = np.dot(qp.F, x0)
        upper = qp.gS @ np.concatenate((self._one, x0))
        recovery.certify_one_row(qp, x0, upper)
        r = upper[qp.nxu:]
        bound = upper.copy()
        bound[qp.nxu:][r >= qp.implied] = OSQP_INF
        self.osqp.update(q=f, u=bound)
        res = self.osqp.solve(raise_error=False)
        z, it = res.x, res.info.iter
        # Solved, solved inaccurate or the iteration cap: the iterate is checked (and
        # corrected) below; an infeasibility claim is certified, the warm start discarded.
        if res.info.status_val not in _USABLE or not np.all(np.isfinite(z)):
            self.osqp.warm_start(x=np.zeros(len(qp.H)), y=np.zeros(len(qp.g)))
            return recovery.corrected_step(qp, x0, upper, t0, it)
        z = np.asarray(z, dtype=float)
        u0 = z[: qp.m].copy()
        if qp.violation(x0, u0) <= qp.tol.qp_check:
            return StepResult(u0, Status.OPTIMAL, time.perf_counter() - t0, it, z, 1)
        return StepResult(recovery.project_admissible(qp, x0, u0), Status.CORRECTED,
                          time.perf_counter() - t0, it, z, 1)
