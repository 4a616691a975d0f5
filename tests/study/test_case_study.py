"""The case study's settings: the Monte Carlo's and the judging thresholds' validation, and
the ledger's rows (the nested settings' values listed by their own names)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from softland.study import paths
from softland.study.case_study import CaseStudy, Judging, MonteCarlo, ledger

#: Rows of the committed design.json's ledger that are no values of the case study.
NOT_VALUES = {"sweep_trials", "fig3_rule"}


@pytest.mark.parametrize("name, bad", [("start_speed", "fastest"),
                                       ("parameter_sampling", "corners")])
def test_monte_carlo_refuses_an_unknown_choice(name, bad):
    with pytest.raises(ValueError, match=name):
        MonteCarlo(**{name: bad})


@pytest.mark.parametrize("changes, named", [
    ({"often_fraction": 1.5}, "often_fraction"),
    ({"often_fraction": 0.0, "sometimes_fraction": 0.0}, "often_fraction"),
    ({"sometimes_fraction": -0.1}, "sometimes_fraction"),
    ({"sometimes_fraction": 0.3}, "sometimes_fraction"),  # above often_fraction (0.25)
    ({"visible_violation": -0.01}, "visible_violation"),
    ({"visible_violation": float("nan")}, "visible_violation"),
])
def test_judging_refuses_bad_thresholds(changes, named):
    with pytest.raises(ValueError, match=named):
        Judging(**changes)


def test_case_study_refuses_an_unknown_choice():
    with pytest.raises(ValueError, match="after_exit"):
        CaseStudy(after_exit="coast")
    with pytest.raises(ValueError, match="relaxed_input"):
        CaseStudy(relaxed_input="U_1")


def test_the_settings_are_nested_frozen_and_compared():
    case = CaseStudy()
    assert case.monte_carlo == MonteCarlo() and case.judging == Judging()
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.monte_carlo.trials = 3  # type: ignore[misc]
    fewer = dataclasses.replace(case, monte_carlo=dataclasses.replace(case.monte_carlo,
                                                                      trials=3))
    assert fewer != case and fewer.parameters()["trials"] == 3
    assert isinstance(hash(fewer), int)  # hashable: the caches key on the case


def test_the_ledger_keeps_the_committed_rows():
    """Every row of the committed design.json's ledger, the same name, value and metadata,
    in the same order (the nested settings' values in the place of their fields)."""
    committed = [r for r in json.loads(paths.DESIGN.read_text())["ledger"]
                 if r["name"] not in NOT_VALUES]
    assert json.loads(json.dumps(ledger(CaseStudy()))) == committed


def test_parameters_and_units_are_flat_by_value_name():
    case = CaseStudy()
    values = case.parameters()
    assert "monte_carlo" not in values and "judging" not in values
    assert values["trials"] == case.monte_carlo.trials == 100
    assert values["visible_violation"] == case.judging.visible_violation == 0.05
    assert set(case.units) == set(values) == {r["name"] for r in ledger(case)}
    committed = json.loads(paths.DESIGN.read_text())["parameters"]
    assert json.loads(json.dumps(values)) == {k: v for k, v in committed.items()
                                              if k not in NOT_VALUES}
    # The design's inputs are the offline values only: none of the nested settings'.
    assert not set(case.parameters("offline")) & {f.name for s in (MonteCarlo, Judging)
                                                  for f in dataclasses.fields(s)}
    assert set(case.parameters("report")) == {"often_fraction", "sometimes_fraction",
                                              "visible_violation"}
