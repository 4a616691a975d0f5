"""Problem (10) on the case study's plant (the core fixture ``plant``): certificate, the
properties of Theorem 1, the line search, bad inputs."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softland.polyhedra import Polytope
from softland.synthesis import (
    InfeasibleDesignError,
    Problem10,
    Template10,
    design_weight,
    likely_active_rows,
)
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT

# Clarabel solves to ~1e-9; constraints re-evaluated in numpy hold to 1e-7 relative.
TOL = 1e-7


@pytest.fixture(scope="module")
def cover(plant):
    return plant.cover


@pytest.fixture(scope="module")
def U0(plant):
    return Polytope.from_vertices(plant.Q)


@pytest.fixture(scope="module")
def design0(plant, cover, U0):
    return design_weight(cover, plant.X, U0)


def _ellipsoid_boundary(P, num=64):
    """Points x with x'Px = 1 (for n = 3: a Fibonacci sphere mapped by L^-T)."""
    k = np.arange(num) + 0.5
    phi, theta = np.arccos(1 - 2 * k / num), np.pi * (1 + 5**0.5) * k
    z = np.c_[np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)]
    return np.linalg.solve(np.linalg.cholesky(P).T, z.T).T


def test_certificate_holds(design0):
    assert design0.certificate.margin >= -TOL
    assert 0.0 < design0.alpha < 1.0
    assert np.all(np.linalg.eigvalsh(design0.W) > 0)
    assert np.all(np.linalg.eigvalsh(design0.P) > 0)


def test_ellipsoid_in_state_and_input_sets(plant, U0, design0):
    """E(P*) inside X (10c) and F* E(P*) inside U (10d): support functions and samples."""
    Xinv = np.linalg.inv(design0.P)
    # Support of E(P) in direction h is sqrt(h' P^-1 h).
    assert np.all(np.sqrt(np.einsum("ij,jk,ik->i", plant.X.A, Xinv, plant.X.A))
                  <= plant.X.b * (1 + TOL))
    G = U0.A @ design0.F
    assert np.all(np.sqrt(np.einsum("ij,jk,ik->i", G, Xinv, G)) <= U0.b * (1 + TOL))
    x = _ellipsoid_boundary(design0.P)
    assert np.all(plant.X.contains(x, tol=1e-7))
    assert np.all(U0.contains(x @ design0.F.T, tol=1e-7))


def test_s_procedure_in_P_W_form(cover, design0):
    """Independent form of (10b): diag((1-a)P, aW) - [A+BF, B]' P [A+BF, B] >= 0."""
    a, P, W, F = design0.alpha, design0.P, design0.W, design0.F
    for A, B in zip(cover.A, cover.B):
        M = np.hstack([A + B @ F, B])
        S = np.block([[(1 - a) * P, np.zeros((3, 2))], [np.zeros((2, 3)), a * W]]) - M.T @ P @ M
        assert np.linalg.eigvalsh(S)[0] >= -TOL * np.linalg.norm(S, 2)


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1))
def test_ellipsoid_is_invariant_under_time_varying_xi_and_errors(cover, design0, seed):
    """Corollary 2: x in E(P*), w in E(W*), xi(k) anywhere in the simplex => stays in E(P*)."""
    rng = np.random.default_rng(seed)
    P, W, F = design0.P, design0.W, design0.F
    Lp, Lw = np.linalg.cholesky(P), np.linalg.cholesky(W)
    z = rng.normal(size=3)
    x = np.linalg.solve(Lp.T, z / np.linalg.norm(z) * rng.random() ** (1 / 3))
    for _ in range(30):
        xi = rng.dirichlet(np.full(len(cover), 0.3))
        A, B = cover.realization(xi)
        v = rng.normal(size=2)
        w = np.linalg.solve(Lw.T, v / np.linalg.norm(v) * np.sqrt(rng.random()))
        x = A @ x + B @ (F @ x - w)  # q = u - w with u = F x
        assert x @ P @ x <= 1.0 + 1e-7


def test_line_search_agrees_with_a_dense_grid(plant, cover, U0, design0):
    """The golden-section optimum is not beaten by a 25-point grid (by more than 2e-3)."""
    prob = Problem10(cover, plant.X, U0)
    grid = [prob.solve(a)[0] for a in np.linspace(0.02, 0.98, 25)]
    assert design0.logdet_Y >= max(grid) - 2e-3
    evaluated = [p["logdet_Y"] for p in design0.alpha_curve if p["logdet_Y"] is not None]
    assert design0.logdet_Y == pytest.approx(max(evaluated))


def test_scalar_case_against_its_closed_form():
    """x+ = u - w, |x| <= 1, |u| <= 1: (10b) needs y <= alpha (s - z^2/((1-alpha) s)).

    With s = P^-1 <= 1 the optimum is z = 0, s = 1, y = alpha: so W* = 1/alpha* and
    alpha* sits at the upper end of the search interval.
    """
    sys1 = PolytopicSystem(np.zeros((1, 1, 1)), np.ones((1, 1, 1)))
    box = Polytope.from_halfspaces([[1.0], [-1.0]], [1.0, 1.0])
    d = design_weight(sys1, box, box)
    assert d.alpha >= 0.99 - 5e-3
    assert d.W[0, 0] == pytest.approx(1.0 / d.alpha, rel=1e-5)
    assert d.P[0, 0] == pytest.approx(1.0, rel=1e-5)


def test_infeasible_problem_raises_clear_error():
    """x+ = 1.5 x + 0.01 u with |u| <= 0.01, |x| <= 1 cannot be held in any ellipsoid."""
    sys1 = PolytopicSystem(np.full((1, 1, 1), 1.5), np.full((1, 1, 1), 0.01))
    X = Polytope.from_halfspaces([[1.0], [-1.0]], [1.0, 1.0])
    U = Polytope.from_halfspaces([[1.0], [-1.0]], [0.01, 0.01])
    with pytest.raises(InfeasibleDesignError, match="infeasible"):
        design_weight(sys1, X, U)


def test_bad_inputs(plant, cover, U0):
    shifted = Polytope.from_halfspaces(plant.X.A, plant.X.b - 10.0, bounded=False)
    with pytest.raises(ValueError, match="interior of X"):
        Problem10(cover, shifted, U0)
    with pytest.raises(ValueError, match="R\\^2"):
        Problem10(cover, plant.X, Polytope.from_halfspaces([[1.0], [-1.0]], [1.0, 1.0]))
    nan_U = Polytope(U0.A, np.where(np.arange(len(U0.b)) == 0, np.nan, U0.b))
    with pytest.raises(ValueError, match="rows of U must be finite"):
        Problem10(cover, plant.X, nan_U)
    with pytest.raises(ValueError, match="working must index range"):
        Problem10(cover, plant.X, U0, working=[0, len(cover)])
    with pytest.raises(ValueError, match="rows must index range"):
        Problem10(cover, plant.X, U0, rows=[-1])
    prob = Problem10(cover, plant.X, U0)
    # alpha = 0 or 1 leaves a diagonal block of (10b) zero: no design, whatever the solver says.
    for alpha in (0.0, 1.0, -0.5, float("nan")):
        with pytest.raises(ValueError, match="alpha in \\(0, 1\\)"):
            prob.solve(alpha)
    with pytest.raises(ValueError, match="no certified solution"):
        prob.active(0.5)


def test_the_design_reports_the_lmis_active_at_alpha_star(plant, cover, U0, design0):
    """The working set returned is that of alpha*, not of the last alpha the search tried."""
    prob = Problem10(cover, plant.X, U0)
    _, sol, _ = prob.solve(design0.alpha)
    cert = sol[3]
    active = tuple(np.flatnonzero(cert.invariance < DEFAULT.sdp_active).tolist())
    assert design0.working == active
    assert design0.certificate.invariance[list(active)].max() < DEFAULT.sdp_active


@pytest.fixture(scope="module")
def full_and_reduced(plant, cover, U0, design0):
    """Problem (10) at alpha* with every LMI (10b) handed to Clarabel, and with the
    working set that the line search ended with."""
    full = Problem10(cover, plant.X, U0)
    # A first solve hands Clarabel every LMI (10b) and (10d) (all 44 systems).
    assert full.working == tuple(range(len(cover)))
    assert full.rows == tuple(range(len(U0.b)))
    value_full, sol_full, _ = full.solve(design0.alpha)
    reduced = Problem10(cover, plant.X, U0, working=design0.working)
    value_red, sol_red, _ = reduced.solve(design0.alpha)
    return (value_full, sol_full), (value_red, sol_red), reduced


def test_working_set_solves_the_full_problem(cover, design0, full_and_reduced):
    """The reduced problem is a relaxation whose solution meets every LMI of (10): its
    optimum is the full problem's (to Clarabel's accuracy: log det Y to ~1e-8; W*
    only to ~sqrt of that, the objective being flat at the optimum)."""
    (v_full, s_full), (v_red, s_red), reduced = full_and_reduced
    assert len(design0.working) < len(cover)
    out = np.setdiff1d(np.arange(len(cover)), reduced.working)
    assert np.all(s_red[3].invariance[out] >= 0.0)
    assert s_red[3].margin >= -TOL
    assert v_red == pytest.approx(v_full, abs=1e-7)
    W_full, W_red = np.linalg.inv(s_full[1]), np.linalg.inv(s_red[1])
    assert np.max(np.abs(W_red - W_full)) <= 1e-4 * np.max(np.abs(W_full))


def test_working_set_grows_from_one_system(plant, cover, U0, design0, full_and_reduced):
    """Started from a single LMI (10b), the violated ones are added until none is."""
    (v_full, _), _, _ = full_and_reduced
    prob = Problem10(cover, plant.X, U0, working=[0])
    value, sol, _ = prob.solve(design0.alpha)
    assert sol[3].margin >= -TOL
    assert value == pytest.approx(v_full, abs=1e-7)
    assert set(design0.working) <= set(range(len(cover)))


def test_vectorized_certificate_matches_the_block_matrices(plant, cover, U0, design0):
    """Certificate's batched eigenvalues against (10b) and (10d) assembled by np.block."""
    prob = Problem10(cover, plant.X, U0)
    a, X, Y, Z = design0.alpha, np.linalg.inv(design0.P), np.linalg.inv(design0.W), \
        design0.F @ np.linalg.inv(design0.P)
    cert = prob.certificate(a, X, Y, Z)
    n, m = cover.n, cover.m

    def rel(M):
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
        return ev[0] / np.linalg.norm(M, 2)

    for i in (0, 7, len(cover) - 1):
        A, B = cover.A[i], cover.B[i]
        M = np.block([[(1 - a) * X, np.zeros((n, m)), (A @ X + B @ Z).T],
                      [np.zeros((m, n)), a * Y, (B @ Y).T],
                      [A @ X + B @ Z, B @ Y, X]])
        assert cert.invariance[i] == pytest.approx(rel(M), abs=1e-12)
    for j, (g, k) in enumerate(zip(U0.A, U0.b)):
        L = np.block([[np.array([[k**2]]), (g @ Z)[None, :]], [(g @ Z)[:, None], X]])
        assert cert.input[j] == pytest.approx(rel(L), abs=1e-12)


def _direct_problem10(cover, X, U, alpha, working, rows):
    """Problem (10) with the LMIs (10b) of ``working`` and (10d) of ``rows`` written out in
    cvxpy and compiled on its own (no template, no parameters): the reference."""
    n, m = cover.n, cover.m
    Xv, Yv = cp.Variable((n, n), symmetric=True), cp.Variable((m, m), symmetric=True)
    Zv = cp.Variable((m, n))
    cons = []
    for i in working:
        A, B = cover.A[i], cover.B[i]
        cons.append(cp.bmat([[(1 - alpha) * Xv, np.zeros((n, m)), (A @ Xv + B @ Zv).T],
                             [np.zeros((m, n)), alpha * Yv, (B @ Yv).T],
                             [A @ Xv + B @ Zv, B @ Yv, Xv]]) >> 0)
    cons += [h @ Xv @ h <= k**2 for h, k in zip(X.A, X.b)]
    cons += [cp.bmat([[np.array([[U.b[r] ** 2]]), (U.A[r] @ Zv)[None, :]],
                      [(U.A[r] @ Zv)[:, None], Xv]]) >> 0 for r in rows]
    prob = cp.Problem(cp.Maximize(cp.log_det(Yv)), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)
    return prob.value, Yv.value


OPTS = {"max_iter": 200, "tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9}


@pytest.mark.parametrize("working, rows", [((0, 1, 2, 3), (0, 1)), ((5, 17, 40), (0, 1, 2, 3))])
def test_a_template_slice_is_the_reduced_problem(plant, cover, U0, design0, working, rows):
    """Slicing the compiled template to a working set gives the optimum of that reduced
    problem compiled on its own (log det Y to 1e-7, W to 1e-4 relative: the objective
    is flat at the optimum)."""
    template = Template10(cover, plant.X)
    value, (_, Y, _), status = template.solve(design0.alpha, U0, working, rows, OPTS)
    ref_value, ref_Y = _direct_problem10(cover, plant.X, U0, design0.alpha, working, rows)
    assert status == "optimal"
    assert value == pytest.approx(ref_value, abs=1e-7)
    W, ref_W = np.linalg.inv(Y), np.linalg.inv(ref_Y)
    assert np.max(np.abs(W - ref_W)) <= 1e-4 * np.max(np.abs(ref_W))


def test_a_template_solve_does_not_depend_on_its_history_or_capacity(plant, cover, U0, design0):
    """A fresh template and a larger one that solved other problems first give the same
    solution (the sliced data are the same cone for cone): to 1e-12."""
    a, working, rows = design0.alpha, design0.working, (0, 1, 2, 3)
    fresh = Template10(cover, plant.X)
    _, (X1, Y1, Z1), _ = fresh.solve(a, U0, working, rows, OPTS)
    used = Template10(cover, plant.X, capacity=24)
    used.solve(0.2, U0, range(len(cover)), rows, OPTS)
    used.solve(a, U0, (0,), (1,), OPTS)
    _, (X2, Y2, Z2), _ = used.solve(a, U0, working, rows, OPTS)
    for M1, M2 in ((X1, X2), (Y1, Y2), (Z1, Z2)):
        assert np.max(np.abs(M1 - M2)) <= 1e-12 * max(1.0, np.max(np.abs(M1)))


def test_a_template_too_small_for_the_rows_is_an_error_naming_them(plant, cover, U0):
    template = Template10(cover, plant.X, capacity=2)
    with pytest.raises(ValueError, match="rows of U"):
        template.solve(0.5, U0, (0,), (0, 1, 2), OPTS)
    template.reserve(3)
    assert template.capacity >= 3


def test_the_input_working_set_changes_the_cost_not_the_optimum(plant, cover, U0, design0):
    """Started from one row of U (10d), the violated rows join until none is: the same
    optimum as with every row (log det Y to 1e-7)."""
    one = design_weight(cover, plant.X, U0, rows_hint=(0,))
    assert abs(one.alpha - design0.alpha) <= DEFAULT.alpha_tol
    assert one.logdet_Y == pytest.approx(design0.logdet_Y, abs=1e-7)
    assert one.certificate.margin >= -TOL
    rows = likely_active_rows(U0, design0)
    assert len(rows) >= 1 and set(rows) <= set(range(len(U0.b)))
