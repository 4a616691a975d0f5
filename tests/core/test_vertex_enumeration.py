"""The exact vertex enumeration (softland.vertex_enumeration) and the certificate over it.

The reference is the definition of a vertex, computed independently here in exact
rational arithmetic (``fractions.Fraction`` of every float, all n-subsets of the rows):
a point where n linearly independent rows are active and every row holds. Where the
sets are 3-D, softland.exact's own adjacency pivots (a separate implementation, written
for the exact recheck) are a second reference. Every comparison is of exact rationals or
of their correctly rounded floats, so no tolerance enters except where stated.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest

from softland import (
    DEFAULT,
    Polytope,
    PolytopicSystem,
    ReducedModel,
    algorithm1,
    algorithm2,
    certify,
    enumerate_vertices,
    exact_certificate,
    reduce_cover,
)
from softland.polyhedra import GeometryError, intersect_halfspaces, normalize_rows
from softland.rounding import validate_input_set


def brute_force_vertices(A, b) -> set[tuple[Fraction, ...]]:
    """Every vertex of {x : A x <= b} by the definition, in Fractions (all n-subsets)."""
    A = [[Fraction(float(x)) for x in row] for row in np.asarray(A, dtype=float)]
    b = [Fraction(float(x)) for x in np.asarray(b, dtype=float)]
    n, found = len(A[0]), set()
    for rows in itertools.combinations(range(len(b)), n):
        x = _solve([A[r] for r in rows], [b[r] for r in rows])
        if x is not None and all(sum(a * xi for a, xi in zip(row, x)) <= bi
                                 for row, bi in zip(A, b)):
            found.add(tuple(x))
    return found


def _solve(M, rhs):
    """Gaussian elimination in Fractions; None if M is singular."""
    M = [[*row, r] for row, r in zip(M, rhs)]
    n = len(M)
    for k in range(n):
        p = next((i for i in range(k, n) if M[i][k] != 0), None)
        if p is None:
            return None
        M[k], M[p] = M[p], M[k]
        for i in range(n):
            if i != k and M[i][k] != 0:
                f = M[i][k] / M[k][k]
                M[i] = [a - f * c for a, c in zip(M[i], M[k])]
    return [M[i][n] / M[i][i] for i in range(n)]


def as_fractions(enum) -> set[tuple[Fraction, ...]]:
    return {tuple(Fraction(N, k[-1]) for N in k[:-1]) for k in enum.exact}


def cube_with_cut_corner(delta: float):
    """[-1, 1]^3 with x + y + z <= 3 - delta: a triangle of side ~delta at (1, 1, 1)."""
    A = np.vstack([np.eye(3), -np.eye(3), np.ones((1, 3))])
    return A, np.r_[np.ones(6), 3.0 - delta]


def generic_3d_set(n_rows: int, seed: int):
    """[-1, 1]^3 cut by planes tangent to the ellipsoid with semi-axes (1.3, 1.2, 1.1)
    at seeded directions (its corners, at distance sqrt(3), stick out of it)."""
    d = np.random.default_rng(seed).standard_normal((n_rows, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    support = np.sqrt(np.sum((d * np.array([1.3, 1.2, 1.1])) ** 2, axis=1))
    return np.vstack([np.eye(3), -np.eye(3), d]), np.r_[np.ones(6), support]


# A square pyramid whose apex is a vertex of 4 rows (more than n = 3 meet there), with a
# second row through the apex tilted by 1e-12 (two nearly coincident facets).
PYRAMID = (np.array([[0, 0, -1], [2, 0, 1], [-2, 0, 1], [0, 2, 1], [0, -2, 1],
                     [2 + 1e-12, 1e-12, 1]], dtype=float), np.ones(6))


def test_qhull_merges_the_vertices_of_a_tiny_facet_and_the_enumeration_finds_them():
    """The cut corner's 3 vertices lie 1.4e-14 apart; Qhull lists one of them."""
    A, b = cube_with_cut_corner(1e-14)
    V, _ = intersect_halfspaces(*normalize_rows(A, b), DEFAULT)
    enum = enumerate_vertices(A, b)
    assert as_fractions(enum) == brute_force_vertices(A, b)
    assert len(enum.exact) == 10 and len(V) == 8  # Qhull's list is 2 short
    listing = enum.compare(V, DEFAULT.vertex_match)
    assert listing == {"listed": 8, "complete": False, "missed": 2, "missed_apart": 0,
                       "merged": 0, "not_vertices": 0, "match_radius": DEFAULT.vertex_match}


@pytest.mark.parametrize("A, b", [PYRAMID, cube_with_cut_corner(1e-12),
                                  cube_with_cut_corner(0.5)])
def test_degenerate_sets_match_the_definition(A, b):
    enum = enumerate_vertices(A, b)
    assert as_fractions(enum) == brute_force_vertices(A, b)
    # The floats are the exact vertices correctly rounded.
    assert {tuple(v) for v in enum.vertices.tolist()} == {
        tuple(float(c) for c in v) for v in brute_force_vertices(A, b)}


@pytest.mark.parametrize("A, b", [generic_3d_set(40, 5), cube_with_cut_corner(1e-14),
                                  PYRAMID])
def test_the_float_filter_changes_nothing(A, b):
    """The filtered pivots (floats with an error bound) give the all-exact pivots' set."""
    assert enumerate_vertices(A, b).exact == enumerate_vertices(A, b, filtered=False).exact


def test_the_pyramid_apex_is_one_degenerate_vertex():
    A, b = PYRAMID
    enum = enumerate_vertices(A, b)
    assert enum.max_active == 5 and enum.degenerate == 1  # the apex: 5 rows meet there
    assert (0, 0, 1, 1) in enum.exact  # the apex (0, 0, 1) exactly


def recheck(A, b, listed):
    """softland.exact's recheck of {A x <= b} listing ``listed``, for x+ = x / 2."""
    model = ReducedModel.exact(PolytopicSystem(np.array([0.5 * np.eye(3)]),
                                               np.zeros((1, 3, 1))))
    U = Polytope(np.array([[1.0], [-1.0]]), np.ones(2), np.array([[-1.0], [1.0]]))
    return exact_certificate(Polytope(A, b, listed), model, U, None,
                             np.zeros((len(listed), 1)))


def test_a_generic_3d_set_agrees_with_the_definition_and_with_softland_exact():
    A, b = generic_3d_set(24, 3)
    enum = enumerate_vertices(A, b)
    ref = brute_force_vertices(A, b)
    assert as_fractions(enum) == ref and len(ref) > 20
    # softland.exact's pivots from one vertex reach as many vertices as the definition...
    one = recheck(A, b, enum.vertices[:1])
    assert one.vertices == len(ref) and one.missing_vertices == len(ref) - 1
    # ... and the same ones: each listed float matches a distinct exact vertex (a point of
    # the set with three independent active rows, so one of ref) and the pivots' closure
    # is exactly the matched set.
    full = recheck(A, b, enum.vertices)
    assert full.listed_complete and full.vertices == len(ref)


# -- the 2-D tutorial plant of notebooks/00_your_plant.py ----------------------------------

@pytest.fixture(scope="module")
def tutorial():
    """The double integrator with a +-10 % input gain, five commands, |x_i| <= 1."""
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    systems = PolytopicSystem(np.stack([A, A]), np.stack([0.9 * B, 1.1 * B]))
    X = Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, 1, 1, 1])
    Q = validate_input_set(np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]]), DEFAULT)
    result = algorithm1(Q, systems, X, DEFAULT)
    model = reduce_cover(systems, [0, 1], X, Polytope.from_vertices(Q))
    rci = algorithm2(model, X, result.U, result.error_set, DEFAULT)
    return model, X, result.U, result.error_set, rci


def test_tutorial_set_agrees_with_the_definition(tutorial):
    *_, rci = tutorial
    C = rci.C
    enum = enumerate_vertices(C.A, C.b)
    assert as_fractions(enum) == brute_force_vertices(C.A, C.b)
    cert = rci.certificate
    assert cert.enumeration["complete"] and cert.enumeration["vertices"] == len(enum.exact)
    assert np.array_equal(cert.points, enum.vertices) and len(cert.slack) == len(enum.exact)


def test_the_certificate_fails_on_a_set_that_is_not_invariant(tutorial):
    """X itself: from the corner (1, 1) no input keeps the position below 1.

    y+ = 1 + 0.1 * 1 + g 0.005 (u - w) >= 1.1 - 1.1 * 0.005 * 1.5 > 1 for |u - w| <= 1.5,
    so the slack of that vertex is below -0.09 (rows of unit norm).
    """
    model, X, U, W, _ = tutorial
    cert = certify(X, model, U, W, X)
    assert not cert.holds and cert.min_slack < -0.09
    assert cert.enumeration["vertices"] == 4 and cert.listing["complete"]


def test_the_certificate_lists_qhulls_gaps_apart_from_its_verdict():
    """C = the cut cube carrying Qhull's 8-vertex list; x+ = x / 2 keeps it invariant."""
    A, b = cube_with_cut_corner(1e-14)
    V, _ = intersect_halfspaces(*normalize_rows(A, b), DEFAULT)
    An, bn = normalize_rows(A, b)
    C = Polytope(An, bn, V)
    model = ReducedModel.exact(PolytopicSystem(np.array([0.5 * np.eye(3)]),
                                               np.zeros((1, 3, 1))))
    U = Polytope(np.array([[1.0], [-1.0]]), np.ones(2), np.array([[-1.0], [1.0]]))
    cert = certify(C, model, U, None, C)
    assert cert.holds and len(cert.slack) == 10
    js = cert.to_json()
    assert js["vertices"] == 10 and js["vertex_enumeration"]["complete"]
    assert js["listed_vertices"]["missed"] == 2 and not js["listed_vertices"]["complete"]
    # Every vertex has a coordinate +-1 on a cube row, where x / 2 leaves slack 1/2; the
    # cut row leaves (3 - delta) / (2 sqrt 3) ~ 0.87. So 1/2, to the LP's round-off (1e-12).
    assert cert.min_slack == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("which, bad, match", [
    ("A", np.nan, r"^C\.A must be finite \(1 entries are inf or nan\)"),
    ("b", np.inf, r"^C\.b must be finite \(1 entries are inf or nan\)"),
])
def test_non_finite_rows_are_refused_by_name(which, bad, match):
    A, b = cube_with_cut_corner(0.5)
    A, b = A.copy(), b.copy()
    (A if which == "A" else b).flat[2] = bad
    model = ReducedModel.exact(PolytopicSystem(np.array([0.5 * np.eye(3)]),
                                               np.zeros((1, 3, 1))))
    U = Polytope(np.array([[1.0], [-1.0]]), np.ones(2), np.array([[-1.0], [1.0]]))
    with pytest.raises(ValueError, match=match):
        certify(Polytope(A, b), model, U, None, Polytope(A[:6], b[:6]))
    with pytest.raises(ValueError, match=r"^H\." + which):
        enumerate_vertices(A, b, name="H")


def test_unbounded_and_empty_sets_are_errors():
    A = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(GeometryError, match="unbounded"):
        enumerate_vertices(A, np.ones(3))
    A2, b2 = cube_with_cut_corner(0.5)
    with pytest.raises(GeometryError, match="empty"):
        enumerate_vertices(np.vstack([A2, [[1.0, 0.0, 0.0]]]), np.r_[b2, -2.0])


def test_an_interval_has_its_two_ends_exactly():
    """n = 1 (Algorithm 2 on a scalar plant): the largest lower and smallest upper bound,
    as exact fractions of the float rows; a point interval is one vertex; no end or
    crossing bounds are errors, as for n >= 2."""
    e = enumerate_vertices([[2.0], [-1.0], [1.0], [-3.0]], [1.5, 0.75, 1.0, 3.0])
    assert [Fraction(n, d) for n, d in e.exact] == [Fraction(-3, 4), Fraction(3, 4)]
    assert e.vertices.shape == (2, 1) and e.max_active == 1
    point = enumerate_vertices([[1.0], [-1.0], [2.0]], [0.5, -0.5, 1.0])
    assert len(point.exact) == 1 and point.max_active == 3 and point.degenerate == 1
    with pytest.raises(GeometryError, match="unbounded"):
        enumerate_vertices([[1.0], [2.0]], [1.0, 1.0])
    with pytest.raises(GeometryError, match="empty"):
        enumerate_vertices([[1.0], [-1.0]], [-1.0, -1.0])
    with pytest.raises(ValueError, match=r"C\.b must be finite"):
        enumerate_vertices([[1.0], [-1.0]], [np.nan, 1.0], name="C")
