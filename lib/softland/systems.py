"""Polytopic linear systems (6) and their exact zero-order-hold discretization.

:class:`PolytopicSystem` is the uncertain plant of the method: any family of LTI systems
x+ = A(xi) x + B(xi) q given by its vertex matrices (A_i, B_i), xi in the simplex. It
knows nothing of a particular plant; a case study builds one (for the vehicle of Sec. 4,
:func:`softland.study.vehicle.polytopic_cover`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import linprog

from softland.tolerances import DEFAULT, Tolerances


def zoh(Ac: np.ndarray, Bc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: ``expm([[Ac, Bc], [0, 0]] dt)``.

    Examples
    --------
    >>> A, B = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 1.0)
    >>> A.tolist(), B.ravel().tolist()
    ([[1.0, 1.0], [0.0, 1.0]], [0.5, 1.0])
    """
    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = Ac, Bc
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]



@dataclass(frozen=True, eq=False)
class PolytopicSystem:
    """The polytopic LPV system (6): x+ = A(xi) x + B(xi) q, xi in the simplex.

    Parameters
    ----------
    A : (N, n, n) array
        Vertex state matrices A_i.
    B : (N, n, m) array
        Vertex input matrices B_i, paired with ``A`` (same i).
    """

    A: np.ndarray
    B: np.ndarray

    def __post_init__(self) -> None:
        A, B = np.asarray(self.A, dtype=float), np.asarray(self.B, dtype=float)
        if A.ndim == 2:
            A = A[None]
        if B.ndim == 2:
            B = B[None]
        if A.ndim != 3 or A.shape[1] != A.shape[2]:
            raise ValueError(f"A must have shape (N, n, n), got {A.shape}")
        if A.shape[0] == 0:
            raise ValueError("a polytopic system needs at least one vertex system")
        if B.ndim != 3 or B.shape[:2] != A.shape[:2]:
            raise ValueError(f"B must have shape (N, n, m) with A of shape (N, n, n); got "
                             f"A {A.shape}, B {B.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ValueError("vertex matrices must be finite")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)

    @property
    def n(self) -> int:
        """State dimension n."""
        return self.A.shape[1]

    @property
    def m(self) -> int:
        """Input dimension m."""
        return self.B.shape[2]

    def __len__(self) -> int:
        return self.A.shape[0]

    def realization(self, xi, tol: Tolerances = DEFAULT) -> tuple[np.ndarray, np.ndarray]:
        """(A(xi), B(xi)) of (6) for convex weights ``xi`` over the vertices."""
        xi = np.asarray(xi, dtype=float)
        if xi.shape != (len(self),) or np.any(xi < 0) or abs(xi.sum() - 1.0) > tol.simplex:
            raise ValueError("xi must be a point of the simplex over the vertices")
        return np.tensordot(xi, self.A, 1), np.tensordot(xi, self.B, 1)

    def hull_residual(self, A, B, tol: Tolerances = DEFAULT) -> tuple[float, np.ndarray]:
        """Distance (max-norm) from (A, B) to the hull of the vertices, and the weights xi.

        Solves the LP  min t  s.t.  |sum_i xi_i [A_i B_i] - [A B]| <= t,  xi in the
        simplex, at tight HiGHS tolerances, and reports the residual of the returned
        weights recomputed in numpy (not the LP's own t, which HiGHS only enforces to its
        feasibility tolerance).
        """
        N = len(self)
        V = np.hstack([self.A.reshape(N, -1), self.B.reshape(N, -1)]).T
        target = np.r_[np.ravel(A), np.ravel(B)]
        ones = np.ones((V.shape[0], 1))
        res = linprog(np.r_[np.zeros(N), 1.0],
                      A_ub=np.block([[V, -ones], [-V, -ones]]), b_ub=np.r_[target, -target],
                      A_eq=np.r_[np.ones(N), 0.0][None], b_eq=[1.0],
                      bounds=[(0, None)] * (N + 1), method="highs",
                      options={"primal_feasibility_tolerance": tol.hull_lp_solver,
                               "dual_feasibility_tolerance": tol.hull_lp_solver})
        if res.status != 0:
            raise RuntimeError(f"hull LP failed: {res.message}")
        xi = np.clip(res.x[:N], 0.0, None)
        xi /= xi.sum()
        return float(np.max(np.abs(V @ xi - target))), xi

    def contains_model(self, A, B, tol: Tolerances = DEFAULT) -> bool:
        """True if (A, B) is a convex combination of the vertex systems (to ``tol.hull_lp``)."""
        return self.hull_residual(A, B, tol)[0] <= tol.hull_lp

    def to_json(self) -> list[dict[str, object]]:
        """The vertex systems as JSON: one ``{"A": ..., "B": ...}`` per system."""
        return [{"A": Ai.tolist(), "B": Bi.tolist()} for Ai, Bi in zip(self.A, self.B)]
