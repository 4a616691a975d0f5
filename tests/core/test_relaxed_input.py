"""Algorithm 1 on the case study's plant (the core fixture ``alg1``): growth of U, the
containment test, the returned set, the iteration cap."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softland.relaxed_input import algorithm1, minkowski_hull
from softland.rounding import RoundingRule
from softland.tolerances import DEFAULT

GEOM = 1e-9  # vertices from float cdd on unit-scale sets


def test_history_is_consistent(alg1):
    hist = alg1.history
    assert alg1.chosen.contained
    # The chosen iteration is the last one that passes, and everything before it passed.
    assert all(it.contained for it in hist[: alg1.chosen.k + 1])
    assert alg1.chosen is [it for it in hist if it.contained][-1]
    if alg1.stop_reason == "error_set_not_contained":
        assert not hist[-1].contained and hist[-1].max_wWw > 1.0
    for it in hist:
        # U_k grows: U_k inside U_{k+1}; U_0 = conv(Q).
        assert it.U.contains(alg1.Q, GEOM).all()
        assert (it.max_wWw <= 1.0 + DEFAULT.containment) == it.contained
    for a, b in itertools.pairwise(hist):
        assert b.U.contains_polytope(a.U, GEOM)


def test_max_wWw_recomputed_independently(alg1):
    """Recompute the error set with the iteration's W* and the value of Corollary 2."""
    for it in alg1.history:
        E = RoundingRule(alg1.Q, it.design.W).error_set(it.U)
        value = max(float(w @ it.design.W @ w) for w in E.vertices)
        assert value == pytest.approx(it.max_wWw, rel=1e-9)


def test_update_is_conv_of_Q_plus_W(alg1):
    """Each vertex of U_{k+1} is q + w for some q in Q and vertex w of W_k."""
    Q = alg1.Q
    for a, b in itertools.pairwise(alg1.history):
        sums = (Q[:, None, :] + a.error_set.vertices[None]).reshape(-1, 2)
        for v in b.U.vertices:
            assert np.min(np.max(np.abs(sums - v), axis=1)) <= 1e-9
        assert np.all(b.U.contains(sums, GEOM))


@settings(max_examples=50)
@given(st.lists(st.floats(0, 1), min_size=12, max_size=12))
def test_rounding_errors_of_requested_inputs_lie_in_E_Wstar(alg1, weights):
    """For u anywhere in the chosen U, the error of the designed rule lies in E(W*)."""
    V = alg1.U.vertices
    lam = np.asarray(weights[: len(V)]) + 1e-12
    u = (lam / lam.sum()) @ V
    w = alg1.rule.error(u[None])[0]
    assert w @ alg1.design.W @ w <= 1.0 + 1e-9
    assert alg1.error_set.contains(w[None], GEOM)[0]


def test_iteration_cap_stops_with_reason(plant):
    tol = dataclasses.replace(DEFAULT, max_algorithm1_iterations=1)
    res = algorithm1(plant.Q, plant.cover, plant.X, tol)
    assert res.stop_reason == "max_iterations" and len(res.history) == 1


def test_minkowski_hull_of_box(alg1):
    E = alg1.error_set
    H = minkowski_hull(np.array([[0.0, 0.0], [1.0, 0.0]]), E)
    # Support function of conv(Q + E) = max_q q'd + h_E(d).
    d = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.3, -0.7]])
    assert np.allclose(H.support(d), np.maximum(0.0, d[:, 0]) + E.support(d), atol=1e-12)
