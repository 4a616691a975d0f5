"""Pre (12), Algorithm 2, the certificate and the admissible set (13) on the case study's
plant (the committed design and its inputs)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from softland.invariance import (
    ReducedModel,
    algorithm2,
    certify,
    predecessor,
    predecessor_lifted,
    vertex_lps,
)
from softland.polyhedra import Polytope
from softland.study.case_study import CaseStudy
from softland.study.vehicle import discrete_model, sample_parameters
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT

# Membership in C after one step: C's rows are unit-norm; the certificate guarantees a
# margin of its min slack (~8e-4), so 1e-9 only absorbs floating-point error.
MEMBER = 1e-9
EXACT = dataclasses.replace(DEFAULT, rci_merge=0.0)


def box(*half_widths) -> Polytope:
    d = len(half_widths)
    A = np.vstack([np.eye(d), -np.eye(d)])
    return Polytope.from_halfspaces(A, np.r_[half_widths, half_widths])


def _admissible_input(design, x):
    """Some u in U with (x, u) in C_xu (an LP on the exported rows), or None."""
    G = design.C_xu.A
    res = linprog(np.zeros(2), A_ub=G[:, 3:], b_ub=design.C_xu.b - G[:, :3] @ x,
                  bounds=[(None, None)] * 2, method="highs")
    return res.x if res.status == 0 else None


@pytest.fixture(scope="module")
def design(offline):
    return offline


def test_case_study_set_is_certified(offline):
    cert = offline.rci.certificate
    assert cert.holds and cert.min_slack > 0.0
    C, X = offline.rci.C, offline.X
    # C lies in X and in X_rci: every vertex, to round-off (X's rows are rows of C).
    assert np.all(X.contains(C.vertices, tol=1e-12))
    assert np.all(offline.rci.X_rci.contains(C.vertices, tol=1e-12))
    assert np.all(C.contains(C.vertices, tol=1e-9))


def test_certificate_is_independent_of_the_reduction(offline):
    """Re-certify C directly against all vertex systems of the cover (D = 0)."""
    full = ReducedModel.exact(offline.systems)
    C = offline.rci.C
    # Every 7th of the certificate's (exactly enumerated) vertices keeps this under ~10 s.
    points = offline.rci.certificate.points[::7]
    slack, _ = vertex_lps(C, points, full, offline.algorithm1.U, offline.algorithm1.error_set)
    assert np.min(slack) >= 0.0


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1))
def test_successor_stays_in_C_for_sampled_xi_and_w(design, offline, seed):
    """x in C, u admissible, xi anywhere in the simplex of the full cover, w in W."""
    rng = np.random.default_rng(seed)
    C, W = design.C, design.error_set
    lam = rng.dirichlet(np.full(len(C.vertices), 0.05))
    x = lam @ C.vertices
    u = _admissible_input(design, x)
    assert u is not None, "no admissible input at a state of C"
    for _ in range(5):
        xi = rng.dirichlet(np.full(len(design.systems), 0.2))
        A, B = design.systems.realization(xi)
        w = rng.dirichlet(np.ones(len(W.vertices))) @ W.vertices
        assert C.contains(A @ x + B @ (u - w), tol=MEMBER)[0]


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1))
def test_closed_loop_with_true_plant_and_rounding_stays_in_C(design, offline, seed):
    """True parameters (exact ZOH), designed rounding of an admissible u: x stays in C."""
    rng = np.random.default_rng(seed)
    case, rule, C = CaseStudy(), design.rule, design.C
    x = rng.dirichlet(np.full(len(C.vertices), 0.05)) @ C.vertices
    for _ in range(10):
        A, B = discrete_model(case, *sample_parameters(case, rng, 1)[0])  # time-varying
        u = _admissible_input(design, x)
        assert u is not None
        # Any admissible u would do; a random point of the admissible slice tests more.
        x = A @ x + B @ rule(u[None])[0]
        assert C.contains(x, tol=MEMBER)[0]


def test_pre_contains_every_state_mapped_inside(offline):
    """x with some u whose successors all lie in Omega is in Pre(Omega) ∩ Omega, and back."""
    model, U, W, X = offline.reduced, offline.algorithm1.U, offline.algorithm1.error_set, \
        offline.rci.X_rci
    Omega = offline.rci.X_rci
    P = predecessor(Omega, model, U, W, X, EXACT, margin=0.0)
    Al, bl = predecessor_lifted(Omega, model, U, W, 0.0)
    rng = np.random.default_rng(3)
    inside = outside = 0
    for x in rng.uniform(Omega.vertices.min(0), Omega.vertices.max(0), size=(300, 3)):
        res = linprog(np.zeros(2), A_ub=Al[:, 3:], b_ub=bl - Al[:, :3] @ x,
                      bounds=[(None, None)] * 2, method="highs")
        feasible = res.status == 0
        in_P = P.contains(x, tol=1e-7)[0]
        strictly = P.contains(x, tol=-1e-7)[0]
        if feasible:
            inside += 1
            assert in_P
        elif strictly:
            pytest.fail(f"{x} is strictly inside the computed Pre but has no input")
        else:
            outside += 1
    assert inside > 10 and outside > 10  # both branches were exercised


def test_projection_agrees_with_support_function_lps(offline):
    """Projection by vertices + Qhull equals the LP support function of the lifted set."""
    model, U, W, X = offline.reduced, offline.algorithm1.U, offline.algorithm1.error_set, \
        offline.rci.X_rci
    P = predecessor(X, model, U, W, X, EXACT, margin=0.0)
    Al, bl = predecessor_lifted(X, model, U, W, 0.0)
    rng = np.random.default_rng(5)
    for c in rng.normal(size=(40, 3)):
        res = linprog(-np.r_[c, 0.0, 0.0], A_ub=Al, b_ub=bl,
                      bounds=[(None, None)] * 5, method="highs")
        assert P.support(c)[0] == pytest.approx(-res.fun, abs=1e-7)


def test_unbounded_start_is_rejected(offline):
    with pytest.raises(ValueError, match="bounded X_rci"):
        algorithm2(offline.reduced, offline.X, offline.algorithm1.U,
                   offline.algorithm1.error_set)


def test_admissible_set_has_the_rounding_margin(design, offline):
    """C_xu rows are H_C A_i x + H_C B_i u <= K_C - max_w(-H_C B_i w) - h_D: check one row."""
    C, W, red = design.C, design.error_set, offline.reduced
    x = C.vertices.mean(axis=0)
    u = _admissible_input(design, x)
    assert u is not None
    A, B = red.systems.A[0], red.systems.B[0]
    for w in W.vertices:
        assert np.all(C.A @ (A @ x + B @ (u - w)) <= C.b - np.abs(C.A) @ red.D + 1e-9)


def test_reduction_box_bounds_the_residual(offline):
    """Every dropped vertex system's successor is a kept combination plus d, |d| <= D."""
    red, cover = offline.reduced, offline.systems
    X_rci, Q = offline.rci.X_rci, offline.Q
    rng = np.random.default_rng(11)
    kept = PolytopicSystem(red.systems.A, red.systems.B)
    for j in range(8, len(cover)):
        _, lam = kept.hull_residual(cover.A[j], cover.B[j])
        dA = cover.A[j] - np.tensordot(lam, kept.A, 1)
        dB = cover.B[j] - np.tensordot(lam, kept.B, 1)
        x = rng.dirichlet(np.full(len(X_rci.vertices), 0.1), size=20) @ X_rci.vertices
        q = Q[rng.integers(len(Q), size=20)]
        assert np.all(np.abs(x @ dA.T + q @ dB.T) <= red.D + 1e-15)
    assert np.all(red.D < 1e-3)  # small against the margin and the set (metres, m/s)


def test_certificate_row_generation_matches_the_full_vertex_lps():
    """certify solves each vertex LP on a working set of rows; on the committed C its
    slacks equal those of the full LP (every row, scipy's HiGHS) to the LP tolerance."""
    from softland.study.design import load_design

    d = load_design()
    cert = certify(d.C, d.reduced, d.U, d.error_set, d.X_rci)
    assert cert.holds
    # The LP's rows written out from (12), apart from the library's own stacking: for
    # every vertex system, H_C B_i u + s <= K_C - max_w(-H_C B_i w) - |H_C| D - H_C A_i v.
    H, K, sys = d.C.A, d.C.b, d.reduced.systems
    hD = np.abs(H) @ d.reduced.D
    G = np.vstack([H @ B for B in sys.B])
    R0 = np.concatenate([K - np.max(-(H @ B) @ d.error_set.vertices.T, axis=1) - hD
                         for B in sys.B])
    RA = np.vstack([H @ A for A in sys.A])
    A_ub = np.block([[G, np.ones((len(G), 1))], [d.U.A, np.zeros((len(d.U.b), 1))]])
    picks = np.r_[np.argmin(cert.slack), np.linspace(0, len(cert.points) - 1, 7, dtype=int)]
    for j in picks:
        b = R0 - RA @ cert.points[j]  # the certificate's vertices: its exact enumeration
        res = linprog(np.r_[0.0, 0.0, -1.0], A_ub=A_ub, b_ub=np.r_[b, d.U.b],
                      bounds=[(None, None)] * 3, method="highs")
        assert res.status == 0
        # HiGHS meets rows to its primal feasibility tolerance 1e-7 (both solves).
        assert cert.slack[j] == pytest.approx(-res.fun, abs=DEFAULT.lp_roundoff)
        # The slack is a witness: recomputed over every row at the returned input.
        u = cert.inputs[j]
        assert cert.slack[j] == pytest.approx(np.min(b - G @ u), abs=1e-15)
        assert np.all(d.U.A @ u <= d.U.b + DEFAULT.lp_roundoff)


def test_the_case_study_caps_algorithm2_by_a_horizon_in_seconds():
    case = CaseStudy()
    assert case.rci_iterations * case.dt >= case.rci_horizon
    assert (case.rci_iterations - 1) * case.dt < case.rci_horizon
    assert CaseStudy(dt=0.1).rci_iterations == round(case.rci_horizon / 0.1)
    with pytest.raises(ValueError, match="rci_horizon"):
        CaseStudy(rci_horizon=0.1)
    with pytest.raises(ValueError, match="rci_horizon"):
        CaseStudy(rci_horizon=float("nan"))


def test_the_incremental_iteration_agrees_with_the_full_one_at_the_case_study(offline, case):
    """Algorithm 2 on the case study's inputs with the lifted polytope carried from one
    iterate to the next (the default) and intersected afresh (the reference): the same
    number of iterations, both certified, each C within a few merge radii of the other
    (the iterates are nested only to about the merge radius; measured ~1e-7)."""
    inc = offline.rci
    full = algorithm2(offline.reduced, offline.X_rci, offline.U, offline.error_set, DEFAULT,
                      max_iterations=case.rci_iterations, dt=case.dt, incremental=False)
    assert inc.certificate.holds and full.certificate.holds
    assert len(inc.iterations) == len(full.iterations)
    assert sum(it["method"] == "cut" for it in inc.iterations) >= len(inc.iterations) // 2
    bound = 5 * DEFAULT.rci_merge
    assert np.max(inc.C.vertices @ full.C.A.T - full.C.b) <= bound
    assert np.max(full.C.vertices @ inc.C.A.T - inc.C.b) <= bound
    assert abs(inc.certificate.min_slack - full.certificate.min_slack) <= bound
