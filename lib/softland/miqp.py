"""The mixed-integer MPC: (11) with its first input optimized over the finite set Q.

The practitioner's alternative to relax-then-round. With the same cost (11a), model
(11b) and horizon as :class:`softland.mpc.QuantizedMPC`,

    minimize    (11a)
    subject to  (11b),  x_k in X (k = 1..N),  u_k in U (k >= 1)
                u_0 = q_0 in Q,  (x_0, q_0) in C_xq                              (M)

where C_xq is the admissible set (13) of C *without* a rounding error (W = {0}: the
applied input is q_0 itself), i.e. A_i x_0 + B_i q_0 + D in C for every vertex system i.
Only u_0 is integer: it is the input the plant receives; later inputs are re-planned at
every step, and restricting them to Q too would multiply the integer choices by 15^(N-1)
for a prediction that is never applied as such. Guarantee: if x_0 is in C, the designed rule
rounds the relaxed optimum of (11) to a q in Q with (x_0, q) in C_xq (its error is in the
designed error set), so (M) is feasible, and every successor under the cover is in C
again: the MIQP inherits C's invariance without any rounding error to cover.

Solver: DAQP's branch and bound on binary constraints (exact up to DAQP's tolerances).
q_0 = Q' lam with lam in {0, 1}^|Q| and sum lam = 1; the candidates that violate
C_xq at x_0 are removed before the solve (a C_xq row is a constant for a fixed q_0). DAQP
needs a positive definite Hessian while (11a) in lam is only semidefinite (rank m), so
eps (lam'lam - 1'lam) is added: it is 0 at every binary lam (lam_j^2 = lam_j), so the
integer optimum is unchanged, and <= 0 on the relaxations, so their values stay lower
bounds and the branch and bound stays exact.
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np

from softland.mpc import (
    INF,
    CondensedQP,
    InfeasibleStateError,
    SolverError,
    Status,
    StepResult,
    Tuning,
    daqp_failure,
)
from softland.polyhedra import Polytope
from softland.rounding import validate_input_set
from softland.tolerances import DEFAULT, Tolerances

_BINARY, _EQUALITY = 16, 5  # DAQP sense flags


class MixedIntegerMPC:
    """The MIQP (M) for a nominal model, the sets X, U, C_xq, the finite set Q and a tuning.

    Parameters
    ----------
    A, B, X, U, tuning, tol
        As for :class:`softland.mpc.CondensedQP` (the same cost and prediction rows).
    C_xq : Polytope
        The admissible set of C for an exactly applied input, in (x, u):
        ``softland.invariance.admissible_set(C, model, U, None)``.
    Q : array_like, shape (|Q|, m)
        The finite input set.

    Raises
    ------
    ValueError
        On any argument :class:`CondensedQP` refuses, or an invalid Q (see
        :func:`softland.rounding.validate_input_set`) of the wrong dimension.
    """

    def __init__(self, A, B, X: Polytope, U: Polytope, C_xq: Polytope, Q, tuning: Tuning,
                 tol: Tolerances = DEFAULT) -> None:
        self.qp = CondensedQP(A, B, X, U, C_xq, tuning, tol=tol)
        Q = validate_input_set(Q)
        if Q.shape[1] != self.qp.m:
            raise ValueError(f"Q must have {self.qp.m} columns (the input dimension), got "
                             f"{Q.shape[1]}")
        qp, m, N = self.qp, self.qp.m, self.qp.N
        self.Q, self.n, self.m, self.N, self.tol, self.tuning = Q, qp.n, m, N, tol, tuning
        # Rows kept: X on x_1..x_N and U on u_1..u_{N-1} (u_0 in Q lies in conv(Q), in U).
        Nu = len(U.b)
        rows = np.r_[np.arange(qp.rows_u.start), np.arange(qp.rows_u.start + Nu,
                                                           qp.rows_u.stop)]
        self._G, self._g, self._S = qp.G[rows], qp.g[rows], qp.S[rows]
        self._Gr = np.ascontiguousarray(self._G[:, m:])
        H = qp.H
        # Contiguous copies: DAQP reads the buffer of its arguments.
        self._H00, self._H0r, self._Hrr = (np.ascontiguousarray(B_) for B_ in
                                           (H[:m, :m], H[:m, m:], H[m:, m:]))
        # eps of the binary-exact regularization, relative to the u_0 block's scale.
        self._eps = 1e-3 * float(np.trace(self._H00)) / m
        # C_xq on q_0: Cx x0 + Cu q_j <= cb for candidate j.
        self._CuQ = qp.Cu @ Q.T
        self.seconds_setup = 0.0

    def candidates(self, x0) -> np.ndarray:
        """Indices j of Q with (x0, Q[j]) in C_xq (to ``qp_check``)."""
        x0 = self.qp.state(x0)
        r = self.qp.cb - self.qp.Cx @ x0
        return np.flatnonzero(np.all(self._CuQ <= r[:, None] + self.tol.qp_check, axis=0))

    def _data(self, x0, J):
        """(H, f, A, bu, bl, sense) of (M) over the candidates J: variables [lam_J; z_rest]."""
        m, p = self.m, len(J)
        QJ = self.Q[J].T  # (m, p): u_0 = QJ lam
        f = self.qp.F @ x0
        H = np.block([[QJ.T @ self._H00 @ QJ + 2.0 * self._eps * np.eye(p), QJ.T @ self._H0r],
                      [self._H0r.T @ QJ, self._Hrr]])
        fv = np.r_[QJ.T @ f[:m] - self._eps, f[m:]]
        Gz = self._G
        A = np.hstack([Gz[:, :m] @ QJ, Gz[:, m:]])
        A = np.vstack([A, np.r_[np.ones(p), np.zeros(H.shape[0] - p)]])
        bu = np.r_[np.ones(p), self._g + self._S @ x0, 1.0]
        bl = np.r_[np.zeros(p), np.full(len(self._g), -INF), 1.0]
        sense = np.r_[np.full(p, _BINARY), np.zeros(len(self._g)), _EQUALITY].astype(np.intc)
        return np.ascontiguousarray(0.5 * (H + H.T)), fv, np.ascontiguousarray(A), bu, bl, sense

    def step(self, x0) -> StepResult:
        """Solve (M) at x0; u0 is the optimal q_0 in Q (the rule of the loop then returns it).

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        InfeasibleStateError
            If no q in Q puts (x0, q) in C_xq (x0 outside C), or DAQP's branch and bound
            finds (M) infeasible (exit flag -1: every node infeasible, no node failed).
        SolverError
            If DAQP fails otherwise (any other exit flag than 1, named in the message) or
            returns a selection that is not binary or violates a row: a solver failure,
            which says nothing about the state.
        """
        t0 = time.perf_counter()
        x0 = self.qp.state(x0)
        J = self.candidates(x0)
        if not len(J):
            raise InfeasibleStateError(f"no q in Q puts (x0, q) in C_xq at x0 = {x0}")
        H, f, A, bu, bl, sense = self._data(x0, J)
        v, _, flag, info = daqp.solve(H, f, A, bu, bl, sense, primal_tol=self.tol.qp_primal)
        v = np.asarray(v, dtype=float)
        # DAQP's branch and bound returns -1 only when every node is infeasible; a node
        # that failed otherwise (iteration limit, ...) ends the search with that flag.
        if flag == -1:
            raise InfeasibleStateError(f"the MIQP (M) has no solution at x0 = {x0}")
        if flag != 1:
            raise daqp_failure(flag, f"the MIQP (M) at x0 = {x0}")
        if not np.isfinite(v).all():
            raise SolverError(f"DAQP returned a non-finite solution of (M) at x0 = {x0}")
        p = len(J)
        lam = v[:p]
        j = int(np.argmax(lam))
        # Checked, not trusted: lam is a vertex of the simplex and the rows hold.
        others = np.delete(lam, j)
        if abs(lam[j] - 1.0) > 1e-6 or (others.size and np.max(np.abs(others)) > 1e-6):
            raise SolverError(f"DAQP returned a non-binary selection {lam} at x0 = {x0}")
        q0 = self.Q[J[j]].copy()
        z = np.r_[q0, v[p:]]
        viol = np.max(self._G @ z - self._g - self._S @ x0)
        if viol > math.sqrt(self.tol.qp_check):
            raise SolverError(f"DAQP's MIQP solution violates a row by {viol:.3g} at {x0}")
        return StepResult(q0, Status.OPTIMAL, time.perf_counter() - t0,
                          int(info.get("nodes", info.get("iterations", 0))), z, 1)

    def cost(self, x0, z) -> float:
        """The QP's objective 1/2 z'Hz + (F x0)'z at stacked inputs z (for comparisons)."""
        z = np.asarray(z, dtype=float)
        return float(0.5 * z @ self.qp.H @ z + (self.qp.F @ self.qp.state(x0)) @ z)

    def by_enumeration(self, x0) -> tuple[np.ndarray, float]:
        """(M) by enumeration: the relaxed QP with u_0 fixed to each candidate (a check).

        Returns the best q_0 and its objective; an independent computation of what
        :meth:`step` returns (every candidate is solved, nothing is pruned).

        Raises
        ------
        InfeasibleStateError
            If DAQP finds every candidate's QP infeasible (exit flag -1).
        SolverError
            If DAQP fails on some candidate otherwise: that candidate is undecided, so
            neither the optimum nor infeasibility is known.
        """
        x0 = self.qp.state(x0)
        f, m = self.qp.F @ x0, self.m
        best, best_val = None, np.inf
        for j in self.candidates(x0):
            q = self.Q[j]
            # Fixed u_0 = q: a QP in the later inputs.
            fr = f[m:] + self._H0r.T @ q
            b = self._g + self._S @ x0 - self._G[:, :m] @ q
            zr, _, flag, _ = daqp.solve(self._Hrr, fr, self._Gr, b, np.full(len(b), -INF),
                                        np.zeros(len(b), dtype=np.intc))
            if flag == -1:  # this q_0 admits no later inputs
                continue
            if flag != 1:
                raise daqp_failure(flag, f"the QP with u_0 = {q} at x0 = {x0}")
            z = np.r_[q, zr]
            val = self.cost(x0, z)
            if val < best_val:
                best, best_val = q.copy(), val
        if best is None:
            raise InfeasibleStateError(f"no candidate of Q is feasible at x0 = {x0}")
        return best, best_val

    def fallback(self, x0) -> StepResult:
        """Outside C: the relaxed MPC's soft fallback (the loop's rule then rounds it)."""
        return self.qp.fallback(x0)
