"""The sweep's configurations vary what their labels say, and sweep.json matches them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from softland.study.case_study import CaseStudy
from softland.study.sweep import configurations

ROOT = Path(__file__).resolve().parents[2]
# What each label may change relative to the baseline (and nothing else).
CHANGES = {
    "baseline": set(),
    "U = conv(Q)": set(),  # same case study; Algorithm 1 is stopped at U_0 instead
    "gamma_max = 0.4": {"gamma_max"},
    "gamma_min = 0.25": {"gamma_min"},
    "intervals x 0.5": {"m_min", "m_max", "b_min", "b_max", "k_a_min", "k_a_max",
                        "k_e_min", "k_e_max"},
    "intervals x 1.5": {"m_min", "m_max", "b_min", "b_max", "k_a_min", "k_a_max",
                         "k_e_min", "k_e_max"},
    "dt = 0.25 s": {"dt"},
    "dt = 1 s": {"dt"},
}


def test_each_configuration_changes_only_what_it_names():
    base = CaseStudy()
    configs = configurations(base)
    assert [c[0] for c in configs] == list(CHANGES)
    for label, case, alg1, why in configs:
        changed = {f.name for f in dataclasses.fields(base)
                   if getattr(case, f.name) != getattr(base, f.name)}
        assert changed == CHANGES[label], label
        assert alg1 == (label != "U = conv(Q)") and why
    for label, factor in (("intervals x 0.5", 0.5), ("intervals x 1.5", 1.5)):
        scaled = dict((c[0], c[1]) for c in configs)[label]
        for name, nominal in base.nominal.items():  # the midpoints stay the nominal model
            lo, hi = scaled.intervals[name]
            b_lo, b_hi = base.intervals[name]
            assert abs(0.5 * (lo + hi) - nominal) <= 1e-12 * nominal
            # each interval's own half-width is scaled (b's +-20 % becomes +-10 %, +-30 %)
            assert abs((hi - lo) - factor * (b_hi - b_lo)) <= 1e-12 * nominal


def test_sweep_json_records_these_configurations():
    rows = json.loads((ROOT / "figures/data/sweep.json").read_text())["rows"]
    for row, (label, case, alg1, why) in zip(rows, configurations(CaseStudy()), strict=True):
        assert (row["config"], row["why"], row["dt"]) == (label, why, case.dt)
        assert (row["gamma_min"], row["gamma_max"]) == (case.gamma_min, case.gamma_max)
        assert row["U"] == ("algorithm1" if alg1 else "conv(Q)")
