"""The verdict rules of softland.study.claims on edited copies of the committed data."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import pytest

from softland.study import claims
from softland.study.report import load, render_readme

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def data():
    files = load(ROOT / "figures/data")
    return files["design"], files["montecarlo"]


def _set(mc: dict, rule: str, key: str, per_tuning) -> dict:
    """The runs of ``mc`` (as the claims' rules read them), ``key`` of ``rule``'s set."""
    return {k: dataclasses.replace(r, **{key: per_tuning(r)}) if k[0] == rule else r
            for k, r in claims.runs(mc).items()}


def _edit(runs: dict, key: tuple[str, str], **changes) -> dict:
    return {**runs, key: dataclasses.replace(runs[key], **changes)}


def test_count_verdict_thresholds():
    assert claims.count_verdict(10, 10) == "reproduced"
    assert claims.count_verdict(9, 10) == "partly"
    assert claims.count_verdict(1, 10) == "partly"
    assert claims.count_verdict(0, 10) == "not reproduced"


def test_weight_exists_flips_at_one(data):
    d, _ = data
    d = copy.deepcopy(d)
    d["max_wWw"] = 1.0
    assert claims.weight_exists(d).verdict == "reproduced"
    d["max_wWw"] = 1.0 + 1e-12
    assert claims.weight_exists(d).verdict == "not reproduced"


def test_invariant_set_flips_at_zero_slack(data):
    d, _ = data
    d = copy.deepcopy(d)
    d["algorithm2"]["certificate"]["min_slack"] = 0.0
    assert claims.invariant_set_certified(d).reproduced
    d["algorithm2"]["certificate"]["min_slack"] = -1e-9
    assert claims.invariant_set_certified(d).verdict == "not reproduced"


def test_exact_recheck_counts_in_the_verdict(data):
    """The float certificate and the exact recheck must both pass; the measurement names both."""
    d, _ = data
    d = copy.deepcopy(d)
    d["algorithm2"]["certificate"]["min_slack"] = 1e-3
    d["exact_certificate"] = {"invariant": True, "vertices": 12, "min_slack": 2e-4}
    claim = claims.invariant_set_certified(d)
    assert claim.reproduced and "exact recheck: invariant at all 12" in claim.measurement
    d["exact_certificate"] = {"invariant": False, "vertices": 12, "min_slack": -1e-6}
    claim = claims.invariant_set_certified(d)
    assert claim.verdict == "not reproduced" and "NOT invariant" in claim.measurement


def test_designed_rule_one_violation_is_partly(data):
    _, mc = data
    clean = _set(mc, "designed", "violated_X", lambda r: 0)
    assert claims.designed_rule_keeps_constraints(clean).verdict == "reproduced"
    one = _edit(clean, ("designed", "slow"), violated_X=1)
    c = claims.designed_rule_keeps_constraints(one)
    assert c.verdict == "partly" and "1/" in c.measurement
    every = _set(mc, "designed", "violated_X", lambda r: r.trials)
    assert claims.designed_rule_keeps_constraints(every).verdict == "not reproduced"


def test_naive_rule_verdict_follows_the_counts(data):
    _, mc = data
    assert claims.naive_rule_violates(_set(mc, "naive", "violated_X", lambda r: 0)).verdict \
        == "not reproduced"
    assert claims.naive_rule_violates(_set(mc, "naive", "violated_X", lambda r: 1)).verdict \
        == "partly"
    every = _set(mc, "naive", "violated_X", lambda r: r.trials)
    assert claims.naive_rule_violates(every).verdict == "reproduced"
    almost = _edit(every, ("naive", "fast"), violated_X=every[("naive", "fast")].violated_X - 1)
    assert claims.naive_rule_violates(almost).verdict == "partly"


@pytest.mark.parametrize("rate, verdict", [(0.25, "reproduced"), (0.2499, "partly"),
                                           (0.05, "partly"), (0.0499, "not reproduced")])
def test_sign_flips_thresholds(data, rate, verdict):
    d, mc = data
    d = copy.deepcopy(d)
    d["parameters"]["often_fraction"], d["parameters"]["sometimes_fraction"] = 0.25, 0.05
    edited = _set(mc, "designed", "sign_flip_fraction",
                  lambda r: rate if r.tuning == "slow" else 0.0)
    assert claims.sign_flips_often(d, edited).verdict == verdict


def test_sign_flips_thresholds_are_the_ledger_values(data):
    """The thresholds come from design.json's parameters, not from the module."""
    d, mc = data
    runs = claims.runs(mc)
    rate = max(runs[("designed", t)].sign_flip_fraction for t in ("fast", "slow"))
    d = copy.deepcopy(d)
    d["parameters"]["often_fraction"] = rate
    assert claims.sign_flips_often(d, runs).verdict == "reproduced"
    d["parameters"]["often_fraction"] = rate + 1e-6
    d["parameters"]["sometimes_fraction"] = rate + 1e-6
    assert claims.sign_flips_often(d, runs).verdict == "not reproduced"


def test_readme_block_is_the_claims_summary(data):
    """The README's generated claims block is claims.summary of the committed data."""
    d, mc = data
    text = (ROOT / "README.md").read_text()
    assert claims.summary(claims.all_claims(d, mc)) in text
    # And an edited verdict shows up there.
    edited = _set(mc, "naive", "violated_X", lambda r: r.trials)
    files = {**load(ROOT / "figures/data"),
             "montecarlo": {**mc, "runs": [r.to_json() for r in edited.values()]}}
    new = render_readme(text, files)
    assert "- **reproduced** — with W = I every trajectory violates the constraints" in new


def test_claims_are_json_independent_of_order(data):
    """Shuffled run rows give the same verdicts (rows are found by rule and tuning)."""
    d, mc = data
    shuffled = copy.deepcopy(mc)
    shuffled["runs"] = list(reversed(shuffled["runs"]))
    assert claims.all_claims(d, shuffled) == claims.all_claims(d, mc)
    json.dumps([c.row() for c in claims.all_claims(d, mc)])


def test_a_count_is_read_by_its_name(data):
    """The rules read the count they are given ("left C" for the atlas's C reading), and
    a name that is no count is an error, not a silent 0."""
    _, mc = data
    runs = _set(mc, "naive", "left_C", lambda r: r.trials)
    runs = _set({"runs": [r.to_json() for r in runs.values()]}, "naive", "violated_X",
                lambda r: 0)
    assert claims.naive_rule_violates(runs).verdict == "not reproduced"
    c = claims.naive_rule_violates(runs, "left_C")
    assert c.verdict == "reproduced" and c.measurement.startswith("left C: ")
    with pytest.raises(ValueError, match="not a trial count"):
        claims.naive_rule_violates(runs, "violated_x")


def test_design_verdicts_on_their_numbers_are_the_design_rules(data):
    """weight_verdict / certificate_verdict (what the atlas reads off a row) decide as
    weight_exists / invariant_set_certified do on design.json, at their thresholds."""
    d, _ = data
    for value in (1.0, 1.0 + 1e-12, 0.5):
        e = {**d, "max_wWw": value}
        assert claims.weight_verdict(value) == claims.weight_exists(e).verdict
    for slack in (0.0, -1e-9, 1e-3):
        e = copy.deepcopy(d)
        e["algorithm2"]["certificate"]["min_slack"] = slack
        e.pop("exact_certificate", None)
        assert claims.certificate_verdict(slack) == claims.invariant_set_certified(e).verdict


def _worst(naive_X: dict, designed_C: int = 0, starts: int = 10) -> dict:
    """A worst_case.json with W = I's starts that leave X per (tuning, reading), and
    ``designed_C`` of W*'s searches that leave C."""
    rows = []
    for rule in ("designed", "naive"):
        for tuning in ("fast", "slow"):
            for reading in claims.WORST_READINGS:
                n = naive_X.get((tuning, reading), 0) if rule == "naive" else 0
                c = designed_C if (rule, tuning, reading) == ("designed", "fast", "fixed") else n
                rows.append({"controller": rule, "tuning": tuning, "reading": reading,
                             "starts": starts, "witness_X": n, "witness_C": c,
                             "steps": 100})
    return {"rows": rows}


def test_worst_case_verdicts(data):
    """W = I: reproduced when a realization leaves X from every start of both tunings
    (the fixed reading), partly from some, not from none; W*: reproduced with the
    certificate and no search that leaves C, not reproduced with one."""
    design, _ = data
    every = {("fast", "fixed"): 10, ("slow", "fixed"): 10}
    some = {("fast", "fixed"): 7, ("slow", "varying"): 10}
    assert claims.naive_rule_worst_case(_worst(every)).verdict == "reproduced"
    assert claims.naive_rule_worst_case(_worst(some)).verdict == "partly"
    assert claims.naive_rule_worst_case(_worst(some), "varying").verdict == "partly"
    assert claims.naive_rule_worst_case(_worst({})).verdict == "not reproduced"
    assert "7/10 (fast), 0/10 (slow)" in claims.naive_rule_worst_case(_worst(some)).measurement
    assert claims.designed_rule_worst_case(design, _worst({})).verdict == "reproduced"
    assert claims.designed_rule_worst_case(design, _worst({}, 1)).verdict == "not reproduced"
    broken = copy.deepcopy(design)
    broken["algorithm2"]["certificate"]["min_slack"] = -1e-3
    assert claims.designed_rule_worst_case(broken, _worst({})).verdict == "not reproduced"
    assert claims.worst_case_claims(design, None) == []
