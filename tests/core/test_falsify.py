"""The falsifier is sound both ways: no witness where the certificate holds, one where a
rule is unsafe by construction; every witness re-simulates; verdicts do not depend on the
order of the searches.

The plant: the README's double integrator, input gain known to +-10 % (two vertex
systems), X = {|x_i| <= 1}, Q = {-1, -0.5, 0, 0.5, 1}, the designed rule with its
certified C.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softland import (
    DEFAULT,
    Polytope,
    PolytopicSystem,
    QuantizedController,
    Tuning,
    admissible_set,
    algorithm1,
    algorithm2,
    reduce_cover,
)
from softland.falsify import Falsifier, PlantFamily, adversary_key, search

A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([[0.005], [0.1]])
X = Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, 1, 1, 1])
Q = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])
STEPS = 60
EPS = DEFAULT.falsify_exit


@pytest.fixture(scope="module")
def plant():
    """The certified design: systems, C, C_xu, U, the error set and the controller."""
    systems = PolytopicSystem(np.stack([A, A]), np.stack([0.9 * B, 1.1 * B]))
    result = algorithm1(Q, systems, X)
    model = reduce_cover(systems, [0, 1], X, Polytope.from_vertices(Q))
    rci = algorithm2(model, X, result.U, result.error_set)
    assert rci.certificate.holds
    C_xu = admissible_set(rci.C, model, result.U, result.error_set)
    ctrl = QuantizedController.build(systems, X, result.U, C_xu,
                                     Tuning(Q=(1.0, 0.1), R=(0.01,), N=10), result.rule)
    return {"systems": systems, "C": rci.C, "C_xu": C_xu, "result": result, "ctrl": ctrl}


def gain_box(lo: float, hi: float) -> PlantFamily:
    return PlantFamily.box([lo], [hi], lambda p: (A, p[0] * B))


def diagnose(witness, plant) -> str:
    """Which side is wrong when the designed rule has a witness: at the last state in C
    before the exit, (x, u) must be in C_xu, the rounding error in the error set and the
    applied plant in the cover; if all hold the certificate is wrong, else the falsifier
    (or the test's family) applied something the certificate does not cover."""
    tr = witness.trajectory
    k = witness.exit_C_step - 1
    if k < 0:
        return "the start is outside C: the falsifier was given a start the claim excludes"
    xu = np.r_[tr.x[k], tr.u[k]][None]
    in_cxu = bool(plant["C_xu"].contains(xu, tol=1e-9)[0])
    in_w = bool(plant["result"].error_set.contains(tr.w[k][None], tol=1e-9)[0])
    return (f"exit at step {k + 1}: (x, u) in C_xu {in_cxu}, w in W {in_w}: "
            + ("the certificate is wrong" if in_cxu and in_w else
               "the falsifier applied what the certificate does not cover"))


def starts_in(C: Polytope, count: int, seed: int) -> np.ndarray:
    """States of C near its boundary: vertices pulled 5 % towards the origin."""
    rng = np.random.default_rng(seed)
    return 0.95 * C.vertices[rng.choice(len(C.vertices), size=count, replace=False)]


@pytest.mark.parametrize("family", ["cover", "box"])
@pytest.mark.parametrize("reading, options", [
    ("fixed", {"maxiter": 3, "popsize": 4}), ("varying", {}),
    ("varying", {"width": 3, "depth": 2})])
def test_no_witness_where_the_certificate_holds(plant, family, reading, options):
    """The designed rule under the cover's vertex systems (the certificate's reading) and
    under every gain of the box [0.9, 1.1] (inside the cover): no search leaves C, from
    states near C's boundary."""
    fam = PlantFamily.cover(plant["systems"]) if family == "cover" else gain_box(0.9, 1.1)
    f = Falsifier(plant["ctrl"], fam, X, plant["C"], STEPS)
    for r in search(f, starts_in(plant["C"], 8, seed=1), reading, **options):
        assert r.witness is None, diagnose(r.witness, plant)
        assert r.min_margin_C >= -EPS and r.steps > 0


@settings(max_examples=10, deadline=None)
@given(weights=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3).filter(
    lambda w: sum(w) > 1e-3))
def test_greedy_adversary_never_leaves_C_from_sampled_states(plant, weights):
    """Hypothesis samples states of C (convex combinations of three of its vertices); the
    one-step greedy adversary over the cover finds no exit."""
    V = plant["C"].vertices
    w = np.asarray(weights) / np.sum(weights)
    x0 = w @ V[[0, len(V) // 3, 2 * len(V) // 3]]
    f = Falsifier(plant["ctrl"], PlantFamily.cover(plant["systems"]), X, plant["C"], STEPS)
    r = f.varying(x0)
    assert r.witness is None, diagnose(r.witness, plant)


def test_witness_where_the_plant_is_unsafe_by_construction(plant):
    """Gains down to 0 (beyond the cover): at gain 0 the input does nothing, so from
    x0 = (0.9, 0.9) the position is 0.9 + 0.09 k and leaves X at step 2 (1.08 > 1). A
    braking input only increases the margin at any gain, so both the fixed search (its
    corners include 0) and the greedy adversary must find that exit at step 2."""
    f = Falsifier(plant["ctrl"], gain_box(0.0, 1.1), X, plant["C"], STEPS)
    x0 = np.array([0.9, 0.9])
    for r in (f.fixed(x0), f.varying(x0)):
        w = r.witness
        assert w is not None and w.repeated
        assert w.exit_X_step == 2
        np.testing.assert_allclose(w.parameters[:2, 0], 0.0)
        np.testing.assert_allclose(w.trajectory.x[2, 0], 1.08, atol=1e-12)
        assert w.worst_margin_X < -EPS
        assert r.found_at_step == r.steps


def test_witness_re_simulates_through_simulate(plant):
    """A witness's trajectory is simulate()'s on a cold controller with the recorded
    plants, and a second identical search gives the identical witness."""
    from softland import simulate

    f = Falsifier(plant["ctrl"], gain_box(0.0, 1.1), X, plant["C"], STEPS)
    x0 = np.array([0.9, 0.9])
    w = f.varying(x0, width=2).witness
    plants = [(A, g * B) for g in w.parameters[:, 0]]
    tr = simulate(plant["ctrl"], x0, lambda k: plants[k], len(plants), X=X, C=plant["C"])
    np.testing.assert_allclose(tr.x, w.trajectory.x, atol=0.0)
    again = f.varying(x0, width=2).witness
    np.testing.assert_array_equal(again.parameters, w.parameters)


def test_verdicts_do_not_depend_on_the_order_of_the_searches(plant):
    """Each search resets the controller cold: the results per start are the same in
    either order (a warm start would carry the working set from one trial to the next)."""
    f = Falsifier(plant["ctrl"], gain_box(0.3, 1.1), X, plant["C"], STEPS)
    starts = [*list(starts_in(plant["C"], 4, seed=2)), np.array([0.9, 0.9])]
    fwd = search(f, starts, "varying")
    bwd = search(f, starts[::-1], "varying")[::-1]
    for a, b in zip(fwd, bwd):
        assert (a.witness is None) == (b.witness is None)
        assert a.steps == b.steps and a.min_margin_X == b.min_margin_X
        if a.witness is not None:
            np.testing.assert_array_equal(a.witness.parameters, b.witness.parameters)


def test_adversary_prefers_leaving_X_then_C_then_the_nearest_to_C():
    keys = [adversary_key(0.5, 0.1, EPS), adversary_key(0.2, -0.1, EPS),
            adversary_key(-0.3, -0.5, EPS), adversary_key(0.4, 0.01, EPS)]
    assert sorted(keys) == [keys[2], keys[1], keys[3], keys[0]]
    # Within a tolerance of the boundary a state is still inside.
    assert adversary_key(-0.5 * EPS, 0.3, EPS)[0] == 2


def test_bad_input_is_refused(plant):
    with pytest.raises(ValueError, match="lower <= upper"):
        PlantFamily.box([1.0], [0.5], lambda p: (A, B))
    with pytest.raises(ValueError, match="finite pair"):
        PlantFamily.box([0.0], [1.0], lambda p: (A, np.nan * B))
    with pytest.raises(ValueError, match="systems must be a PolytopicSystem"):
        PlantFamily.cover([(A, B)])
    f = Falsifier(plant["ctrl"], gain_box(0.9, 1.1), X, plant["C"], STEPS)
    with pytest.raises(ValueError, match="start must be a finite vector"):
        f.varying([np.nan, 0.0])
    with pytest.raises(ValueError, match="outside X"):
        f.fixed([2.0, 0.0])
    with pytest.raises(ValueError, match="width must be"):
        f.varying([0.0, 0.0], width=0)
    with pytest.raises(ValueError, match="controller must be a QuantizedController"):
        Falsifier(plant["ctrl"].mpc, gain_box(0.9, 1.1), X)
    with pytest.raises(ValueError, match="reading must be one of"):
        search(f, [[0.0, 0.0]], "random")
