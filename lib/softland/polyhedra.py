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


def _cdd(call, *args):
    # pycddlib raises a bare RuntimeError on numerical trouble (e.g. degenerate input).
    try:
        return call(*args)
    except RuntimeError as err:
        raise GeometryError(f"cdd failed: {err}") from err


def vertices_of(A: np.ndarray, b: np.ndarray, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Vertices of the bounded polyhedron ``{x : A x <= b}`` (H to V by cdd)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    gen = _cdd(cdd.copy_generators, _cdd(cdd.polyhedron_from_matrix, _h_matrix(A, b)))
    G = np.array(gen.array, dtype=float).reshape(-1, A.shape[1] + 1)
    if G.shape[0] == 0:
        raise GeometryError("the polyhedron is empty")
    if np.any(G[:, 0] == 0.0) or gen.lin_set:
        raise GeometryError("the polyhedron is unbounded (cdd returned rays or lines)")
    V = G[:, 1:]
    if np.max(A @ V.T - b[:, None]) > tol.geometry * max(1.0, np.max(np.abs(b))):
        raise GeometryError("cdd returned a vertex that violates the inequalities")
    return V


def irredundant(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``A x <= b`` that are not implied by the others (cdd's LP test)."""
    mat = _h_matrix(A, b)
    _cdd(cdd.matrix_canonicalize, mat)
    if mat.lin_set:
        raise GeometryError("the inequalities imply an equality: the set is not full-dimensional")
    M = np.array(mat.array, dtype=float).reshape(-1, A.shape[1] + 1)
    return -M[:, 1:], M[:, 0]


def extreme_points(V: np.ndarray) -> np.ndarray:
    """The points of ``V`` that are vertices of conv(V) (cdd's LP test on generators)."""
    mat = cdd.matrix_from_array(np.hstack([np.ones((len(V), 1)), V]).tolist(),
                                rep_type=cdd.RepType.GENERATOR)
    _cdd(cdd.matrix_canonicalize, mat)
    return np.array(mat.array, dtype=float).reshape(-1, V.shape[1] + 1)[:, 1:]


def halfspaces_of(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Irredundant inequalities ``A x <= b`` of conv(V) (V to H by cdd).

    Raises :class:`GeometryError` if conv(V) is not full-dimensional (cdd then
    reports equalities), because every set of this package has an interior.
    """
    V = np.atleast_2d(np.asarray(V, dtype=float))
    mat = cdd.matrix_from_array(np.hstack([np.ones((V.shape[0], 1)), V]).tolist(),
                                rep_type=cdd.RepType.GENERATOR)
    H = _cdd(cdd.copy_inequalities, _cdd(cdd.polyhedron_from_matrix, mat))
    if H.lin_set:
        raise GeometryError("conv(V) is not full-dimensional")
    _cdd(cdd.matrix_canonicalize, H)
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
        A, b = _normalize(*irredundant(A, b))
        return cls(A, b, vertices_of(A, b, tol) if bounded else None)

    @classmethod
    def from_vertices(cls, V, tol: Tolerances = DEFAULT) -> Polytope:
        V = np.atleast_2d(np.asarray(V, dtype=float))
        A, b = _normalize(*halfspaces_of(V))
        V = extreme_points(V)
        if np.max(A @ V.T - b[:, None]) > tol.geometry * max(1.0, np.max(np.abs(b))):
            raise GeometryError("cdd returned inequalities that cut off a vertex")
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
