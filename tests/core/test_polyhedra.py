"""Tests of softland.polyhedra against scipy.spatial.ConvexHull (Qhull, an independent
convex-hull code) and against hand-derived geometry."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from softland.polyhedra import (
    GeometryError,
    Polytope,
    distinct_rows,
    normalize_rows,
    vertices_of,
)
from softland.tolerances import DEFAULT

# Coordinates of the random clouds are in [-1, 1]; Qhull's equations are accurate to
# ~1e-15 there and float vertices (Qhull or cdd) to ~1e-12 (tolerances.py). 1e-9 is the
# library's own geometry slack, so every comparison below uses it.
TOL = 1e-9
# Test points closer than this to the boundary are ambiguous between two float codes
# and are skipped. 1e-6 is 1000x the comparison tolerance and far above float noise.
AMBIGUOUS = 1e-6
# A cloud is "well conditioned" if each distinct point is exactly on the boundary of
# the hull of the other distinct points or at least this far inside or outside it.
FEATURE = 1e-3

# Coordinates on the dyadic lattice k/16, |k| <= 16. Float polyhedral codes have
# absolute zero tolerances (cdd ~1e-7, used by vertices_of), and a feature (a
# coordinate, a distance from a point to a line through two others, ...) between 0 and
# ~1e-6 is where they break (see the "thin clouds" regression tests). On this lattice
# every such quantity is an exact dyadic number, either exactly 0 or >= ~1e-4, so
# exact answers can be demanded, and degeneracies (collinear / coplanar points, points
# on edges, duplicates) are still exercised. Arbitrary float clouds are tested too,
# with a tolerance-aware LP oracle (test_from_vertices_on_float_clouds).
coord = st.integers(-16, 16).map(lambda k: k / 16.0)

# Tests running the LP oracle (~40 LPs per example) use a third of the profile's
# examples (ci: 20); the others use the full profile.
HALF = max(10, settings().max_examples // 3)


def clouds(d: int):
    """(n, d) point clouds with d+1 <= n <= 14, coordinates in [-1, 1]."""
    return st.integers(d + 1, 14).flatmap(
        lambda n: hnp.arrays(np.float64, (n, d), elements=coord, fill=st.nothing()))


def _outside_margin(hull_eq: np.ndarray, x: np.ndarray) -> np.ndarray:
    """max over Qhull facets of n.x + c: > 0 outside, < 0 strictly inside."""
    return np.max(np.atleast_2d(x) @ hull_eq[:, :-1].T + hull_eq[:, -1], axis=1)


def _well_conditioned_hull(P: np.ndarray) -> ConvexHull:
    """Qhull of P, assuming away clouds whose extreme points are ambiguous.

    Every distinct point must be exactly on the boundary of the hull of the other
    distinct points, or at least FEATURE inside or outside it. Duplicates are allowed in
    P but must not mask the test.
    """
    try:
        hull = ConvexHull(P)
    except QhullError:
        assume(False)  # flat or degenerate cloud: Qhull refuses, nothing to compare
    assume(hull.volume > 1e-2)
    D = np.unique(P, axis=0)
    for i in range(len(D)):
        others = np.delete(D, i, axis=0)
        try:
            h = ConvexHull(others)
        except QhullError:
            assume(False)
        margin = _outside_margin(h.equations, D[i])[0]
        assume(abs(margin) <= 1e-12 or abs(margin) >= FEATURE)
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


# --------------------------------------------------------------------------- LP oracle
# from_vertices / from_halfspaces run on Qhull (and vertices_of on cdd), so ConvexHull
# is not an independent witness for them. These checks use only linear programs
# (HiGHS with feasibility tolerance 1e-10, so LP answers are good to ~1e-10).

_LP_OPTS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def _distance_to_hull(p: np.ndarray, V: np.ndarray) -> float:
    """max-norm distance from p to conv(V): min t s.t. |V' lam - p| <= t, lam in simplex."""
    n, d = V.shape
    ones = np.ones((d, 1))
    res = linprog(np.r_[np.zeros(n), 1.0],
                  A_ub=np.block([[V.T, -ones], [-V.T, -ones]]), b_ub=np.r_[p, -p],
                  A_eq=np.r_[np.ones(n), 0.0][None], b_eq=[1.0],
                  bounds=[(0, None)] * (n + 1), method="highs", options=_LP_OPTS)
    assert res.status == 0
    return float(res.x[-1])


def _lp_max(c: np.ndarray, A: np.ndarray, b: np.ndarray) -> float:
    """max c'x s.t. A x <= b (inf if unbounded)."""
    res = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * len(c), method="highs",
                  options=_LP_OPTS)
    if res.status == 3:
        return float("inf")
    assert res.status == 0
    return float(-res.fun)


def _directions(d: int, k: int = 12) -> np.ndarray:
    # Fixed test directions: the coordinate axes, both signs, and some generic ones.
    g = np.random.default_rng(1234).normal(size=(k, d))
    return np.vstack([np.eye(d), -np.eye(d), g / np.linalg.norm(g, axis=1, keepdims=True)])


def _extremeness(v: np.ndarray, others: np.ndarray) -> float:
    """max delta s.t. c'(v - p) >= delta for all p in others, |c|_inf <= 1.

    > 0 iff v is a vertex of conv(others + v); clearly < 0 if v is deep inside.
    """
    d = len(v)
    diff = v - others  # rows v - p
    res = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.hstack([-diff, np.ones((len(diff), 1))]),
                  b_ub=np.zeros(len(diff)), bounds=[(-1, 1)] * d + [(None, None)],
                  method="highs", options=_LP_OPTS)
    assert res.status == 0
    return float(-res.fun)


def _check_hull_by_lp(P: np.ndarray, poly: Polytope, clear: float = 1e-6,
                      exact: bool = False) -> None:
    """poly must be conv(P): checked with LPs only.

    * every returned vertex is a row of P, and every input point is within 1e-9 (the
      library's slack) of conv(returned vertices);
    * a distinct input point farther than ``clear`` from the hull of the other distinct
      points is a vertex; a returned vertex is not deep inside the others' hull
      (extremeness >= -1e-9). With ``exact`` (lattice clouds: no near-duplicates, no
      sub-1e-4 features) a point in the others' hull (LP distance < 1e-11) must not be
      a vertex: this rejects e.g. edge midpoints reported as vertices;
    * every input point satisfies every inequality (slack 1e-9);
    * every inequality is tight (1e-9) on d affinely independent input points (rank
      tolerance 1e-12: thin facets are legitimate): a facet, not just a supporting plane;
    * {A x <= b} and conv(P) have the same support function in 12 + 2d directions
      (tolerance 1e-8 absolute: LP accuracy 1e-10, coordinates <= 1), so no facet is
      missing (a missing facet would make the H-set larger, or unbounded); skipped
      for rows with coefficients below HiGHS's 1e-9 resolution (see below).
    """
    d = P.shape[1]
    D = np.unique(P, axis=0)
    V = poly.vertices

    def near(x, Y):  # x equals a row of Y up to the 1e-9 slack (computed vertices)
        return bool(np.any(np.max(np.abs(Y - x), axis=1) <= TOL))

    assert all(near(v, P) for v in V)
    for p in D:
        if not near(p, V):
            assert _distance_to_hull(p, V) <= TOL
    for i in range(len(D)):
        others = np.delete(D, i, axis=0)
        is_vertex = near(D[i], V)
        t = _distance_to_hull(D[i], others)
        if t > clear:
            assert is_vertex, f"{D[i]} is {t:.2e} outside the others' hull but not a vertex"
        if is_vertex:
            assert _extremeness(D[i], others) >= -TOL, f"{D[i]} is inside, not a vertex"
        if exact and t < 1e-11:
            assert not is_vertex, f"{D[i]} lies in the others' hull but is a vertex"
    assert np.max(P @ poly.A.T - poly.b) <= TOL
    for a, b in zip(poly.A, poly.b):
        T = P[np.abs(P @ a - b) <= TOL]
        assert np.linalg.matrix_rank(T[1:] - T[0], tol=1e-12) >= d - 1
    tiny = (poly.A != 0) & (np.abs(poly.A) < 1e-8)
    if np.any(tiny):
        # HiGHS drops matrix entries below 1e-9 (its small_matrix_value), so the LP
        # would solve another problem (seen: the sliver triangle (0, 1e-11), 0, (1, 0)
        # has the exact facet 1e-11 x + y <= 1e-11, which HiGHS reads as y <= 1e-11,
        # "unbounded"). Such slivers keep only the checks above.
        return
    for c in _directions(d):
        assert _lp_max(c, poly.A, poly.b) == pytest.approx(np.max(P @ c), abs=1e-8)


# --------------------------------------------------------------------------- V <-> H

@pytest.mark.parametrize("d", [2, 3])
@settings(max_examples=HALF)
@given(data=st.data())
def test_from_vertices_matches_qhull(d, data):
    P = data.draw(clouds(d))
    hull = _well_conditioned_hull(P)
    poly = Polytope.from_vertices(P)
    # Vertices: the library returns copies of input points, so they must be exactly
    # Qhull's extreme points (tolerance 0: both are exact copies of rows of P).
    assert _same_point_sets(poly.vertices, P[hull.vertices], 0.0)
    # Rows unit-normalized (normalization is one division: 1e-12 relative).
    assert np.allclose(np.linalg.norm(poly.A, axis=1), 1.0, rtol=0, atol=1e-12)
    # Facets: the irredundant inequalities equal Qhull's facet equations (tol 1e-9:
    # float facets ~1e-15 on this lattice).
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), _qhull_facets(hull), TOL)
    # And independently of Qhull (lattice: no ambiguous points, so clear=FEATURE/10).
    _check_hull_by_lp(P, poly, clear=FEATURE / 10, exact=True)


float_coord = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)


@pytest.mark.parametrize("d", [2, 3])
@settings(max_examples=HALF)
@given(data=st.data())
def test_from_vertices_on_float_clouds(d, data):
    # Arbitrary float clouds (hypothesis favours tiny values, duplicates and thin
    # configurations). Either the cloud is (nearly) flat and GeometryError is raised,
    # or the result is conv(P) by the LP oracle.
    n = data.draw(st.integers(d + 1, 14))
    P = data.draw(hnp.arrays(np.float64, (n, d), elements=float_coord, fill=st.nothing()))
    sv = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    try:
        poly = Polytope.from_vertices(P)
    except GeometryError:
        # Only a cloud thinner than 1e-6 (relative to its extent) may be refused.
        assert sv[-1] <= 1e-6 * max(sv[0], 1e-300)
        return
    _check_hull_by_lp(P, poly)


@pytest.mark.parametrize("d", [2, 3])
@settings(max_examples=HALF)
@given(data=st.data())
def test_from_halfspaces_round_trip(d, data):
    P = data.draw(clouds(d))
    hull = _well_conditioned_hull(P)
    facets = _qhull_facets(hull)
    # Start from Qhull's facets (independent of the library) and from the library's
    # own from_vertices rows. Scale each row by a positive factor (same half-space) and
    # add redundant rows: exact duplicates and outward-shifted copies.
    for A0, b0 in ((facets[:, :-1], facets[:, -1]), _h(P)):
        k = len(b0)
        scale = data.draw(hnp.arrays(np.float64, k, elements=st.floats(0.1, 10.0),
                                     fill=st.nothing()))
        shift = data.draw(hnp.arrays(np.float64, k, elements=st.floats(0.01, 1.0),
                                     fill=st.nothing()))
        A = np.vstack([A0 * scale[:, None], A0, A0])
        b = np.r_[b0 * scale, b0, b0 + shift]
        back = Polytope.from_halfspaces(A, b)
        # These vertices are computed in float from the rows: accurate to ~1e-12.
        assert _same_point_sets(back.vertices, P[hull.vertices], TOL)
        assert len(back.b) == len(facets)  # all redundant rows dropped
        assert np.allclose(np.linalg.norm(back.A, axis=1), 1.0, rtol=0, atol=1e-12)
        assert _same_point_sets(np.hstack([back.A, back.b[:, None]]), facets, TOL)
    # Independently of Qhull: the vertices satisfy every row, and {A x <= b} has the
    # support function of conv(P) (LPs, 1e-8 absolute: LP accuracy 1e-10).
    assert np.max(back.vertices @ back.A.T - back.b) <= TOL
    for c in _directions(d):
        assert _lp_max(c, back.A, back.b) == pytest.approx(np.max(P @ c), abs=1e-8)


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
    # Hand-derived vertices c + (+-r, +-r); float, coordinates up to ~110: 1e-9
    # relative to that scale.
    corners = c + r * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=float)
    assert _same_point_sets(poly.vertices, corners, TOL * (1 + np.abs(corners).max()))



def test_normalize_rows_scales_each_row_and_refuses_a_zero_row():
    # Rows of norm 5 and 2 (exact in float): each row and its bound divided by its norm.
    A, b = normalize_rows(np.array([[3.0, 4.0], [0.0, -2.0]]), np.array([5.0, 1.0]))
    np.testing.assert_array_equal(A, [[0.6, 0.8], [0.0, -1.0]])
    np.testing.assert_array_equal(b, [1.0, 0.5])
    with pytest.raises(ValueError, match="row of A is zero"):
        normalize_rows(np.array([[1.0, 0.0], [0.0, 0.0]]), np.ones(2))

# --------------------------------------------------------------------------- failures

@given(t=hnp.arrays(np.float64, st.integers(2, 10), elements=coord, fill=st.nothing()),
       y0=st.floats(-1.0, 1.0))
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
    # x <= 0 and x >= 1 (and |y| <= 1): empty.
    A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    b = np.array([0.0, -1.0, 1.0, 1.0])
    with pytest.raises(GeometryError, match="empty"):
        vertices_of(A, b)
    with pytest.raises(GeometryError, match="empty"):
        Polytope.from_halfspaces(A, b)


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

def test_from_vertices_4d_cross_polytope_edge_midpoint():
    # In dim 4 an edge of the 16-cell lies in 4 facets, so "tight on >= dim facets" is
    # not a vertex test; the midpoint of an edge must not be reported as a vertex.
    V = np.vstack([np.eye(4), -np.eye(4)])
    mid = 0.5 * (V[0] + V[1])
    poly = Polytope.from_vertices(np.vstack([V, mid]))
    # The 16-cell has exactly the 8 vertices +-e_i and 16 facets (hand-derived).
    assert _same_point_sets(poly.vertices, V, TOL)
    assert len(poly.vertices) == 8
    assert len(poly.b) == 16


def test_from_halfspaces_4d_redundant_row_through_2_face():
    # x1 + x2 <= 2 supports the 4-cube along the square 2-face x1 = x2 = 1 (4 vertices,
    # i.e. >= dim): it is redundant all the same and must be dropped.
    A = np.vstack([np.eye(4), -np.eye(4), [[1.0, 1.0, 0.0, 0.0]]])
    b = np.r_[np.ones(8), 2.0]
    poly = Polytope.from_halfspaces(A, b)
    assert len(poly.b) == 8  # the 4-cube has 8 facets (hand-derived)
    cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4)).reshape(4, -1).T
    assert _same_point_sets(poly.vertices, cube, TOL)


# --------------------------------------------------------------------------- thin clouds
# Regression tests for clouds with points on (or within float cdd's tolerance of) the
# boundary. Each is a plain, bounded, full-dimensional input with a known answer; each
# failed (wrong facets, silent V/H mismatch, GeometryError or SIGSEGV) when
# from_vertices used float cdd, before the switch to Qhull.

def test_triangle_with_interior_point_near_edge():
    P = np.array([[0.5, 1e-9], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    poly = Polytope.from_vertices(P)
    # conv(P) is the unit triangle: vertices are exact input copies (tol 0), facets
    # -x <= 0, -y <= 0, (x + y)/sqrt2 <= 1/sqrt2 (float: 1e-9).
    assert _same_point_sets(poly.vertices, P[1:], 0.0)
    s = np.sqrt(0.5)
    facets = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [s, s, s]])
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), facets, TOL)
    _check_hull_by_lp(P, poly)


def test_triangle_with_interior_point_near_chord():
    P = np.array([[1e-9, 0.5], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]])
    poly = Polytope.from_vertices(P)
    s = np.sqrt(0.5)
    # Triangle (-1, 0), (1, 0), (0, 1): facets -y <= 0, (+-x + y)/sqrt2 <= 1/sqrt2.
    facets = np.array([[0.0, -1.0, 0.0], [s, s, s], [-s, s, s]])
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), facets, TOL)
    _check_hull_by_lp(P, poly)


def test_2d_quadrilateral_keeps_all_facets():
    e = 2.0 ** -24
    P = np.array([[0.5, 0.0], [0.0, 0.0], [-0.5, 0.0], [e, 1.0], [1.0, 0.0], [0.0, -1.0]])
    hull = ConvexHull(P)  # independent: the 4 extreme points (-1/2,0), (e,1), (1,0), (0,-1)
    poly = Polytope.from_vertices(P)
    assert _same_point_sets(poly.vertices, P[hull.vertices], 0.0)
    assert len(poly.b) == 4
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), _qhull_facets(hull), TOL)
    _check_hull_by_lp(P, poly)


def test_3d_cloud_with_point_on_edge():
    P = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-0.875, 0.0, 0.0], [0.0, 0.0, 0.03125],
                  [0.0, -0.0625, 0.0], [0.0, 0.0, 1.0], [-6.103515625e-05, 1.0, 0.0]])
    hull = ConvexHull(P)  # independent: 5 extreme points, 5 facets
    poly = Polytope.from_vertices(P)
    assert _same_point_sets(poly.vertices, P[hull.vertices], 0.0)
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), _qhull_facets(hull), TOL)
    _check_hull_by_lp(P, poly)


def test_vertices_and_halfspaces_describe_the_same_set():
    e = 2.0 ** -23
    P = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, -1.0],
                  [1.0, e, 0.0]])
    poly = Polytope.from_vertices(P)
    # Every input point must lie in conv(returned vertices) up to the 1e-9 slack, and
    # the H-representation must be the same set (LP oracle).
    hull = ConvexHull(poly.vertices)
    assert np.max(_outside_margin(hull.equations, P)) <= TOL
    _check_hull_by_lp(P, poly)


_SEGFAULT_CLOUDS = {
    "2d": [[-6.1e-05, 1e-09], [0.0, 0.5238511064956415], [1e-06, 1e-06],
           [-0.03836066633321167, 0.40769979442054916], [0.0, 1e-09],
           [-0.875, -0.3917451925233051], [-2.97e-10, 0.0]],
    "3d": [[1.1920929e-07, 1.1920929e-07, 0.0], [-0.4152353526739645, 1.1920929e-07, -2.97e-10],
           [1e-06, -0.6378787034717859, 0.056681359791570296], [-2.97e-10, 0.0, -0.5],
           [1e-06, 0.05958766569478402, -0.8355317760684677], [0.0, 1.1920929e-07, -6.1e-05]],
}


@pytest.mark.parametrize("name", sorted(_SEGFAULT_CLOUDS))
def test_thin_cloud_does_not_crash(name):
    # Run in a child process: a segfault must fail this test, not kill the session.
    code = ("import numpy as np\n"
            "from softland.polyhedra import Polytope, GeometryError\n"
            f"P = np.array({_SEGFAULT_CLOUDS[name]!r})\n"
            "try:\n    Polytope.from_vertices(P)\nexcept GeometryError:\n    pass\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode()[-500:]


def test_sliver_triangle():
    # Height 1e-11: refusing it (GeometryError) is allowed, but an answer must be the
    # triangle itself. Facets by hand: -x <= 0, -y <= 0 and the hypotenuse
    # (1e-11 x + y) / |(1e-11, 1)| <= 1e-11 / |(1e-11, 1)|; float: 1e-9 (TOL), and the
    # hypotenuse's tiny x-component must really be there (1e-6 relative: the normal is
    # computed from unit-scale differences, ~1e-16 absolute error on 1e-11).
    h = 1e-11
    P = np.array([[0.0, h], [0.0, 0.0], [1.0, 0.0]])
    try:
        poly = Polytope.from_vertices(P)
    except GeometryError:
        return
    n = np.array([h, 1.0]) / np.hypot(h, 1.0)
    facets = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [*n, h / np.hypot(h, 1.0)]])
    assert _same_point_sets(np.hstack([poly.A, poly.b[:, None]]), facets, TOL)
    hyp = poly.A[np.argmax(poly.A[:, 1])]
    assert hyp[0] == pytest.approx(h, rel=1e-6)
    assert _same_point_sets(poly.vertices, P, 0.0)
    _check_hull_by_lp(P, poly)


def test_distinct_rows_keeps_the_first_copy_in_the_given_order():
    """Rows equal to tolerances.duplicate_row are one inequality; the one first in
    ``order`` stays, a row farther away than the tolerance is kept."""
    A = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    b = np.array([1.0, 1.0 + 0.1 * DEFAULT.duplicate_row, 2.0, 2.0 + 1e3 * DEFAULT.duplicate_row])
    assert distinct_rows(A, b).tolist() == [0, 2, 3]
    assert distinct_rows(A, b, order=[1, 0, 3, 2]).tolist() == [1, 2, 3]
