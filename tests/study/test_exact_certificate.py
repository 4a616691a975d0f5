"""The exact rational recheck (softland.exact) of the committed design's set C."""

from __future__ import annotations

import numpy as np
import pytest

from softland.exact import exact_certificate
from softland.invariance import certify
from softland.study import paths
from softland.study.design import load_design


@pytest.fixture(scope="module")
def committed():
    if not paths.DESIGN.exists():
        pytest.skip("no committed design.json")
    d = load_design(paths.DESIGN)
    cert = certify(d.C, d.reduced, d.U, d.error_set, d.X_rci)
    return d, cert, exact_certificate(d.C, d.reduced, d.U, d.error_set, cert.inputs, X=d.X_rci)


def test_committed_set_is_exactly_invariant(committed):
    d, cert, exact = committed
    assert exact.invariant and exact.in_X
    # The exact minimum over all exact vertices is the float certificate's, to round-off.
    assert exact.min_slack > 0.0
    assert exact.min_slack == pytest.approx(cert.min_slack, abs=1e-9)
    assert exact.systems == len(d.reduced.systems) and exact.error_vertices == 8


def test_every_listed_vertex_is_an_exact_vertex(committed):
    d, cert, exact = committed
    assert exact.listed_vertices == len(cert.slack) == len(d.C.vertices)
    assert exact.unmatched_listed == 0 and exact.merged_listed == 0
    # The listing is a subset of the exact vertex set; the closure finds the rest.
    assert exact.vertices == exact.listed_vertices + exact.missing_vertices
    assert np.isfinite(exact.seconds)


def test_design_json_records_the_recheck(committed):
    """design.json's exact_certificate is what the recheck gives on its C (file = pipeline)."""
    d, _, exact = committed
    rec = d.exact_certificate
    if rec is None:
        pytest.skip("design.json predates the exact recheck")
    assert rec["invariant"] == exact.invariant and rec["holds"] == exact.holds
    assert rec["vertices"] == exact.vertices
    assert rec["missing_vertices"] == exact.missing_vertices
    assert rec["min_slack"] == pytest.approx(exact.min_slack, rel=1e-12)
