"""The exported design.json: keys, self-consistency, round trip, cache."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from softland import tolerances
from softland.study import design as design_mod
from softland.study.case_study import CaseStudy, ledger
from softland.study.design import input_hash, load_design, write_design
from softland.study.readings import READING_KINDS, READINGS
from softland.tolerances import DEFAULT, Tolerances

KEYS = {"parameters", "units", "dt", "Q", "nominal_system", "vertex_systems", "X", "U",
        "W_star", "P_star", "F_star", "alpha", "error_set_vertices", "algorithm1"}


@pytest.fixture(scope="module")
def exported(offline, tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "design.json"
    data = offline.to_json()
    path.write_text(json.dumps(data))
    return path, json.loads(path.read_text())


def test_keys_and_plain_json(exported):
    _, data = exported
    assert KEYS <= set(data)
    assert len(data["Q"]) == 15 and len(data["vertex_systems"]) > 16
    assert set(data["units"]) == set(data["parameters"])
    assert all({"A", "B"} == set(s) for s in data["vertex_systems"])


def test_exported_sets_are_consistent(exported):
    """U contains conv(Q) and Q + W; the error set lies in E(W*); H-reps hold at vertices."""
    path, data = exported
    d = load_design(path)
    assert np.all(d.U.contains(d.Q, 1e-9))
    assert np.all(d.error_set.contains(np.asarray(data["error_set_vertices"]), 1e-9))
    w = np.asarray(data["error_set_vertices"])
    assert np.max(np.einsum("ij,jk,ik->i", w, d.W_star, w)) <= 1.0 + 1e-9
    # The rule read back from JSON reproduces the exported error set.
    E = d.rule.error_set(d.U)
    assert np.allclose(np.sort(E.support(np.eye(2)), axis=None),
                       np.sort(d.error_set.support(np.eye(2)), axis=None), atol=1e-9)


def test_ledger_is_complete():
    rows = ledger(CaseStudy())
    assert {r["name"] for r in rows} == set(CaseStudy().parameters())
    assert all(r["unit"] and r["equation"] and r["reason"] for r in rows)
    assert all(set(r) == {"kind", "passage", "reading", "reason"} for r in READINGS)
    assert {r["kind"] for r in READINGS} == set(READING_KINDS)


def test_tolerance_ledger_is_complete():
    """Every tolerance has a reason and a stage; the design hash sees only offline ones."""
    rows = tolerances.ledger()
    assert [r["name"] for r in rows] == [f.name for f in dataclasses.fields(Tolerances)]
    assert all(r["reason"] and r["stage"] in ("offline", "closed_loop") for r in rows)
    case = CaseStudy()
    online = dataclasses.replace(tolerances.DEFAULT, qp_primal=1e-6, osqp_max_iter=10)
    assert input_hash(case, online) == input_hash(case, tolerances.DEFAULT)
    offline_changed = dataclasses.replace(tolerances.DEFAULT, rci_margin=2e-3)
    assert input_hash(case, offline_changed) != input_hash(case, tolerances.DEFAULT)


def test_cache_hit_and_force(tmp_path, monkeypatch, offline):
    calls = []

    def fake_compute(case, tol, cache=False, exact=False):
        calls.append(1)
        return offline

    monkeypatch.setattr(design_mod, "compute_design", fake_compute)
    path = tmp_path / "design.json"
    write_design(path)
    write_design(path)
    assert len(calls) == 1
    write_design(path, force=True)
    assert len(calls) == 2
    assert input_hash(CaseStudy(gamma_max=0.5), DEFAULT) != input_hash(CaseStudy(), DEFAULT)


def test_committed_design_is_what_the_code_computes(offline):
    """figures/data/design.json is current: same cache key, and the design computed here
    (the ``offline`` fixture, from scratch) agrees with it."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "figures/data/design.json"
    committed = json.loads(path.read_text())
    assert committed["input_hash"] == input_hash(CaseStudy(), DEFAULT)
    fresh = offline.to_json()
    for key in ("W_star", "P_star", "F_star", "alpha", "max_wWw"):
        assert np.allclose(fresh[key], committed[key], rtol=1e-7, atol=1e-9), key
    assert fresh["algorithm1_chosen_k"] == committed["algorithm1_chosen_k"]
    C_comm, C_fresh = load_design(path).C, design_mod.Design.from_json(fresh).C
    # Same set: each one's vertices satisfy the other's rows (to the merge tolerance).
    slack = DEFAULT.rci_merge
    assert np.all(C_comm.contains(C_fresh.vertices, tol=slack))
    assert np.all(C_fresh.contains(C_comm.vertices, tol=slack))
