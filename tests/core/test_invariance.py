"""Pre (12) and Algorithm 2 on small plants with known answers: golden sets from the
literature and closed forms, the coarse restart past the facet cap, the certificate's
fallbacks and the look-ahead cap's message."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from softland import invariance
from softland.invariance import InvarianceError, ReducedModel, algorithm2, predecessor
from softland.polyhedra import Polytope
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT

EXACT = dataclasses.replace(DEFAULT, rci_merge=0.0)


def box(*half_widths) -> Polytope:
    d = len(half_widths)
    A = np.vstack([np.eye(d), -np.eye(d)])
    return Polytope.from_halfspaces(A, np.r_[half_widths, half_widths])


def test_golden_pre_of_borrelli_bemporad_morari():
    """BBM, Predictive Control for Linear and Hybrid Systems (2017), Example 10.2.

    x+ = [[1.5, 0], [1, -1.5]] x + [1, 0]' u, |x_i| <= 10, |u| <= 5 gives
    Pre(X) ∩ X = {|x_1| <= 10, |x_2| <= 10, |x_1 - 1.5 x_2| <= 10}.
    """
    sys1 = PolytopicSystem(np.array([[1.5, 0.0], [1.0, -1.5]]), np.array([[1.0], [0.0]]))
    X = box(10.0, 10.0)
    P = predecessor(X, ReducedModel.exact(sys1), box(5.0), None, X, EXACT, margin=0.0)
    expected = Polytope.from_halfspaces(
        [[1, 0], [-1, 0], [0, 1], [0, -1], [1, -1.5], [-1, 1.5]], [10, 10, 10, 10, 10, 10])
    assert P.contains_polytope(expected, 1e-9) and expected.contains_polytope(P, 1e-9)


def test_golden_scalar_robust_invariant_set():
    """x+ = 2x + u - w, |x| <= 1, |u| <= 1, |w| <= 1/4: the maximal RCI set is |x| <= 3/4.

    Closed form for C = [-c, c]: x = c needs 2c - 1 + 1/4 <= c, so c <= 3/4 (and x = 0
    needs c >= 1/4). With the margin eps on every Pre row the fixed point of
    c -> (c + 3/4 - eps)/2 is 3/4 - eps, reached within the stopping tolerance.
    """
    sys1 = PolytopicSystem(np.full((1, 1), 2.0), np.ones((1, 1)))
    res = algorithm2(ReducedModel.exact(sys1), box(1.0), box(1.0), box(0.25), DEFAULT)
    c = res.C.vertices.max()
    assert res.C.vertices.min() == pytest.approx(-c, abs=1e-12)
    assert 0.75 - DEFAULT.rci_margin <= c <= 0.75 - DEFAULT.rci_margin + 2 * DEFAULT.rci_stop
    assert res.certificate.holds


def test_empty_invariant_set_raises():
    """x+ = 2x + u - w with |w| <= 1 > |u| <= 1: no robust invariant set exists."""
    sys1 = PolytopicSystem(np.full((1, 1), 2.0), np.ones((1, 1)))
    with pytest.raises(InvarianceError, match="empty"):
        algorithm2(ReducedModel.exact(sys1), box(1.0), box(1.0), box(1.0), DEFAULT)


def _double_integrator(dt: float = 0.2):
    """x+ = [[1, dt], [0, 1]] x + [dt^2/2, dt] (u - w): C's boundary needs many facets."""
    A = np.array([[[1.0, dt], [0.0, 1.0]]])
    B = np.array([[[dt * dt / 2], [dt]]])
    return ReducedModel.exact(PolytopicSystem(A, B)), box(1.0, 1.0), box(1.0), box(0.1)


def test_too_many_facets_restart_with_the_coarse_settings_and_still_certify():
    model, X, U, W = _double_integrator()
    fine = algorithm2(model, X, U, W, DEFAULT)
    assert not fine.coarse and fine.margin == DEFAULT.rci_margin
    assert len(fine.C.b) > 6
    tol = dataclasses.replace(DEFAULT, rci_max_facets=6)
    res = algorithm2(model, X, U, W, tol)
    f = DEFAULT.rci_coarse
    assert res.coarse and res.certificate.holds
    assert res.margin == pytest.approx(f * DEFAULT.rci_margin, rel=1e-12)
    assert res.merge == pytest.approx(f * DEFAULT.rci_merge, rel=1e-12)
    assert res.stop == pytest.approx(f * DEFAULT.rci_stop, rel=1e-12)
    # The larger margin gives a smaller set: the coarse C lies in the fine one.
    assert fine.C.contains(res.C.vertices, 1e-9).all()
    assert res.to_json()["coarse"] is True


def test_a_set_that_outgrows_both_caps_fails_in_terms_of_the_method():
    model, X, U, W = _double_integrator()
    tol = dataclasses.replace(DEFAULT, rci_max_facets=6, rci_max_facets_coarse=6)
    with pytest.raises(InvarianceError, match="outgrew the method"):
        algorithm2(model, X, U, W, tol)


def test_the_look_ahead_cap_states_seconds_and_the_trend():
    model, X, U, W = _double_integrator()
    with pytest.raises(InvarianceError, match=r"cap of 3 iterations \(0\.6 s of look-ahead "
                                              r"at dt = 0\.2 s\).*(more iterations|stopped)"):
        algorithm2(model, X, U, W, DEFAULT, max_iterations=3, dt=0.2)
    for bad in (0, 2.5, -1):
        with pytest.raises(ValueError, match="max_iterations"):
            algorithm2(model, X, U, W, DEFAULT, max_iterations=bad)


def test_a_fine_set_that_fails_its_certificate_is_recomputed_with_the_coarse_settings(
        monkeypatch):
    """Certificate failures: the doubled margin first, then the coarse settings; the
    certificate of the set returned is the real one (only the fine sets' are made to fail)."""
    model, X, U, W = _double_integrator()
    real, calls = invariance.certify, []

    def failing_fine(C, model, U, W, X, tol):
        cert = real(C, model, U, W, X, tol)
        calls.append(tol.rci_stop)
        if tol.rci_stop == DEFAULT.rci_stop:
            return dataclasses.replace(cert, slack=cert.slack - 1.0)
        return cert

    monkeypatch.setattr(invariance, "certify", failing_fine)
    res = algorithm2(model, X, U, W, DEFAULT)
    f = DEFAULT.rci_coarse
    assert calls == [DEFAULT.rci_stop, DEFAULT.rci_stop, f * DEFAULT.rci_stop]
    assert res.coarse and res.certificate.holds
    assert res.margin == pytest.approx(f * DEFAULT.rci_margin, rel=1e-12)

    calls.clear()
    monkeypatch.setattr(invariance, "certify", lambda *a: dataclasses.replace(
        real(*a), slack=real(*a).slack - 1.0))
    with pytest.raises(InvarianceError, match="fails its certificate"):
        algorithm2(model, X, U, W, DEFAULT)


def test_a_threshold_that_is_not_positive_and_finite_is_refused_by_name():
    for name, bad in (("rci_stop", 0.0), ("rci_stop", float("nan")), ("rci_margin", -1e-3),
                      ("qp_rounds", 2.5), ("rci_max_facets", 0)):
        with pytest.raises(ValueError, match=name):
            dataclasses.replace(DEFAULT, **{name: bad})
    with pytest.raises(ValueError, match="alpha_bounds"):
        dataclasses.replace(DEFAULT, alpha_bounds=(0.6, 0.4))
    assert dataclasses.replace(DEFAULT, rci_merge=0.0).rci_merge == 0.0  # no merging
