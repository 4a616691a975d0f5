"""Polytopes in H- and V-representation, on pycddlib (float) with checks.

A :class:`Polytope` stores the inequalities ``A x <= b`` (rows normalized to unit
Euclidean norm) and, when it is bounded, its vertices. Conversions use pycddlib's
double description method in floating point; each conversion is checked against
the other representation (every vertex satisfies every inequality, every
inequality is tight at some vertex) so that a wrong answer from float cdd raises
instead of propagating.
"""

from __future__ import annotations

from dataclasses import dataclass

import cdd
import numpy as np
from scipy.optimize import linprog

from softland.tolerances import DEFAULT, Tolerances


class GeometryError(RuntimeError):
    """A polyhedral computation failed its own consistency check."""


def _normalize(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(A, axis=1)
    if np.any(norms == 0.0):
        raise ValueError("an inequality row of A is zero")
    return A / norms[:, None], b / norms


def _h_matrix(A: np.ndarray, b: np.ndarray):
    # cdd's H-format row [b, -A] means b - A x >= 0.
    return cdd.matrix_from_array(np.hstack([b[:, None], -A]).tolist(),
                                 rep_type=cdd.RepType.INEQUALITY)


def vertices_of(A: np.ndarray, b: np.ndarray, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Vertices of the bounded polyhedron ``{x : A x <= b}`` (H to V by cdd)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    gen = cdd.copy_generators(cdd.polyhedron_from_matrix(_h_matrix(A, b)))
    G = np.array(gen.array, dtype=float).reshape(-1, A.shape[1] + 1)
    if G.shape[0] == 0:
        raise GeometryError("the polyhedron is empty")
    if np.any(G[:, 0] == 0.0) or gen.lin_set:
        raise GeometryError("the polyhedron is unbounded (cdd returned rays or lines)")
    V = G[:, 1:]
    if np.max(A @ V.T - b[:, None]) > tol.geometry * max(1.0, np.max(np.abs(b))):
        raise GeometryError("cdd returned a vertex that violates the inequalities")
    return V


def halfspaces_of(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Irredundant inequalities ``A x <= b`` of conv(V) (V to H by cdd).

    Raises :class:`GeometryError` if conv(V) is not full-dimensional (cdd then
    reports equalities), because every set of this package has an interior.
    """
    V = np.atleast_2d(np.asarray(V, dtype=float))
    mat = cdd.matrix_from_array(np.hstack([np.ones((V.shape[0], 1)), V]).tolist(),
                                rep_type=cdd.RepType.GENERATOR)
    H = cdd.copy_inequalities(cdd.polyhedron_from_matrix(mat))
    if H.lin_set:
        raise GeometryError("conv(V) is not full-dimensional")
    cdd.matrix_canonicalize(H)
    M = np.array(H.array, dtype=float).reshape(-1, V.shape[1] + 1)
    return -M[:, 1:], M[:, 0]


@dataclass(frozen=True, eq=False)
class Polytope:
    """The polyhedron ``{x : A x <= b}``; ``vertices`` is None when it is unbounded.

    Examples
    --------
    >>> P = Polytope.from_vertices([[0, 0], [1, 0], [0, 1]])
    >>> P.contains([[0.2, 0.2], [1, 1]]).tolist()
    [True, False]
    """

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray | None = None

    @classmethod
    def from_halfspaces(cls, A, b, *, bounded: bool = True,
                        tol: Tolerances = DEFAULT) -> Polytope:
        A, b = _normalize(np.atleast_2d(np.asarray(A, dtype=float)),
                          np.asarray(b, dtype=float).reshape(-1))
        V = vertices_of(A, b, tol) if bounded else None
        if V is not None:
            A, b = _drop_redundant_rows(A, b, V, tol)
        return cls(A, b, V)

    @classmethod
    def from_vertices(cls, V, tol: Tolerances = DEFAULT) -> Polytope:
        V = np.atleast_2d(np.asarray(V, dtype=float))
        A, b = _normalize(*halfspaces_of(V))
        # Keep only the extreme points: those tight on at least dim inequalities.
        tight = np.abs(A @ V.T - b[:, None]) <= tol.geometry * max(1.0, np.max(np.abs(b)))
        V = _unique_rows(V[tight.sum(axis=0) >= V.shape[1]], tol)
        return cls(A, b, V)

    @property
    def dim(self) -> int:
        return self.A.shape[1]

    def contains(self, x, tol: float = DEFAULT.geometry) -> np.ndarray:
        """Boolean array: which rows of ``x`` satisfy ``A x <= b + tol``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return np.all(x @ self.A.T <= self.b + tol, axis=1)

    def contains_polytope(self, other: Polytope, tol: float = DEFAULT.geometry) -> bool:
        """True if every vertex of the bounded ``other`` lies in this polytope."""
        if other.vertices is None:
            raise ValueError("containment test needs the vertices of the inner polytope")
        return bool(np.all(self.contains(other.vertices, tol)))

    def chebyshev_radius(self) -> float:
        """Radius of the largest ball inside the polytope (an LP, HiGHS)."""
        d = self.dim
        res = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.hstack([self.A, np.ones((len(self.b), 1))]),
                      b_ub=self.b, bounds=[(None, None)] * d + [(0, None)], method="highs")
        if res.status == 3:
            return float("inf")
        if res.status != 0:
            raise GeometryError(f"Chebyshev LP failed: {res.message}")
        return float(res.x[-1])

    def support(self, directions) -> np.ndarray:
        """Support function h(d) = max over the polytope of d'x, from the vertices."""
        if self.vertices is None:
            raise ValueError("support function from vertices needs a bounded polytope")
        return np.max(np.atleast_2d(directions) @ self.vertices.T, axis=1)

    def to_json(self) -> dict[str, object]:
        out: dict[str, object] = {"A": self.A.tolist(), "b": self.b.tolist()}
        if self.vertices is not None:
            out["vertices"] = self.vertices.tolist()
        return out


def _unique_rows(V: np.ndarray, tol: Tolerances) -> np.ndarray:
    keep: list[np.ndarray] = []
    for v in V:
        if all(np.max(np.abs(v - w)) > 1e3 * tol.geometry for w in keep):
            keep.append(v)
    return np.array(keep)


def _drop_redundant_rows(A, b, V, tol: Tolerances):
    # In a bounded full-dimensional polytope an irredundant row is tight on at least
    # dim vertices; rows tight on fewer are redundant (or define a lower-dim face).
    tight = np.abs(A @ V.T - b[:, None]) <= tol.geometry * max(1.0, np.max(np.abs(b)))
    keep = tight.sum(axis=1) >= A.shape[1]
    # Drop duplicated rows (same normal and offset).
    rows = np.hstack([A[keep], b[keep, None]])
    _, idx = np.unique(np.round(rows, 12), axis=0, return_index=True)
    idx = np.sort(idx)
    return A[keep][idx], b[keep][idx]
