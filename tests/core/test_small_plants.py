"""The method on small plants whose answers are known in closed form.

Reference values are derived by hand (in each test's docstring), not taken from the
library: the SDP (10) on a scalar plant, Algorithm 2's maximal robust control invariant
set of a decoupled pair of scalar plants, and its admissible set (13).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

from softland import (
    DEFAULT,
    Polytope,
    PolytopicSystem,
    ReducedModel,
    admissible_set,
    algorithm2,
    certify,
    design_weight,
)


def box(*half_widths) -> Polytope:
    d = len(half_widths)
    A = np.vstack([np.eye(d), -np.eye(d)])
    return Polytope.from_halfspaces(A, np.r_[half_widths, half_widths])


# -- the SDP (10) on x+ = a x + b (u + w), |x| <= 1, |u| <= u_max ------------------------
#
# With X = P^-1, Y = W^-1 and c = a + b f, the LMI (10b) is, by a Schur complement,
# c^2 X / (1 - alpha) + b^2 Y / alpha <= X; (10c) is X <= 1 and (10d) f^2 X <= u_max^2.
# For 0 < b u_max <= |a| < 1 the best f has |c| = |a| - b u_max / sqrt(X), and
# max_alpha alpha (1 - alpha - c^2) / (1 - alpha) = (1 - |c|)^2 at alpha = 1 - |c|, so
# Y = (sqrt(X)(1 - |a|) + b u_max)^2 / b^2 grows with X: X* = 1 and
#     W* = b^2 / (1 - |a| + b u_max)^2,  alpha* = 1 - |a| + b u_max,  F* = -u_max sign(a).

@pytest.mark.parametrize("a, b, u_max", [(0.9, 1.0, 0.3), (0.8, 2.0, 0.2), (-0.7, 0.5, 0.4)])
def test_sdp_weight_of_a_scalar_plant_matches_the_closed_form(a, b, u_max):
    systems = PolytopicSystem(np.array([[[a]]]), np.array([[[b]]]))
    d = design_weight(systems, box(1.0), box(u_max))
    W_ref = b * b / (1.0 - abs(a) + b * u_max) ** 2
    alpha_ref = 1.0 - abs(a) + b * u_max
    # log det Y is quadratic in alpha at alpha*: an alpha error of tol.alpha_tol (5e-3)
    # moves W* by O(alpha_tol^2); Clarabel solves to ~1e-8.
    assert d.W[0, 0] == pytest.approx(W_ref, rel=1e-3)
    assert d.alpha == pytest.approx(alpha_ref, abs=DEFAULT.alpha_tol)
    assert d.P[0, 0] == pytest.approx(1.0, rel=1e-4)
    assert d.F[0, 0] == pytest.approx(-u_max * np.sign(a), rel=1e-3)
    # The optimum makes (10c)-(10d) tight: accepted to the LMI round-off tol.lmi_margin.
    assert d.certificate.margin >= -DEFAULT.lmi_margin


def test_sdp_weight_of_a_polytopic_plant_is_set_by_its_worst_vertex():
    """Two vertices a in {0.8, 0.9}: one f serves both, and a = 0.9 binds (as above)."""
    systems = PolytopicSystem(np.array([[[0.8]], [[0.9]]]), np.array([[[1.0]], [[1.0]]]))
    d = design_weight(systems, box(1.0), box(0.3))
    assert d.W[0, 0] == pytest.approx(1.0 / 0.4 ** 2, rel=1e-3)


# -- Algorithm 2 on two decoupled scalar plants ----------------------------------------
#
# x_j+ = a_j x_j + b_j (u_j - w_j), |x_j| <= 1, |u_j| <= u_j, |w_j| <= w_j, with
# a_1 in {1.5, 2.0} (two vertex systems) and a_2 = 2. For the scalar plant with
# a in [a_lo, a_hi], a_hi > 1, a common u must put the interval {a x} + b u +- b w
# inside [-c, c]; at |x| = c this is possible iff c (a_hi - 1) <= b (u - w) - margin
# (Algorithm 2 tightens every row by ``rci_margin``), and iff c (1 - (a_hi - a_lo)/2)
# >= b w at x = 0. Pre([-c, c]) = [-(c - margin + b(u - w))/a_hi, ...] contracts to the
# fixed point c* = (b (u - w) - margin) / (a_hi - 1). Every RCI set projects onto an RCI
# set of each coordinate, so the maximal RCI set is the box [-c1*, c1*] x [-c2*, c2*].

B = np.diag([1.0, 0.5])
U_MAX, W_MAX = (0.5, 0.8), (0.1, 0.2)
TOL = dataclasses.replace(DEFAULT, rci_margin=1e-6, rci_stop=1e-9, rci_merge=0.0)
C_REF = np.array([(B[0, 0] * (U_MAX[0] - W_MAX[0]) - TOL.rci_margin) / (2.0 - 1.0),
                  (B[1, 1] * (U_MAX[1] - W_MAX[1]) - TOL.rci_margin) / (2.0 - 1.0)])


@pytest.fixture(scope="module")
def decoupled():
    systems = PolytopicSystem(np.array([np.diag([1.5, 2.0]), np.diag([2.0, 2.0])]),
                              np.array([B, B]))
    model = ReducedModel.exact(systems)
    X, U, W = box(1.0, 1.0), box(*U_MAX), box(*W_MAX)
    return model, X, U, W, algorithm2(model, X, U, W, TOL)


def test_algorithm2_finds_the_maximal_rci_box(decoupled):
    *_, rci = decoupled
    V = rci.C.vertices
    # Geometric contraction by 1/a_hi = 1/2 per iteration to rci_stop = 1e-9.
    assert len(V) == 4
    assert np.allclose(np.sort(np.abs(V), axis=0), np.tile(C_REF, (4, 1)), atol=1e-8)
    assert rci.certificate.holds


def test_a_larger_box_is_not_robust_control_invariant(decoupled):
    """Maximality: growing either side by 1 % breaks the certificate."""
    model, X, U, W, _ = decoupled
    for grow in (np.array([1.01, 1.0]), np.array([1.0, 1.01])):
        cert = certify(box(*(C_REF * grow)), model, U, W, X, TOL)
        assert not cert.holds and cert.min_slack < 0.0


def test_admissible_inputs_at_the_origin_and_at_a_vertex(decoupled):
    """C_xu (13) at x = 0: |b_j u_j| <= c_j* - b_j w_j (the spread of a vanishes there);
    at the vertex x1 = c1* the only admissible u1 is -u_max (the set is maximal)."""
    model, _, U, W, rci = decoupled
    C_xu = admissible_set(rci.C, model, U, W, TOL)

    def u_range(x, j):
        out = []
        for sign in (1.0, -1.0):
            c = np.zeros(2)
            c[j] = -sign
            res = linprog(c, A_ub=C_xu.A[:, 2:], b_ub=C_xu.b - C_xu.A[:, :2] @ x,
                          bounds=[(None, None)] * 2, method="highs")
            assert res.status == 0
            out.append(res.x[j])
        return out

    for j in range(2):
        half = (C_REF[j] - B[j, j] * W_MAX[j]) / B[j, j]
        hi, lo = u_range(np.zeros(2), j)
        assert hi == pytest.approx(half, abs=1e-7) and lo == pytest.approx(-half, abs=1e-7)
    # u1 <= (c1* (1 - a_hi) - b w) / b = -u_max + margin / b, and u1 >= -u_max. C's
    # side is c1* to the fixed point's gap (rci_stop) and the incremental step's cut
    # tolerance (rci_cut, a face cut by less keeps its vertex), each 1e-9 here.
    hi, lo = u_range(np.array([C_REF[0], 0.0]), 0)
    assert hi == pytest.approx(-U_MAX[0] + TOL.rci_margin / B[0, 0],
                               abs=(TOL.rci_stop + TOL.rci_cut) / B[0, 0])
    assert lo == pytest.approx(-U_MAX[0], abs=1e-9)


# -- Algorithm 2 on the tutorial's plant (notebooks/00_your_plant.py) -------------------
#
# The double integrator with the input gain known to +-10 %, |x_i| <= 1 and five
# commands. Omega_0 = X, so the hull of the projected vertices reproduces rows of X that
# predecessor() then appends again: C carried 3 of its 29 rows twice.

@pytest.fixture(scope="module")
def tutorial():
    from softland import algorithm1, reduce_cover

    A, b = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    systems = PolytopicSystem(np.stack([A, A]), np.stack([0.9 * b, 1.1 * b]))
    X, Q = box(1.0, 1.0), np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])
    result = algorithm1(Q, systems, X)
    model = reduce_cover(systems, [0, 1], X, Polytope.from_vertices(Q))
    return X, algorithm2(model, X, result.U, result.error_set)


def _row_distances(A, b):
    """Max-norm distances between the rows [a_i, b_i] (unit a_i), the diagonal at inf."""
    M = np.c_[A, b]
    D = np.max(np.abs(M[:, None, :] - M[None, :, :]), axis=2)
    np.fill_diagonal(D, np.inf)
    return D


def test_rows_of_C_are_distinct_on_the_tutorial_plant(tutorial):
    """No two rows of C are the same inequality (to tolerances.duplicate_row); each row of
    X is still one row of C (C lies in X exactly)."""
    X, rci = tutorial
    C, tol = rci.C, DEFAULT.duplicate_row * max(1.0, float(np.max(np.abs(rci.C.b))))
    assert np.min(_row_distances(C.A, C.b)) > tol
    assert len(C.b) == len(C.vertices)  # a polygon: one edge per vertex, no spare row
    for a, k in zip(X.A, X.b):
        assert np.sum(np.max(np.abs(np.c_[C.A, C.b] - np.r_[a, k]), axis=1) <= tol) == 1


def test_removing_duplicate_rows_leaves_C_unchanged_as_a_set(tutorial):
    """C's rows with X's rows appended again (what C carried before) describe the same
    polygon: the same vertices (cdd, independent of Qhull) to tolerances.geometry, and they
    are the vertices stored with C; the certificate holds on it."""
    from softland.polyhedra import vertices_of

    X, rci = tutorial
    C = rci.C
    before = vertices_of(np.vstack([C.A, X.A]), np.r_[C.b, X.b])
    after = vertices_of(C.A, C.b)

    def same(P, V):  # every point of P is one of V, and back
        d = np.max(np.abs(P[:, None, :] - V[None, :, :]), axis=2)
        return np.all(d.min(axis=1) <= DEFAULT.geometry) and np.all(
            d.min(axis=0) <= DEFAULT.geometry)

    assert len(before) == len(after) == len(C.vertices)
    assert same(before, after) and same(after, C.vertices)
    assert rci.certificate.holds


def test_the_highs_backed_certificate_prints_nothing():
    """Algorithm 2 and its certificate (HiGHS through highspy and scipy) write nothing to
    stdout or stderr: no HiGHS banner in a notebook's output or a dask worker's log. In a
    fresh interpreter, since HiGHS prints its banner once per process (a capfd test in this
    one would miss it once any earlier test had printed it)."""
    code = ("import numpy as np\n"
            "from softland import PolytopicSystem, Polytope, ReducedModel, algorithm2\n"
            "def box(*h):\n"
            "    return Polytope.from_halfspaces(np.vstack([np.eye(len(h)), -np.eye(len(h))]),"
            " np.r_[h, h])\n"
            "B = np.diag([1.0, 0.5])\n"
            "s = PolytopicSystem(np.array([np.diag([1.5, 2.0]), np.diag([2.0, 2.0])]),"
            " np.array([B, B]))\n"
            "rci = algorithm2(ReducedModel.exact(s), box(1.0, 1.0), box(0.5, 0.8), box(0.1, 0.2))\n"
            "assert rci.certificate.holds\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode()[-500:]
    assert proc.stdout.decode() == "" and proc.stderr.decode() == ""
