"""The verdict under every reading (softland.study.atlas.readings_map)."""

from __future__ import annotations

import json

import pytest

from softland.study import paths
from softland.study.atlas import readings_map as rm
from softland.study.atlas.row import AtlasRow


def _run(controller, tuning, trials=10, violated_X=0, visible=0, left_C=0, flips=0.0,
         differs=0.0):
    return {"controller": controller, "tuning": tuning, "trials": trials,
            "violated_X": violated_X, "violated_X_visible": visible, "left_C": left_C,
            "reached_target": trials, "max_violation": 0.0, "sign_flip_fraction": flips,
            "fallback_steps": 0, "corrected_steps": 0, "steps": 100,
            "mean_time_to_target": 5.0, "sign_differs_fraction": differs, "ran_away": 0}


def _row(naive_left_C=10, naive_X=3, flips=0.12, differs=0.4, certified="reproduced"):
    """W* stays in C; W = I leaves C in every trial but violates X in some: reproduces
    every claim under "C" up to often = flips (opposite sign), not under "X"."""
    runs = [_run("designed", "fast", flips=flips, differs=differs),
            _run("designed", "slow", flips=flips / 2, differs=differs / 2),
            _run("naive", "fast", left_C=naive_left_C, violated_X=naive_X),
            _run("naive", "slow", left_C=naive_left_C, violated_X=naive_X)]
    return {"id": "sobol_x", "values": {}, "design": "ok", "version": "v",
            "softland_version": "0", "runs": runs,
            "claims": {"weight_exists": "reproduced", "invariant_set_certified": certified}}


def test_a_row_reproduces_every_claim_only_under_the_readings_its_counts_meet():
    row = _row()
    assert rm.reproduces_every_claim(row, "C", 0.10, "opposite")
    assert not rm.reproduces_every_claim(row, "C", 0.15, "opposite")  # 12 % < 15 %
    assert rm.reproduces_every_claim(row, "C", 0.33, "opposite or q_e = 0")  # 40 %
    assert not rm.reproduces_every_claim(row, "X", 0.05, "opposite")  # naive: 3 of 10
    assert not rm.reproduces_every_claim(_row(certified="not reproduced"), "C", 0.05,
                                         "opposite")


def _worst(naive_X: dict[str, int], designed_X: int = 0, starts: int = 6) -> list[dict]:
    """A row's worst-case search: W = I with a witness outside X from ``naive_X[reading]``
    starts per tuning (and outside C from every start), W* from ``designed_X``."""
    return [{"controller": rule, "tuning": t, "reading": g, "starts": starts,
             "witness_X": naive_X.get(g, 0) if rule == "naive" else designed_X,
             "witness_C": starts if rule == "naive" else designed_X}
            for rule in ("designed", "naive") for t in ("fast", "slow")
            for g in ("fixed", "varying", "cover")]


def test_the_worst_case_readings_of_every_trajectory_read_the_search():
    """W = I violates X in 3 of 10 sampled trials, but from every start in the worst case
    with one plant per trial (not per step over the cover): every claim under ('X',
    fixed), not under ('X', sampled) or ('X', cover); under 'C' in every reading; a
    witness for W* voids every worst-case reading; a row without a search is unrecorded
    under them, and the selection rule (c) reads the sampled cells only."""
    row = {**_row(), "worst_case": _worst({"fixed": 6, "varying": 6, "cover": 2})}
    assert not rm.reproduces_every_claim(row, "X", 0.10, "opposite")
    assert rm.reproduces_every_claim(row, "X", 0.10, "opposite", "fixed")
    assert rm.reproduces_every_claim(row, "X", 0.10, "opposite", "varying")
    assert not rm.reproduces_every_claim(row, "X", 0.10, "opposite", "cover")
    assert rm.reproduces_every_claim(row, "C", 0.10, "opposite", "cover")
    assert not rm.reproduces_every_claim(row, "X", 0.15, "opposite", "fixed")  # flips 12 %
    broken = {**row, "worst_case": _worst({"fixed": 6}, designed_X=1)}
    assert not rm.reproduces_every_claim(broken, "X", 0.10, "opposite", "fixed")
    assert rm.reproduces_every_claim(_row(), "X", 0.10, "opposite", "fixed") is None
    table = rm.readings_map([row, {**_row(), "id": "sobol_y"}])
    cell = next(c for c in table["cells"] if (c["trajectories"], c["constraints"], c["often"],
                                              c["sign"]) == ("fixed", "X", 0.10, "opposite"))
    assert cell["ids"] == ["sobol_x"] and cell["unrecorded"] == 1
    assert not any(c["trajectories"] != "sampled" and c["constraints"] == "X visibly"
                   for c in table["cells"])
    from softland.study.atlas.figure_cases import every_claim

    only_worst = {**_row(naive_left_C=3), "worst_case": _worst({"fixed": 6})}
    table = rm.readings_map([only_worst])
    assert any(c["count"] for c in table["cells"] if c["trajectories"] == "fixed")
    assert every_claim([only_worst], table)["id"] is None


def test_a_row_without_the_sign_reading_is_unrecorded_not_false():
    row = _row()
    for r in row["runs"]:
        del r["sign_differs_fraction"]
    assert rm.reproduces_every_claim(row, "C", 0.05, "opposite or q_e = 0") is None
    cell = next(c for c in rm.readings_map([row])["cells"]
                if (c["constraints"], c["often"], c["sign"]) == ("C", 0.05,
                                                                 "opposite or q_e = 0"))
    assert cell == {**cell, "count": 0, "ids": [], "unrecorded": 1}


def test_the_map_is_monotone_in_often_and_marks_the_ledger():
    """Raising the 'often' threshold never adds a configuration; the ledger's cell is
    the claims' own reading (X, CaseStudy.often_fraction, opposite)."""
    table = rm.readings_map([_row(), _row(flips=0.3), _row(naive_X=10)])
    groups = {(c["sign"], c["trajectories"], c["constraints"]) for c in table["cells"]}
    for group in groups:
        counts = [c["count"] for c in table["cells"]
                  if (c["sign"], c["trajectories"], c["constraints"]) == group]
        assert counts == sorted(counts, reverse=True) and len(counts) == len(rm.OFTEN)
    assert table["ledger"] == {"constraints": "X", "often": 0.25, "sign": "opposite",
                               "trajectories": "sampled"}
    from softland.study import report

    files = report.load()
    text = report.render({**files, "atlas": {**files["atlas"], "readings": table}},
                         report.ATLAS_TEMPLATE)
    section = text[text.index("## The verdict under every reading"):
                   text.index("## W = I's violations against")]
    ledger = [line for line in section.splitlines() if "(ledger)" in line]
    assert len(ledger) == 1 and ledger[0].startswith("| random plants | X |") and "**" in ledger[0]


def test_the_committed_atlas_map_agrees_with_its_verdicts():
    """At the ledger's reading the map counts the rows whose recorded verdicts reproduce
    every claim (an independent path: the rows' stored claims)."""
    data = json.loads((paths.DATA / "atlas.json").read_text())
    cell = next(c for c in data["readings"]["cells"]
                if (c["constraints"], c["often"], c["sign"]) == ("X", 0.25, "opposite"))
    every = [r["id"] for r in data["rows"] if AtlasRow.of(r).claims and all(
        AtlasRow.of(r).claims.get(k) == "reproduced" for k in
        ("weight_exists", "invariant_set_certified", "designed_keeps_X", "naive_violates_X",
         "sign_flips_often"))]
    assert sorted(every) == cell["ids"]
    # A reading the map records as reproduced somewhere (under C): checked the same way,
    # against the rows' stored verdicts with "the constraints" read as C.
    cell_C = next(c for c in data["readings"]["cells"]
                  if (c["constraints"], c["often"], c["sign"]) == ("C", 0.05, "opposite"))
    assert cell_C["count"] > 0
    for i in cell_C["ids"]:
        row = next(AtlasRow.of(r) for r in data["rows"] if r["id"] == i)
        assert row.claims["naive_leaves_C"] == "reproduced"


def test_the_exclusion_counts_are_the_rows_counted_directly():
    """atlas.exclusion against a direct count over synthetic rows (a failed row and a row
    without runs are left out)."""
    from softland.study.atlas import contrast

    rows = [_row(naive_X=10, flips=0.05), _row(naive_X=0, flips=0.3), _row(naive_X=3),
            {"id": "f", "values": {}, "design": "failed", "error": "InvarianceError",
             "reason": "InvarianceError: x", "runs": [], "claims": {}},
            {**_row(naive_X=10, flips=0.5), "runs": []}]  # designed, no Monte Carlo
    for r, k, ratio in zip(rows, (0, 3, 1, 0, 0), (0.1, 0.5, 0.3, 0.2, 0.2)):
        r["algorithm1_k"], r["values"] = k, {"k_e_over_k_a": ratio}
    e = contrast.exclusion(rows, often=0.25)
    assert e["rows"] == 3
    assert (e["naive_violates_X_some"], e["naive_violates_X_every"]) == (2, 1)
    assert (e["flips_often"], e["flips_10"]) == (1, 2)
    assert (e["both_some_and_10"], e["both_every_and_10"]) == (1, 0)
    assert e["by_U"]["k <= 1"]["rows"] == 2 and e["by_U"]["k >= 2"]["rows"] == 1
    assert e["by_U"]["k >= 2"]["flips"] == pytest.approx(0.3)
    assert contrast.naive_crossings_and_flips(rows[0]) == (1.0, 0.05)
    assert contrast.naive_crossings_and_flips(rows[3]) is None
    assert contrast.naive_crossings_and_flips(rows[4]) is None


def test_where_W_I_violates_X_in_every_trial_runaways_and_edge_crossings_are_apart():
    """exclusion's naive_violates_X_every_rows: per row, the runaways counted apart and
    the other crossings' worst distance in m and m/s (the worse tuning's), None for a
    coordinate that re-enters X from none of them; the report says it per row; a row of
    a version without the distances says so instead of a number."""
    from softland.study import report
    from softland.study.atlas import contrast

    row = _row(naive_X=10, flips=0.05)
    for r, away, pos, vel in zip(row["runs"][2:], (7, 10), (0.4, 0.9), (0.02, None)):
        r.update(ran_away=away, worst_position_m=pos, worst_velocity_m_per_s=vel)
    for r in row["runs"][:2]:
        r.update(worst_position_m=0.0, worst_velocity_m_per_s=0.0)
    row["values"] = {"after_exit": "hold"}
    old = json.loads(json.dumps(row))
    for r in old["runs"]:
        del r["worst_position_m"], r["worst_velocity_m_per_s"]
    old["id"] = "sobol_old"
    e = contrast.exclusion([row, old], often=0.25)
    d, o = e["naive_violates_X_every_rows"]
    # The slow tuning's 10 trials all ran away: its velocity None does not count.
    assert d == {"id": "sobol_x", "after_exit": "hold", "violated_X": 20,
                 "runaways_recorded": True, "distances_recorded": True, "ran_away": 17,
                 "worst_position_m": 0.4, "worst_velocity_m_per_s": 0.02}
    assert not o["distances_recorded"] and o["worst_position_m"] is None
    files = report.load()
    text = report.render({**files, "atlas": {**files["atlas"], "exclusion": e}},
                         report.ATLAS_TEMPLATE)
    text = " ".join(text[text.index("## W = I's violations against"):
                         text.index("## The paper's figures at the")].split())
    assert ("`sobol_x` (after leaving C: hold), 20 trials outside X, 17 of them ran away, "
            "3 crossed the edge by at most 0.4 m or 0.02 m/s") in text
    assert "`sobol_old` (after leaving C: hold), 20 trials outside X, 17 of them ran away, " \
           "3 crossed the edge (distances not recorded at its version)" in text


def test_the_scale_out_plan_is_the_longest_first_schedule():
    """makespan against hand-worked schedules; more workers never take longer, and the
    floor is the longest task."""
    from softland.study.atlas import schedule

    assert schedule.makespan([4, 3, 3, 2], 2) == 6.0  # {4, 2} and {3, 3}
    # Longest first gives {5, 3}, {4, 3, 3}... = 10; the optimum is 9 ({5, 4}, {3, 3, 3}):
    # the plan is the runner's order, not the best schedule.
    assert schedule.makespan([5, 4, 3, 3, 3], 2) == 10.0
    rows = [{"seconds": s} for s in (3600.0, 1800.0, 1800.0, 900.0, 900.0)]
    plan = schedule.scale_out(rows, workers=(1, 2, 3, 8))
    hours = [p["hours"] for p in plan]
    assert hours == sorted(hours, reverse=True)
    assert hours[0] == pytest.approx(9000 / 3600) and hours[-1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="workers"):
        schedule.makespan([1.0], 0)
    for bad in ([float("nan"), 1.0], [float("inf")], [-1.0]):
        with pytest.raises(ValueError, match="seconds must be finite"):
            schedule.makespan(bad, 2)
