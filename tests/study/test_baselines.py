"""The baselines on the vehicle: the MIQP's guarantee, its exactness, the rules' coverage.

Against the committed design (``figures/data/design.json``). The MIQP's claim is that its
q_0 keeps every true plant's successor in C without any rounding error to cover; it is
tested on states of C and true parameters sampled from Sec. 4's intervals (hypothesis),
and its branch and bound against enumeration of Q.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softland.miqp import MixedIntegerMPC
from softland.mpc import InfeasibleStateError
from softland.simulation import margin
from softland.study import baselines, paths
from softland.study.case_study import CaseStudy
from softland.study.design import load_design
from softland.study.montecarlo import coverage, rule_error_sets
from softland.study.trials import tunings
from softland.study.vehicle import discrete_model, nominal_model, sample_parameters

INSIDE = -1e-9  # margin of a successor to C (unit rows): the guarantee holds to round-off
COST = 1e-7  # relative agreement of two exact MIQP optima


@pytest.fixture(scope="module")
def setup():
    case, design = CaseStudy(), load_design()
    C_xq = baselines.exact_input_set(design)
    A, B = nominal_model(case)
    miqp = {t: MixedIntegerMPC(A, B, case.X, design.U, C_xq, design.Q, tun)
            for t, tun in tunings(case).items()}
    return case, design, C_xq, miqp


def _state_of_C(design, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    V = design.C.vertices
    # Sparse convex weights: states near C's boundary, where the guarantee is tight.
    return rng.dirichlet(np.full(len(V), 0.05)) @ V


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), tuning=st.sampled_from(["fast", "slow"]))
def test_miqp_keeps_every_sampled_plant_in_C(setup, seed, tuning):
    """For x in C: q_0 in Q, and A(xi) x + B(xi) q_0 in C for sampled true parameters xi."""
    case, design, _, miqp = setup
    x = _state_of_C(design, seed)
    q0 = miqp[tuning].step(x).u0
    assert any(np.array_equal(q0, q) for q in design.Q)
    for p in sample_parameters(case, np.random.default_rng(seed), 8):
        Ad, Bd = discrete_model(case, *p)
        assert margin(design.C, Ad @ x + Bd @ q0)[0] >= INSIDE


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1))
def test_miqp_branch_and_bound_equals_enumeration(setup, seed):
    """DAQP's branch and bound and enumeration of Q give the same optimal value."""
    _, design, _, miqp = setup
    x = _state_of_C(design, seed)
    M = miqp["fast"]
    res = M.step(x)
    _, val = M.by_enumeration(x)
    assert M.cost(x, res.z) == pytest.approx(val, rel=COST, abs=COST)


def test_miqp_refuses_a_state_outside_C(setup):
    _, _, _, miqp = setup
    with pytest.raises(InfeasibleStateError):
        miqp["fast"].step(np.array([-1000.0, 500.0, 0.0]))


def test_coverage_matches_the_monte_carlo_error_sets(setup):
    """The designed rule is covered, the naive one is not, as rule_error_sets measures."""
    _, design, _, _ = setup
    ref = rule_error_sets(design)
    for rule, W in (("designed", design.W_star), ("naive", np.eye(2))):
        c = coverage(design, W)
        assert c["outside_error_set"] == pytest.approx(ref[rule]["outside_error_set"], abs=1e-12)
        assert c["covered"] == (rule == "designed")


def test_small_run_keeps_the_guaranteed_controllers_in_C(setup):
    """3 paired trials: the covered controllers never leave C; rows have the schema."""
    case, design, _, _ = setup
    data = baselines.baselines_json(design, case, trials=3)
    keys = {"controller", "tuning", "time_varying", "trials", "violated_X", "left_C",
            "cost_mean", "mean_time_to_target", "solve_us_median", "solve_us_p90",
            "covered_by_guarantee"}
    assert len(data["rows"]) == 16
    for r in data["rows"]:
        assert keys <= r.keys()
        if r["covered_by_guarantee"]:
            assert r["left_C"] == 0 and r["violated_X"] == 0, r


def test_committed_baselines_match_the_coverage(setup):
    """baselines.json's coverage is what the committed design gives (file = pipeline)."""
    path = paths.DATA / "baselines.json"
    if not path.exists():
        pytest.skip("baselines.json not generated yet")
    _, design, _, _ = setup
    data = json.loads(path.read_text())
    assert data["coverage"]["designed/fast"]["covered"] is True
    W = np.array(data["coverage"]["hessian/slow"]["W"])
    assert coverage(design, W)["outside_error_set"] == pytest.approx(
        data["coverage"]["hessian/slow"]["outside_error_set"], abs=1e-12)


def _synthetic(naive_cost: float, naive_left: int, naive_us: float,
               designed_left: int = 0) -> dict:
    def row(name, tuning, tv, rel, left, us, t):
        return {"controller": name, "tuning": tuning, "time_varying": tv, "trials": 100,
                "violated_X": 0, "left_C": left, "cost_vs_designed": rel, "reached_target": 100,
                "cost_vs_designed_se": 1e-4, "mean_time_to_target": t,
                "solve_us_median": us, "covered_by_guarantee": name in ("designed", "miqp")}
    rows = []
    for tuning in ("fast", "slow"):
        for tv in (False, True):
            rows += [row("designed", tuning, tv, 0.0, designed_left, 100.0, 10.0),
                     row("naive", tuning, tv, naive_cost, naive_left, naive_us, 10.0),
                     row("hessian", tuning, tv, 0.0, 0, 100.0, 10.0),
                     row("miqp", tuning, tv, -0.01, 0, 1000.0, 12.0)]
    return {"rows": rows}


def test_verdicts_follow_the_numbers():
    """Each verdict follows its rule: exits and no guarantee win, cost and speed by tie bands."""
    v = baselines.verdicts(_synthetic(naive_cost=-0.01, naive_left=5, naive_us=50.0))
    naive = v[0]
    assert "wins on guarantee" in naive and (
        "safety (trials that left X: naive 0, designed 0; left C: naive 10, designed 0; of "
        "200 each, both realizations pooled)") in naive
    assert "loses on cost (naive -1.000%" in naive and "step time (naive x0.5)" in naive
    assert "tie band +-0.100%" in naive
    miqp = v[4]
    assert "wins on time to target" in miqp and "step time (miqp x10.0)" in miqp
    assert "loses on cost (miqp -1.000%" in miqp
    tie = baselines.verdicts(_synthetic(naive_cost=0.0005, naive_left=0, naive_us=110.0))[0]
    assert "ties on cost" in tie and "step time (naive x1.1)" in tie.split("ties on")[1]
    worse = baselines.verdicts(_synthetic(0.0, 0, 100.0, designed_left=3))[2]  # vs hessian
    assert "loses on safety (trials that left X: hessian 0, designed 0; left C: hessian 0, " \
        "designed 6" in worse
