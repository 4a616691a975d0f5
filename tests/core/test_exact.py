"""The exact rational recheck (softland.exact) on small 3-D sets with known answers.

Three decoupled scalar plants x_j+ = a_j x_j + (u_j - w_j), a_j = 2 (a_3 in {1.5, 2}),
|u_j| <= 1/2, |w| <= (1/4, 1/4, 1/8): the maximal RCI box has c_j* = (u_j - w_j) /
(2 - 1) = (1/4, 1/4, 3/8), and u_j = -sign(x_j)/2 at its vertices puts the successor
exactly on the boundary (slack 0 exactly: every number here is dyadic).
"""

from __future__ import annotations

import numpy as np
import pytest

from softland import Polytope, PolytopicSystem, ReducedModel, certify, exact_certificate

C_STAR = np.array([0.25, 0.25, 0.375])


def box(*half_widths) -> Polytope:
    d = len(half_widths)
    A = np.vstack([np.eye(d), -np.eye(d)])
    b = np.r_[half_widths, half_widths]
    corners = np.array(np.meshgrid(*[[-h, h] for h in half_widths])).reshape(d, -1).T
    return Polytope(A, b, corners)


@pytest.fixture(scope="module")
def plant():
    systems = PolytopicSystem(np.array([np.diag([2.0, 2.0, 2.0]), np.diag([2.0, 2.0, 1.5])]),
                              np.array([np.eye(3), np.eye(3)]))
    return ReducedModel.exact(systems), box(0.5, 0.5, 0.5), box(0.25, 0.25, 0.125)


def bang_bang(C: Polytope) -> np.ndarray:
    return -0.5 * np.sign(C.vertices)


def test_maximal_box_is_certified_with_zero_slack(plant):
    model, U, W = plant
    C = box(*C_STAR)
    cert = exact_certificate(C, model, U, W, bang_bang(C), X=box(1.0, 1.0, 1.0))
    assert cert.invariant and cert.listed_complete and cert.in_X
    assert cert.reason == "" and cert.notes == ""
    assert cert.min_slack == 0.0 and cert.vertices == 8 and cert.missing_vertices == 0
    assert set(cert.to_json()) >= {"invariant", "listed_complete", "min_slack", "vertices",
                                   "seconds"}


def test_enlarged_box_fails(plant):
    """Maximality: no input in U keeps the 1 % larger box invariant."""
    model, U, W = plant
    C = box(*(C_STAR * 1.01))
    inputs = certify(C, model, U, W, box(1.0, 1.0, 1.0)).inputs
    cert = exact_certificate(C, model, U, W, inputs)
    assert not cert.invariant and cert.min_slack < 0.0 and cert.reason


def test_a_missing_vertex_is_found(plant):
    model, U, W = plant
    C = box(*C_STAR)
    short = Polytope(C.A, C.b, C.vertices[1:])
    cert = exact_certificate(short, model, U, W, bang_bang(C)[1:])
    assert not cert.listed_complete and cert.missing_vertices == 1 and cert.vertices == 8
    # The missing vertex gets the float LP's input: C itself is still invariant, and the
    # verdict says so with no reason against it; the list's gap is a note apart from it.
    assert cert.invariant and cert.reason == ""
    assert cert.notes == "1 exact vertices are not listed"


def test_perturbed_inputs_are_detected(plant):
    model, U, W = plant
    C = box(*C_STAR)
    outside = bang_bang(C)
    outside[0] *= 1.5  # outside U
    cert = exact_certificate(C, model, U, W, outside)
    assert cert.inputs_pulled_into_U == 1 and "pulled into U" in cert.notes
    # Pulled towards U's centre, the input no longer reaches this zero-slack box's edge.
    assert not cert.invariant and cert.reason == "some successor leaves C"
    inside = bang_bang(C)
    inside[3] = 0.0  # in U, but the successor of that vertex leaves C
    cert = exact_certificate(C, model, U, W, inside)
    assert not cert.invariant and cert.min_slack < 0.0


def test_degenerate_apex_and_containment_in_X():
    """A square pyramid: 4 rows meet at the apex; the contraction x+ = x / 2 keeps it."""
    A = np.array([[0, 0, -1], [2, 0, 1], [-2, 0, 1], [0, 2, 1], [0, -2, 1]], dtype=float)
    V = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [0, 0, 1]], dtype=float)
    C = Polytope(A, np.ones(5), V)
    model = ReducedModel.exact(PolytopicSystem(np.array([0.5 * np.eye(3)]),
                                               np.zeros((1, 3, 1))))
    U = Polytope(np.array([[1.0], [-1.0]]), np.ones(2), np.array([[-1.0], [1.0]]))
    cert = exact_certificate(C, model, U, None, np.zeros((5, 1)), X=box(1.0, 1.0, 1.0))
    assert cert.invariant and cert.listed_complete
    assert cert.vertices == 5 and cert.min_slack == 0.5
    # Without the apex the closure still finds it.
    cert = exact_certificate(Polytope(A, np.ones(5), V[:4]), model, U, None, np.zeros((4, 1)))
    assert cert.vertices == 5 and cert.missing_vertices == 1
    cert = exact_certificate(C, model, U, None, np.zeros((5, 1)), X=box(1.0, 1.0, 0.5))
    assert cert.in_X is False and not cert.invariant and "not inside X" in cert.reason


@pytest.mark.parametrize("bad, match", [
    (np.zeros((7, 3)), r"shape \(8, 3\)"),  # one row short
    (np.zeros((8, 2)), r"shape \(8, 3\)"),  # wrong input dimension
    (np.full((8, 3), np.nan), "finite"),
    ("inputs", "numbers"),
])
def test_bad_inputs_are_refused(plant, bad, match):
    """A wrong-length or non-finite ``inputs`` is refused by name, not rechecked silently."""
    model, U, W = plant
    with pytest.raises(ValueError, match=rf"^inputs must .*{match}"):
        exact_certificate(box(*C_STAR), model, U, W, bad)
