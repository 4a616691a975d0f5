"""The soft-landing MPC (11) as a controller: one online step per measured state.

:class:`QuantizedMPC` puts together the condensed QP (:mod:`softland.mpc.condensed`), a
solver for its online step (the working-set solver on DAQP,
:mod:`softland.mpc.working_set`, or OSQP, :mod:`softland.mpc.osqp_backend`) and the
recovery when a step has no verified optimum (:mod:`softland.mpc.recovery`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from softland.mpc import recovery
from softland.mpc.condensed import CondensedQP
from softland.mpc.osqp_backend import OSQPSolver
from softland.mpc.status import StepResult
from softland.mpc.tuning import Tuning
from softland.mpc.working_set import WorkingSetSolver
from softland.polyhedra import Polytope
from softland.tolerances import DEFAULT, Tolerances

BACKENDS = {"daqp": WorkingSetSolver, "osqp": OSQPSolver}


class QuantizedMPC:
    """The MPC (11) for a nominal model, constraint sets and a tuning.

    Parameters
    ----------
    A, B, X, U, C_xu, tuning, tol
        As for :class:`~softland.mpc.CondensedQP`: the model (11b), the sets of (11c)-(11d),
        the weights and horizon of (11a), the closed-loop thresholds (``qp_*``, ``osqp_*``).
    backend : {"daqp", "osqp"}
        QP solver for the online step.

    Attributes
    ----------
    qp : CondensedQP
        The QP (H, F, G, g, S, its named row blocks); ``H``, ``F``, ``G``, ``g``, ``S``,
        ``U``, ``n``, ``m``, ``N`` are also read here.
    solver : WorkingSetSolver or OSQPSolver
        The backend's state between steps (working set and DAQP workspace, or OSQP's).

    Raises
    ------
    ValueError
        On an unknown backend, or any argument :class:`~softland.mpc.CondensedQP` refuses.
    """

    def __init__(self, A, B, X: Polytope, U: Polytope, C_xu: Polytope, tuning: Tuning,
                 backend: str = "daqp", tol: Tolerances = DEFAULT) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; use 'daqp' or 'osqp'")
        self.qp = CondensedQP(A, B, X, U, C_xu, tuning, tol)
        self.n, self.m, self.N, self.tol = self.qp.n, self.qp.m, self.qp.N, tol
        self.tuning, self.backend = tuning, backend
        self.solver = BACKENDS[backend](self.qp)

    def __copy__(self) -> QuantizedMPC:
        # A copy shares the QP (never changed) but steps on a solver of its own.
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.solver = self.solver.__copy__()
        return new

    # The condensed QP's data, read by the references (cvxpy) and the baselines.
    H = property(lambda self: self.qp.H, doc="H of the QP's cost (11a).")
    F = property(lambda self: self.qp.F, doc="F of the QP's cost (11a): f = F x0.")
    G = property(lambda self: self.qp.G, doc="G of the QP's rows G z <= g + S x0.")
    g = property(lambda self: self.qp.g, doc="g of the QP's rows G z <= g + S x0.")
    S = property(lambda self: self.qp.S, doc="S of the QP's rows G z <= g + S x0.")
    U = property(lambda self: self.qp.U, doc="The relaxed input set U.")

    def step(self, x0) -> StepResult:
        """Solve (11) at x0; the returned u0 is the verified optimum, admissible in C_xu and U.

        Exact constraint generation (DAQP backend): solve the QP on the working set (the
        rows active lately, DAQP starting from the last active set), add the rows its solution
        violates, solve again; a solution that meets every row to ``qp_check`` and the KKT
        conditions of its restricted QP to ``qp_kkt`` is the optimum of the full QP. After
        ``qp_rounds`` rounds the full QP is solved from scratch; an infeasible restricted
        QP (which implies an infeasible full QP) is certified by :meth:`certify_infeasible`.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            The measured state; finite.

        Returns
        -------
        StepResult
            u0, the status ("optimal"; "corrected" only if no solver produced a verified
            optimum at a feasible state, u0 then being an admissible input), the solve
            time, the stacked inputs z and the number of restricted QPs solved.

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        InfeasibleStateError
            When (11) has no solution at x0 (to ``qp_check``), whatever was solved
            before; this happens only for x0 outside C. :meth:`fallback` then gives a soft
            solution.
        """
        t0 = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.n,):
            raise ValueError(f"x0 must have shape ({self.n},), got {x0.shape}")
        xl = x0.tolist()  # Python floats: faster than numpy for a short vector
        if not all(map(math.isfinite, xl)):
            raise ValueError(f"x0 must be finite, got {x0}")
        return self.solver.step(x0, xl, t0)

    def qp_data(self, x0):
        """(H, f, G, upper) of the QP at x0: :meth:`CondensedQP.qp_data`."""
        return self.qp.qp_data(x0)

    def violation(self, x0, u0) -> float:
        """Largest violation of (x0, u0) in C_xu and u0 in U: :meth:`CondensedQP.violation`."""
        return self.qp.violation(x0, u0)

    def certify_infeasible(self, x0, upper=None) -> np.ndarray:
        """A point of the QP's feasible set at x0, or InfeasibleStateError with a
        certificate: :func:`softland.mpc.recovery.certify_infeasible`."""
        return recovery.certify_infeasible(self.qp, x0, upper)

    def project_admissible(self, x0, u0) -> np.ndarray:
        """The admissible input nearest u0 at x0:
        :func:`softland.mpc.recovery.project_admissible`."""
        return recovery.project_admissible(self.qp, x0, u0)

    def fallback(self, x0) -> StepResult:
        """The soft-constrained (11) at a state outside its feasible set:
        :func:`softland.mpc.recovery.fallback`."""
        return recovery.fallback(self.qp, x0)


#: The paper's name for :class:`QuantizedMPC` (the soft-landing MPC (11)).
SoftLandingMPC = QuantizedMPC
