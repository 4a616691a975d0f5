"""The polytopic system (6) and the exact zero-order hold: shapes, hull distance, and
agreement with scipy's ``cont2discrete`` and with the double integrator by hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.signal import cont2discrete

from softland import systems as model


def test_realization_is_the_convex_combination():
    sys = model.PolytopicSystem(np.array([np.eye(2), 2 * np.eye(2)]),
                                np.array([np.ones((2, 1)), np.zeros((2, 1))]))
    A, B = sys.realization([0.25, 0.75])
    np.testing.assert_allclose(A, 1.75 * np.eye(2), atol=1e-15)
    np.testing.assert_allclose(B, 0.25 * np.ones((2, 1)), atol=1e-15)
    with pytest.raises(ValueError, match="xi"):
        sys.realization([0.5, 0.6])
    assert sys.contains_model(A, B) and not sys.contains_model(3 * np.eye(2), B)


@given(n=st.integers(1, 4), m=st.integers(1, 3), dt=st.floats(0.01, 2.0), data=st.data())
def test_zoh_matches_scipy_cont2discrete(n, m, dt, data):
    Ac = data.draw(hnp.arrays(np.float64, (n, n), elements=st.floats(-2, 2), fill=st.nothing()))
    Bc = data.draw(hnp.arrays(np.float64, (n, m), elements=st.floats(-2, 2), fill=st.nothing()))
    A, B = model.zoh(Ac, Bc, dt)
    Ad, Bd, *_ = cont2discrete((Ac, Bc, np.eye(n), np.zeros((n, m))), dt, method="zoh")
    # Both exponentiate the block matrix [[Ac, Bc], [0, 0]] dt (entries |.| <= 4), so
    # they agree to rounding, ~1e-15 relative; 1e-12 relative + 1e-12 absolute is safe
    # and far below any modelling error (a wrong block or dt changes O(dt) entries).
    np.testing.assert_allclose(A, Ad, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B, Bd, rtol=1e-12, atol=1e-12)


def test_zoh_of_double_integrator_by_hand():
    # x'' = u, dt = h: A = [[1, h], [0, 1]], B = [h^2/2, h] (hand-derived); expm exact
    # for nilpotent matrices up to rounding: 1e-14.
    for h in (0.1, 0.5, 2.0):
        A, B = model.zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), h)
        np.testing.assert_allclose(A, [[1.0, h], [0.0, 1.0]], atol=1e-14)
        np.testing.assert_allclose(B.ravel(), [h * h / 2, h], atol=1e-14)


@pytest.mark.parametrize(
    "A, B",
    [
        (np.zeros((4, 3, 2)), np.zeros((4, 3, 2))),       # A not square
        (np.zeros((4, 3, 3)), np.zeros((4, 2, 2))),       # B rows != n
        (np.zeros((4, 3, 3)), np.zeros((5, 3, 2))),       # different N
        (np.zeros((2, 4, 3, 3)), np.zeros((4, 3, 2))),    # A 4-D
        (np.zeros(3), np.zeros((3, 2))),                  # A 1-D
        (np.zeros((4, 3, 3)), np.zeros((4, 3))),          # B 2-D with N > 1 (read as N=1)
        (np.full((1, 3, 3), np.nan), np.zeros((1, 3, 2))),
        (np.zeros((1, 3, 3)), np.full((1, 3, 2), np.inf)),
    ],
)
def test_polytopic_system_rejects_bad_shapes(A, B):
    with pytest.raises(ValueError):
        model.PolytopicSystem(A, B)


def test_polytopic_system_rejects_zero_vertices():
    with pytest.raises(ValueError):
        model.PolytopicSystem(np.zeros((0, 3, 3)), np.zeros((0, 3, 2)))


def test_polytopic_system_single_vertex_from_2d_arrays():
    A, B = np.eye(3), np.ones((3, 2))
    sys = model.PolytopicSystem(A, B)
    assert len(sys) == 1 and sys.n == 3 and sys.m == 2
    # One vertex: the hull is a point; the residual is the max-norm distance to it
    # (an LP with one free weight: exact up to 1e-12).
    assert sys.hull_residual(A, B)[0] <= 1e-12
    assert sys.hull_residual(A + 0.25, B)[0] == pytest.approx(0.25, abs=1e-9)
