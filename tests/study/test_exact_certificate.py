"""The exact rational recheck (softland.exact) of the committed design's set C."""

from __future__ import annotations

import numpy as np
import pytest

from softland.exact import exact_certificate
from softland.invariance import ReducedModel, certify
from softland.polyhedra import Polytope
from softland.study import paths
from softland.study.design import load_design
from softland.systems import PolytopicSystem
from softland.vertex_enumeration import enumerate_vertices


@pytest.fixture(scope="module")
def committed():
    # design.json is committed (the figures pipeline writes it): its absence is a failure.
    d = load_design(paths.DESIGN)
    cert = certify(d.C, d.reduced, d.U, d.error_set, d.X_rci)
    checked = Polytope(d.C.A, d.C.b, cert.points)  # the vertices the certificate checked
    return d, cert, exact_certificate(checked, d.reduced, d.U, d.error_set, cert.inputs,
                                      X=d.X_rci)


def test_committed_set_is_exactly_invariant(committed):
    d, cert, exact = committed
    assert exact.invariant and exact.in_X
    # The exact minimum over all exact vertices is the float certificate's, to round-off.
    assert exact.min_slack > 0.0
    assert exact.min_slack == pytest.approx(cert.min_slack, abs=1e-9)
    assert exact.systems == len(d.reduced.systems) and exact.error_vertices == 8


def test_the_certificate_checked_every_exact_vertex(committed):
    """The float certificate's list is C's exact vertex set, by the recheck's own pivots."""
    d, cert, exact = committed
    assert exact.listed_vertices == len(cert.slack) == exact.vertices
    assert exact.listed_complete and exact.missing_vertices == 0
    assert exact.unmatched_listed == 0 and exact.merged_listed == 0
    assert np.isfinite(exact.seconds)
    # Qhull's list (what the certificate checked before) is stated apart: it misses some.
    listing = cert.listing
    assert listing["listed"] == len(d.C.vertices) and listing["not_vertices"] == 0
    assert listing["missed"] == exact.vertices - len(d.C.vertices) + listing["merged"]


def test_design_json_records_the_recheck(committed):
    """design.json's exact_certificate is what the recheck gives on its C (file = pipeline)."""
    d, _, exact = committed
    rec = d.exact_certificate
    # Every design.json the pipeline writes carries the recheck (an older one is
    # recomputed: design.write_design), so its absence is a failure, not a skip.
    assert rec is not None and "listed_complete" in rec
    assert rec["invariant"] == exact.invariant
    assert rec["listed_complete"] == exact.listed_complete
    assert rec["vertices"] == exact.vertices
    assert rec["missing_vertices"] == exact.missing_vertices
    assert rec["min_slack"] == pytest.approx(exact.min_slack, rel=1e-12)


def test_exact_vertices_with_one_float_image_are_each_listed_once():
    """The cube [-1, 1]^3 cut by x + y - 2 z <= 1e-20: the cut passes 1e-20 from the
    corners (1, 1, 1) and (-1, -1, -1), so edges of ~1e-20 end there and 2, resp. 3,
    exact vertices round to the same floats. The float enumeration lists each such point
    once per exact vertex; the recheck pairs the copies with the vertices instead of
    calling a copy merged and a vertex missing. A further copy stays merged, and a copy
    is not paired with a missing vertex of another float image."""
    A = np.vstack([np.eye(3), -np.eye(3), [[1.0, 1.0, -2.0]]])
    b = np.r_[np.ones(6), 1e-20]
    V = enumerate_vertices(A, b).vertices
    assert len(V) == 10 and len({tuple(v) for v in V.tolist()}) == 7
    model = ReducedModel.exact(PolytopicSystem(np.array([0.5 * np.eye(3)]),
                                               np.zeros((1, 3, 1))))
    U = Polytope(np.array([[1.0], [-1.0]]), np.ones(2), np.array([[-1.0], [1.0]]))

    def recheck(listed):
        return exact_certificate(Polytope(A, b, listed), model, U, None,
                                 np.zeros((len(listed), 1)))

    every = recheck(V)
    assert every.listed_complete and every.vertices == 10
    assert every.merged_listed == 0 and every.missing_vertices == 0
    corner = next(i for i, v in enumerate(V.tolist()) if v == [1.0, 1.0, 1.0])
    extra = recheck(np.vstack([V, V[corner]]))  # a third copy of (1, 1, 1)
    assert extra.merged_listed == 1 and extra.missing_vertices == 0
    assert extra.notes == "1 listed vertices merge into others"
    # A vertex of its own float image, (1, -1, -5e-21), left out: the copy does not take it.
    far = next(i for i, v in enumerate(V.tolist()) if v[:2] == [1.0, -1.0] and v[2] < 0)
    apart = recheck(np.vstack([np.delete(V, far, axis=0), V[corner]]))
    assert apart.merged_listed == 1 and apart.missing_vertices == 1
