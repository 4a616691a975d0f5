"""The exact rational recheck (softland.exact) of the committed design's set C."""

from __future__ import annotations

import numpy as np
import pytest

from softland.exact import exact_certificate
from softland.invariance import certify
from softland.polyhedra import Polytope
from softland.study import paths
from softland.study.design import load_design


@pytest.fixture(scope="module")
def committed():
    if not paths.DESIGN.exists():
        pytest.skip("no committed design.json")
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
    """Two exact vertices 1e-20 apart round to the same floats: the float enumeration lists
    that point twice, once for each; the recheck pairs the copies with both vertices
    instead of calling one copy merged and one vertex missing. A third copy stays merged."""
    from softland.exact import _share_float_images

    k1, k2 = (1, 2, 3, 1), (10**20 + 1, 2 * 10**20, 3 * 10**20, 10**20)
    listed = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    match, merged, missing = _share_float_images(listed, [k1, k1], {k2})
    assert sorted(match) == sorted([k1, k2]) and merged == 0 and missing == set()
    far = (2, 2, 3, 1)  # a missing vertex with another float image is not taken
    match, merged, missing = _share_float_images(np.vstack([listed, listed[:1]]),
                                                 [k1, k1, k1], {k2, far})
    assert merged == 1 and missing == {far}
