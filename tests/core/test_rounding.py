"""Tests of the rounding rule (7), its Voronoi cells and the error set (9).

Every property is checked against an independent computation: a brute-force argmin
over Q, Qhull areas (scipy.spatial.ConvexHull), and hand-derived 1-D cells.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial import ConvexHull

from softland.polyhedra import Polytope
from softland.rounding import RoundingRule
from softland.study.case_study import CaseStudy

# The library's geometry slack (tolerances.DEFAULT.geometry): points computed in float
# (Qhull / cdd) are exact to ~1e-12 on these unit-scale sets, 1e-9 leaves 1000x margin.
GEOM_TOL = 1e-9

CASE_Q = CaseStudy().Q  # the 15 points {-1, 0, 1} x {-1, -0.5, 0, 0.5, 1}

# Tests that build all Voronoi cells twice (cells + error_set: ~150 LPs and 30 Qhull
# calls, ~0.5 s per example) run a quarter of the profile's examples (ci: 15, dev: 50),
# to keep the module fast; the others run the full profile.
HEAVY = max(10, settings().max_examples // 4)


# --------------------------------------------------------------------------- strategies

@st.composite
def spd_weights(draw, m: int = 2):
    """W = L L' + eps I with bounded entries: eigenvalues in [0.05, ~17]."""
    L = draw(hnp.arrays(np.float64, (m, m), elements=st.floats(-2.0, 2.0),
                        fill=st.nothing()))
    eps = draw(st.floats(0.05, 1.0))
    W = L @ L.T + eps * np.eye(m)
    return 0.5 * (W + W.T)


def points_in(U: Polytope, k: int = 20):
    """k points of U as convex combinations of its vertices (boundary included)."""
    nv = len(U.vertices)
    return hnp.arrays(np.float64, (k, nv), elements=st.floats(0.0, 1.0),
                      fill=st.nothing()).map(lambda w: _combine(w, U.vertices))


def _combine(w: np.ndarray, V: np.ndarray) -> np.ndarray:
    w = w.copy()
    w[w.sum(axis=1) == 0.0, 0] = 1.0  # all-zero weights: take the first vertex
    return (w / w.sum(axis=1, keepdims=True)) @ V


def _octagon() -> Polytope:
    # Non-box relaxed set containing conv(Q) = [-1, 1]^2: the box [-1.2, 1.2]^2 with
    # its corners cut at 45 degrees by |x| + |y| <= 2.1 (>= 2, so (+-1, +-1) stay in).
    return Polytope.from_vertices([[1.2, 0.9], [0.9, 1.2], [-0.9, 1.2], [-1.2, 0.9],
                                   [-1.2, -0.9], [-0.9, -1.2], [0.9, -1.2], [1.2, -0.9]])


RELAXED_SETS = {
    "conv(Q)": Polytope.from_vertices(CASE_Q),
    "1.5 conv(Q)": Polytope.from_vertices(1.5 * CASE_Q),
    "octagon": _octagon(),
}


@st.composite
def generic_input_sets(draw):
    """A random finite Q in R^2 with 0 in the interior of conv(Q), and a relaxed set U.

    Three points at angles theta, theta + 2pi/3, theta + 4pi/3 and radii >= 0.3 put a
    ball of radius >= 0.15 around 0 inside conv(Q); up to 8 more points anywhere in
    [-1, 1]^2. Points closer than 0.02 to an earlier one are dropped (distinct Q, and
    no cells thinner than the float resolution of the polytope code).
    """
    theta = draw(st.floats(0.0, 2 * np.pi))
    radii = draw(hnp.arrays(np.float64, 3, elements=st.floats(0.3, 1.0), fill=st.nothing()))
    ang = theta + 2 * np.pi * np.arange(3) / 3
    tri = radii[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    extra = draw(hnp.arrays(np.float64, (draw(st.integers(0, 8)), 2),
                            elements=st.floats(-1.0, 1.0), fill=st.nothing()))
    kept: list[np.ndarray] = []
    for q in np.vstack([tri, extra]):
        if all(np.linalg.norm(q - p) >= 0.02 for p in kept):
            kept.append(q)
    Q = np.array(kept)
    hull = Polytope.from_vertices(Q)
    grow = draw(st.sampled_from([1.0, 1.5]))
    U = hull if grow == 1.0 else Polytope.from_vertices(grow * hull.vertices)
    return Q, U


def _cells_setup(Q, W, U):
    rule = RoundingRule(Q, W)
    return rule, rule.cells(U)


def _brute_force_check(rule: RoundingRule, u: np.ndarray) -> None:
    q = rule(u)
    idx = rule.index(u)
    assert np.array_equal(q, rule.Q[idx])
    d = u[:, None, :] - rule.Q[None, :, :]
    cost = np.einsum("kni,ij,knj->kn", d, rule.W, d)  # (u - q)' W (u - q), all q in Q
    chosen = cost[np.arange(len(u)), idx]
    # Ties aside, the chosen point is a minimizer: its cost is <= every other cost up
    # to rounding. The library expands ||u-q||_W^2 = u'Wu - 2u'Wq + q'Wq, whose float
    # error is ~1e-16 x (costs <= ~200 here); 1e-12 x max(1, cost) is a safe bound.
    assert np.all(chosen <= cost.min(axis=1) + 1e-12 * np.maximum(1.0, cost.max(axis=1)))


# --------------------------------------------------------------------------- case-study Q

@pytest.mark.parametrize("uname", sorted(RELAXED_SETS))
@given(W=spd_weights(), data=st.data())
def test_rule_is_brute_force_argmin(uname, W, data):
    U = RELAXED_SETS[uname]
    rule = RoundingRule(CASE_Q, W)
    u = data.draw(points_in(U, 40))
    _brute_force_check(rule, u)
    # Vectorization over leading axes: a (2, 20, 2) batch gives the same answer.
    assert np.array_equal(rule(u.reshape(2, 20, 2)).reshape(40, 2), rule(u))
    # One input at a time (the closed loop's fast path): the same points of Q.
    assert np.array_equal(np.array([rule(v) for v in u]), rule(u))
    assert [int(rule.index(v)) for v in u] == rule.index(u).tolist()


def test_returned_points_cannot_change_q():
    """q(u) of a single u is a row of Q itself (no copy): Q is read-only, so a caller that
    writes into it gets an error instead of changing the rule."""
    rule = RoundingRule(CASE_Q, np.eye(2))
    q = rule(np.array([0.3, -0.2]))
    with pytest.raises(ValueError, match="read-only"):
        q[0] = 5.0
    assert np.array_equal(rule.Q, CASE_Q)


@settings(max_examples=HEAVY)
@given(uname=st.sampled_from(sorted(RELAXED_SETS)), W=spd_weights(), data=st.data())
def test_error_and_cells(uname, W, data):
    U = RELAXED_SETS[uname]
    rule, cells = _cells_setup(CASE_Q, W, U)
    E = rule.error_set(U)
    u = data.draw(points_in(U, 20))
    idx = rule.index(u)
    # (2) the rounding error lies in the error set W of (9) (geometry slack 1e-9).
    assert np.all(E.contains(rule.error(u), GEOM_TOL))
    assert np.array_equal(rule.error(u), u - rule(u))
    # (3) u lies in the cell of the point it is rounded to.
    for j, x in zip(idx, u):
        assert cells[j].contains(x, GEOM_TOL)[0]
    # cell(j, U) alone is the same polytope as cells(U)[j] (same vertices, 1e-9).
    j = data.draw(st.integers(0, len(CASE_Q) - 1))
    assert _same_point_sets(rule.cell(j, U).vertices, cells[j].vertices, GEOM_TOL)
    _check_partition(rule, cells, U, u, data)


def _same_point_sets(X, Y, tol):
    D = np.max(np.abs(X[:, None, :] - Y[None, :, :]), axis=2)
    return bool(np.all(D.min(axis=1) <= tol) and np.all(D.min(axis=0) <= tol))


def _check_partition(rule, cells, U, u, data) -> None:
    # (4a) the cells cover U: every sample lies in at least one cell.
    inside = np.array([c.contains(u, GEOM_TOL) for c in cells])
    assert np.all(inside.any(axis=0))
    # Each cell lies in U and contains its own point of Q.
    for c, q in zip(cells, rule.Q):
        assert U.contains_polytope(c, GEOM_TOL)
        assert c.contains(q, GEOM_TOL)[0]
    # (4b) areas add up: sum of Qhull areas of the cells = area of U. Cell vertices are
    # exact to ~1e-12, so the areas agree to ~1e-11 relative; 1e-9 relative is safe.
    areas = [ConvexHull(c.vertices).volume for c in cells]
    assert sum(areas) == pytest.approx(ConvexHull(U.vertices).volume, rel=1e-9)
    # (4c) interiors are disjoint: a point strictly inside one cell (a random convex
    # combination of its vertices pulled 1 % towards the vertex mean, which is interior
    # because every cell is full-dimensional) is not strictly inside another one.
    for j, c in enumerate(cells):
        w = data.draw(hnp.arrays(np.float64, len(c.vertices), elements=st.floats(0.0, 1.0),
                                 fill=st.nothing()))
        x = _combine(w[None], c.vertices)[0]
        x = 0.99 * x + 0.01 * c.vertices.mean(axis=0)
        slack = np.max(c.A @ x - c.b)
        assert slack < 0  # strictly inside its own cell
        for k, other in enumerate(cells):
            if k != j:
                # "strictly inside" = every row satisfied with margin > 1e-9.
                assert np.max(other.A @ x - other.b) >= -GEOM_TOL


@pytest.mark.parametrize("uname", sorted(RELAXED_SETS))
def test_identity_weight_cells_are_hand_derived(uname):
    # With W = I the cells of the grid Q are the boxes [q_e -+ 1/2] x [q_a -+ 1/4] (cut
    # at the grid's mid-lines), clipped to U; their union is U.
    U = RELAXED_SETS[uname]
    rule = RoundingRule(CASE_Q, np.eye(2))
    cells = rule.cells(U)
    lo_u, hi_u = U.vertices.min(axis=0), U.vertices.max(axis=0)
    for c, q in zip(cells, CASE_Q):
        lo = np.where(q == CASE_Q.min(axis=0), -np.inf, q - [0.5, 0.25])
        hi = np.where(q == CASE_Q.max(axis=0), np.inf, q + np.array([0.5, 0.25]))
        # The cell's bounding box is the clipped grid box (float vertices: 1e-9).
        np.testing.assert_allclose(c.vertices.min(axis=0), np.maximum(lo, lo_u), atol=GEOM_TOL)
        np.testing.assert_allclose(c.vertices.max(axis=0), np.minimum(hi, hi_u), atol=GEOM_TOL)
    if uname == "conv(Q)":
        # Then the error set is [-1/2, 1/2] x [-1/4, 1/4] (largest error half a step).
        E = rule.error_set(U)
        np.testing.assert_allclose(E.vertices.min(axis=0), [-0.5, -0.25], atol=GEOM_TOL)
        np.testing.assert_allclose(E.vertices.max(axis=0), [0.5, 0.25], atol=GEOM_TOL)


def test_ties_go_to_the_first_point():
    # u = (1/2, 1/4) is at squared distance 1/4 + 1/16 from the four grid points (0, 0),
    # (0, 1/2), (1, 0), (1, 1/2) (all costs exact in binary). Q is ordered q_e-major, so
    # (0, 0) comes first among them; the rule documents "ties: the first point of Q".
    rule = RoundingRule(CASE_Q, np.eye(2))
    u = np.array([0.5, 0.25])
    tied = [i for i, q in enumerate(CASE_Q) if np.sum((u - q) ** 2) == 0.3125]
    assert len(tied) == 4
    assert rule.index(u) == min(tied)
    assert np.array_equal(rule(u), [0.0, 0.0])


# --------------------------------------------------------------------------- generic Q

@settings(max_examples=HEAVY)
@given(QU=generic_input_sets(), W=spd_weights(), data=st.data())
def test_generic_input_set(QU, W, data):
    Q, U = QU
    rule, cells = _cells_setup(Q, W, U)
    u = data.draw(points_in(U, 20))
    _brute_force_check(rule, u)
    E = rule.error_set(U)
    assert np.all(E.contains(rule.error(u), GEOM_TOL))
    for j, x in zip(rule.index(u), u):
        assert cells[j].contains(x, GEOM_TOL)[0]
    _check_partition(rule, cells, U, u, data)


# --------------------------------------------------------------------------- m = 1

@st.composite
def one_dim_sets(draw):
    """Sorted distinct Q in R with min < 0 < max (gaps >= 0.05), U = [lo, hi] >= conv Q."""
    neg = draw(st.lists(st.floats(-2.0, -0.05), min_size=1, max_size=3, unique=True))
    pos = draw(st.lists(st.floats(0.05, 2.0), min_size=1, max_size=3, unique=True))
    zero = draw(st.booleans())
    q = np.sort(np.r_[neg, [0.0] if zero else [], pos])
    q = q[np.r_[True, np.diff(q) >= 0.05]]
    grow = draw(st.floats(0.0, 1.0))
    return q, q[0] - grow, q[-1] + grow


@given(q_lo_hi=one_dim_sets(), w=st.floats(0.1, 10.0), data=st.data())
def test_one_dimensional_rule(q_lo_hi, w, data):
    q, lo, hi = q_lo_hi
    rule = RoundingRule(q[:, None], [[w]])
    U = Polytope.from_vertices([[lo], [hi]])
    # Hand-derived: in 1-D the weight is irrelevant and the cells are the intervals
    # between the midpoints of consecutive points, clipped to [lo, hi].
    mids = 0.5 * (q[1:] + q[:-1])
    bounds = np.r_[lo, mids, hi]
    cells = rule.cells(U)
    for j, c in enumerate(cells):
        np.testing.assert_allclose(np.sort(c.vertices.ravel()), bounds[j:j + 2], atol=GEOM_TOL)
    # Error set: [min_j (bounds_j - q_j), max_j (bounds_{j+1} - q_j)].
    E = rule.error_set(U)
    np.testing.assert_allclose(
        np.sort(E.vertices.ravel()),
        [np.min(bounds[:-1] - q), np.max(bounds[1:] - q)], atol=GEOM_TOL)
    u = data.draw(hnp.arrays(np.float64, 30, elements=st.floats(lo, hi), fill=st.nothing()))
    _brute_force_check(rule, u[:, None])
    # Nearest point: |u - q(u)| <= |u - q_j| for all j (float, 1e-12 slack).
    err = np.abs(rule.error(u[:, None]).ravel())
    assert np.all(err <= np.abs(u[:, None] - q[None]).min(axis=1) + 1e-12)
    assert np.all(E.contains(rule.error(u[:, None]), GEOM_TOL))


def test_one_dimensional_example():
    # Q = {-1, 0, 2}, U = [-1, 2]: cells [-1, -1/2], [-1/2, 1], [1, 2]; errors in
    # [0, 1/2], [-1/2, 1], [-1, 0], so the error set is [-1, 1] (hand-derived).
    rule = RoundingRule([[-1.0], [0.0], [2.0]], [[1.0]])
    U = Polytope.from_vertices([[-1.0], [2.0]])
    got = [np.sort(c.vertices.ravel()) for c in rule.cells(U)]
    np.testing.assert_allclose(np.array(got), [[-1, -0.5], [-0.5, 1], [1, 2]], atol=GEOM_TOL)
    np.testing.assert_allclose(np.sort(rule.error_set(U).vertices.ravel()), [-1, 1],
                               atol=GEOM_TOL)
    assert rule([[0.99], [1.01], [-0.6]]).ravel().tolist() == [0.0, 2.0, -1.0]


# --------------------------------------------------------------------------- validation

GOOD_W = np.eye(2)


@pytest.mark.parametrize(
    "Q, match",
    [
        (np.array([0.0, 1.0, -1.0]), r"\(N, m\) array"),                 # 1-D array
        (np.zeros((1, 2)), r"N >= 2"),                                   # one point
        (np.zeros((3, 0)), r"\(N, m\) array"),                           # m = 0
        (np.zeros((2, 2, 2)), r"\(N, m\) array"),                        # 3-D array
        (np.array([[np.nan, 0], [1, 0], [-1, 1], [-1, -1]]), "finite"),
        (np.array([[np.inf, 0], [1, 0], [-1, 1], [-1, -1]]), "finite"),
        (np.array([[1.0, 0], [1, 0], [-1, 1], [-1, -1]]), "distinct"),
        (np.array([[1.0, 1], [2, 1], [1, 2]]), "interior"),              # 0 outside conv Q
        (np.array([[0.0, 0], [1, 0], [0, 1], [1, 1]]), "interior"),      # 0 a vertex
        (np.array([[-1.0, 0], [1, 0], [0, 1], [-1, 1]]), "interior"),    # 0 on an edge
        (np.array([[-1.0, 0], [1, 0], [0.5, 0]]), "interior"),           # flat conv Q
        (np.array([[-1.0, -1], [1, 1], [0.5, 0.5]]), "interior"),        # flat, diagonal
        (np.array([[0.0], [1.0]]), "interior"),                          # 1-D, 0 a vertex
    ],
)
def test_invalid_input_set(Q, match):
    m = Q.shape[-1] if Q.ndim == 2 and Q.shape[-1] > 0 else 2
    with pytest.raises(ValueError, match=match):
        RoundingRule(Q, np.eye(m))


@pytest.mark.parametrize(
    "W, match",
    [
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive definite"),   # eigenvalues 3, -1
        (np.array([[1.0, 0.0], [0.0, 0.0]]), "positive definite"),   # singular
        (np.zeros((2, 2)), "positive definite"),
        (-np.eye(2), "positive definite"),
        (np.eye(3), r"shape \(2, 2\)"),
        (np.ones(2), r"shape \(2, 2\)"),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), "finite"),
        (np.array([[np.inf, 0.0], [0.0, 1.0]]), "finite"),
    ],
)
def test_invalid_weight(W, match):
    with pytest.raises(ValueError, match=match):
        RoundingRule(CASE_Q, W)


def test_invalid_relaxed_set():
    rule = RoundingRule(CASE_Q, GOOD_W)
    small = Polytope.from_vertices(0.5 * CASE_Q)  # misses the corners of conv(Q)
    with pytest.raises(ValueError, match="contain conv"):
        rule.cells(small)
    with pytest.raises(ValueError, match="contain conv"):
        rule.error_set(small)
    shifted = Polytope.from_vertices(CASE_Q + np.array([0.1, 0.0]))
    with pytest.raises(ValueError, match="contain conv"):
        rule.error_set(shifted)
    cube = Polytope.from_vertices(np.array(np.meshgrid(*[[-2.0, 2.0]] * 3)).reshape(3, -1).T)
    with pytest.raises(ValueError, match=r"R\^3 but Q in R\^2"):
        rule.cells(cube)
    with pytest.raises(ValueError, match=r"R\^3 but Q in R\^2"):
        rule.error_set(cube)
    half = Polytope.from_halfspaces([[1.0, 0.0]], [2.0], bounded=False)
    with pytest.raises(ValueError, match="bounded"):
        rule.cells(half)


def test_invalid_u_shape():
    rule = RoundingRule(CASE_Q, GOOD_W)
    with pytest.raises(ValueError, match="last dimension 2"):
        rule(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="last dimension 2"):
        rule.error(np.zeros(3))


# --------------------------------------------------------------------------- near-diagonal W

def _brute_force_vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices of a bounded 2-D {A x <= b}: all feasible pairwise row intersections.

    Independent of Qhull and cdd; duplicates merged at 1e-13 only (float noise of a
    2x2 solve on unit-scale rows), so vertices 1e-7 apart stay distinct.
    """
    pts = []
    for i in range(len(b)):
        for j in range(i + 1, len(b)):
            M = A[[i, j]]
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            x = np.linalg.solve(M, b[[i, j]])
            if np.all(A @ x <= b + 1e-12):
                pts.append(x)
    out: list[np.ndarray] = []
    for p in pts:
        if all(np.max(np.abs(p - q)) > 1e-13 for q in out):
            out.append(p)
    return np.array(out)


def _true_cell(rule: RoundingRule, j: int, U: Polytope) -> np.ndarray:
    Q, W = rule.Q, rule.W
    others = np.delete(np.arange(len(Q)), j)
    qWq = np.einsum("ij,jk,ik->i", Q, W, Q)
    A = np.vstack([U.A, 2.0 * (Q[others] - Q[j]) @ W])
    b = np.r_[U.b, qWq[others] - qWq[j]]
    return _brute_force_vertices(A, b)


NEAR_DIAGONAL_W = np.array([[1.0, 1e-6], [1e-6, 1.0]])  # SPD, eigenvalues 1 +- 1e-6


def test_brute_force_cells_partition_u():
    # Sanity check of the oracle itself (so the near-diagonal tests below fail for the
    # right reason): the brute-force cells of the near-diagonal W tile U (area 1e-12 rel.).
    U = RELAXED_SETS["conv(Q)"]
    rule = RoundingRule(CASE_Q, NEAR_DIAGONAL_W)
    areas = [ConvexHull(_true_cell(rule, j, U)).volume for j in range(len(CASE_Q))]
    assert sum(areas) == pytest.approx(ConvexHull(U.vertices).volume, rel=1e-12)


def test_cells_tile_u_for_nearly_diagonal_weight():
    U = RELAXED_SETS["conv(Q)"]
    rule = RoundingRule(CASE_Q, NEAR_DIAGONAL_W)
    for j, c in enumerate(rule.cells(U)):
        # Same vertex set as the brute-force cell (1e-9, the geometry slack).
        assert _same_point_sets(c.vertices, _true_cell(rule, j, U), GEOM_TOL)


def test_error_set_bounds_errors_for_nearly_diagonal_weight():
    U = RELAXED_SETS["conv(Q)"]
    rule = RoundingRule(CASE_Q, NEAR_DIAGONAL_W)
    E = rule.error_set(U)
    for j, q in enumerate(CASE_Q):
        V = _true_cell(rule, j, U)
        # Points of cell j just inside its true vertices (pulled 1e-12 towards q_j,
        # which lies in the cell): they round to q_j or a tied neighbour.
        u = V + 1e-12 * (q - V)
        assert np.all(E.contains(rule.error(u), GEOM_TOL))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("method", ["__call__", "index", "error"])
def test_non_finite_u_is_refused(bad, method):
    """A NaN or infinite relaxed input is refused, not rounded to the first point of Q."""
    rule = RoundingRule(CASE_Q, np.eye(2))
    call = getattr(rule, method)
    for u in (np.array([[bad, 0.0]]), np.array([0.3, bad]), np.array([[0.1, 0.2], [bad, bad]])):
        with pytest.raises(ValueError, match="u must be finite"):
            call(u)


@pytest.mark.parametrize("u", [0.5, "a", [[0.1, 0.2, 0.3]], np.zeros((0, 3))])
def test_mis_shaped_or_non_numeric_u_is_refused(u):
    rule = RoundingRule(CASE_Q, np.eye(2))
    with pytest.raises(ValueError, match=r"^u must"):
        rule(u)
