"""The MPC (11), its backends, the closed loop, the Monte Carlo summary and the recording."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softland.mpc import InfeasibleStateError, QuantizedMPC
from softland.rounding import RoundingRule
from softland.study.closed_loop import controller, initial_states, margin
from softland.study.closed_loop import simulate_vehicle as simulate
from softland.study.design import load_design
from softland.study.montecarlo import rule_error_sets, run
from softland.study.summary import summarize
from softland.study.trials import tunings
from softland.study.vehicle import nominal_model

FEAS = 1e-8  # DAQP primal tolerance is 1e-9; rows are unit-norm


@pytest.fixture(scope="module")
def design(offline):
    return offline


@pytest.fixture(scope="module", params=["fast", "slow"])
def mpc(request, design, case):
    A, B = nominal_model(case)
    return QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)[request.param])


@pytest.fixture(scope="module")
def states(design, case):
    return initial_states(case, design.C, np.random.default_rng(1), 12)


def reference(mpc: QuantizedMPC, x0):
    """The full QP (all C_xu rows, none filtered) by Clarabel through cvxpy."""
    z = cp.Variable(len(mpc.H))
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(mpc.H)) + (mpc.F @ x0) @ z),
                      [mpc.G @ z <= mpc.g + mpc.S @ x0])
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL
    return z.value, prob.value


def test_qp_solution_satisfies_every_constraint(mpc, states):
    for x0 in states:
        res = mpc.step(x0)
        assert res.status == "optimal"
        assert mpc.violation(x0, res.u0) <= FEAS
        # Full constraint set of the QP, including the C_xu rows filtered for speed.
        assert np.max(mpc.G @ res.z - (mpc.g + mpc.S @ x0)) <= FEAS


def test_daqp_agrees_with_clarabel(mpc, states):
    """u0 to 1e-5 (both solve the QP to ~1e-8; the QP is strictly convex, R > 0)."""
    for x0 in states[:6]:
        z_ref, _ = reference(mpc, x0)
        assert np.allclose(mpc.step(x0).u0, z_ref[:2], atol=1e-5)


def test_osqp_returns_admissible_and_near_optimal_input(design, case, states):
    """OSQP is first order: its u0 may differ, but it is admissible and near the optimum."""
    A, B = nominal_model(case)
    osqp_mpc = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)["slow"],
                              backend="osqp")
    for x0 in states[:6]:
        res = osqp_mpc.step(x0)
        assert osqp_mpc.violation(x0, res.u0) <= FEAS
        z_ref, _ = reference(osqp_mpc, x0)
        assert np.linalg.norm(res.u0 - z_ref[:2]) <= 0.2


@settings(max_examples=8)
@given(seed=st.integers(0, 2**32 - 1), time_varying=st.booleans())
def test_designed_rule_never_leaves_X_or_C(design, case, seed, time_varying):
    """From sampled states of C, random true parameters (fixed or per step), W*: stay in C."""
    rng = np.random.default_rng(seed)
    A, B = nominal_model(case)
    rule = RoundingRule(design.Q, design.W_star)
    x0 = initial_states(case, design.C, rng, 1)[0]
    for tuning in tunings(case).values():
        m = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning)
        tr = simulate(controller(case, m, rule), case, case.X, design.C, x0, rng, 200,
                      time_varying)
        assert not tr.violated_X and not tr.left_C
        assert tr.fallback_steps == 0
        assert tr.reached_target


def test_fallback_outside_C(design, case):
    """A state in X but outside C: (11) is infeasible, the soft fallback answers."""
    A, B = nominal_model(case)
    m = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)["fast"])
    # At y = -10 m the cone allows y' up to 0.6 * 12 = 7.2 m/s; C stops far lower.
    x0 = np.array([-10.0, 6.5, 0.0])
    assert margin(case.X, x0)[0] > 0 and margin(design.C, x0)[0] < 0
    with pytest.raises(InfeasibleStateError):
        m.step(x0)
    tr = simulate(controller(case, m, RoundingRule(design.Q, design.W_star)), case, case.X,
                  design.C, x0, np.random.default_rng(0), 5)
    assert tr.status[0] == "fallback" and tr.fallback_steps >= 1
    assert np.all(design.U.contains(tr.u, tol=FEAS))


def test_held_steps_are_counted_as_fallback_steps(design, case):
    """after_exit = 'hold': where (11) is infeasible the last input is held (status 'held'),
    that controller's fallback, so Trajectory.fallback_steps and the Monte Carlo summary
    count it (they read 0 for every held step before)."""
    A, B = nominal_model(case)
    m = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)["fast"])
    x0 = np.array([-10.0, 6.5, 0.0])  # in X, outside C: see test_fallback_outside_C
    held_case = dataclasses.replace(case, after_exit="hold")
    tr = simulate(controller(held_case, m, RoundingRule(design.Q, design.W_star)), held_case,
                  case.X, design.C, x0, np.random.default_rng(0), 5)
    held = sum(s == "held" for s in tr.status)
    assert tr.status[0] == "held" and held >= 1
    assert tr.fallback_steps == held + sum(s == "fallback" for s in tr.status)
    (summary,) = summarize({("designed", "fast"): [tr]}, case.judging.visible_violation, case.X)
    assert summary.fallback_steps == tr.fallback_steps


def test_bad_input_is_refused_clearly(design, case):
    A, B = nominal_model(case)
    with pytest.raises(ValueError, match="C_xu must live"):
        QuantizedMPC(A, B, case.X, design.U, design.C, tunings(case)["fast"])
    with pytest.raises(ValueError, match="unknown backend"):
        QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)["fast"], "cplex")
    m = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)["fast"])
    with pytest.raises(ValueError, match=r"x0 must have shape \(3,\)"):
        m.step(np.zeros(2))


def test_summary_counts(design, case):
    runs = run(design, case, trials=3)
    rows = [r.to_json() for r in summarize(runs, case.judging.visible_violation, case.X)]
    assert {(r["controller"], r["tuning"]) for r in rows} == set(runs)
    for r in rows:
        trajs = runs[(r["controller"], r["tuning"])]
        assert r["trials"] == 3
        assert r["violated_X"] == sum(np.min(t.margin_X) < 0 for t in trajs)
        assert r["reached_target"] == sum(t.reached_target for t in trajs)
    # Paired trials: every rule sees the same initial states.
    x0 = {k: np.array([t.x[0] for t in v]) for k, v in runs.items()}
    assert np.array_equal(x0[("designed", "fast")], x0[("naive", "slow")])


def test_reruns_are_identical(design, case):
    """Seeded trials: two runs give the same arrays, bit for bit, and both rules share x0."""
    first, second = run(design, case, trials=3), run(design, case, trials=3)
    for key in first:
        for a, b in zip(first[key], second[key], strict=True):
            assert np.array_equal(a.x, b.x) and np.array_equal(a.q, b.q)
            assert np.array_equal(a.params, b.params)
    for t in ("fast", "slow"):
        for a, b in zip(first[("designed", t)], first[("naive", t)], strict=True):
            assert np.array_equal(a.x[0], b.x[0]) and np.array_equal(a.params[0], b.params[0])


def test_committed_monte_carlo_is_what_the_committed_design_gives(case):
    """figures/data/montecarlo.json is reproduced from figures/data/design.json."""
    data = Path(__file__).resolve().parents[2] / "figures/data"
    committed = json.loads((data / "montecarlo.json").read_text())["runs"]
    fresh = [r.to_json() for r in summarize(run(load_design(data / "design.json"), case),
                                            case.judging.visible_violation, case.X)]
    assert [r.keys() for r in fresh] == [r.keys() for r in committed]
    for f, c in zip(fresh, committed, strict=True):
        for key, value in c.items():  # counts exactly, floats to round-off across machines
            assert f[key] == (value if isinstance(value, (str, int)) or value is None
                              else pytest.approx(value, rel=1e-9, abs=1e-12)), (key, f, c)


def test_rule_error_sets_against_the_design(design):
    """The designed rule's errors are the design's error set; the naive rule's are not."""
    sets = rule_error_sets(design)
    # Two computations of the same number: Algorithm 1's containment test and this one.
    assert sets["designed"]["max_wWw"] == pytest.approx(design.raw["max_wWw"], rel=1e-9)
    assert sets["designed"]["outside_error_set"] <= 1e-9
    assert sets["naive"]["max_wWw"] > 1.0 and sets["naive"]["outside_error_set"] > 0.0
