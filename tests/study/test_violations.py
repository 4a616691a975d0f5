"""Distances outside X in m and in m/s apart (softland.study.violations)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from softland.study.case_study import CaseStudy
from softland.study.violations import components, ran_away, shift_to, summary

CASE = CaseStudy()  # X: gamma_min (x_min - y) <= y' <= gamma_max (x_max - y)


def test_a_state_above_the_cone_by_hand():
    """(y, y') = (-10, 8): the upper edge allows y' <= 0.6 (2 + 10) = 7.2 at y = -10
    (0.8 m/s too fast), and y' = 8 is allowed from y <= 2 - 8 / 0.6 (1.333 m back)."""
    x = np.array([-10.0, 8.0, 0.0])
    assert shift_to(CASE.X, x, 1) == pytest.approx(0.8, abs=1e-12)
    assert shift_to(CASE.X, x, 0) == pytest.approx(8.0 / 0.6 - 2.0 - 10.0, abs=1e-12)
    assert components(CASE.X, x[None]) == pytest.approx((4.0 / 3.0, 0.8), abs=1e-12)


def test_inside_is_zero_and_an_unrepairable_coordinate_is_infinite():
    inside = np.array([-10.0, 3.0, 0.0])
    assert shift_to(CASE.X, inside, 0) == 0.0 and shift_to(CASE.X, inside, 1) == 0.0
    # Beyond the point where the edges cross (y = 10/3 m): no velocity meets both; at
    # y' = 0 positions in [x_min, x_max] do.
    beyond = np.array([4.0, 0.0, 0.0])
    assert shift_to(CASE.X, beyond, 1) == np.inf
    assert shift_to(CASE.X, beyond, 0) == pytest.approx(2.0, abs=1e-12)
    # x_q enters no row of X: moving it never helps, and a violated row says so.
    assert shift_to(CASE.X, np.array([-10.0, 8.0, 0.0]), 2) == np.inf


def test_the_summary_counts_runaways_apart_and_keeps_the_units_apart():
    X, v = CASE.X, CASE.judging.visible_violation

    def trial(xs):
        xs = np.array(xs, dtype=float)
        return SimpleNamespace(x=xs, margin_X=np.min((X.b - xs @ X.A.T), axis=1))

    edge = trial([[-10.0, 3.0, 0.0], [-10.0, 7.3, 0.0], [-5.0, 2.0, 0.0]])  # back inside
    away = trial([[-10.0, 3.0, 0.0], [-10.0, 9.0, 0.0]])  # ends 1.8 m/s too fast
    calm = trial([[-10.0, 3.0, 0.0]])
    (row,) = summary({("naive", "fast"): [edge, away, calm]}, X, v)
    assert (row["outside_X"], row["ran_away"], row["edge_crossings"]) == (2, 1, 1)
    # The edge crossing's distances (the runaway's 1.8 m/s is counted, not measured).
    assert row["worst_velocity_m_per_s"] == pytest.approx(0.1, abs=1e-12)
    assert row["worst_position_m"] == pytest.approx(7.3 / 0.6 - 2.0 - 10.0, abs=1e-12)


def test_each_unit_is_the_worst_over_the_states_it_can_repair():
    """(4, 0) is repaired by a position shift only (2 m), (-10, 8) by both (1.333 m,
    0.8 m/s): the velocity's worst is 0.8 m/s, not infinite because of the first state."""
    states = np.array([[4.0, 0.0, 0.0], [-10.0, 8.0, 0.0]])
    assert components(CASE.X, states) == pytest.approx((2.0, 0.8), abs=1e-12)
    assert components(CASE.X, states[:1]) == (pytest.approx(2.0, abs=1e-12), np.inf)


def test_a_non_finite_or_mis_shaped_state_is_an_error_naming_it():
    for bad in (np.array([np.nan, 1.0, 0.0]), np.array([np.inf, 1.0, 0.0]), np.zeros(2)):
        with pytest.raises(ValueError, match="x must be a finite state"):
            shift_to(CASE.X, bad, 0)


def test_a_runaway_ends_beyond_X_and_a_crossing_comes_back():
    """ran_away reads the last state: a crossing of X's edge that returns is not a
    runaway, nor is a trial that ends outside X by less than the threshold."""
    assert ran_away(np.array([0.5, -0.3, -0.4]), 0.1)       # ends 0.4 outside
    assert not ran_away(np.array([0.5, -0.3, 0.2]), 0.1)    # crossed and came back
    assert not ran_away(np.array([0.5, -0.3, -0.05]), 0.1)  # ends outside, not visibly
    assert not ran_away(np.array([]), 0.1)
