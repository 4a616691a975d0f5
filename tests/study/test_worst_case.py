"""The vehicle's worst case (softland.study.worst_case): the committed worst_case.json
re-simulates, W* has no witness under any reading, and a rerun gives the same verdicts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from softland.study import claims, worst_case
from softland.study.case_study import CaseStudy

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "figures/data"


@pytest.fixture(scope="module")
def wc():
    path = DATA / "worst_case.json"
    if not path.exists():
        pytest.skip("worst_case.json not written yet (nox -s figures)")
    return json.loads(path.read_text())


def test_the_designed_rule_has_no_witness_and_its_certificate_holds(wc, design):
    rows = [r for r in wc["rows"] if r["controller"] == "designed"]
    assert len(rows) == 6 and all(r["witness_C"] == 0 for r in rows)
    assert all(w is None for r in rows for w in r["witnesses"])
    assert all(r["min_margin_C"] >= -wc["exit_tolerance"] for r in rows)
    assert design.raw["algorithm2"]["certificate"]["min_slack"] >= 0


def test_every_witness_repeated_and_the_table_counts_them(wc):
    for r in wc["rows"]:
        found = [w for w in r["witnesses"] if w is not None]
        assert len(r["witnesses"]) == r["starts"] == len(r["closest"])
        assert r["witness_C"] == len(found) and r["repeated"] == len(found)
        assert r["witness_X"] == sum(w["exit_X_step"] is not None for w in found)
        # Each search's count is at most the reading's (the reading takes the best).
        assert all(n <= r["witness_X"] for n in r["witness_X_by_search"].values())
        for w in found:
            if r["reading"] == "fixed":
                assert len(w["parameters"]) == 1
            if w["exit_X_step"] is not None:
                assert w["worst_margin_X"] < -wc["exit_tolerance"]


def test_witnesses_replay_through_simulate(wc, design):
    """An independent re-simulation (Falsifier.replay, through simulate on a cold
    controller) of a sample of W = I's witnesses leaves X at the recorded step."""
    case = CaseStudy()
    for reading in worst_case.READINGS:
        (row,) = [r for r in wc["rows"] if (r["controller"], r["tuning"], r["reading"])
                  == ("naive", "fast", reading)]
        f = worst_case.falsifiers(design, case, "naive", "fast")[reading]
        sample = [w for w in row["witnesses"] if w and w["exit_X_step"] is not None][:3]
        assert sample, f"no witness of W = I under the {reading} reading"
        for w in sample:
            tr = f.replay(w["start"], worst_case.realizations(f, w))
            first = int(np.flatnonzero(tr.margin_X < -f.eps)[0])
            assert first == w["exit_X_step"]
            assert tr.margin_X[first] == pytest.approx(w["worst_margin_X"], abs=1e-9)


def test_a_rerun_gives_the_same_verdicts(design):
    """Two runs from the same two starts: the same witnesses, steps and margins (every
    trial starts cold, so nothing carries over from the first run)."""
    case = CaseStudy()
    a = worst_case.run(design, case, trials=2, rules=("naive",), shares=False)
    b = worst_case.run(design, case, trials=2, rules=("naive",), shares=False)
    for ra, rb in zip(a["rows"], b["rows"], strict=True):
        for key in ("witness_X", "witness_C", "steps", "earliest_exit_X_step",
                    "min_margin_X", "witnesses"):
            assert ra[key] == rb[key], (ra["tuning"], ra["reading"], key)


def test_the_worst_case_claims_read_the_file(wc, design):
    des, nai = claims.worst_case_claims(design.raw, wc)
    assert des.verdict == "reproduced"
    fixed = [r for r in wc["rows"] if r["controller"] == "naive" and r["reading"] == "fixed"]
    assert nai.verdict == claims.count_verdict(sum(r["witness_X"] for r in fixed),
                                               sum(r["starts"] for r in fixed))
