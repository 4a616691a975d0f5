"""Polytopes in H- and V-representation, on Qhull and pycddlib, with checks.

A :class:`Polytope` stores the inequalities ``A x <= b`` (rows normalized to unit
Euclidean norm) and, when it is bounded, its vertices.

Conversions go through Qhull (:func:`intersect_halfspaces`, :func:`hull_of_points`):
float cdd was seen to drop facets of small hulls without an error, to crash on thin
point clouds and to return wrong generators for the large degenerate polyhedra of
Algorithm 2 (exact ``cdd.gmp`` took minutes there). pycddlib does what it does
reliably here: the LP redundancy test for unbounded sets (:func:`irredundant`) and an
H-to-V conversion (:func:`vertices_of`) that serves as an independent check.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cdd
import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from softland.tolerances import DEFAULT, Tolerances

log = logging.getLogger(__name__)


class GeometryError(RuntimeError):
    """A polyhedral computation failed its own consistency check."""


def normalize_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``A x <= b`` scaled to unit Euclidean norm, as :class:`Polytope` keeps them.

    The set is unchanged; a zero row of ``A`` is a ValueError (it has no direction).
    """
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
    """Vertices of the bounded ``{x : A x <= b}`` by cdd (an independent check of Qhull)."""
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


def chebyshev_center(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the largest ball in ``{x : A x <= b}`` (an LP, HiGHS).

    Returns radius ``inf`` for an unbounded ball and raises :class:`GeometryError` when
    the set is empty.
    """
    d = A.shape[1]
    norms = np.linalg.norm(A, axis=1)
    res = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.hstack([A, norms[:, None]]), b_ub=b,
                  bounds=[(None, None)] * d + [(0, None)], method="highs")
    if res.status == 3:
        return np.zeros(d), float("inf")
    if res.status != 0:
        raise GeometryError(f"the polyhedron is empty (Chebyshev LP: {res.message})")
    return res.x[:d], float(res.x[-1])


def intersect_halfspaces(A: np.ndarray, b: np.ndarray, tol: Tolerances = DEFAULT,
                         rows: bool = True, check_bounded: bool = True, joggle: bool = True
                         ) -> tuple[np.ndarray, np.ndarray | None]:
    """Vertices of the bounded ``{x : A x <= b}`` and the indices of its irredundant rows.

    Qhull's halfspace intersection around the Chebyshev centre; the irredundant rows
    (a second hull, of the dual points) only when ``rows`` is true. ``check_bounded``
    (a hull of the normals, :func:`_bounded`) may be switched off by callers whose rows
    include a bounded set's. Where Qhull fails, the input is joggled ('QJ') and the
    intersection retried, unless ``joggle`` is false (a caller with a fallback of its own:
    a joggled intersection can lose vertices). Raises :class:`GeometryError` if the set
    is empty, flat or unbounded, or Qhull fails.
    """
    center, radius = chebyshev_center(A, b)
    if not np.isfinite(radius):
        raise GeometryError("the polyhedron is unbounded")
    if radius <= tol.interior:
        raise GeometryError(f"the polyhedron has no interior (Chebyshev radius {radius:.2e})")
    if A.shape[1] == 1:  # an interval; Qhull needs dimension >= 2
        return _interval(A[:, 0], b, rows)
    if check_bounded and not _bounded(A, tol):
        raise GeometryError("the polyhedron is unbounded (its recession cone is not {0})")
    halfspaces = np.hstack([A, -b[:, None]])
    try:
        hs = HalfspaceIntersection(halfspaces, center)
    except QhullError as err:
        if not joggle:
            raise GeometryError(f"Qhull halfspace intersection failed: {err}") from err
        # Nearly coincident halfspaces can make Qhull's merging fail ("dupridge",
        # seen in Algorithm 2 in 5-D). Joggling the input ('QJ', ~1e-11 relative)
        # removes the degeneracy; callers carry margins far above that.
        log.info("Qhull halfspace intersection failed on %d rows; retrying with 'QJ'", len(b))
        try:
            hs = HalfspaceIntersection(halfspaces, center, qhull_options="QJ")
        except QhullError as err:
            raise GeometryError(f"Qhull halfspace intersection failed: {err}") from err
    V = hs.intersections
    if not np.all(np.isfinite(V)):
        raise GeometryError("the polyhedron is unbounded (Qhull returned points at infinity)")
    if not rows:
        return V, None
    # Irredundant rows are the vertices of the hull of the dual points (scipy's own
    # dual_vertices fails on non-simplicial dual facets).
    try:
        idx = ConvexHull(hs.dual_points).vertices
    except QhullError as err:
        raise GeometryError(f"Qhull dual hull failed: {err}") from err
    return V, np.sort(idx)


def _bounded(A: np.ndarray, tol: Tolerances = DEFAULT) -> bool:
    """True if {d : A d <= 0} = {0}, i.e. the origin is interior to conv of A's unit rows.

    A d <= 0 with d != 0 says exactly that d separates the origin from the normals, so
    the test is one small Qhull hull of the normals (flat normals: a line is recessive);
    the origin must lie ``tol.geometry`` inside every facet. (2 d LPs give the same
    answer at ~50x the cost, ~1.5 s over Algorithm 1's Voronoi cells.)
    """
    try:
        hull = ConvexHull(A / np.linalg.norm(A, axis=1)[:, None])
    except QhullError:
        return False
    return bool(np.all(hull.equations[:, -1] < -tol.geometry))


def distinct_points(V: np.ndarray, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Rows of V with exact-up-to-round-off duplicates removed.

    Qhull reports a degenerate vertex once per simplicial facet around it; the copies
    agree to ~1e-15 relative. Points farther apart than ``tol.duplicate`` (relative to
    the set's scale) are kept: merging at 1e-6 was seen to break the tiling of Voronoi
    cells for a nearly diagonal W.
    """
    return V[distinct_index(V, tol)]


def distinct_index(V: np.ndarray, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Indices (sorted) of the rows :func:`distinct_points` keeps: the first of each group
    of copies."""
    scale = max(1.0, float(np.max(np.abs(V))))
    key = np.round(V / (tol.duplicate * scale))
    _, idx = np.unique(key, axis=0, return_index=True)
    return np.sort(idx)


def distinct_rows(A: np.ndarray, b: np.ndarray, order=None,
                  tol: Tolerances = DEFAULT) -> np.ndarray:
    """Indices (sorted) of the rows of ``A x <= b`` (unit rows) left after dropping copies.

    Two rows are one inequality when [a_i, b_i] and [a_j, b_j] differ by at most
    ``tol.duplicate_row`` (max-norm, relative to max(1, max |b|)). Rows are taken in
    ``order`` (default: their index): of a group of copies, the first one in it is kept.
    Dropping a copy leaves the set unchanged up to that tolerance.
    """
    order = np.arange(len(b)) if order is None else np.asarray(order)
    M = np.c_[A, b][order]
    eps = tol.duplicate_row * max(1.0, float(np.max(np.abs(b)))) if len(b) else 0.0
    keep = np.ones(len(M), dtype=bool)
    for i in range(1, len(M)):
        earlier = M[:i][keep[:i]]
        keep[i] = not np.any(np.max(np.abs(earlier - M[i]), axis=1) <= eps)
    return np.sort(order[keep])


def _interval(a: np.ndarray, b: np.ndarray, rows: bool):
    """Vertices and irredundant rows of {x in R : a x <= b} (a bounded interval)."""
    up, down = np.flatnonzero(a > 0), np.flatnonzero(a < 0)
    if len(up) == 0 or len(down) == 0:
        raise GeometryError("the interval is unbounded")
    i, j = up[np.argmin(b[up] / a[up])], down[np.argmax(b[down] / a[down])]
    V = np.array([[b[j] / a[j]], [b[i] / a[i]]])
    return V, (np.sort([i, j]) if rows else None)


def hull_of_points(V: np.ndarray, merge: float = 0.0,
                   tol: Tolerances = DEFAULT) -> tuple[np.ndarray, np.ndarray]:
    """Facets ``A x <= b`` (unit rows) of conv(V) by Qhull, coplanar triangles grouped.

    ``merge > 0`` lets Qhull merge facets whose centrums lie within ``merge`` of their
    neighbours ('C' option): the result may lie outside conv(V) by a few ``merge``
    (measured: up to ~5x), which callers must cover by a margin.
    """
    if V.shape[1] == 1:
        return np.array([[1.0], [-1.0]]), np.array([V.max(), -V.min()])
    options = "Qt" if merge <= 0.0 else f"Qt C{merge:g}"
    try:
        hull = ConvexHull(V, qhull_options=options)
    except QhullError as err:
        raise GeometryError(f"Qhull convex hull failed: {err}") from err
    eq = hull.equations  # rows [a, c] with a'x + c <= 0, |a| = 1
    # Qhull triangulates ('Qt'): coplanar triangles have equal rows up to round-off.
    eq = eq[np.lexsort(np.round(eq, int(-np.log10(tol.geometry))).T)]
    keep = np.r_[True, np.any(np.abs(np.diff(eq, axis=0)) > tol.geometry, axis=1)]
    return eq[keep, :-1], -eq[keep, -1]


def polygon(vertices: np.ndarray) -> np.ndarray:
    """Vertices of a convex polygon ordered counter-clockwise (closed: first repeated)."""
    c = vertices.mean(axis=0)
    order = np.argsort(np.arctan2(vertices[:, 1] - c[1], vertices[:, 0] - c[0]))
    v = vertices[order]
    return np.vstack([v, v[:1]])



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
        """The polytope ``{x : A x <= b}`` with redundant rows removed.

        Bounded sets go through Qhull (:func:`intersect_halfspaces`); an unbounded set
        (``bounded=False``) keeps no vertices and is made irredundant by cdd's LPs.
        """
        A, b = normalize_rows(np.atleast_2d(np.asarray(A, dtype=float)),
                          np.asarray(b, dtype=float).reshape(-1))
        if not bounded:
            return cls(*normalize_rows(*irredundant(A, b)))
        V, rows = intersect_halfspaces(A, b, tol)
        return cls(A[rows], b[rows], distinct_points(V, tol))

    @classmethod
    def from_vertices(cls, V, tol: Tolerances = DEFAULT) -> Polytope:
        """conv(V) by Qhull: unit-norm facets and the extreme points of ``V``.

        Float cdd was seen to drop facets of small hulls silently (a point on an edge)
        and to crash on thin clouds, so cdd is not used here. Raises
        :class:`GeometryError` if conv(V) is flat (no interior).
        """
        V = np.atleast_2d(np.asarray(V, dtype=float))
        if not np.all(np.isfinite(V)):
            raise ValueError("points must be finite")
        if V.shape[1] == 1:
            lo, hi = V.min(), V.max()
            if hi - lo <= tol.interior:
                raise GeometryError("conv(V) is a point: no interior")
            return cls(np.array([[1.0], [-1.0]]), np.array([hi, -lo]), np.array([[lo], [hi]]))
        try:
            hull = ConvexHull(V)
        except QhullError as err:
            raise GeometryError(f"conv(V) has no interior (Qhull: {err})") from err
        A, b = hull_of_points(V, tol=tol)
        E = V[np.sort(hull.vertices)]
        scale = max(1.0, float(np.max(np.abs(V))))
        if np.max(A @ V.T - b[:, None]) > tol.geometry * scale:
            raise GeometryError("Qhull returned facets that cut off an input point")
        return cls(A, b, E)

    @property
    def dim(self) -> int:
        """Dimension of the ambient space."""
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
        return chebyshev_center(self.A, self.b)[1]

    def project(self, dims) -> Polytope:
        """Projection onto the coordinates ``dims`` (vertex projection, then Qhull hull)."""
        if self.vertices is None:
            raise ValueError("projection needs a bounded polytope")
        V = self.vertices[:, list(dims)]
        A, b = hull_of_points(V)
        return Polytope(A, b, V[ConvexHull(V).vertices])

    def support(self, directions) -> np.ndarray:
        """Support function h(d) = max over the polytope of d'x, from the vertices."""
        if self.vertices is None:
            raise ValueError("support function from vertices needs a bounded polytope")
        return np.max(np.atleast_2d(directions) @ self.vertices.T, axis=1)

    def to_json(self) -> dict[str, object]:
        """``{"A", "b"}`` (meaning ``A x <= b``) and, if bounded, ``"vertices"``."""
        out: dict[str, object] = {"A": self.A.tolist(), "b": self.b.tolist()}
        if self.vertices is not None:
            out["vertices"] = self.vertices.tolist()
        return out
