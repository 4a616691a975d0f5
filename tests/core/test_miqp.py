"""The mixed-integer MPC (M) and the Hessian rounding weight on small plants.

(M) is checked against two independent computations: enumeration of Q (the relaxed QP
with u_0 fixed to each candidate, solved by DAQP, every candidate solved) and, per
candidate, Clarabel through cvxpy. The Hessian weight is checked against its definition:
the cost increase of moving u_0 while the later inputs re-optimize.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from softland.miqp import MixedIntegerMPC
from softland.mpc import InfeasibleStateError, SolverError, Tuning
from softland.polyhedra import Polytope
from softland.rounding import hessian_weight

COST = 1e-7  # two exact solutions of the same MIQP: equal objectives (relative)

# A double integrator with two inputs (thrust and a weaker second actuator), N = 4.
A = np.array([[1.0, 0.5], [0.0, 1.0]])
B = np.array([[0.125, 0.1], [0.5, 0.1]])
Q = np.array([[i, j] for i in (-1.0, 0.0, 1.0) for j in (-1.0, 0.0, 1.0)])
X = Polytope.from_halfspaces(np.vstack([np.eye(2), -np.eye(2)]), [10.0, 3.0, 10.0, 3.0])
U = Polytope.from_halfspaces(np.vstack([np.eye(2), -np.eye(2)]), [1.5] * 4)
# (x, u) with x and the one-step successor in a smaller box, u in U.
_succ = np.hstack([A, B])
C_xq = Polytope.from_halfspaces(
    np.vstack([np.hstack([np.eye(2), np.zeros((2, 2))]), -np.hstack([np.eye(2), np.zeros((2, 2))]),
               _succ, -_succ, np.hstack([np.zeros((4, 2)), U.A])]),
    [8.0, 2.5, 8.0, 2.5, 8.0, 2.5, 8.0, 2.5, *U.b])
TUNING = Tuning((1.0, 0.3), (0.05, 0.2), 4, name="small")


def mpc() -> MixedIntegerMPC:
    return MixedIntegerMPC(A, B, X, U, C_xq, Q, TUNING)


@given(st.floats(-7.5, 7.5), st.floats(-2.0, 2.0))
def test_branch_and_bound_equals_enumeration(p, v):
    """DAQP's branch and bound returns the enumeration's optimal q_0 (objective to 1e-7)."""
    M, x = mpc(), np.array([p, v])
    try:
        _, val = M.by_enumeration(x)
    except InfeasibleStateError:
        with pytest.raises(InfeasibleStateError):
            M.step(x)
        return
    res = M.step(x)
    assert any(np.array_equal(res.u0, q) for q in Q)  # a point of Q, exactly
    assert M.cost(x, res.z) <= val + COST * (1.0 + abs(val))
    assert M.cost(x, res.z) >= val - COST * (1.0 + abs(val))


def test_enumeration_agrees_with_clarabel():
    """The MIQP's optimum equals Clarabel's best fixed-u_0 QP over every q in Q, built from
    the full QP of (11) (all rows of X, U and C_xq, none of the MIQP's own row selection or
    candidate filter): to 1e-6, relative."""
    M = mpc()
    H, F, G, g, S = M.qp.H, M.qp.F, M.qp.G, M.qp.g, M.qp.S
    for x in (np.array([-6.0, 1.5]), np.array([3.0, -1.0]), np.array([0.5, 0.2])):
        res = M.step(x)
        z = cp.Variable(H.shape[0])
        vals = []
        for q in Q:
            prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(H)) + (F @ x) @ z),
                              [G @ z <= g + S @ x, z[:2] == q])
            prob.solve(solver=cp.CLARABEL)
            if prob.status == cp.OPTIMAL:
                vals.append(prob.value)
        assert vals, "some q in Q is admissible at these states"
        assert M.cost(x, res.z) == pytest.approx(min(vals), rel=1e-6, abs=1e-6)


def test_outside_every_candidate_raises():
    """A state at which no q in Q meets C_xq raises InfeasibleStateError (never a q)."""
    with pytest.raises(InfeasibleStateError, match="no q in Q"):
        mpc().step([9.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        mpc().step([np.nan, 0.0])


def _failing_daqp(flag):
    """A stand-in for the daqp module whose every solve returns exit flag ``flag``."""

    class Failing:
        @staticmethod
        def solve(H, f, *args, **kw):
            return np.zeros(len(f)), 0.0, flag, {"iterations": 0, "lam": np.zeros(0)}

    return Failing


@pytest.mark.parametrize("flag, error, says", [
    (-1, InfeasibleStateError, "no solution"), (-4, SolverError, "iteration limit"),
    (-2, SolverError, "cycling"), (-7, SolverError, "time limit")])
def test_solver_failure_is_not_called_infeasible(monkeypatch, flag, error, says):
    """DAQP's infeasible flag (-1) means the state has no (M); any other failure (iteration
    limit -4, cycling -2, time limit -7: DAQP's docs, settings.md "Exit flags") is the
    solver's, raised as SolverError naming the flag, never as InfeasibleStateError (which
    the closed loop answers with its fallback)."""
    import softland.miqp

    M, x = mpc(), np.array([1.0, 0.5])
    M.step(x)  # feasible here
    monkeypatch.setattr(softland.miqp, "daqp", _failing_daqp(flag))
    with pytest.raises(error, match=says) as info:
        M.step(x)
    assert type(info.value) is error


@pytest.mark.parametrize("flag", [-4, -2])
def test_enumeration_does_not_call_a_solver_failure_infeasible(monkeypatch, flag):
    """by_enumeration skips a candidate DAQP finds infeasible (-1), but a failed solve of a
    candidate leaves (M) undecided: SolverError, not InfeasibleStateError."""
    import softland.miqp

    M, x = mpc(), np.array([1.0, 0.5])
    assert len(M.candidates(x))  # so every candidate is solved, and fails
    monkeypatch.setattr(softland.miqp, "daqp", _failing_daqp(flag))
    with pytest.raises(SolverError, match=f"exit flag {flag}"):
        M.by_enumeration(x)
    monkeypatch.setattr(softland.miqp, "daqp", _failing_daqp(-1))
    with pytest.raises(InfeasibleStateError, match="no candidate"):
        M.by_enumeration(x)


def test_q_of_wrong_dimension_is_refused():
    with pytest.raises(ValueError, match="columns"):
        MixedIntegerMPC(A, B, X, U, C_xq, np.array([[-1.0], [0.0], [1.0]]), TUNING)


@given(st.integers(0, 2**32 - 1))
def test_hessian_weight_is_the_cost_of_moving_u0(seed):
    """1/2 d'S d = min_r 1/2 [d; r]'H[d; r]: the Schur complement (up to its trace scale)."""
    rng = np.random.default_rng(seed)
    m, k = 2, 4
    L = rng.normal(size=(m * k, m * k))
    H = L @ L.T + 0.1 * np.eye(m * k)
    S = hessian_weight(H, m)
    d = rng.normal(size=m)
    # The later inputs' best response to d, by least squares on the stationarity rows.
    r = np.linalg.lstsq(H[m:, m:], -H[m:, :m] @ d, rcond=None)[0]
    increase = 0.5 * np.r_[d, r] @ H @ np.r_[d, r]
    Hs = H[:m, :m] - H[:m, m:] @ np.linalg.solve(H[m:, m:], H[m:, :m])
    assert 0.5 * d @ S @ d * np.trace(Hs) / m == pytest.approx(increase, rel=1e-8)
    assert np.trace(S) == pytest.approx(m)


def test_hessian_weight_refuses_bad_input():
    with pytest.raises(ValueError, match="multiple of m"):
        hessian_weight(np.eye(3), 2)
    with pytest.raises(ValueError, match="positive definite"):
        hessian_weight(-np.eye(4), 2)
    with pytest.raises(ValueError, match="unknown kind"):
        hessian_weight(np.eye(4), 2, kind="diag")
