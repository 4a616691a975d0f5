"""The generic closed loop (11) -> (7) -> plant: the caller's plant, stop rule and sets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from softland import (
    InfeasibleStateError,
    Polytope,
    QuantizedController,
    RoundingRule,
    StepResult,
    simulate,
)

Q = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])


class Proportional:
    """u = -k x (saturated to [-1, 1]); infeasible beyond |x| > limit (then a fallback)."""

    def __init__(self, k: float, limit: float = np.inf) -> None:
        self.k, self.limit, self.calls = k, limit, []

    def step(self, x):
        self.calls.append(("step", float(x[0])))
        if abs(x[0]) > self.limit:
            raise InfeasibleStateError("outside")
        return StepResult(np.clip(-self.k * x, -1.0, 1.0), "optimal", 1e-6)

    def fallback(self, x):
        self.calls.append(("fallback", float(x[0])))
        return StepResult(np.clip(-np.sign(x), -1.0, 1.0), "fallback", 2e-6)


@given(x0=st.floats(-3.0, 3.0), a=st.floats(0.5, 1.2), steps=st.integers(0, 30))
def test_trajectory_follows_the_given_plant_and_rounding(x0, a, steps):
    """x_{k+1} = a x_k + q_k with q_k = q(u_k) exactly; the error w = u - q (8)."""
    rule = RoundingRule(Q, np.eye(1))
    tr = simulate(QuantizedController(Proportional(0.8), rule), [x0],
                  lambda k: (np.array([[a]]), np.eye(1)), steps)
    assert tr.steps == steps and len(tr.x) == steps + 1
    np.testing.assert_allclose(tr.x[1:], a * tr.x[:-1] + tr.q, rtol=0, atol=0)
    np.testing.assert_array_equal(tr.q, rule(tr.u))
    np.testing.assert_allclose(tr.w, tr.u - tr.q, atol=0)
    assert np.all(np.abs(tr.w) <= 0.25 + 1e-15)  # half the spacing of Q
    assert not tr.reached_target  # no stop rule


def test_time_varying_plant_is_called_once_per_step_in_order():
    seen = []

    def plant(k):
        seen.append(k)
        return np.array([[1.0 if k % 2 else 0.5]]), np.eye(1)

    tr = simulate(QuantizedController(Proportional(0.5), RoundingRule(Q, np.eye(1))),
                  [2.0], plant, 6, record=lambda k: np.array([k, 1.0 if k % 2 else 0.5]))
    assert seen == list(range(6))
    np.testing.assert_array_equal(tr.params[:, 0], np.arange(6))
    np.testing.assert_allclose(tr.x[1:, 0], tr.params[:, 1] * tr.x[:-1, 0] + tr.q[:, 0])


def test_stop_rule_ends_the_trial_and_is_checked_at_x0():
    ctrl = Proportional(1.0)
    tr = simulate(QuantizedController(ctrl, RoundingRule(Q, np.eye(1))),
                  [3.0], lambda k: (np.eye(1), np.eye(1)), 100,
                  stop=lambda x: abs(x[0]) <= 0.5)
    assert tr.reached_target and abs(tr.x[-1, 0]) <= 0.5 and np.all(np.abs(tr.x[:-1, 0]) > 0.5)
    tr0 = simulate(QuantizedController(ctrl, RoundingRule(Q, np.eye(1))),
                   [0.1], lambda k: (np.eye(1), np.eye(1)), 100,
                   stop=lambda x: abs(x[0]) <= 0.5)
    assert tr0.reached_target and tr0.steps == 0


def test_margins_are_signed_distances_to_the_given_sets():
    X = Polytope.from_halfspaces(np.array([[1.0], [-1.0]]), np.array([2.0, 2.0]))
    C = Polytope.from_halfspaces(np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]))
    # Unstable plant, zero request: x doubles every step from 0.6.
    class Zero(Proportional):
        def step(self, x):
            return StepResult(np.zeros(1), "optimal", 0.0)
    tr = simulate(QuantizedController(Zero(0.0), RoundingRule(Q, np.eye(1))), [0.6],
                  lambda k: (np.array([[2.0]]), np.eye(1)), 3, X=X, C=C)
    np.testing.assert_allclose(tr.x[:, 0], [0.6, 1.2, 2.4, 4.8])
    np.testing.assert_allclose(tr.margin_X, 2.0 - tr.x[:, 0])
    np.testing.assert_allclose(tr.margin_C, 1.0 - tr.x[:, 0])
    assert tr.violated_X and tr.left_C


def test_infeasible_step_uses_the_fallback_and_marks_it():
    ctrl = Proportional(0.5, limit=1.0)
    tr = simulate(QuantizedController(ctrl, RoundingRule(Q, np.eye(1))), [1.6],
                  lambda k: (np.array([[0.9]]), np.eye(1)), 4)
    assert tr.status[0] == "fallback" and tr.fallback_steps >= 1
    assert ("fallback", 1.6) in ctrl.calls


@pytest.mark.parametrize("x0", [[np.nan], [np.inf], [[1.0]]])
def test_bad_initial_state_is_refused(x0):
    with pytest.raises(ValueError, match="x0"):
        simulate(QuantizedController(Proportional(1.0), RoundingRule(Q, np.eye(1))), x0,
                 lambda k: (np.eye(1), np.eye(1)), 3)


def test_policies_where_the_qp_is_infeasible():
    """Outside (11)'s feasible set: 'soft' answers with the MPC's fallback, 'hold' with
    the last request made at a feasible state (zero before any), 'raise' re-raises."""
    rule = RoundingRule(Q, np.eye(1))
    soft = QuantizedController(Proportional(0.5, limit=1.0), rule, "soft")
    assert soft.step(np.array([1.6])).status == "fallback"
    hold = QuantizedController(Proportional(0.5, limit=1.0), rule, "hold")
    first = hold.step(np.array([1.6]))  # nothing requested yet: holds zero
    assert first.status == "held" and first.u.tolist() == [0.0] and first.mpc is None
    assert hold.step(np.array([0.8])).u.tolist() == [-0.4]
    held = hold.step(np.array([1.6]))
    assert held.status == "held" and held.u.tolist() == [-0.4] and held.q.tolist() == [-0.5]
    hold.reset()
    assert hold.step(np.array([1.6])).u.tolist() == [0.0]  # a new trial holds zero again
    with pytest.raises(InfeasibleStateError):
        QuantizedController(Proportional(0.5, limit=1.0), rule, "raise").step(np.array([1.6]))


def test_controller_is_validated():
    with pytest.raises(ValueError, match="fallback must be one of"):
        QuantizedController(Proportional(1.0), RoundingRule(Q, np.eye(1)), "ignore")
    with pytest.raises(ValueError, match="rule must be a RoundingRule"):
        QuantizedController(Proportional(1.0), np.eye(1))
