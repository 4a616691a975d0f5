"""Tests of the MPC step (11): input checks, exactness of constraint generation, infeasibility.

Two plants:

- a scalar system with horizon 1, whose optimum is the unconstrained minimizer clipped to
  an interval computed by hand (exact to round-off: DAQP is an active-set solver);
- the committed vehicle design (``figures/data/design.json`` via ``load_design()``,
  marked VEHICLE below), whose 1,538 rows of C_xu are what constraint generation is for.
  Its references are a fresh DAQP solve of the full QP from scratch (cold, every live
  row; fast, exact to ~1e-10) and Clarabel through cvxpy (independent, interior point,
  ~1e-8; u0 compared to 1e-5 as in tests/study/test_closed_loop.py).
"""

from __future__ import annotations

import math

import cvxpy as cp
import daqp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from softland.mpc import INF, InfeasibleStateError, QuantizedMPC, Tuning, recovery
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import controller, initial_states, simulate_vehicle
from softland.study.design import load_design
from softland.study.montecarlo import tunings
from softland.study.vehicle import nominal_model
from softland.tolerances import DEFAULT

QP_CHECK = DEFAULT.qp_check  # admissibility of a returned u0 (unit-norm rows)
EXACT = 1e-8  # two active-set solutions of the same strictly convex QP (seen: 3e-10)
CLARABEL = 1e-5  # u0 against Clarabel (interior point to ~1e-8; the QP is well scaled)

# --------------------------------------------------------------------------- scalar plant
# x+ = a x + b u, U = [-1, 1], X = [-10, 10], C_xu = {|x| <= 5, |x + u| <= 4}, N = 1.
a, b, q, r = 1.2, 1.0, 1.0, 0.5
# Scalar DARE b^2 P^2 + (r (1 - a^2) - q b^2) P - q r = 0, positive root.
_p = (-(r * (1 - a * a) - q * b * b) + math.sqrt((r * (1 - a * a) - q * b * b) ** 2
                                                + 4 * b * b * q * r)) / (2 * b * b)


def scalar_mpc(**kw) -> QuantizedMPC:
    U = Polytope.from_halfspaces([[1.0], [-1.0]], [1.0, 1.0])
    X = Polytope.from_halfspaces([[1.0], [-1.0]], [10.0, 10.0])
    C_xu = Polytope.from_halfspaces([[1, 0], [-1, 0], [1, 1], [-1, -1]], [5, 5, 4, 4])
    return QuantizedMPC([[a]], [[b]], X, U, C_xu, Tuning((q,), (r,), 1, name="scalar"), **kw)


def scalar_optimum(x: float) -> tuple[float | None, float]:
    """u0 of (11) at x (None if infeasible) and the distance of x to the feasibility boundary."""
    lo = max(-1.0, -4.0 - x, (-10.0 - a * x) / b)
    hi = min(1.0, 4.0 - x, (10.0 - a * x) / b)
    gap = min(hi - lo, 5.0 - abs(x))
    if gap < 0:
        return None, gap
    return float(np.clip(-_p * a * b * x / (r + _p * b * b), lo, hi)), gap


scalar_states = st.one_of(st.floats(-8.0, 8.0), st.sampled_from([np.nan, np.inf, -np.inf]))


@given(xs=st.lists(scalar_states, min_size=1, max_size=12))
def test_scalar_step_is_the_clipped_minimizer_whatever_came_before(xs):
    """Each step raises the documented error or returns the analytic optimum (to 1e-9)."""
    mpc = scalar_mpc()
    for x in xs:
        if not math.isfinite(x):
            with pytest.raises(ValueError, match="x0 must be finite"):
                mpc.step([x])
            continue
        u, gap = scalar_optimum(x)
        if abs(gap) < 1e-7:  # within solver tolerance of the boundary: either answer is right
            continue
        if u is None:
            with pytest.raises(InfeasibleStateError):
                mpc.step([x])
        else:
            res = mpc.step([x])
            assert res.status == "optimal"
            assert res.u0[0] == pytest.approx(u, abs=1e-9)
            assert mpc.violation([x], res.u0) <= QP_CHECK


def test_scalar_fallback_and_projection_outside():
    mpc = scalar_mpc()
    res = mpc.fallback([7.0])  # |x| > 5: (11) infeasible, the soft QP answers in U
    assert res.status == "fallback" and np.all(np.abs(res.u0) <= 1.0 + QP_CHECK)
    with pytest.raises(InfeasibleStateError):
        mpc.project_admissible([7.0], [0.0])
    assert mpc.project_admissible([3.5], [1.0])[0] == pytest.approx(0.5, abs=1e-8)


def test_fallback_keeps_the_request_in_U_to_qp_check_and_its_direction(monkeypatch):
    """A solver that returns a point outside U by more than qp_check (DAQP at its default
    tolerance did so by 1.8e-7 beside two nearly parallel rows of U) for both the soft QP
    and the projection: the fallback scales the request into U, it does not coast on
    u = 0 (which turned braking into coasting and 26 of 50 trials of an atlas row into
    violations of X). Every DAQP call of the fallback runs at qp_primal."""
    mpc = scalar_mpc()
    calls = []
    real = daqp.solve

    def outside(H, f, A, bupper, blower, sense, **kw):
        calls.append(kw.get("primal_tol"))
        z, fval, flag, info = real(H, f, A, bupper, blower, sense, **kw)
        z = np.asarray(z, dtype=float).copy()
        z[0] = -(1.0 + 1.8e-7)  # the hard row |u| <= 1 broken by 1.8e-7
        return z, fval, flag, info

    monkeypatch.setattr(recovery.daqp, "solve", outside)
    res = mpc.fallback([7.0])  # x > 5: the soft QP wants u = -1 (towards the set)
    assert res.status == "fallback"
    assert abs(res.u0[0]) <= 1.0 - QP_CHECK + 1e-15
    assert res.u0[0] == pytest.approx(-1.0, abs=1e-8)  # the request's direction, scaled
    assert calls and all(t == DEFAULT.qp_primal for t in calls)


def test_scaling_into_U_stays_finite_beside_a_row_closer_to_0_than_qp_check():
    """A row of U with 0 < b <= qp_check leaves no room to spare: the request is scaled to
    0 (inside U), not by a negative factor (which reversed its direction)."""
    U = Polytope(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]),
                 np.array([1.0, 1.0, QP_CHECK / 2, 1.0]))
    for u in (np.array([0.5, 0.5]), np.array([2.0, 0.0]), np.array([0.0, -3.0])):
        out = recovery._into_U(U, u, DEFAULT)
        assert np.all(np.isfinite(out)) and np.all(U.A @ out <= U.b)
        assert out @ u >= 0.0 and np.linalg.norm(out) <= np.linalg.norm(u)  # along u, to 0
        assert abs(out[0] * u[1] - out[1] * u[0]) <= 1e-15  # parallel to u


def test_scalar_kkt_check_accepts_the_optimum_only():
    """WorkingSetSolver.kkt: DAQP's optimum and multipliers of the full scalar QP pass at
    1e-9; the same z moved by 1e-6 fails (stationarity is then off by ~1e-6)."""
    mpc = scalar_mpc()
    for x in (-3.9, 0.5, 3.0):  # the clip active below and above, and inactive
        H, f, G, upper = mpc.qp_data([x])
        keep = upper < 1e29
        z, _, flag, info = daqp.solve(H, f, G[keep], upper[keep], np.full(keep.sum(), -1e30),
                                      np.zeros(keep.sum(), dtype=np.intc))
        assert flag == 1
        lam = info["lam"]
        assert mpc.solver.kkt(z, f, lam, G[keep], upper[keep], 1e-9)
        assert not mpc.solver.kkt(z + 1e-6, f, lam, G[keep], upper[keep], 1e-9)


def test_scalar_one_row_certificate():
    """recovery.certify_one_row: at |x| > 5 the row |x| <= 5 of C_xu (no u in it) is met by
    no u in U, an exact certificate; inside, no row is (no claim at x = 3.9)."""
    mpc = scalar_mpc()
    with pytest.raises(InfeasibleStateError, match="no u in U meets row 0 of C_xu"):
        recovery.certify_one_row(mpc.qp, [7.0], mpc.qp.upper(np.array([7.0])))
    assert recovery.certify_one_row(mpc.qp, [3.9], mpc.qp.upper(np.array([3.9]))) is None


# --------------------------------------------------------------------------- condensed QP

@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), tuning=st.sampled_from(["fast", "slow"]))
def test_condensed_qp_is_the_mpc_it_condenses(design, vehicle, seed, tuning):
    """VEHICLE: for random x_0 and z, (i) Phi x_0 + Gamma z are the states x_1..x_N of the
    nominal model (11b); (ii) the row blocks X, U, C_xu of G z - g - S x_0 are the
    residuals of x_k in X, u_k in U and (x_0, u_0) in C_xu (11c)-(11d); (iii)
    1/2 z'Hz + (F x_0)'z is half the cost (11a) minus its terms in x_0 alone. All to
    1e-9 relative to the size of the terms (sums of products of O(1e3) numbers)."""
    case, (A, B) = vehicle
    qp = build(design, vehicle, tuning).qp
    n, m, N = qp.n, qp.m, qp.N
    rng = np.random.default_rng(seed)
    x0, z = rng.normal(0, 50, n), rng.normal(0, 1, N * m)
    u = z.reshape(N, m)
    xs = [x0]
    for k in range(N):
        xs.append(A @ xs[-1] + B @ u[k])
    xs = np.array(xs)
    pred = (qp.Phi @ x0 + qp.Gamma @ z).reshape(N, n)
    assert np.allclose(pred, xs[1:], rtol=1e-9, atol=1e-9 * np.abs(xs).max())
    res = qp.G @ z - qp.g - qp.S @ x0
    X = case.X
    scale = 1e-9 * (1.0 + np.abs(xs).max())
    assert np.allclose(res[qp.rows_x], (xs[1:] @ X.A.T - X.b).ravel(), atol=scale)
    assert np.allclose(res[qp.rows_u], (u @ qp.U.A.T - qp.U.b).ravel(), atol=1e-12)
    assert np.allclose(res[qp.rows_c], qp.Cx @ x0 + qp.Cu @ u[0] - qp.cb, atol=scale)
    Qx, R = qp.tuning.matrices()
    cost = (sum(x @ Qx @ x for x in xs[1:N]) + xs[N] @ qp.P @ xs[N]
            + sum(uk @ R @ uk for uk in u))
    # The terms in x_0 alone: 1/2 (Phi x_0)' Qbar (Phi x_0), Qbar = diag(Q, ..., Q, P).
    Qbar_Phi_x0 = np.concatenate([Qx @ x for x in (qp.Phi @ x0).reshape(N, n)[:-1]]
                                 + [qp.P @ (qp.Phi @ x0)[-n:]])
    const = 0.5 * (qp.Phi @ x0) @ Qbar_Phi_x0
    condensed = 0.5 * z @ qp.H @ z + (qp.F @ x0) @ z
    assert condensed == pytest.approx(0.5 * cost - const, rel=1e-9, abs=1e-9 * abs(const))


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1))
def test_implied_and_unmeetable_rows_are_decided_by_every_u_in_U(design, vehicle, seed):
    """VEHICLE: at a random x_0 near C, a C_xu row the QP marks implied (right side >=
    ``implied``) is met by every vertex of U grown by qp_check (hence by every u the QP
    returns), exactly; a row below ``lU_tol`` is violated by every vertex of U by more
    than qp_check, so no u in U meets it: the one-row certificate is sound."""
    qp = build(design, vehicle, "slow").qp
    rng = np.random.default_rng(seed)
    lo, hi = design.C.vertices.min(0), design.C.vertices.max(0)
    x0 = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
    r = qp.cb - qp.Cx @ x0
    V = qp.U.vertices * (1.0 + QP_CHECK / np.min(qp.U.b))  # {U.A u <= U.b + qp_check} in it
    CuV = qp.Cu @ V.T
    implied = r >= qp.implied
    assert implied.any()
    assert np.all(CuV[implied] <= r[implied, None])
    unmet = r < qp.lU_tol
    assert np.all(qp.Cu[unmet] @ qp.U.vertices.T > r[unmet, None] + QP_CHECK)
    _, _, _, upper = qp.qp_data(x0)
    assert np.array_equal(upper[qp.rows_c] == INF, implied)


# --------------------------------------------------------------------------- input checks

@pytest.mark.parametrize("kwargs, match", [
    (dict(N=0), "Tuning.N"), (dict(N=2.5), "Tuning.N"), (dict(N=True), "Tuning.N"),
    (dict(Q=(-1.0,)), "Tuning.Q must be positive semidefinite"),
    (dict(R=(0.0,)), "Tuning.R must be positive definite"),
    (dict(R=(np.nan,)), "Tuning.R must be finite"), (dict(Q=()), "Tuning.Q must be a non-empty"),
    (dict(Q="ab"), "Tuning.Q must be numbers"),
])
def test_tuning_is_validated(kwargs, match):
    args = dict(name="t", Q=(1.0,), R=(1.0,), N=3) | kwargs
    with pytest.raises(ValueError, match=match):
        Tuning(**args)


def test_constructor_is_validated():
    ok = scalar_mpc()
    X, U = Polytope.from_halfspaces([[1.0], [-1.0]], [10.0, 10.0]), ok.U
    C_xu = Polytope.from_halfspaces([[1, 0], [-1, 0], [1, 1], [-1, -1]], [5, 5, 4, 4])
    t = Tuning((q,), (r,), 1, name="scalar")
    with pytest.raises(ValueError, match="A and B must be finite"):
        QuantizedMPC([[np.nan]], [[b]], X, U, C_xu, t)
    with pytest.raises(ValueError, match=r"A must be \(1, 1\)"):
        QuantizedMPC([[a, 0.0]], [[b]], X, U, C_xu, t)
    with pytest.raises(ValueError, match="Q must be 1 x 1 and R 1 x 1"):
        QuantizedMPC([[a]], [[b]], X, U, C_xu, Tuning((1.0, 1.0), (r,), 1, name="t"))
    with pytest.raises(ValueError, match="U must be a Polytope"):
        QuantizedMPC([[a]], [[b]], X, [[-1.0, 1.0]], C_xu, t)
    with pytest.raises(ValueError, match="C_xu must live"):
        QuantizedMPC([[a]], [[b]], X, U, X, t)
    shifted = Polytope.from_halfspaces([[1.0], [-1.0]], [2.0, -1.0])  # U = [1, 2]
    with pytest.raises(ValueError, match="0 in its interior"):
        QuantizedMPC([[a]], [[b]], X, shifted, C_xu, t)
    with pytest.raises(ValueError, match="DARE"):  # unstable and no input: not stabilizable
        QuantizedMPC([[a]], [[0.0]], X, U, C_xu, t)
    with pytest.raises(ValueError, match="unknown backend"):
        QuantizedMPC([[a]], [[b]], X, U, C_xu, t, backend="cplex")


@pytest.mark.parametrize("method", ["step", "fallback", "qp_data", "certify_infeasible"])
@pytest.mark.parametrize("x0, match", [([np.nan], "x0 must be finite"),
                                       ([np.inf], "x0 must be finite"),
                                       ([1.0, 2.0], r"x0 must have shape \(1,\)"),
                                       (1.0, r"x0 must have shape \(1,\)")])
def test_bad_states_are_refused_by_every_entry_point(method, x0, match):
    with pytest.raises(ValueError, match=match):
        getattr(scalar_mpc(), method)(x0)


@pytest.mark.parametrize("method", ["violation", "project_admissible"])
def test_bad_inputs_are_refused(method):
    mpc = scalar_mpc()
    with pytest.raises(ValueError, match="u0 must be finite"):
        getattr(mpc, method)([0.0], [np.nan])
    with pytest.raises(ValueError, match=r"u0 must have shape \(1,\)"):
        getattr(mpc, method)([0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="x0 must be finite"):
        getattr(mpc, method)([np.inf], [0.0])


# --------------------------------------------------------------------------- VEHICLE design

@pytest.fixture(scope="module")
def design():
    """VEHICLE: the committed offline design (figures/data/design.json)."""
    return load_design()


@pytest.fixture(scope="module")
def vehicle():
    case = CaseStudy()
    return case, nominal_model(case)


def build(design, vehicle, tuning: str, **kw) -> QuantizedMPC:
    case, (A, B) = vehicle
    return QuantizedMPC(A, B, case.X, design.U, design.C_xu, tunings(case)[tuning], **kw)


def full_qp(mpc: QuantizedMPC, x0) -> np.ndarray | None:
    """The full QP by DAQP from scratch (cold; implied rows dropped), None if infeasible."""
    H, f, G, upper = mpc.qp_data(x0)
    keep = upper < 1e29
    z, _, flag, _ = daqp.solve(H, f, G[keep], upper[keep], np.full(keep.sum(), -1e30),
                               np.zeros(keep.sum(), dtype=np.intc),
                               primal_tol=DEFAULT.qp_primal)
    if flag != 1:
        return None
    assert np.max(G @ z - (mpc.g + mpc.S @ x0)) <= QP_CHECK  # the reference is feasible
    return z


class Clarabel:
    """The full QP (every row, none filtered) in cvxpy with x0 a Parameter, built once."""

    def __init__(self, mpc: QuantizedMPC):
        self.x0 = cp.Parameter(mpc.n)
        self.z = cp.Variable(len(mpc.H))
        self.prob = cp.Problem(
            cp.Minimize(0.5 * cp.quad_form(self.z, cp.psd_wrap(mpc.H))
                        + (mpc.F @ self.x0) @ self.z),
            [mpc.G @ self.z <= mpc.g + mpc.S @ self.x0])

    def __call__(self, x0) -> np.ndarray | str | None:
        """u0, None if certified infeasible, or "unknown" (inaccurate)."""
        self.x0.value = np.asarray(x0, float)
        self.prob.solve(solver=cp.CLARABEL)
        if self.prob.status == cp.OPTIMAL:
            return self.z.value[:2]
        return None if self.prob.status == cp.INFEASIBLE else "unknown"


@pytest.fixture(scope="module")
def pool(design, vehicle):
    """VEHICLE: states of C (uniform by rejection), states outside C, non-finite states."""
    rng = np.random.default_rng(3)
    lo, hi = design.C.vertices.min(0), design.C.vertices.max(0)
    P = rng.uniform(lo, hi, (4000, 3))
    inside = P[design.C.contains(P)][:60]
    wide = rng.uniform(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), (4000, 3))
    outside = wide[~design.C.contains(wide)][:60]
    named = np.array([[-1000.0, 500.0, 0.0], [0.0, -5.0, 0.0], [-200.0, 10.0, 0.0]])
    bad = np.array([[np.nan, 0.0, 0.0], [-20.0, np.inf, 0.0], [0.0, 0.0, -np.inf]])
    return np.vstack([inside, outside, named, bad])


@pytest.fixture(scope="module")
def references(design, vehicle, pool):
    """Clarabel's answer at every finite state of the pool, per tuning (solved once)."""
    out = {}
    for t in ("fast", "slow"):
        ref = Clarabel(build(design, vehicle, t))
        out[t] = [ref(x) if np.isfinite(x).all() else "bad" for x in pool]
    return out


@settings(max_examples=25)
@given(data=st.data(), tuning=st.sampled_from(["fast", "slow"]))
def test_vehicle_steps_do_not_depend_on_the_sequence(design, vehicle, pool, references,
                                                      data, tuning):
    """VEHICLE: on random sequences of states in C, outside C and non-finite, every step
    raises the documented error or returns an admissible u0 equal to Clarabel's (1e-5) and
    to a fresh MPC's at that state (1e-8)."""
    seq = data.draw(st.lists(st.integers(0, len(pool) - 1), min_size=2, max_size=15))
    mpc = build(design, vehicle, tuning)
    for i in seq:
        x, ref = pool[i], references[tuning][i]
        if isinstance(ref, str) and ref == "bad":
            with pytest.raises(ValueError, match="x0 must be finite"):
                mpc.step(x)
            continue
        assume(not isinstance(ref, str))  # Clarabel inaccurate: no reference
        if ref is None:
            with pytest.raises(InfeasibleStateError):
                mpc.step(x)
            with pytest.raises(InfeasibleStateError):
                build(design, vehicle, tuning).step(x)
            continue
        res = mpc.step(x)
        assert res.status == "optimal" and np.isfinite(res.u0).all()
        assert mpc.violation(x, res.u0) <= QP_CHECK
        assert np.allclose(res.u0, ref, atol=CLARABEL)
        assert np.allclose(res.u0, build(design, vehicle, tuning).step(x).u0, atol=EXACT)


def test_issue_states(design, vehicle):
    """VEHICLE: the states of issue 10, after a NaN state: infeasible, and Clarabel agrees."""
    for t in ("fast", "slow"):
        mpc = build(design, vehicle, t)
        ref = Clarabel(mpc)
        with pytest.raises(ValueError, match="x0 must be finite"):
            mpc.step(np.array([np.nan, 0.0, 0.0]))
        for x in ([-1000.0, 500.0, 0.0], [0.0, -5.0, 0.0], [-200.0, 10.0, 0.0]):
            assert ref(x) is None
            with pytest.raises(InfeasibleStateError):
                mpc.step(np.array(x))
            with pytest.raises(InfeasibleStateError):
                mpc.certify_infeasible(np.array(x))


@pytest.fixture(scope="module")
def agreement_states(design, vehicle):
    """VEHICLE: closed-loop states (in order, 20 landings per tuning) and 800 states of C."""
    case, _ = vehicle
    rule = RoundingRule(design.Q, design.W_star)
    out = {}
    for t in ("fast", "slow"):
        mpc = build(design, vehicle, t)
        x0s = initial_states(case, design.C, np.random.default_rng(5), 20)
        ctrl = controller(case, mpc, rule)
        out[t] = np.vstack([simulate_vehicle(ctrl, case, case.X, design.C, x0,
                                             np.random.default_rng([5, i]),
                                             case.monte_carlo.max_steps,
                                             warm_start=True).x[:-1]
                            for i, x0 in enumerate(x0s)])
    rng = np.random.default_rng(6)
    lo, hi = design.C.vertices.min(0), design.C.vertices.max(0)
    P = rng.uniform(lo, hi, (20000, 3))
    out["random"] = P[design.C.contains(P)][:800]
    return out


def test_constraint_generation_equals_the_full_qp(design, vehicle, agreement_states):
    """VEHICLE: >= 1,000 steps per tuning agree with the full QP solved from scratch (1e-8),
    every 40th also with Clarabel (1e-5); all optimal and admissible.

    The full-QP reference is DAQP without working sets or warm starts (a different code
    path, exact like the step); Clarabel on a subset is the independent check, at ~10 ms a
    solve too slow for every state.
    """
    for t in ("fast", "slow"):
        mpc = build(design, vehicle, t)
        clarabel = Clarabel(mpc)
        states = np.vstack([agreement_states[t], agreement_states["random"]])
        assert len(states) >= 1000
        dev = 0.0
        for i, x in enumerate(states):
            res = mpc.step(x)
            assert res.status == "optimal"
            assert mpc.violation(x, res.u0) <= QP_CHECK
            z = full_qp(mpc, x)
            dev = max(dev, float(np.max(np.abs(res.u0 - z[:2]))))
            if i % 40 == 0:
                assert np.allclose(res.u0, clarabel(x), atol=CLARABEL)
        assert dev <= EXACT, (t, dev)


class Liar:
    """Replacements for ``daqp.solve`` and ``daqp.Model`` whose solves lie (claim optimal
    with a wrong z, or infeasible), sharing one count of lies."""

    def __init__(self, lie: str, times: int):
        self.lie, self.times = lie, times
        self.honest = daqp.solve
        liar = self

        class Model(daqp.Model):
            def setup(self, H, f, A, bu, *args, **kw):
                self.sizes = len(f), len(bu)
                return super().setup(H, f, A, bu, *args, **kw)

            def solve(self):
                return liar.tell(*self.sizes) or super().solve()

        self.Model = Model

    def tell(self, n: int, m: int):
        """A lie about a QP with n variables and m rows, while lies are left (else None)."""
        if self.times <= 0:
            return None
        self.times -= 1
        info = {"iterations": 0, "lam": np.zeros(m)}
        return np.zeros(n), 0.0, 1 if self.lie == "optimal" else -1, info

    def solve(self, H, f, A, bu, *args, **kw):
        return self.tell(len(f), len(bu)) or self.honest(H, f, A, bu, *args, **kw)

    def install(self, monkeypatch) -> None:
        """Every DAQP solve of the package (the working set's, the recovery's) lies."""
        monkeypatch.setattr(daqp, "solve", self.solve)
        monkeypatch.setattr(daqp, "Model", self.Model)


@pytest.mark.parametrize("lie", ["optimal", "infeasible"])
@pytest.mark.parametrize("times", [1, 3, 10**6])
def test_exit_flags_are_never_trusted(design, vehicle, monkeypatch, lie, times):
    """VEHICLE: a solver that lies about its exit flag never reaches the plant: the step
    returns the verified optimum, or an admissible input marked "corrected" (always when
    every solve lies); never an inadmissible u0, never InfeasibleStateError at a state of C.

    One lie is absorbed by the cold full-QP solve; three reach the projection of the
    feasibility LP's point, which is only checked for admissibility."""
    x = initial_states(CaseStudy(), design.C, np.random.default_rng(2), 1)[0]
    z = full_qp(build(design, vehicle, "slow"), x)  # the reference, by an honest DAQP
    Liar(lie, times).install(monkeypatch)
    mpc = build(design, vehicle, "slow")  # its persistent model lies too
    res = mpc.step(x)
    assert np.isfinite(res.u0).all() and mpc.violation(x, res.u0) <= QP_CHECK
    expected = {1: {"optimal"}, 3: {"optimal", "corrected"}, 10**6: {"corrected"}}[times]
    assert res.status in expected
    if res.status == "optimal":
        assert np.allclose(res.u0, z[:2], atol=EXACT)
    monkeypatch.undo()  # honest again: the optimum, whatever before
    assert np.allclose(mpc.step(x).u0, z[:2], atol=EXACT)


def test_osqp_backend_checks_its_answers(design, vehicle, pool):
    """VEHICLE: OSQP's u0 is admissible (corrected if needed); bad and infeasible states raise."""
    mpc = build(design, vehicle, "slow", backend="osqp")
    for x in pool[:3]:
        res = mpc.step(x)
        assert res.status in ("optimal", "corrected")
        assert mpc.violation(x, res.u0) <= QP_CHECK
    with pytest.raises(ValueError, match="x0 must be finite"):
        mpc.step(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(InfeasibleStateError):
        mpc.step(np.array([-1000.0, 500.0, 0.0]))
    res = mpc.step(pool[0])
    assert mpc.violation(pool[0], res.u0) <= QP_CHECK


class LyingOnce:
    """A set-up daqp.Model whose next solve claims 'optimal' with z = 0 (then honest)."""

    def __init__(self, model):
        self.model, self.lies = model, 1

    def update(self, **kw):
        return self.model.update(**kw)

    def setup(self, *args):
        return self.model.setup(*args)

    def solve(self):
        z, fval, flag, info = self.model.solve()
        if self.lies:
            self.lies -= 1
            return np.zeros_like(z), 0.0, 1, {**info, "lam": np.zeros_like(info["lam"])}
        return z, fval, flag, info


def test_a_lie_of_the_warm_model_is_caught(design, vehicle):
    """VEHICLE: after honest steps (the persistent model set up and hot), a model whose
    solve claims 'optimal' with a wrong z is caught by the checks: the step returns the
    verified optimum (via the cold full QP), and the next step is honest again."""
    mpc = build(design, vehicle, "slow")
    xs = initial_states(CaseStudy(), design.C, np.random.default_rng(5), 4)
    for x in xs[:3]:
        mpc.step(x)
    assert mpc.solver.ready  # the hot path: update + solve on the set-up model
    mpc.solver.model = LyingOnce(mpc.solver.model)
    x = xs[3]
    z = full_qp(mpc, x)
    res = mpc.step(x)
    assert res.status == "optimal" and np.allclose(res.u0, z[:2], atol=EXACT)
    assert res.rounds == DEFAULT.qp_rounds + 1  # the cold full QP answered, not the lie
    assert np.allclose(mpc.step(x).u0, z[:2], atol=EXACT)


def test_an_interrupted_step_leaves_a_usable_controller(design, vehicle, monkeypatch):
    """VEHICLE: an exception in mid-step (after rows were added and the model set up on them,
    e.g. Ctrl-C) does not leave the model on other rows than the working set: every later
    step returns the optimum."""
    mpc = build(design, vehicle, "slow")
    xs = initial_states(CaseStudy(), design.C, np.random.default_rng(6), 12)
    mpc.step(xs[0])

    def interrupt(*args):
        raise KeyboardInterrupt

    interrupted = 0
    for x in xs[1:]:
        with monkeypatch.context() as m:
            m.setattr(mpc.solver, "kkt", interrupt)
            try:
                mpc.step(x)
            except KeyboardInterrupt:
                interrupted += 1
        res = mpc.step(x)
        assert res.status == "optimal" and np.allclose(res.u0, full_qp(mpc, x)[:2], atol=EXACT)
    assert interrupted >= 1


def test_copies_and_pickles_are_independent_controllers(design, vehicle):
    """VEHICLE: copy.copy, copy.deepcopy and pickle give controllers with their own DAQP
    workspace: stepping two copies in turn gives each the optimum (the model is not shared)."""
    import copy
    import pickle

    mpc = build(design, vehicle, "slow")
    xs = initial_states(CaseStudy(), design.C, np.random.default_rng(7), 16)
    for x in xs[:4]:
        mpc.step(x)
    copies = [copy.copy(mpc), copy.deepcopy(mpc), pickle.loads(pickle.dumps(mpc))]
    assert len({id(c.solver.model) for c in (mpc, *copies)}) == 4
    for i, x in enumerate(xs[4:]):
        ctrl = (mpc, *copies)[i % 4]
        assert np.allclose(ctrl.step(x).u0, full_qp(mpc, x)[:2], atol=EXACT)
