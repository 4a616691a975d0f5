"""Algorithm 2's incremental step (LiftedPolytope.cut) against a full intersection.

The cut is exact: its vertices are those of one Qhull intersection of all its rows. The
references here are that intersection (the same rows) and, where the iterates are
nested exactly (no facet merging), the lifted polytope of the next iterate computed
afresh (:meth:`LiftedPolytope.full`, today's method).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softland import DEFAULT, Polytope, PolytopicSystem, ReducedModel, algorithm2
from softland.invariance import LiftedPolytope, lift_rows, predecessor
from softland.polyhedra import distinct_points, intersect_halfspaces

# Without merging, Omega_{k+1} is inside Omega_k to round-off: the cut is then exact.
EXACT = dataclasses.replace(DEFAULT, rci_merge=0.0)
# Vertices of two computations of one polytope agree to Qhull's precision (~1e-12 on
# these unit-scale sets); 1e-7 leaves room for near-degenerate vertices.
MATCH = 1e-7


def box(*half_widths) -> Polytope:
    d = len(half_widths)
    return Polytope.from_halfspaces(np.vstack([np.eye(d), -np.eye(d)]),
                                    np.r_[half_widths, half_widths])


def same_points(P: np.ndarray, Q: np.ndarray, tol: float = MATCH) -> tuple[float, float]:
    """The farthest point of P from Q and of Q from P (max-norm)."""
    d = np.max(np.abs(P[:, None, :] - Q[None, :, :]), axis=2)
    return float(np.max(np.min(d, axis=1))), float(np.max(np.min(d, axis=0)))


def recount(P: LiftedPolytope, tol=EXACT) -> np.ndarray:
    """Per row of P, its vertices within the activity tolerance, counted afresh."""
    act = P.activity(tol)
    return np.sum(P.V @ P.A.T - P.b >= -act, axis=0)


def plant(seed: int) -> tuple[ReducedModel, Polytope, Polytope, Polytope]:
    """A double integrator (dt = 0.2) whose input gain is one of two random values, with
    |x| <= 1, |u| <= 1 and a rounding error up to a random fraction of the input."""
    rng = np.random.default_rng(seed)
    A = np.array([[1.0, 0.2], [0.0, 1.0]]) + rng.uniform(-0.05, 0.05, (2, 2))
    gains = rng.uniform(0.6, 1.4, 2)
    B = np.array([[0.02], [0.2]])
    systems = PolytopicSystem(np.stack([A, A]), np.stack([g * B for g in gains]))
    return ReducedModel.exact(systems), box(1.0, 1.0), box(1.0), box(rng.uniform(0.0, 0.2))


def iterates(model, X, U, W, k: int, margin: float = 0.0) -> list[Polytope]:
    """Omega_0 = X, ..., Omega_k by today's full step (no merging)."""
    out = [X]
    for _ in range(k):
        out.append(predecessor(out[-1], model, U, W, X, EXACT, margin))
    return out


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_cut_has_the_vertices_of_a_full_intersection_of_its_rows(seed):
    model, X, U, W = plant(seed)
    Omegas = iterates(model, X, U, W, 5)
    P = LiftedPolytope.full(Omegas[0], model, U, W, X, 0.0, EXACT)
    cuts = 0
    for k, Omega in enumerate(Omegas[1:], start=1):
        rows_before = np.vstack([P.A, lift_rows(Omega.A, Omega.b, model, W, 0.0, 1)[0]])
        rhs_before = np.r_[P.b, lift_rows(Omega.A, Omega.b, model, W, 0.0, 1)[1]]
        cut, info = P.cut(Omega, model, W, 0.0, EXACT)
        if cut is None:  # the fallback: the caller intersects afresh, as today
            assert info["method"] == "full"
            P = LiftedPolytope.full(Omega, model, U, W, X, 0.0, EXACT)
            continue
        # The same rows, one Qhull intersection: the same vertices, both directions.
        V, _ = intersect_halfspaces(rows_before, rhs_before, EXACT, rows=False,
                                    check_bounded=False)
        assert max(same_points(cut.V, distinct_points(V))) <= MATCH, (k, info)
        # Nested iterates: the next iterate's own lifted polytope, computed afresh.
        ref = LiftedPolytope.full(Omega, model, U, W, X, 0.0, EXACT)
        assert max(same_points(cut.V, ref.V)) <= MATCH, (k, info)
        # The per-row activity counts carried from step to step are a fresh recount, and
        # every row kept beyond the bounding ones (U's, X's) holds a vertex (the rows it
        # dropped held none: redundant, as the first check confirms).
        assert np.array_equal(cut.count, recount(cut)), (k, info)
        assert np.all(cut.count[cut.bounding:] > 0)
        P, cuts = cut, cuts + (info["method"] == "cut")
    assert cuts >= 1  # the local step ran (these plants cut 6-10 of 20-48 vertices)


def _prism() -> tuple[ReducedModel, Polytope, Polytope]:
    """B = 0: the lifted polytope of Omega is Omega x U (its successor rows are Omega's)."""
    systems = PolytopicSystem(np.eye(2)[None], np.zeros((1, 2, 1)))
    return ReducedModel.exact(systems), box(1.0, 1.0), box(1.0)


def test_a_cut_through_vertices_keeps_them_and_adds_none_twice():
    """Omega = the square cut along its diagonal x1 + x2 <= 0: the new row passes through
    the vertices (1, -1, +-1) and (-1, 1, +-1), where four rows are then active (a
    degenerate vertex in R^3); the triangular prism has 6 vertices."""
    model, X, U = _prism()
    P = LiftedPolytope.full(X, model, U, None, X, 0.0, EXACT)
    assert len(P.V) == 8
    s = np.sqrt(0.5)
    Omega = Polytope.from_halfspaces(np.vstack([X.A, [s, s]]), np.r_[X.b, 0.0])
    cut, info = P.cut(Omega, model, None, 0.0, EXACT)
    assert info["method"] == "cut" and info["cut_vertices"] == 2
    expected = np.array([[x1, x2, u] for x1, x2 in [(1, -1), (-1, 1), (-1, -1)]
                         for u in (-1, 1)], dtype=float)
    assert len(cut.V) == 6 and max(same_points(cut.V, expected)) <= MATCH
    # The diagonal row (twice: with B = 0 its successor row repeats its state row) is
    # active at its four vertices, each counted once, and every count is a fresh recount.
    diagonal = np.flatnonzero(np.all(np.isclose(cut.A[:, :2], [s, s]), axis=1)
                              & np.isclose(cut.A[:, 2], 0.0) & np.isclose(cut.b, 0.0))
    assert len(diagonal) == 2 and np.all(cut.count[diagonal] == 4)
    assert np.array_equal(cut.count, recount(cut))


def test_a_row_that_only_touches_a_vertex_cuts_nothing():
    model, X, U = _prism()
    P = LiftedPolytope.full(X, model, U, None, X, 0.0, EXACT)
    s = np.sqrt(0.5)
    # Built as is: from_halfspaces would drop the row (it is redundant).
    Omega = Polytope(np.vstack([X.A, [s, s]]), np.r_[X.b, 2 * s], X.vertices)
    cut, info = P.cut(Omega, model, None, 0.0, EXACT)
    assert info == {"new_rows": 1, "cut_vertices": 0, "method": "kept"}
    assert max(same_points(cut.V, P.V)) == 0.0


def test_a_cut_of_most_vertices_falls_back_to_the_full_intersection():
    """x1 <= -0.5 cuts 4 of the prism's 8 vertices (half, not more: a local step), and
    x1 + x2 <= -1.5 cuts 6 of 8 (past tol.rci_cut_fraction: the full intersection)."""
    model, X, U = _prism()
    P = LiftedPolytope.full(X, model, U, None, X, 0.0, EXACT)
    half = Polytope.from_halfspaces(np.vstack([X.A, [1.0, 0.0]]), np.r_[X.b, -0.5])
    cut, info = P.cut(half, model, None, 0.0, EXACT)
    assert info["method"] == "cut" and info["cut_vertices"] == 4 and len(cut.V) == 8
    s = np.sqrt(0.5)
    most = Polytope.from_halfspaces(np.vstack([X.A, [s, s]]), np.r_[X.b, -1.5 * s])
    cut, info = P.cut(most, model, None, 0.0, EXACT)
    assert cut is None and info["method"] == "full" and info["cut_vertices"] == 6


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_algorithm2_incremental_and_full_return_the_same_certified_set(seed):
    """With the ledger's merging the iterates are nested only to ~the merge radius, so
    the two sets agree to a few merge radii (measured: 1e-7 at the case study); both
    carry a certificate that holds and lie in X."""
    model, X, U, W = plant(seed)
    runs = [algorithm2(model, X, U, W, DEFAULT, incremental=inc) for inc in (True, False)]
    for r in runs:
        assert r.certificate.holds
        assert np.max(r.C.vertices @ X.A.T - X.b) <= 1e-9
    inc, full = runs
    # Each set's vertices lie within 5 merge radii of the other set (unit rows).
    bound = 5 * DEFAULT.rci_merge
    assert np.max(inc.C.vertices @ full.C.A.T - full.C.b) <= bound
    assert np.max(full.C.vertices @ inc.C.A.T - inc.C.b) <= bound
    assert abs(len(inc.iterations) - len(full.iterations)) <= 1
    assert any(it["method"] == "cut" for it in inc.iterations)


def _polygon_prism(corners: int):
    """B = 0 and Omega a regular polygon with ``corners`` corners of circumradius 1: P is
    Omega x U, with 2 * corners vertices."""
    model, _, U = _prism()
    t = 2 * np.pi * (np.arange(corners) + 0.5) / corners
    H = np.c_[np.cos(t), np.sin(t)]
    Omega = Polytope.from_halfspaces(H, np.full(corners, np.cos(np.pi / corners)))
    return model, Omega, U


def test_a_cut_estimated_on_a_sample_to_cut_most_vertices_falls_back_unscanned():
    """Past twice the sample size the cut share is first estimated on every k-th vertex:
    x1 <= -0.5 cuts two thirds of a 2,400-corner prism's 4,800 vertices, so the step
    falls back without the full scan; x1 <= 0.9 cuts a seventh and is cut locally, with
    the vertices of a full intersection of the same rows."""
    model, Omega, U = _polygon_prism(2400)
    P = LiftedPolytope.full(Omega, model, U, None, Omega, 0.0, EXACT)
    assert len(P.V) == 4800
    most = Polytope.from_halfspaces(np.vstack([Omega.A, [1.0, 0.0]]), np.r_[Omega.b, -0.5])
    cut, info = P.cut(most, model, None, 0.0, EXACT)
    assert cut is None and info["method"] == "full" and "sample" in info["why"]
    assert info["cut_share"] == pytest.approx(2 / 3, abs=0.01)
    assert "cut_vertices" not in info  # the full scan did not run
    few = Polytope.from_halfspaces(np.vstack([Omega.A, [1.0, 0.0]]), np.r_[Omega.b, 0.9])
    cut, info = P.cut(few, model, None, 0.0, EXACT)
    assert info["method"] == "cut"
    assert info["cut_vertices"] == pytest.approx(4800 * np.arccos(0.9) / np.pi, abs=4)
    ref = LiftedPolytope.full(few, model, U, None, Omega, 0.0, EXACT)
    assert len(cut.V) == len(ref.V) and max(same_points(cut.V, ref.V)) <= MATCH


def test_a_failed_local_intersection_falls_back_with_qhulls_first_line(monkeypatch):
    """Qhull's error in the local step is not joggled away: the step falls back to the
    full intersection and says why in Qhull's first line, and Algorithm 2 still returns
    the set the full iteration returns."""
    import softland.invariance as invariance
    from softland.polyhedra import GeometryError

    model, X, U = _prism()
    P = LiftedPolytope.full(X, model, U, None, X, 0.0, EXACT)
    real = invariance.intersect_halfspaces

    def failing(A, b, tol, **kw):
        if kw.get("joggle") is False:  # only the local step passes joggle=False
            raise GeometryError("QH6271 qhull precision error\nlong diagnostic dump")
        return real(A, b, tol, **kw)

    monkeypatch.setattr(invariance, "intersect_halfspaces", failing)
    half = Polytope.from_halfspaces(np.vstack([X.A, [1.0, 0.0]]), np.r_[X.b, -0.5])
    cut, info = P.cut(half, model, None, 0.0, EXACT)
    assert cut is None and info["method"] == "full"
    assert info["why"] == "local intersection: QH6271 qhull precision error"
    model, X, U, W = plant(0)
    inc = algorithm2(model, X, U, W, DEFAULT)
    full = algorithm2(model, X, U, W, DEFAULT, incremental=False)
    assert all(it["method"] in ("full", "kept") for it in inc.iterations)
    assert inc.certificate.holds and len(inc.iterations) == len(full.iterations)
    # Both intersect all rows at every step: one set, to round-off.
    assert np.max(inc.C.vertices @ full.C.A.T - full.C.b) <= 1e-9
    assert np.max(full.C.vertices @ inc.C.A.T - inc.C.b) <= 1e-9
