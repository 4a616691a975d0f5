"""Tests of softland.polyhedra against scipy.spatial.ConvexHull (Qhull, an independent
convex-hull code) and against hand-derived geometry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial import ConvexHull, QhullError

from softland.polyhedra import GeometryError, Polytope, vertices_of

# Coordinates of the random clouds are in [-1, 1]; Qhull's equations are accurate to
# ~1e-15 there and cdd's float vertices to ~1e-12 (tolerances.py). 1e-9 is the
# library's own geometry slack, so every comparison below uses it.
TOL = 1e-9
# Points whose position relative to the hull is closer than this to "on the boundary"
# are ambiguous between two float codes; such clouds/points are excluded (assume) or
# skipped. 1e-6 is 1000x the comparison tolerance and far above float noise.
AMBIGUOUS = 1e-6

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def clouds(d: int):
    """(n, d) point clouds with d+1 <= n <= 20, coordinates in [-1, 1]."""
    return st.integers(d + 1, 20).flatmap(
        lambda n: hnp.arrays(np.float64, (n, d), elements=coord, fill=st.nothing()))


def _outside_margin(hull_eq: np.ndarray, x: np.ndarray) -> np.ndarray:
    """max over Qhull facets of n.x + c: > 0 outside, < 0 strictly inside."""
    return np.max(np.atleast_2d(x) @ hull_eq[:, :-1].T + hull_eq[:, -1], axis=1)


def _well_conditioned_hull(P: np.ndarray) -> ConvexHull:
    """Qhull of P, assuming away clouds whose extreme points are ambiguous.

    Every point must be either clearly extreme (distance >= AMBIGUOUS outside the hull
    of the others) or clearly not (inside that hull, or exactly on its boundary).
    """
    try:
        hull = ConvexHull(P)
    except QhullError:
        assume(False)  # flat or degenerate cloud: Qhull refuses, nothing to compare
    assume(hull.volume > 1e-3)
    for i in range(len(P)):
        others = np.delete(P, i, axis=0)
        try:
            h = ConvexHull(others)
        except QhullError:
            assume(False)
        margin = _outside_margin(h.equations, P[i])[0]
        # Exactly on the boundary (|margin| ~ 1e-16) is unambiguous: not extreme.
        assume(not (1e-13 < margin < AMBIGUOUS))
    return hull


def _same_point_sets(X: np.ndarray, Y: np.ndarray, tol: float) -> bool:
    """Set equality of the rows of X and Y up to tol in max-norm."""
    D = np.max(np.abs(X[:, None, :] - Y[None, :, :]), axis=2)
    return len(X) > 0 and len(Y) > 0 and bool(np.all(D.min(axis=1) <= tol)
                                              and np.all(D.min(axis=0) <= tol))


def _qhull_facets(hull: ConvexHull) -> np.ndarray:
    """Rows [n, b] with n.x <= b, unit n (Qhull triangulates, so dedupe coplanar ones)."""
    H = np.hstack([hull.equations[:, :-1], -hull.equations[:, -1:]])
    keep: list[np.ndarray] = []
    for h in H:
        if all(np.max(np.abs(h - k)) > 1e-9 for k in keep):
            keep.append(h)
    return np.array(keep)


# --------------------------------------------------------------------------- V <-> H

@pytest.mark.parametrize("d", [2, 3])
@given(data=st.data())
def test_from_vertices_matches_qhull(d, data):
    P = data.draw(clouds(d))
    hull = _well_conditioned_hull(P)
    poly = Polytope.from_vertices(P)
    # Vertices: the library keeps input points, so they must be exactly Qhull's
    # extreme points; 1e-9 only absorbs nothing but guards the set comparison.
    assert _same_point_sets(poly.vertices, P[hull.vertices], TOL)
    # Rows unit-normalized (normalization is one division: 1e-12 relative).
    assert np.allclose(np.linalg.norm(poly.A, axis=1), 1.0, rtol=0, atol=1e-12)
    # Facets: the irredundant inequalities equal Qhull's facet equations (tol 1e-9:
    # cdd float facets ~1e-12, Qhull ~1e-15).
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), _qhull_facets(hull), TOL)


@pytest.mark.parametrize("d", [2, 3])
@given(data=st.data())
def test_from_halfspaces_round_trip(d, data):
    P = data.draw(clouds(d))
    hull = _well_conditioned_hull(P)
    poly = Polytope.from_vertices(P)
    # Scale each row by a positive factor (same half-space) and add redundant rows:
    # duplicates and outward-shifted copies. The result must be the same polytope.
    scale = data.draw(hnp.arrays(np.float64, len(poly.b),
                                 elements=st.floats(0.1, 10.0), fill=st.nothing()))
    shift = data.draw(hnp.arrays(np.float64, len(poly.b),
                                 elements=st.floats(0.01, 1.0), fill=st.nothing()))
    A = np.vstack([poly.A * scale[:, None], poly.A, poly.A])
    b = np.r_[poly.b * scale, poly.b, poly.b + shift]
    back = Polytope.from_halfspaces(A, b)
    # cdd computes these vertices in float from the rows: accurate to ~1e-12.
    assert _same_point_sets(back.vertices, P[hull.vertices], TOL)
    assert len(back.b) == len(_qhull_facets(hull))  # redundant rows dropped
    assert np.allclose(np.linalg.norm(back.A, axis=1), 1.0, rtol=0, atol=1e-12)
    assert _same_point_sets(np.hstack([back.A, back.b[:, None]]), _qhull_facets(hull), TOL)


@pytest.mark.parametrize("d", [2, 3])
@given(data=st.data())
def test_containment_agrees_with_qhull(d, data):
    P = data.draw(clouds(d))
    hull = _well_conditioned_hull(P)
    X = data.draw(hnp.arrays(np.float64, (50, d), elements=st.floats(-1.5, 1.5),
                             fill=st.nothing()))
    margin = _outside_margin(hull.equations, X)
    clear = np.abs(margin) > AMBIGUOUS  # points within 1e-6 of the boundary: skipped
    expected = margin[clear] < 0
    for poly in (Polytope.from_vertices(P), Polytope.from_halfspaces(*_h(P))):
        assert np.array_equal(poly.contains(X[clear]), expected)
        # The vertices themselves are inside (library slack 1e-9).
        assert np.all(poly.contains(poly.vertices))


def _h(P):
    poly = Polytope.from_vertices(P)
    return poly.A, poly.b


@given(r=st.floats(0.01, 100.0), c=hnp.arrays(np.float64, 2, elements=st.floats(-10, 10)))
def test_unnormalized_rows_are_normalized(r, c):
    # Box c + [-r, r]^2 written with rows of norm 1..4 (and b scaled alike).
    k = np.array([1.0, 2.0, 3.0, 4.0])
    A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]) * k[:, None]
    b = (A @ c) + r * k
    poly = Polytope.from_halfspaces(A, b)
    assert np.allclose(np.linalg.norm(poly.A, axis=1), 1.0, rtol=0, atol=1e-12)
    # Hand-derived vertices c + (+-r, +-r); cdd float, coordinates up to ~110: 1e-9
    # relative to that scale.
    corners = c + r * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=float)
    assert _same_point_sets(poly.vertices, corners, TOL * (1 + np.abs(corners).max()))


# --------------------------------------------------------------------------- failures

@given(t=hnp.arrays(np.float64, st.integers(2, 10), elements=coord, fill=st.nothing()),
       y0=coord)
def test_flat_point_set_2d_raises(t, y0):
    # Points on the horizontal line y = y0 and on the diagonal y = 2x (both exact in
    # float): conv has no interior in R^2.
    for P in (np.c_[t, np.full_like(t, y0)], np.c_[t, 2.0 * t]):
        with pytest.raises(GeometryError):
            Polytope.from_vertices(P)


@given(P=hnp.arrays(np.float64, (8, 2), elements=coord, fill=st.nothing()))
def test_flat_point_set_3d_raises(P):
    # Points on the plane z = x (exact in float).
    with pytest.raises(GeometryError):
        Polytope.from_vertices(np.c_[P, P[:, 0]])


@pytest.mark.parametrize(
    "A, b",
    [
        ([[1.0, 0.0]], [1.0]),                                        # half-plane
        ([[0.6, 1.0, 0.0], [-0.15, -1.0, 0.0]], [1.2, 0.3]),          # wedge x R (like X)
        ([[1.0, 0.0], [-1.0, 0.0]], [1.0, 1.0]),                      # strip (has a line)
        ([[-1.0, 0.0], [0.0, -1.0], [1.0, -1.0]], [0.0, 0.0, 1.0]),   # cut quadrant
    ],
    ids=["half-plane", "wedge", "strip", "cut-quadrant"],
)
def test_unbounded_halfspaces_raise(A, b):
    with pytest.raises(GeometryError, match="unbounded"):
        vertices_of(np.array(A), np.array(b))
    with pytest.raises(GeometryError, match="unbounded"):
        Polytope.from_halfspaces(A, b)
    # bounded=False is the documented way to hold such a set: no vertices.
    assert Polytope.from_halfspaces(A, b, bounded=False).vertices is None


def test_empty_halfspaces_raise():
    # x <= 0 and x >= 1: empty.
    with pytest.raises(GeometryError, match="empty"):
        vertices_of(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]),
                    np.array([0.0, -1.0, 1.0, 1.0]))


# --------------------------------------------------------------------------- Chebyshev

@given(r=st.floats(1e-3, 1e3), c=hnp.arrays(np.float64, 2, elements=st.floats(-10, 10)))
def test_chebyshev_radius_of_box(r, c):
    # Box c + [-r, r]^2: the largest inscribed ball has radius r (hand-derived). The LP
    # optimum is a basic solution of a system with unit coefficients: exact up to
    # rounding, so 1e-9 relative (+1e-9 absolute for the offset c) is generous.
    box = Polytope.from_vertices(c + r * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1.0]]))
    assert box.chebyshev_radius() == pytest.approx(r, rel=1e-9, abs=1e-9)
    centred = Polytope.from_vertices(r * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1.0]]))
    assert centred.chebyshev_radius() == pytest.approx(r, rel=1e-9)


@given(r1=st.floats(0.01, 10.0), r2=st.floats(0.01, 10.0))
def test_chebyshev_radius_of_rectangle_and_triangle(r1, r2):
    # Rectangle [-r1, r1] x [-r2, r2]: inradius min(r1, r2).
    rect = Polytope.from_vertices([[r1, r2], [r1, -r2], [-r1, r2], [-r1, -r2]])
    assert rect.chebyshev_radius() == pytest.approx(min(r1, r2), rel=1e-9)
    # Right triangle with legs r1, r2: inradius (r1 + r2 - hypot(r1, r2)) / 2.
    tri = Polytope.from_vertices([[0, 0], [r1, 0], [0, r2]])
    assert tri.chebyshev_radius() == pytest.approx((r1 + r2 - np.hypot(r1, r2)) / 2,
                                                   rel=1e-8)


def test_chebyshev_radius_unbounded_is_inf():
    half = Polytope.from_halfspaces([[1.0, 0.0]], [1.0], bounded=False)
    assert half.chebyshev_radius() == float("inf")


# --------------------------------------------------------------------------- dim >= 4

@pytest.mark.xfail(strict=True, reason=(
    "library bug: from_vertices keeps every input point tight on >= dim facets, but in "
    "dim >= 4 an edge can lie in >= dim facets (the cross-polytope's edges lie in 4), "
    "so a non-extreme edge midpoint is returned as a vertex"))
def test_from_vertices_4d_cross_polytope_edge_midpoint():
    V = np.vstack([np.eye(4), -np.eye(4)])
    mid = 0.5 * (V[0] + V[1])
    poly = Polytope.from_vertices(np.vstack([V, mid]))
    # The 16-cell has exactly 8 vertices, +-e_i (hand-derived); exact inputs, tol 0.
    assert _same_point_sets(poly.vertices, V, 0.0)
    assert len(poly.vertices) == 8


@pytest.mark.xfail(strict=True, reason=(
    "library bug: from_halfspaces keeps every row tight on >= dim vertices, but in dim "
    ">= 4 a redundant supporting hyperplane through a square 2-face of the 4-cube is "
    "tight on 4 vertices and is kept"))
def test_from_halfspaces_4d_redundant_row_through_2_face():
    A = np.vstack([np.eye(4), -np.eye(4), [[1.0, 1.0, 0.0, 0.0]]])
    b = np.r_[np.ones(8), 2.0]  # x1 + x2 <= 2 touches only the face x1 = x2 = 1
    poly = Polytope.from_halfspaces(A, b)
    assert len(poly.b) == 8  # the 4-cube has 8 facets (hand-derived)
