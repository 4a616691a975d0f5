"""The rounding rule (7), its Voronoi cells and the rounding-error set (9).

For a finite input set Q in R^m and a weight W > 0, the rule

    q(u) = argmin_{q in Q} ||u - q||_W^2                                  (7)

maps a relaxed input u in U to a point of Q. The rounding error w = u - q(u) (8)
lies in the shifted Voronoi cell V(q, Q) - q of the chosen point, where

    V(q, Q) = {u in U : ||u - q||_W^2 <= ||u - p||_W^2 for all p in Q},

and all errors lie in the polytope W = conv{V(q, Q) - q : q in Q} (9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softland.polyhedra import Polytope
from softland.tolerances import DEFAULT, Tolerances


def validate_input_set(Q, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Check a finite input set Q given as an (N, m) array of points.

    Raises ``ValueError`` unless Q is finite, has distinct points and the origin lies
    in the interior of conv(Q) (the standing assumption of Sec. 2.2).
    """
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[0] < 2 or Q.shape[1] < 1:
        raise ValueError(f"Q must be an (N, m) array with N >= 2 points, got shape {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ValueError("Q must contain finite numbers")
    if len(np.unique(Q, axis=0)) != len(Q):
        raise ValueError("the points of Q must be distinct")
    try:
        hull = Polytope.from_vertices(Q, tol)
    except RuntimeError as err:  # GeometryError: conv(Q) is flat
        raise ValueError("0 must lie in the interior of conv(Q); conv(Q) has no interior") from err
    if np.min(hull.b) <= tol.interior:
        raise ValueError("0 must lie in the interior of conv(Q) (Sec. 2.2); "
                         f"its distance to the boundary is {max(np.min(hull.b), 0.0):.3g}")
    return Q


def validate_weight(W, m: int, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Check that W is a symmetric positive definite (m, m) matrix."""
    W = np.asarray(W, dtype=float)
    if W.shape != (m, m):
        raise ValueError(f"W must have shape ({m}, {m}), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError("W must be finite")
    if not np.allclose(W, W.T, rtol=tol.symmetry, atol=tol.symmetry * np.max(np.abs(W))):
        raise ValueError("W must be symmetric")
    if np.min(np.linalg.eigvalsh(W)) <= 0.0:
        raise ValueError("W must be positive definite")
    return 0.5 * (W + W.T)


@dataclass(frozen=True, eq=False)
class RoundingRule:
    """The weighted nearest-neighbour rule (7) on a finite set Q.

    q(u) = argmin_{q in Q} (u - q)' W (u - q); ties go to the point listed first in Q.

    Parameters
    ----------
    Q : array_like, shape (|Q|, m)
        The finite input set: finite, distinct points whose hull has 0 in its interior.
    W : array_like, shape (m, m)
        Symmetric positive definite weight (W* of problem (10), or I for the naive rule).

    Raises
    ------
    ValueError
        On a wrong shape, a non-finite entry, duplicate points, 0 not inside conv(Q), or
        a W that is not symmetric positive definite.

    Examples
    --------
    >>> rule = RoundingRule([[-1.0], [0.0], [1.0]], [[1.0]])
    >>> rule([[0.4], [0.6], [-2.0]]).ravel().tolist()
    [0.0, 1.0, -1.0]
    """

    Q: np.ndarray
    W: np.ndarray

    def __post_init__(self) -> None:
        Q = np.array(validate_input_set(self.Q))
        Q.flags.writeable = False  # q(u) of one u is a row of Q, returned without a copy
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "W", validate_weight(self.W, Q.shape[1]))
        # ||u - q||_W^2 = u'Wu - 2 u'W q + q'W q; the first term is common to all q.
        object.__setattr__(self, "_WQ", self.W @ Q.T)
        object.__setattr__(self, "_WQ2", 2.0 * self._WQ)
        object.__setattr__(self, "_qWq", np.einsum("ij,jk,ik->i", Q, self.W, Q))
        object.__setattr__(self, "_shape1", (Q.shape[1],))

    @property
    def m(self) -> int:
        """Input dimension m."""
        return self.Q.shape[1]

    def index(self, u) -> np.ndarray:
        """Index into Q of q(u) for each row of ``u`` (ties: the first point of Q).

        Raises
        ------
        ValueError
            If u is not numeric, has no last axis of length m, or has a non-finite entry
            (a NaN would otherwise be rounded silently to the first point of Q).
        """
        if type(u) is np.ndarray and u.shape == self._shape1 and u.dtype == np.float64:
            # One input of the closed loop: checked in Python, faster than numpy.
            if not all(map(math.isfinite, u.tolist())):
                raise ValueError("u must be finite (a non-finite relaxed input has no rounding)")
            return (self._qWq - np.dot(u, self._WQ2)).argmin()
        try:
            u = np.asarray(u, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"u must be an array of numbers, got {u!r}") from err
        if u.ndim == 0 or u.shape[-1] != self.m:
            raise ValueError(f"u must have last dimension {self.m}, got shape {u.shape}")
        # A short u (one input of the closed loop) is checked in Python, faster than numpy.
        if not (all(map(math.isfinite, u.ravel().tolist())) if u.size <= 16
                else np.isfinite(u).all()):
            raise ValueError("u must be finite (a non-finite relaxed input has no rounding)")
        return np.argmin(self._qWq - u @ self._WQ2, axis=-1)

    def __call__(self, u) -> np.ndarray:
        """The quantized input q(u) in Q, eq. (7), vectorized over the leading axes of u.

        For a single input (shape (m,)) the result is the row of the read-only Q itself,
        not a copy: copy it before writing into it or handing it to a writer.

        Raises
        ------
        ValueError
            As :meth:`index`.
        """
        return self.Q[self.index(u)]

    def error(self, u) -> np.ndarray:
        """The rounding error w = u - q(u), eq. (8).

        Raises
        ------
        ValueError
            As :meth:`index`.
        """
        q = self(u)
        return np.asarray(u, dtype=float) - q

    def cell(self, j: int, U: Polytope) -> Polytope:
        """The Voronoi cell V(Q[j], Q) in the W-metric, clipped to U, as a polytope.

        ``||u - q||_W^2 <= ||u - p||_W^2``  <=>  ``2 (p - q)' W u <= p'Wp - q'Wq``.
        """
        _check_relaxed_set(U, self.Q)
        q = self.Q[j]
        others = np.delete(np.arange(len(self.Q)), j)
        A = 2.0 * (self.Q[others] - q) @ self.W
        b = self._qWq[others] - self._qWq[j]
        return Polytope.from_halfspaces(np.vstack([U.A, A]), np.r_[U.b, b])

    def cells(self, U: Polytope) -> list[Polytope]:
        """All Voronoi cells V(q, Q), q in Q, clipped to U (ordered as Q)."""
        return [self.cell(j, U) for j in range(len(self.Q))]

    def error_set(self, U: Polytope) -> Polytope:
        """The rounding-error polytope W = conv{V(q, Q) - q : q in Q}, eq. (9)."""
        points = np.vstack([c.vertices - q for c, q in zip(self.cells(U), self.Q)])
        return Polytope.from_vertices(points)


def _check_relaxed_set(U: Polytope, Q: np.ndarray, tol: Tolerances = DEFAULT) -> None:
    if U.dim != Q.shape[1]:
        raise ValueError(f"U lives in R^{U.dim} but Q in R^{Q.shape[1]}")
    if U.vertices is None:
        raise ValueError("U must be a bounded polytope")
    if not np.all(U.contains(Q, tol.geometry)):
        raise ValueError("U must contain conv(Q) (Sec. 3.2): some point of Q lies outside U")


def hessian_weight(H, m: int, kind: str = "schur") -> np.ndarray:
    """The weight of finite-control-set MPC: the metric of the QP's Hessian on u_0.

    For the condensed QP of (11), cost 1/2 z'Hz + ... in z = [u_0; u_1; ...], the cost
    of moving u_0 by d while the later inputs re-optimize (unconstrained) is
    1/2 d'S d with S = H_00 - H_0r H_rr^-1 H_r0, the Schur complement ("schur"); the
    sphere-decoding rounding of power-electronics FCS-MPC rounds in this metric. "block"
    is H_00 alone (the later inputs held). Either is returned scaled to trace m: the rule
    (7) does not depend on W's scale.

    Raises
    ------
    ValueError
        If H is not a finite symmetric positive definite (k m, k m) matrix, or ``kind``
        is unknown.
    """
    H = np.asarray(H, dtype=float)
    if H.ndim != 2 or H.shape[0] != H.shape[1] or H.shape[0] % m or not np.isfinite(H).all():
        raise ValueError(f"H must be a finite square matrix of size a multiple of m = {m}, "
                         f"got shape {H.shape}")
    if kind == "block" or H.shape[0] == m:
        S = H[:m, :m]
    elif kind == "schur":
        S = H[:m, :m] - H[:m, m:] @ np.linalg.solve(H[m:, m:], H[m:, :m])
    else:
        raise ValueError(f"unknown kind {kind!r}; use 'schur' or 'block'")
    S = 0.5 * (S + S.T)
    if np.linalg.eigvalsh(S)[0] <= 0.0:
        raise ValueError("H must be positive definite (its u_0 metric is not)")
    return validate_weight(S * (m / np.trace(S)), m)
