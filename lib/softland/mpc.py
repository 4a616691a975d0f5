"""The soft-landing MPC (11) as a condensed QP, solved online by DAQP or OSQP.

    minimize    x_N' P x_N + sum_{k<N} x_k' Q x_k + u_k' R u_k             (11a)
    subject to  x_{k+1} = A(xi_hat) x_k + B(xi_hat) u_k                    (11b)
                x_k in X (k = 1..N),  u_k in U                             (11c)
                (x_0, u_0) in C_xu                                         (11d)

With the nominal model the predictions are affine in the stacked inputs
z = [u_0; ...; u_{N-1}], x_{1..N} = Phi x_0 + Gamma z, so (11) is the QP
min 1/2 z' H z + (F x_0)' z subject to G z <= g + S x_0. Everything but x_0 is built
once; a step changes only the linear term and the right-hand side.

The rows of C_xu whose left side cannot reach its right side for any u in U are implied
by u_0 in U; they are set to +inf for the step (exact, and most rows are). cvxpy with
Clarabel solves the same QP as the reference in the tests and the benchmark.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import daqp
import numpy as np
import osqp
import scipy.sparse as sp
from scipy.linalg import solve_discrete_are

from softland.polyhedra import Polytope
from softland.tolerances import DEFAULT, Tolerances

INF = 1e30  # DAQP's infinite bound
_OSQP_USABLE = {int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE),
                int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)}


@dataclass(frozen=True)
class Tuning:
    """Weights of the cost (11a) and the horizon N."""

    name: str
    Q: tuple[float, ...]
    R: tuple[float, ...]
    N: int

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The diagonal weight matrices (Q, R) of (11a)."""
        return np.diag(self.Q), np.diag(self.R)


@dataclass(frozen=True)
class StepResult:
    """One MPC step: the requested input u0 and how it was obtained."""

    u0: np.ndarray
    status: str  # "optimal", "corrected", "fallback"
    seconds: float
    iterations: int = 0
    z: np.ndarray | None = None  # the stacked inputs u_0..u_{N-1} of the QP


class InfeasibleStateError(RuntimeError):
    """The QP (11) has no solution at this state (x0 outside the feasible set of C_xu)."""


class QuantizedMPC:
    """The QP (11) for a nominal model, constraint sets and a tuning.

    Parameters
    ----------
    A, B : arrays
        Nominal model (11b).
    X : Polytope
        State constraints (possibly unbounded: only ``A``, ``b`` are used).
    U : Polytope
        Relaxed input set.
    C_xu : Polytope
        Admissible set (13) in (x, u).
    tuning : Tuning
        Cost weights and horizon; the terminal weight P is the nominal DARE solution.
    backend : {"daqp", "osqp"}
        QP solver for the online step.
    """

    def __init__(self, A, B, X: Polytope, U: Polytope, C_xu: Polytope, tuning: Tuning,
                 backend: str = "daqp", tol: Tolerances = DEFAULT) -> None:
        A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        n, m = B.shape
        if A.shape != (n, n):
            raise ValueError(f"A must be ({n}, {n}), got {A.shape}")
        if C_xu.dim != n + m or X.dim != n or U.dim != m:
            raise ValueError("C_xu must live in R^(n+m), X in R^n and U in R^m")
        if backend not in ("daqp", "osqp"):
            raise ValueError(f"unknown backend {backend!r}; use 'daqp' or 'osqp'")
        self.n, self.m, self.N, self.tol = n, m, tuning.N, tol
        self.tuning, self.backend = tuning, backend
        Qx, R = tuning.matrices()
        P = solve_discrete_are(A, B, Qx, R)
        N = tuning.N
        # Predictions x_{1..N} = Phi x0 + Gamma z.
        Phi = np.vstack([np.linalg.matrix_power(A, k) for k in range(1, N + 1)])
        Gamma = np.zeros((N * n, N * m))
        for k in range(N):
            for j in range(k + 1):
                Gamma[k * n:(k + 1) * n, j * m:(j + 1) * m] = (
                    np.linalg.matrix_power(A, k - j) @ B)
        Qbar = sp.block_diag([Qx] * (N - 1) + [P]).toarray()
        Rbar = np.kron(np.eye(N), R)
        H = Gamma.T @ Qbar @ Gamma + Rbar
        self.H = 0.5 * (H + H.T)
        self.F = Gamma.T @ Qbar @ Phi
        # Rows: X for x_1..x_N, U for u_0..u_{N-1}, C_xu on u_0.
        HX = np.kron(np.eye(N), X.A)
        Gx, Sx, gx = HX @ Gamma, -HX @ Phi, np.tile(X.b, N)
        Gu, gu = np.kron(np.eye(N), U.A), np.tile(U.b, N)
        Cx, Cu = C_xu.A[:, :n], C_xu.A[:, n:]
        Gc = np.hstack([Cu, np.zeros((len(C_xu.b), (N - 1) * m))])
        self.G = np.vstack([Gx, Gu, Gc])
        self.g = np.r_[gx, gu, C_xu.b]
        self.S = np.vstack([Sx, np.zeros((len(gu), n)), -Cx])
        self.rows_u = slice(len(gx), len(gx) + len(gu))
        self.rows_c = slice(len(gx) + len(gu), len(self.g))
        self.Cx, self.Cu, self.cb = Cx, Cu, C_xu.b
        self.U = U
        # Support of U in each C_xu row direction: rows with b - Cx x0 >= h_U(Cu) are implied.
        self.hU = np.max(Cu @ U.vertices.T, axis=1)
        self._setup_solver()

    # -- solvers ----------------------------------------------------------------------
    def _setup_solver(self) -> None:
        rhs = self.g.copy()
        if self.backend == "daqp":
            self._daqp = daqp.Model()
            self._daqp.setup(self.H, np.zeros(len(self.H)), self.G, rhs,
                             np.full(len(rhs), -INF), np.zeros(len(rhs), dtype=np.int32))
            self._daqp.settings = {"primal_tol": self.tol.qp_primal}
        else:
            self._osqp = osqp.OSQP()
            self._osqp.setup(sp.csc_matrix(np.triu(self.H)), np.zeros(len(self.H)),
                             sp.csc_matrix(self.G), np.full(len(rhs), -np.inf), rhs,
                             verbose=False, eps_abs=self.tol.osqp_eps, eps_rel=self.tol.osqp_eps,
                             max_iter=self.tol.osqp_max_iter, polishing=False,
                             warm_starting=True)

    def qp_data(self, x0: np.ndarray):
        """(H, f, G, upper) of the QP at x0 (implied C_xu rows set to +inf)."""
        upper = self.g + self.S @ x0
        c = upper[self.rows_c]
        c[c - self.hU >= 0.0] = INF
        upper[self.rows_c] = c
        return self.H, self.F @ x0, self.G, upper

    def step(self, x0) -> StepResult:
        """Solve (11) at x0; the returned u0 satisfies C_xu and U (checked, corrected).

        Parameters
        ----------
        x0 : array_like, shape (n,)
            The measured state.

        Returns
        -------
        StepResult
            u0, the status ("optimal", or "corrected" if the solver's u0 violated C_xu
            or U by more than ``tol.qp_check`` and was projected back), the solve time
            and the stacked inputs z.

        Raises
        ------
        InfeasibleStateError
            When (11) has no solution at x0, i.e. no u in U puts (x0, u) in C_xu; this
            happens only for x0 outside C. :meth:`fallback` then gives a soft solution.
        """
        t0 = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.n,):
            raise ValueError(f"x0 must have shape ({self.n},), got {x0.shape}")
        _, f, _, upper = self.qp_data(x0)
        it = 0
        if self.backend == "daqp":
            self._daqp.update(f=f, bupper=upper)
            z, _, flag, info = self._daqp.solve()
            it = int(info.get("iterations", 0)) if isinstance(info, dict) else 0
            if flag < 0:
                raise InfeasibleStateError(f"DAQP exit flag {flag} at x0 = {x0}")
        else:
            self._osqp.update(q=f, u=np.minimum(upper, 1e20))
            res = self._osqp.solve(raise_error=False)  # a capped iterate is checked below
            # solved, solved inaccurate, or the iteration cap: the iterate is checked and
            # corrected below; only an infeasibility certificate (or NaN) is a failure.
            if res.info.status_val not in _OSQP_USABLE or not np.all(np.isfinite(res.x)):
                raise InfeasibleStateError(f"OSQP status {res.info.status} at x0 = {x0}")
            z, it = res.x, res.info.iter
        u0 = np.asarray(z[: self.m], dtype=float)
        status = "optimal"
        # Only the live C_xu rows need checking: the others (+inf in upper) hold for every
        # u in U, and u0 in U is checked. violation() is the full check.
        vc = np.max(self.Cu @ u0 - upper[self.rows_c])
        vu = np.max(self.U.A @ u0 - self.U.b)
        if max(vc, vu) > self.tol.qp_check:
            u0 = self.project_admissible(x0, u0)
            status = "corrected"
        return StepResult(u0, status, time.perf_counter() - t0, it, np.asarray(z))

    def violation(self, x0, u0) -> float:
        """Largest violation of (x0, u0) in C_xu and u0 in U (<= 0 when admissible)."""
        vc = np.max(self.Cx @ x0 + self.Cu @ u0 - self.cb)
        vu = np.max(self.U.A @ u0 - self.U.b)
        return float(max(vc, vu))

    def project_admissible(self, x0, u0) -> np.ndarray:
        """Nearest u to u0 with (x0, u) in C_xu and u in U (a 2-variable DAQP QP)."""
        G = np.vstack([self.Cu, self.U.A])
        b = np.r_[self.cb - self.Cx @ x0, self.U.b] - self.tol.qp_check
        u, _, flag, _ = daqp.solve(np.eye(self.m), -u0, G, b, np.full(len(b), -INF),
                                   np.zeros(len(b), dtype=np.int32))
        if flag < 0:
            raise InfeasibleStateError(f"no admissible input at x0 = {x0}")
        return np.asarray(u)

    def fallback(self, x0) -> StepResult:
        """Soft-constrained (11) for a state outside the feasible set (e.g. after naive rounding).

        The X and C_xu rows become soft (DAQP sense 8) with the U rows kept hard, so the
        QP always has a solution; the step is recorded as "fallback".
        """
        t0 = time.perf_counter()
        upper = self.g + self.S @ x0  # all rows: the soft ones may need to be violated
        sense = np.full(len(upper), 8, dtype=np.int32)  # soft: X rows and C_xu rows
        sense[self.rows_u] = 0  # hard: u_k in U
        z, _, flag, _ = daqp.solve(self.H, self.F @ x0, self.G, upper,
                                   np.full(len(upper), -INF), sense)
        if flag < 0:
            raise InfeasibleStateError(f"soft-constrained fallback failed (flag {flag})")
        return StepResult(np.asarray(z[: self.m], dtype=float), "fallback",
                          time.perf_counter() - t0)


#: The paper's name for :class:`QuantizedMPC` (the soft-landing MPC (11)).
SoftLandingMPC = QuantizedMPC
