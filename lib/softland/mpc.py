"""The soft-landing MPC (11) as a condensed QP, solved online by DAQP or OSQP.

    minimize    x_N' P x_N + sum_{k<N} x_k' Q x_k + u_k' R u_k             (11a)
    subject to  x_{k+1} = A(xi_hat) x_k + B(xi_hat) u_k                    (11b)
                x_k in X (k = 1..N),  u_k in U                             (11c)
                (x_0, u_0) in C_xu                                         (11d)

With the nominal model the predictions are affine in the stacked inputs
z = [u_0; ...; u_{N-1}], x_{1..N} = Phi x_0 + Gamma z, so (11) is the QP

    min 1/2 z' H z + (F x_0)' z   subject to   G z <= g + S x_0,

with the rows of G ordered X (x_1..x_N), U (u_0..u_{N-1}), C_xu (on u_0). Everything
but x_0 is built once.

The DAQP step is exact constraint generation. It solves the QP restricted to a working
set of rows (those active since the last pruning, which happens every ``tol.qp_memory``
steps), checks the solution against every row (one mat-vec over the X and U rows, one
over the C_xu rows: Cu u_0 against the right side at x_0), adds the
violated rows (at most m + 1 of C_xu per round: they all act on u_0) and solves again. A
solution that violates no row by more than ``tol.qp_check`` and meets the KKT conditions
of its restricted QP (``tol.qp_kkt``) is the unique (R > 0) optimum of the full QP. After
``tol.qp_rounds`` rounds, or when a solve fails its check, the full QP is solved from
scratch and checked. An infeasible restricted QP implies an infeasible full QP, but its
exit flag is not taken on trust: a single row of (11d) that no u in U meets is an exact
certificate, and otherwise :meth:`QuantizedMPC.certify_infeasible` checks a Farkas
multiplier of an LP. The restricted QP lives in one persistent ``daqp.Model``, set up again
only when the working set changes; between steps only f and the right sides change, and
DAQP starts from the last active set (in closed loop most steps take one iteration). Its
answer is never taken on trust: every row and the KKT conditions are checked, and a
failed or infeasible step discards the working set and the model's state, then solves
from scratch with ``daqp.solve``.

A row of (11d) whose right side at x_0 is at least the support of U in its direction
(scaled for ``qp_check``, see ``_implied``) holds for every u_0 in U: it is implied (most
rows are) and is left out of the full QP and the LP. cvxpy with Clarabel solves the same
QP as the reference in the tests and the benchmark.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import daqp
import numpy as np
import osqp
import scipy.sparse as sp
from scipy.linalg import solve_discrete_are
from scipy.optimize import linprog

from softland.polyhedra import Polytope
from softland.tolerances import DEFAULT, Tolerances

INF = 1e30  # DAQP's infinite bound
_dot = np.dot  # faster than the @ operator on the online step's short vectors
_OSQP_USABLE = {int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE),
                int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)}


def _vector(value, name: str, size: int) -> np.ndarray:
    """``value`` as a finite float vector of length ``size``, or a ValueError naming it."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a vector of {size} numbers, got {value!r}") from err
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def _weights(value, name: str) -> tuple[float, ...]:
    try:
        w = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"Tuning.{name} must be a sequence of numbers, got {value!r}") from err
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"Tuning.{name} must be a non-empty 1-D sequence (the diagonal of "
                         f"{name}), got shape {w.shape}")
    if not np.isfinite(w).all():
        raise ValueError(f"Tuning.{name} must be finite, got {tuple(w)}")
    return tuple(float(x) for x in w)


@dataclass(frozen=True)
class Tuning:
    """Weights of the cost (11a) and the horizon N.

    Q and R are the diagonals of the weight matrices. Q >= 0 (entrywise: Q is positive
    semidefinite, a state may be left unweighted) and R > 0 (H of the QP is then positive
    definite and its optimum unique). Their lengths are checked against the model by
    :class:`QuantizedMPC`, which also refuses a (Q, A) whose DARE has no stabilizing
    solution.

    Raises
    ------
    ValueError
        If N is not an integer >= 1, or Q, R are not finite 1-D sequences with Q >= 0 and
        R > 0.
    """

    name: str
    Q: tuple[float, ...]
    R: tuple[float, ...]
    N: int

    def __post_init__(self) -> None:
        if not isinstance(self.N, numbers.Integral) or isinstance(self.N, bool) or self.N < 1:
            raise ValueError(f"Tuning.N (the horizon) must be an integer >= 1, got {self.N!r}")
        Q, R = _weights(self.Q, "Q"), _weights(self.R, "R")
        if min(Q) < 0.0:
            raise ValueError(f"Tuning.Q must be >= 0 (a positive semidefinite weight), got {Q}")
        if min(R) <= 0.0:
            raise ValueError(f"Tuning.R must be > 0 (a positive definite weight), got {R}")
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "N", int(self.N))

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The diagonal weight matrices (Q, R) of (11a)."""
        return np.diag(self.Q), np.diag(self.R)


class Status(StrEnum):
    """How a step's u0 was obtained. A str: the values are those the JSON summaries store.

    OPTIMAL: u0 is the verified optimum of (11). CORRECTED: the solver gave no verified
    optimum at a feasible state; u0 is admissible but not optimal. FALLBACK: (11) is
    infeasible, u0 is the soft QP of :meth:`QuantizedMPC.fallback`. HELD: (11) is
    infeasible and the controller holds its last input instead (a controller without a
    soft fallback, the case study's ``after_exit = "hold"``).
    """

    OPTIMAL = "optimal"
    CORRECTED = "corrected"
    FALLBACK = "fallback"
    HELD = "held"


#: The statuses of a step where (11) was infeasible and something else answered.
FALLBACK_STATUSES = frozenset({Status.FALLBACK, Status.HELD})


class StepResult(NamedTuple):
    """One MPC step: the requested input u0 and how it was obtained (immutable).

    ``status`` is a :class:`Status` (or its string value: "optimal", "corrected",
    "fallback", "held"). ``iterations`` are DAQP's
    (summed over the rounds of constraint generation) or OSQP's, ``rounds`` the number of
    restricted QPs solved. A named tuple: built in every online step, where a frozen
    dataclass's construction was measured at a few microseconds.
    """

    u0: np.ndarray
    status: Status | str
    seconds: float
    iterations: int = 0
    z: np.ndarray | None = None  # the stacked inputs u_0..u_{N-1} of the QP
    rounds: int = 0


class InfeasibleStateError(RuntimeError):
    """The QP (11) has no solution at this state (x0 outside the feasible set of C_xu)."""


class SolverError(RuntimeError):
    """A solver failed without deciding the problem (an iteration limit, cycling, a wrong
    answer): nothing is known about the state, so unlike :class:`InfeasibleStateError` the
    closed loop does not answer it with a fallback."""


#: DAQP's exit flags (DAQP's docs, settings.md "Exit flags"; include/constants.h).
DAQP_EXIT_FLAGS = {2: "soft optimal", 1: "optimal", -1: "infeasible", -2: "cycling detected",
                   -3: "unbounded problem", -4: "iteration limit reached",
                   -5: "nonconvex problem", -6: "initial working set overdetermined",
                   -7: "time limit reached", -8: "unsupported problem"}


def daqp_failure(flag: int, what: str) -> SolverError:
    """The SolverError for DAQP's exit ``flag`` on ``what``, naming the flag's meaning."""
    meaning = DAQP_EXIT_FLAGS.get(int(flag), "an exit flag DAQP does not document")
    return SolverError(f"DAQP failed on {what} (exit flag {int(flag)}: {meaning})")


def _polytope(P, name: str) -> Polytope:
    if not isinstance(P, Polytope):
        raise ValueError(f"{name} must be a Polytope, got {type(P).__name__}")
    if not (np.isfinite(P.A).all() and np.isfinite(P.b).all()):
        raise ValueError(f"{name} must have finite inequalities")
    return P


class QuantizedMPC:
    """The QP (11) for a nominal model, constraint sets and a tuning.

    Parameters
    ----------
    A, B : arrays, shapes (n, n) and (n, m)
        Nominal model (11b); finite.
    X : Polytope
        State constraints in R^n (possibly unbounded: only ``A``, ``b`` are used).
    U : Polytope
        Relaxed input set in R^m: bounded, with 0 in its interior (it contains conv(Q),
        Sec. 3.2); the test that a row of C_xu is implied by u in U relies on it.
    C_xu : Polytope
        Admissible set (13) in (x, u), R^(n+m).
    tuning : Tuning
        Cost weights (lengths n and m) and horizon; the terminal weight P is the nominal
        DARE solution.
    backend : {"daqp", "osqp"}
        QP solver for the online step.
    tol : Tolerances
        The closed-loop thresholds (``qp_*``, ``osqp_*``).

    Raises
    ------
    ValueError
        On a non-finite or mis-shaped argument, a U that is unbounded or does not contain 0
        in its interior, a tuning of the wrong lengths, or a DARE without a stabilizing
        solution.
    """

    def __init__(self, A, B, X: Polytope, U: Polytope, C_xu: Polytope, tuning: Tuning,
                 backend: str = "daqp", tol: Tolerances = DEFAULT) -> None:
        A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        if B.ndim != 2 or min(B.shape) < 1:
            raise ValueError(f"B must be an (n, m) matrix, got shape {B.shape}")
        n, m = B.shape
        if A.shape != (n, n):
            raise ValueError(f"A must be ({n}, {n}), got {A.shape}")
        if not (np.isfinite(A).all() and np.isfinite(B).all()):
            raise ValueError("A and B must be finite")
        X, U, C_xu = _polytope(X, "X"), _polytope(U, "U"), _polytope(C_xu, "C_xu")
        if C_xu.dim != n + m or X.dim != n or U.dim != m:
            raise ValueError(f"C_xu must live in R^(n+m), X in R^n and U in R^m (n = {n}, "
                             f"m = {m}); got R^{C_xu.dim}, R^{X.dim} and R^{U.dim}")
        if U.vertices is None:
            raise ValueError("U must be bounded")
        if np.min(U.b) <= 0.0:
            raise ValueError("U must contain 0 in its interior (it contains conv(Q), Sec. 3.2)")
        if not isinstance(tuning, Tuning):
            raise ValueError(f"tuning must be a Tuning, got {type(tuning).__name__}")
        if len(tuning.Q) != n or len(tuning.R) != m:
            raise ValueError(f"tuning {tuning.name!r}: Q needs {n} entries and R {m} for this "
                             f"model, got {len(tuning.Q)} and {len(tuning.R)}")
        if backend not in ("daqp", "osqp"):
            raise ValueError(f"unknown backend {backend!r}; use 'daqp' or 'osqp'")
        if not isinstance(tol, Tolerances):
            raise ValueError(f"tol must be a Tolerances, got {type(tol).__name__}")
        self.n, self.m, self.N, self.tol = n, m, tuning.N, tol
        self.tuning, self.backend = tuning, backend
        Qx, R = tuning.matrices()
        try:
            P = solve_discrete_are(A, B, Qx, R)
        except (np.linalg.LinAlgError, ValueError) as err:
            raise ValueError(f"tuning {tuning.name!r}: the DARE of (A, B, Q, R) has no "
                             "stabilizing solution (needs (A, B) stabilizable and (A, Q^1/2) "
                             f"detectable): {err}") from err
        if not np.isfinite(P).all():
            raise ValueError(f"tuning {tuning.name!r}: the DARE solution is not finite")
        N = tuning.N
        # Predictions x_{1..N} = Phi x0 + Gamma z.
        Phi = np.vstack([np.linalg.matrix_power(A, k) for k in range(1, N + 1)])
        Gamma = np.zeros((N * n, N * m))
        for k in range(N):
            for j in range(k + 1):
                Gamma[k * n:(k + 1) * n, j * m:(j + 1) * m] = (
                    np.linalg.matrix_power(A, k - j) @ B)
        Qbar = sp.block_diag([Qx] * (N - 1) + [0.5 * (P + P.T)]).toarray()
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
        # Support of U in each C_xu row direction: a row with b - Cx x0 >= h_U(Cu) holds for
        # every u in U. A returned u0 meets U only to qp_check, i.e. lies in
        # {U.A u <= U.b + eps} which is inside (1 + eps / min U.b) U (0 is interior), so the
        # implied test uses h_U scaled by that factor: an implied row is then met exactly.
        self.hU = np.max(Cu @ U.vertices.T, axis=1)
        scale = 1.0 + tol.qp_check / np.min(U.b)
        self._implied = np.where(self.hU > 0, self.hU * scale, self.hU / scale)
        self._lU = np.min(Cu @ U.vertices.T, axis=1)  # rows with b - Cx x0 below: infeasible
        self._zmax = scale * np.max(np.abs(U.vertices))  # |z|_inf for z with u_k in U (+eps)
        # Layout for the step, in the coordinates w = [1; x0; z]: the right sides are
        # B [1; x0] (B = [g, S]), the residuals G z - g - S x0 of the X and U rows are
        # M_xu w, those of C_xu are M_c [1; x0; u0] (a prefix of w), and H z + F x0 is
        # [F, H] [x0; z]: one mat-vec each, so that a step makes few numpy calls.
        nxu = len(gx) + len(gu)
        self._nxu, self._L, self._nw = nxu, len(self.g), 1 + n + m
        self._B = np.hstack([self.g[:, None], self.S])
        # Stored transposed (w @ M.T): numpy's matrix-vector product with a C-ordered
        # matrix of few columns was measured 3-5x slower than the vector-matrix one.
        self._MxuT = np.ascontiguousarray(np.hstack([-self._B[:nxu], self.G[:nxu]]).T)
        self._McT = np.ascontiguousarray(np.hstack([-C_xu.b[:, None], Cx, Cu]).T)
        self._Fnorm = float(np.linalg.norm(self.F, 2))  # |F x0| <= |F| |x0| scales qp_kkt
        self._one = np.ones(1)
        self._lU_tol = self._lU - tol.qp_check
        self._neg = np.full(self._L, -INF)
        self._zeros = np.zeros(self._L, dtype=np.intc)
        self._reset()
        self._setup_solver()

    def _reset(self) -> None:
        """Discard the warm start (after a failed or infeasible step, and at construction)."""
        self._ws = np.zeros(0, dtype=np.intp)  # the working set: rows active lately
        self._Gw, self._Bw = self.G[self._ws], self._B[self._ws]
        self._lam = np.zeros(0)  # multipliers at the last optimum, on the working set
        self._seen = np.zeros(0, dtype=bool)  # working-set rows active since the last pruning
        self._t = 0  # verified steps since the reset
        self._new_model()

    def _new_model(self) -> None:
        """A fresh DAQP workspace (no state of an earlier solve), not yet set up."""
        self._daqp = daqp.Model()
        self._daqp.settings = {"primal_tol": self.tol.qp_primal}
        self._ready = False  # whether self._daqp holds the QP on the working set

    def __getstate__(self) -> dict:
        # A daqp.Model cannot be pickled or shared: copies get their own, set up afresh.
        state = self.__dict__.copy()
        del state["_daqp"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._new_model()

    def __copy__(self) -> QuantizedMPC:
        new = object.__new__(type(self))
        new.__setstate__(self.__getstate__())
        return new

    def _remember(self, rows, Gw, Bw, lam) -> bool:
        """Keep the working set for the next step; False if pruning changed it.

        Every ``qp_memory`` steps the rows not active since the last pruning are dropped
        (so a row stays qp_memory to 2 qp_memory - 1 steps after it was last active, at a
        cost per step of a few small vector operations); a model set up on ``rows`` is then
        set up again, its last active rows warm-started.
        """
        self._t += 1
        # Pruning every qp_memory steps keeps the rows active since the last pruning.
        if len(rows) != len(self._seen):
            self._seen = np.r_[self._seen, np.zeros(len(rows) - len(self._seen), dtype=bool)]
        np.logical_or(self._seen, lam, out=self._seen)
        if self._t % self.tol.qp_memory == 0:
            keep = self._seen
            pruned = not keep.all()
            if pruned:
                rows, Gw, Bw, lam = rows[keep], Gw[keep], Bw[keep], lam[keep]
            self._seen = np.zeros(len(rows), dtype=bool)
        else:
            pruned = False
        self._ws, self._Gw, self._Bw, self._lam = rows, Gw, Bw, lam
        return not pruned

    # -- input checks -----------------------------------------------------------------
    def _state(self, x0, name: str = "x0") -> np.ndarray:
        x = np.asarray(x0, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"{name} must have shape ({self.n},), got {x.shape}")
        if not all(map(math.isfinite, x.tolist())):  # faster than numpy for a short vector
            raise ValueError(f"{name} must be finite, got {x}")
        return x

    # -- solvers ----------------------------------------------------------------------
    def _setup_solver(self) -> None:
        if self.backend == "osqp":
            self._osqp = osqp.OSQP()
            self._osqp.setup(sp.csc_matrix(np.triu(self.H)), np.zeros(len(self.H)),
                             sp.csc_matrix(self.G), np.full(len(self.g), -np.inf),
                             self.g.copy(), verbose=False, eps_abs=self.tol.osqp_eps,
                             eps_rel=self.tol.osqp_eps, max_iter=self.tol.osqp_max_iter,
                             polishing=True, warm_starting=True)
            # Polishing (a KKT solve on OSQP's guess of the active set) makes the answer
            # exact where the guess is right; without it, u0 was seen 0.66 from the optimum
            # (H is ill-conditioned: R = 1e-3), at about the same time per step.

    def qp_data(self, x0):
        """(H, f, G, upper) of the QP at x0 (implied C_xu rows set to +inf).

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        """
        x0 = self._state(x0)
        upper = self.g + self.S @ x0
        c = upper[self.rows_c]
        c[c >= self._implied] = INF
        upper[self.rows_c] = c
        return self.H, self.F @ x0, self.G, upper

    def _kkt(self, z, f, lam, Gw, bw, eps: float) -> bool:
        """True if (z, lam) certify the optimum of the QP restricted to the rows (Gw, bw).

        Given that z meets every row (the caller's check), the KKT conditions are
        stationarity H z + f + Gw' lam = 0, lam >= 0 and a zero duality gap
        lam' (bw - Gw z); each is checked to ``eps``. A non-finite z fails.
        """
        res = _dot(self.H, z) + f
        if lam.size:
            gl = _dot(lam, Gw)
            res += gl
            if not (lam[lam.argmin()] >= -eps and _dot(lam, bw) - _dot(gl, z) <= eps):
                return False
        return bool(_dot(res, res) <= eps * eps)

    def _new_rows(self, v_xu, v_c) -> np.ndarray:
        """The rows violated by more than ``qp_check``, at most m + 1 of them from C_xu.

        All C_xu rows constrain the same u_0 in R^m, so at most m of them are active; a
        poor working set (the first step, a state far from the last) violates hundreds.
        """
        qc, cap = self.tol.qp_check, self.m + 1
        c = np.flatnonzero(v_c > qc)
        if len(c) > cap:
            c = c[np.argpartition(v_c[c], -cap)[-cap:]]
        return np.concatenate((np.flatnonzero(v_xu > qc), c + self._nxu))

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
        w0 = np.concatenate((self._one, x0))
        f = _dot(self.F, x0)
        if self.backend == "osqp":
            return self._step_osqp(x0, f, self._B @ w0, t0)
        tol = self.tol
        qc, nw, model = tol.qp_check, self._nw, self._daqp
        eps = tol.qp_kkt * (1.0 + self._Fnorm * math.hypot(*xl))
        rows, Gw, Bw, lam = self._ws, self._Gw, self._Bw, self._lam
        # The model counts as set up on self._ws only once a step has ended well: an
        # exception in mid-step (rows added, model set up on them) leaves it not ready.
        ready, self._ready = self._ready, False
        its = 0
        for k in range(1, tol.qp_rounds + 1):
            bw = _dot(Bw, w0)
            if ready:
                # DAQP starts from its last active set (no bounds to pass for no rows).
                model.update(f=f, bupper=bw) if len(bw) else model.update(f=f)
            else:
                # Warm start: the rows active at the last optimum (new rows inactive).
                sense = np.zeros(len(rows), dtype=np.intc)
                sense[: len(lam)] = lam != 0.0
                ready = model.setup(self.H, f, Gw, bw, self._neg[: len(rows)], sense)[0] >= 0
                if not ready:
                    break
            z, _, flag, info = model.solve()
            its += info["iterations"]
            lam = info["lam"]
            if flag != 1 or len(lam) != len(rows):
                break  # infeasible or failed restricted QP (or not the rows': a guard)
            w = np.concatenate((w0, z))
            v_xu, v_c = _dot(w, self._MxuT), _dot(w[:nw], self._McT)
            # Every row met (False for a NaN, which argmax picks); v[v.argmax()] was measured
            # 3x faster than ufunc.reduce on these short vectors.
            if v_xu[v_xu.argmax()] <= qc and v_c[v_c.argmax()] <= qc:
                if not self._kkt(z, f, lam, Gw, bw, eps):
                    break
                self._ready = self._remember(rows, Gw, Bw, lam)
                return StepResult(z[: self.m].copy(), Status.OPTIMAL, time.perf_counter() - t0,
                                  its, z, k)
            new = self._new_rows(v_xu, v_c)
            if not new.size:
                break  # a non-finite z
            rows = np.concatenate((rows, new))
            Gw, Bw = np.vstack((Gw, self.G[new])), np.vstack((Bw, self._B[new]))
            ready = False
        return self._resolve(x0, f, self._B @ w0, t0, its, eps)

    def _resolve(self, x0, f, upper, t0, its, eps) -> StepResult:
        """No verified optimum from the working sets: certify infeasibility or solve afresh.

        A single C_xu row that no u in U meets is an exact certificate; otherwise the full
        QP (X, U and the live C_xu rows) is solved cold and checked, and if that fails too
        :meth:`certify_infeasible` decides.
        """
        self._reset()
        tol = self.tol
        r = upper[self._nxu:]
        if np.any(r < self._lU_tol):
            i = int(np.argmax(self._lU - r))
            raise InfeasibleStateError(f"no u in U meets row {i} of C_xu at x0 = {x0}")
        rows = np.concatenate((np.arange(self._nxu),
                               np.flatnonzero(r < self._implied) + self._nxu))
        Gw, bw = self.G[rows], upper[rows]
        z, _, flag, info = daqp.solve(self.H, f, Gw, bw, self._neg[: len(rows)],
                                      self._zeros[: len(rows)], primal_tol=tol.qp_primal)
        its += info["iterations"]
        if flag == 1:
            w = np.concatenate((self._one, x0, z))
            lam = info["lam"]
            if (np.max(w @ self._MxuT) <= tol.qp_check
                    and np.max(w[: self._nw] @ self._McT) <= tol.qp_check
                    and self._kkt(z, f, lam, Gw, bw, eps)):
                active = lam != 0.0
                self._remember(rows[active], Gw[active], self._B[rows[active]], lam[active])
                return StepResult(z[: self.m].copy(), Status.OPTIMAL, time.perf_counter() - t0,
                                  its, z, tol.qp_rounds + 1)
        return self._certified(x0, upper, t0, its)

    def _certified(self, x0, upper, t0, its) -> StepResult:
        """Raise if (11) is certified infeasible at x0, else return a corrected input."""
        z = self.certify_infeasible(x0, upper)
        u0 = self.project_admissible(x0, z[: self.m])
        return StepResult(u0, Status.CORRECTED, time.perf_counter() - t0, its, z, 0)

    def certify_infeasible(self, x0, upper=None) -> np.ndarray:
        """A point of the QP's feasible set at x0, or InfeasibleStateError with a certificate.

        Solves the LP  min s  s.t.  G z - s <= upper  (HiGHS) over the X, U and live C_xu
        rows. A returned z that meets every row to ``qp_check`` is returned. Otherwise the
        LP's multipliers y >= 0 bound the violation of every z with |z|_inf <= z_max (all
        z with u_k in U, to ``qp_check``):
        max_i (G z - upper)_i >= (-upper'y - |G'y|_1 z_max) / sum(y). If that bound
        exceeds ``qp_check`` (a Farkas certificate, checked here) no input meets (11).

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        InfeasibleStateError
            When no z meets every row to ``qp_check``: certified by the bound above, or,
            when the bound is inconclusive (x0 within the LP's tolerance of the boundary
            of the feasible set), because the LP found none.
        """
        x0 = self._state(x0)
        if upper is None:
            upper = self.g + self.S @ x0
        r = upper[self._nxu:]
        rows = np.concatenate((np.arange(self._nxu),
                               np.flatnonzero(r < self._implied) + self._nxu))
        G, b = self.G[rows], upper[rows]
        nz = G.shape[1]
        res = linprog(np.r_[np.zeros(nz), 1.0], A_ub=np.hstack([G, -np.ones((len(b), 1))]),
                      b_ub=b, bounds=[(None, None)] * (nz + 1), method="highs")
        if res.status != 0:
            raise InfeasibleStateError(f"the feasibility LP failed at x0 = {x0}: {res.message}")
        z = res.x[:nz]
        if np.max(G @ z - b) <= self.tol.qp_check:
            return z
        y = np.maximum(-res.ineqlin.marginals, 0.0)
        bound = (-(b @ y) - np.sum(np.abs(G.T @ y)) * self._zmax) / max(np.sum(y), 1e-300)
        if bound > self.tol.qp_check:
            raise InfeasibleStateError(
                f"(11) is infeasible at x0 = {x0}: every input violates a row by at least "
                f"{bound:.3g} (Farkas certificate of the LP)")
        raise InfeasibleStateError(
            f"(11) has no solution to {self.tol.qp_check:g} at x0 = {x0} (least violation "
            f"{res.x[-1]:.3g}: x0 is at the boundary of its feasible set)")

    def _step_osqp(self, x0, f, upper, t0) -> StepResult:
        r = upper[self._nxu:]
        if np.any(r < self._lU_tol):
            raise InfeasibleStateError(f"no u in U meets a row of C_xu at x0 = {x0}")
        bound = upper.copy()
        bound[self._nxu:][r >= self._implied] = 1e20  # implied rows: OSQP's infinity
        self._osqp.update(q=f, u=bound)
        res = self._osqp.solve(raise_error=False)
        z, it = res.x, res.info.iter
        # Solved, solved inaccurate or the iteration cap: the iterate is checked (and
        # corrected) below; an infeasibility claim is certified, the warm start discarded.
        if res.info.status_val not in _OSQP_USABLE or not np.all(np.isfinite(z)):
            self._osqp.warm_start(x=np.zeros(len(self.H)), y=np.zeros(self._L))
            return self._certified(x0, upper, t0, it)
        z = np.asarray(z, dtype=float)
        u0 = z[: self.m].copy()
        if self.violation(x0, u0) <= self.tol.qp_check:
            return StepResult(u0, Status.OPTIMAL, time.perf_counter() - t0, it, z, 1)
        return StepResult(self.project_admissible(x0, u0), Status.CORRECTED,
                          time.perf_counter() - t0, it, z, 1)

    def violation(self, x0, u0) -> float:
        """Largest violation of (x0, u0) in C_xu and u0 in U (<= 0 when admissible).

        Raises
        ------
        ValueError
            If x0 or u0 is not a finite vector of the right length.
        """
        x0, u0 = self._state(x0), _vector(u0, "u0", self.m)
        vc = np.max(self.Cx @ x0 + self.Cu @ u0 - self.cb)
        vu = np.max(self.U.A @ u0 - self.U.b)
        return float(max(vc, vu))

    def project_admissible(self, x0, u0) -> np.ndarray:
        """Nearest u to u0 with (x0, u) in C_xu and u in U (a 2-variable DAQP QP), checked.

        Raises
        ------
        ValueError
            If x0 or u0 is not a finite vector of the right length.
        InfeasibleStateError
            If no admissible input exists at x0 (certified by :meth:`certify_infeasible`).
        """
        x0, u0 = self._state(x0), _vector(u0, "u0", self.m)
        G = np.vstack([self.Cu, self.U.A])
        b = np.r_[self.cb - self.Cx @ x0, self.U.b] - self.tol.qp_check
        u, _, flag, _ = daqp.solve(np.eye(self.m), -u0, G, b, np.full(len(b), -INF),
                                   np.zeros(len(b), dtype=np.intc))
        u = np.asarray(u, dtype=float)
        if flag >= 0 and np.isfinite(u).all() and self.violation(x0, u) <= self.tol.qp_check:
            return u
        # The projection failed its check: an admissible point, if one exists, from the LP.
        z = self.certify_infeasible(x0)
        return np.asarray(z[: self.m], dtype=float)

    def fallback(self, x0) -> StepResult:
        """Soft-constrained (11) for a state outside the feasible set (e.g. after naive rounding).

        The X and C_xu rows become soft (DAQP sense 8) with the U rows kept hard, so the
        QP always has a solution; the step is recorded as "fallback". Its u0 is checked to
        be finite and in U (to ``qp_check``); if not, the nearest point of U is returned.

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        """
        t0 = time.perf_counter()
        x0 = self._state(x0)
        upper = self.g + self.S @ x0  # all rows: the soft ones may need to be violated
        sense = np.full(len(upper), 8, dtype=np.intc)  # soft: X rows and C_xu rows
        sense[self.rows_u] = 0  # hard: u_k in U
        z, _, flag, _ = daqp.solve(self.H, self.F @ x0, self.G, upper,
                                   np.full(len(upper), -INF), sense)
        z = np.asarray(z, dtype=float)
        u0 = z[: self.m].copy()
        if flag < 0 or not np.isfinite(u0).all() or np.max(
                self.U.A @ u0 - self.U.b) > self.tol.qp_check:
            base = np.where(np.isfinite(u0), u0, 0.0) if flag >= 0 else np.zeros(self.m)
            u0, _, flag, _ = daqp.solve(np.eye(self.m), -base, self.U.A,
                                        self.U.b - self.tol.qp_check,
                                        np.full(len(self.U.b), -INF),
                                        np.zeros(len(self.U.b), dtype=np.intc))
            u0 = np.asarray(u0, dtype=float)
            if flag < 0 or np.max(self.U.A @ u0 - self.U.b) > self.tol.qp_check:
                u0 = np.zeros(self.m)  # 0 is interior to U (checked at construction)
        return StepResult(u0, Status.FALLBACK, time.perf_counter() - t0, 0, z)


#: The paper's name for :class:`QuantizedMPC` (the soft-landing MPC (11)).
SoftLandingMPC = QuantizedMPC
