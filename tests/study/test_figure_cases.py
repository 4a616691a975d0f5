"""The selection rules of the paper's figures (softland.study.atlas.figure_cases)."""

from __future__ import annotations

import json

import pytest

from softland.study import paths
from softland.study.atlas import BASELINE
from softland.study.atlas import figure_cases as fc
from softland.study.atlas import readings_map as rm
from softland.study.atlas.space import distance
from softland.study.summary import RunSummary

REPRODUCED = "reproduced"




def _run(controller, tuning, violated_X=0, visible=0, left_C=0, flips=0.0, ran_away=0):
    return RunSummary(controller, tuning, 10, violated_X, visible, left_C, 10, 0.0, flips,
                      0, 0, 100, 5.0, flips, ran_away).to_json()


def _row(id_, dt=0.5, designed_X=0, naive_visible=0, ran_away=0, flips=0.0, naive_C=10):
    runs = [_run("designed", "fast", violated_X=designed_X, flips=flips),
            _run("designed", "slow", flips=flips / 2),
            _run("naive", "fast", violated_X=naive_visible, visible=naive_visible,
                 ran_away=ran_away, left_C=naive_C),
            _run("naive", "slow", left_C=naive_C)]
    return {"id": id_, "values": {**BASELINE, "dt": dt}, "design": "ok", "version": "v",
            "softland_version": "0", "runs": runs,
            "claims": {"weight_exists": REPRODUCED, "invariant_set_certified": REPRODUCED,
                       "designed_keeps_X": REPRODUCED if designed_X == 0 else "no"}}


def test_fig2_counts_visible_edge_crossings_not_runaways():
    rows = [_row("a", naive_visible=8, ran_away=8),   # 8 crossings, all runaways: 0
            _row("b", naive_visible=5, ran_away=1),   # 4 edge crossings
            _row("c", naive_visible=9, designed_X=1)]  # W* violates X: not eligible
    pick = fc.fig2_as_printed(rows)
    assert pick["id"] == "b" and pick["score"] == {"edge_crossings": 4}
    assert pick["eligible"] == 2 and pick["why"] is None


def test_fig2_ties_go_to_the_nearest_row_then_the_id():
    far, near = _row("z", dt=0.25, naive_visible=3), _row("y", dt=0.45, naive_visible=3)
    assert distance(near["values"]) < distance(far["values"])
    assert fc.fig2_as_printed([far, near])["id"] == "y"
    assert fc.fig2_as_printed([_row("q", naive_visible=3), _row("p", naive_visible=3)])[
        "id"] == "p"


def test_fig2_leaves_out_rows_without_recorded_runaways_and_says_why_when_empty():
    row = _row("a", naive_visible=5)
    for r in row["runs"]:
        r["ran_away"] = None
    pick = fc.fig2_as_printed([row, _row("b")])
    assert pick["id"] is None and pick["unrecorded"] == 1
    assert "does W = I cross X's edge visibly" in pick["why"]


def test_fig3_takes_the_largest_flip_fraction_where_W_star_keeps_X():
    rows = [_row("a", flips=0.2), _row("b", flips=0.3, designed_X=2), _row("c", flips=0.1)]
    pick = fc.fig3_as_printed(rows)
    assert pick["id"] == "a" and pick["score"] == {"sign_flip_fraction": 0.2}
    assert "sign_flips_often" not in pick["shows"] or pick["score"]["sign_flip_fraction"] > 0
    assert fc.fig3_as_printed([_row("a")])["id"] is None


def test_every_claim_uses_the_reading_with_the_most_rows():
    """Under 'C' two rows reproduce every claim at often = 5 %, under 'X' none: the cell
    with the most rows is C's, and of its rows the nearest is drawn."""
    rows = [_row("far", dt=0.25, flips=0.2), _row("near", dt=0.45, flips=0.06)]
    readings = rm.readings_map(rows)
    pick = fc.every_claim(rows, readings)
    assert pick["reading"] == {"constraints": "C", "often": 0.05, "sign": "opposite"}
    assert pick["score"] == {"rows": 2} and pick["id"] == "near"
    none = fc.every_claim([_row("a")], rm.readings_map([_row("a")]))
    assert none["id"] is None and "no configuration" in none["why"]


def test_the_committed_atlas_records_each_rules_pick():
    """atlas.json's cases are the rules applied to its own rows (recomputed here)."""
    atlas = json.loads(paths.ATLAS.read_text())
    again = fc.figure_cases(atlas["rows"], atlas["readings"])
    assert atlas["cases"] == json.loads(json.dumps(again))
    for name, entry in atlas["cases"].items():
        assert entry["rule"] == name and (entry["id"] is None) == (entry["why"] is not None)


@pytest.mark.parametrize("name", list(fc.RULES))
def test_every_rule_is_a_case_with_its_own_files(name):
    assert name in paths.FIGURE_CASES


def test_a_drawn_case_repeats_its_atlas_rows_counts_at_the_same_code_version():
    """A case runs its atlas row's 50 seeded trials with the row's realization: where the
    row is of this code version, the case's Monte Carlo counts agree with the row's
    within the atlas's agreement tolerances (two independent runs of the same trials:
    the atlas task and the figures pipeline)."""
    from softland.study.atlas import AGREEMENT, version

    atlas = json.loads(paths.ATLAS.read_text())
    rows = {r["id"]: r for r in atlas["rows"]}
    checked = 0
    for name in paths.CASES[1:]:
        entry = atlas["paper_like"] if name == "paper_like" else atlas["cases"].get(name)
        folder = paths.DATA / name
        if not entry or entry.get("id") is None or not (folder / "case.json").exists():
            continue
        case = json.loads((folder / "case.json").read_text())
        row = rows[entry["id"]]
        if case["atlas_id"] != entry["id"] or row["version"] != version():
            continue  # a drawing of another pick, or a row of another code version
        mc = json.loads((folder / "montecarlo.json").read_text())
        runs = {(r["controller"], r["tuning"]): r
                for r in mc["runs_time_varying" if case["time_varying"] else "runs"]}
        for r in row["runs"]:
            mine = runs[(r["controller"], r["tuning"])]
            assert mine["trials"] == r["trials"]
            for count in ("violated_X", "left_C", "reached_target"):
                assert abs(mine[count] - r[count]) <= AGREEMENT.count, (name, count)
            assert abs(mine["sign_flip_fraction"] - r["sign_flip_fraction"]) <= \
                AGREEMENT.flip_fraction
        checked += 1
    if not checked:
        pytest.skip("no drawn case's atlas row is of this code version yet (a refresh "
                    "recomputes them)")
