"""The MPC (11) as a condensed QP in the stacked inputs z, built once for all states x_0.

    minimize    x_N' P x_N + sum_{k<N} x_k' Q x_k + u_k' R u_k             (11a)
    subject to  x_{k+1} = A(xi_hat) x_k + B(xi_hat) u_k                    (11b)
                x_k in X (k = 1..N),  u_k in U                             (11c)
                (x_0, u_0) in C_xu                                         (11d)

With the nominal model the predictions are affine in z = [u_0; ...; u_{N-1}],
x_{1..N} = Phi x_0 + Gamma z, so (11) is the QP

    min 1/2 z' H z + (F x_0)' z   subject to   G z <= g + S x_0,

with the rows of G in three named blocks: X (x_1..x_N, ``rows_x``), U (u_0..u_{N-1},
``rows_u``) and C_xu (on u_0, ``rows_c``). Everything but x_0 is built once.

A row of (11d) whose right side at x_0 is at least the support of U in its direction
(scaled for ``qp_check``, see :attr:`CondensedQP.implied`) holds for every u_0 in U: it is
implied (most rows are) and is left out of the full QP and the feasibility LP.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve_discrete_are

from softland.mpc.tuning import Tuning
from softland.polyhedra import Polytope
from softland.tolerances import DEFAULT, Tolerances

INF = 1e30  # DAQP's infinite bound: the right side of a row that constrains nothing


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


def _polytope(P, name: str) -> Polytope:
    if not isinstance(P, Polytope):
        raise ValueError(f"{name} must be a Polytope, got {type(P).__name__}")
    if not (np.isfinite(P.A).all() and np.isfinite(P.b).all()):
        raise ValueError(f"{name} must have finite inequalities")
    return P


class CondensedQP:
    """The QP data (H, F, G, g, S) of (11) for a nominal model, constraint sets and a tuning.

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
    tol : Tolerances
        ``qp_check``, the admissibility threshold the implied-row test is scaled for.

    Attributes
    ----------
    H, F : arrays, shapes (Nm, Nm) and (Nm, n)
        The cost 1/2 z'Hz + (F x_0)'z of (11a); H is symmetric positive definite (R > 0).
    G, g, S : arrays, shapes (L, Nm), (L,) and (L, n)
        The rows G z <= g + S x_0 of (11c)-(11d), in the blocks ``rows_x``, ``rows_u``,
        ``rows_c`` (slices of the L rows).
    Phi, Gamma, P : arrays
        The predictions x_{1..N} = Phi x_0 + Gamma z and the terminal weight of (11a).
    Cx, Cu, cb : arrays
        C_xu = {(x, u): Cx x + Cu u <= cb}.
    hU, lU : arrays, shape (len(cb),)
        max and min of Cu u over u in U, row by row: at x_0 a row with
        cb - Cx x_0 >= :attr:`implied` is met by every u in U, one with
        cb - Cx x_0 < lU by none.

    Raises
    ------
    ValueError
        On a non-finite or mis-shaped argument, a U that is unbounded or does not contain 0
        in its interior, a tuning of the wrong lengths, or a DARE without a stabilizing
        solution.

    Examples
    --------
    The scalar plant x+ = 1.2 x + u with N = 2: two X rows, two U rows per input, C_xu's rows.

    >>> X = Polytope.from_halfspaces([[1.0], [-1.0]], [10.0, 10.0])
    >>> U = Polytope.from_halfspaces([[1.0], [-1.0]], [1.0, 1.0])
    >>> C_xu = Polytope.from_halfspaces([[1, 0], [-1, 0], [1, 1], [-1, -1]], [5, 5, 4, 4])
    >>> qp = CondensedQP([[1.2]], [[1.0]], X, U, C_xu, Tuning((1,), (1,), 2))
    >>> qp.H.shape, qp.rows_x, qp.rows_u, qp.rows_c
    ((2, 2), slice(0, 4, None), slice(4, 8, None), slice(8, 12, None))
    """

    def __init__(self, A, B, X: Polytope, U: Polytope, C_xu: Polytope, tuning: Tuning,
                 tol: Tolerances = DEFAULT) -> None:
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
        if tuning.n != n or tuning.m != m:
            raise ValueError(f"tuning {tuning.name!r}: Q must be {n} x {n} and R {m} x {m} for "
                             f"this model, got {tuning.n} x {tuning.n} and {tuning.m} x {tuning.m}")
        if not isinstance(tol, Tolerances):
            raise ValueError(f"tol must be a Tolerances, got {type(tol).__name__}")
        self.n, self.m, self.N, self.tol, self.tuning = n, m, tuning.N, tol, tuning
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
        self.Phi, self.Gamma, self.P = Phi, Gamma, P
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
        self.rows_x = slice(0, len(gx))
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
        self.implied = np.where(self.hU > 0, self.hU * scale, self.hU / scale)
        self.lU = np.min(Cu @ U.vertices.T, axis=1)  # rows with b - Cx x0 below: infeasible
        self.lU_tol = self.lU - tol.qp_check
        self.zmax = scale * np.max(np.abs(U.vertices))  # |z|_inf for z with u_k in U (+eps)
        # Layout for the online step, in the coordinates w = [1; x0; z]: the right sides are
        # gS [1; x0] (gS = [g, S]), the residuals G z - g - S x0 of the X and U rows are
        # M_xu w, those of C_xu are M_c [1; x0; u0] (a prefix of w), and H z + F x0 is
        # [F, H] [x0; z]: one mat-vec each, so that a step makes few numpy calls.
        nxu = len(gx) + len(gu)
        self.nxu = nxu
        self.gS = np.hstack([self.g[:, None], self.S])
        # Stored transposed (w @ M.T): numpy's matrix-vector product with a C-ordered
        # matrix of few columns was measured 3-5x slower than the vector-matrix one.
        self.Mxu_T = np.ascontiguousarray(np.hstack([-self.gS[:nxu], self.G[:nxu]]).T)
        self.Mc_T = np.ascontiguousarray(np.hstack([-C_xu.b[:, None], Cx, Cu]).T)
        self.Fnorm = float(np.linalg.norm(self.F, 2))  # |F x0| <= |F| |x0| scales qp_kkt

    def state(self, x0, name: str = "x0") -> np.ndarray:
        """``x0`` as a float vector of length n, or a ValueError naming ``name``.

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        """
        x = np.asarray(x0, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"{name} must have shape ({self.n},), got {x.shape}")
        if not all(map(math.isfinite, x.tolist())):  # faster than numpy for a short vector
            raise ValueError(f"{name} must be finite, got {x}")
        return x

    def upper(self, x0) -> np.ndarray:
        """The right sides g + S x0 of every row at a (checked) state x0."""
        return self.g + self.S @ x0

    def live_rows(self, upper) -> np.ndarray:
        """The rows of the full QP at right sides ``upper``: every X and U row and the C_xu
        rows that are not implied (in order)."""
        r = upper[self.nxu:]
        return np.concatenate((np.arange(self.nxu), np.flatnonzero(r < self.implied) + self.nxu))

    def qp_data(self, x0):
        """(H, f, G, upper) of the QP at x0 (implied C_xu rows set to +inf, i.e. INF).

        Raises
        ------
        ValueError
            If x0 is not a finite vector of length n.
        """
        x0 = self.state(x0)
        upper = self.g + self.S @ x0
        c = upper[self.rows_c]
        c[c >= self.implied] = INF
        upper[self.rows_c] = c
        return self.H, self.F @ x0, self.G, upper

    def violation(self, x0, u0) -> float:
        """Largest violation of (x0, u0) in C_xu and u0 in U (<= 0 when admissible).

        Raises
        ------
        ValueError
            If x0 or u0 is not a finite vector of the right length.
        """
        x0, u0 = self.state(x0), _vector(u0, "u0", self.m)
        vc = np.max(self.Cx @ x0 + self.Cu @ u0 - self.cb)
        vu = np.max(self.U.A @ u0 - self.U.b)
        return float(max(vc, vu))
