"""The claim atlas: its dimensions, the mapping onto the case study, the paper-like rule,
and a smoke atlas on a 2-worker dask LocalCluster that resumes from its cache."""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
import signal

import numpy as np
import pytest

from softland.study import atlas, claims, cli
from softland.study.atlas import runner
from softland.study.case_study import CaseStudy
from softland.study.summary import RunSummary


def test_the_baseline_point_is_the_ledger():
    a, b = atlas.configure(atlas.BASELINE).parameters(), CaseStudy().parameters()
    assert {name for name in b if a[name] != b[name]} == set()


@pytest.mark.parametrize("dim", atlas.DIMENSIONS, ids=lambda d: d.name)
def test_dimension_maps_the_unit_interval_onto_its_range(dim):
    values = [dim.value(t) for t in (0.0, 0.25, 0.5, 0.75, 0.999999)]
    if dim.scale == "factor":
        assert set(values) == set(dim.levels)  # [0, 1) reaches every level (2 or 3 here)
        # ... and so do the atlas's own Sobol points: no level goes unsampled.
        used = {p[dim.name] for p in atlas.sobol_points(atlas.CONFIGURATIONS, atlas.SEED)}
        assert used == set(dim.levels)
        assert dim.baseline in dim.levels
        return
    assert all(dim.low <= v <= dim.high for v in values)
    assert values == sorted(values)
    if dim.scale != "integer":  # inverse to round-off
        assert all(dim.unit(dim.value(t)) == pytest.approx(t, abs=1e-12) for t in (0.1, 0.7))
    assert dim.why and dim.low <= dim.baseline <= dim.high


def test_sobol_points_are_seeded_and_in_range():
    a, b, c = atlas.sobol_points(16, 1), atlas.sobol_points(16, 1), atlas.sobol_points(16, 2)
    assert a == b and a != c
    for p in a:
        for d in atlas.DIMENSIONS:
            assert d.value(0.0) <= p[d.name] <= d.value(0.999999) if d.scale != "factor" \
                else p[d.name] in d.levels


NAMED_CHANGES = {  # the case-study fields each named row may change
    "baseline": set(), "sweep: U = conv(Q)": {"relaxed_input"},
    "sweep: gamma_max = 0.4": {"gamma_max"}, "sweep: gamma_min = 0.25": {"gamma_min"},
    "sweep: intervals x 0.5": {"m_min", "m_max", "b_min", "b_max", "k_a_min", "k_a_max",
                               "k_e_min", "k_e_max"},
    "sweep: intervals x 1.5": {"m_min", "m_max", "b_min", "b_max", "k_a_min", "k_a_max",
                               "k_e_min", "k_e_max"},
    "sweep: dt = 0.25 s": {"dt", "max_steps"}, "sweep: dt = 1 s": {"dt", "max_steps"},
    "gamma_max = 0.2": {"gamma_max"}, "|x_q| <= 1.0": {"rci_xq_max"},
}


@pytest.mark.parametrize("row_id, over, why", atlas.named_rows(), ids=lambda x: str(x)[:20])
def test_named_rows_change_only_what_their_label_says(row_id, over, why):
    assert why
    if row_id.startswith(("sweep: gamma", "gamma_max")):  # the cone its label names
        assert atlas.configure(over).gamma_max == float(re.search(
            r"gamma_max (?:= |stays )?([0-9.]+)", row_id + " " + why).group(1))
    case = atlas.configure(over)
    ours, ledger_values = case.parameters(), CaseStudy().parameters()
    changed = {name for name, value in ours.items() if value != ledger_values[name]}
    assert row_id in NAMED_CHANGES, f"named row {row_id!r} has no entry in NAMED_CHANGES"
    assert changed == NAMED_CHANGES[row_id]
    if row_id.startswith("sweep: intervals x"):  # each half-width scaled around its centre
        b, factor = CaseStudy(), float(row_id.rsplit("x ", 1)[1])
        for lo, hi in (("m_min", "m_max"), ("b_min", "b_max"), ("k_e_min", "k_e_max")):
            assert getattr(case, hi) - getattr(case, lo) == pytest.approx(
                factor * (getattr(b, hi) - getattr(b, lo)), rel=1e-12)


def test_row_key_changes_with_every_input():
    """A row's name is its configuration and trial count; the code version is in the row."""
    v = dict(atlas.BASELINE)
    k = atlas.row_key(v, 50)
    assert k == atlas.row_key(dict(v), 50)
    assert k != atlas.row_key({**v, "dt": 0.25}, 50)
    assert k != atlas.row_key(v, 51)


def _run(rule, tuning, trials=10, **counts):
    """A run summary's JSON: ``trials`` trials, every count 0 but those given."""
    zero = RunSummary(rule, tuning, trials, violated_X=0, violated_X_visible=0, left_C=0,
                      reached_target=trials, max_violation=0.0, sign_flip_fraction=0.0,
                      fallback_steps=0, corrected_steps=0, steps=10 * trials,
                      mean_time_to_target=5.0, sign_differs_fraction=0.0, ran_away=0,
                      worst_position_m=0.0, worst_velocity_m_per_s=0.0)
    return {**zero.to_json(), **counts}


def _row(row_id, values, missed=()):
    verdicts = {c: (claims.NOT_REPRODUCED if c in missed else claims.REPRODUCED)
                for c in atlas.PAPER_CLAIMS}
    return {"id": row_id, "values": {**atlas.BASELINE, **values}, "design": "ok",
            "claims": verdicts}


def test_paper_like_is_the_nearest_qualifying_configuration():
    rows = [_row("far", {"dt": 0.1}), _row("near", {"dt": 0.45}),
            _row("nearest_but_misses", {}, missed=("naive_violates_X",)),
            {"id": "broken", "values": atlas.BASELINE, "design": "failed", "claims": {}}]
    pl = atlas.paper_like(rows)
    assert pl["qualifies"] and pl["id"] == "near" and pl["qualifying"] == ["near", "far"]


def test_without_a_qualifying_configuration_the_closest_and_its_misses_are_named():
    rows = [_row("two", {}, missed=("naive_violates_X", "sign_flips_often")),
            _row("one_far", {"dt": 0.1}, missed=("sign_flips_often",))]
    pl = atlas.paper_like(rows)
    assert not pl["qualifies"] and pl["id"] == "one_far" and pl["missed"] == ["sign_flips_often"]


def test_nearest_reproducing_names_for_each_claim_the_nearest_row_that_holds_it():
    """Baseline misses two claims; a far row reproduces the flips (and misses the naive
    violation), a nearer one the naive violation only, a failed row is never chosen."""
    rows = [_row("baseline", {}, missed=("naive_violates_X", "sign_flips_often")),
            _row("flips_far", {"dt": 0.1}, missed=("naive_violates_X",)),
            _row("naive_near", {"dt": 0.45}, missed=("sign_flips_often",)),
            _row("naive_far", {"dt": 0.2}, missed=("sign_flips_often",)),
            {"id": "broken", "values": atlas.BASELINE, "design": "failed", "claims": {}}]
    near = atlas.nearest_reproducing(rows)
    assert near["weight_exists"]["id"] == "baseline" and near["weight_exists"]["distance"] == 0
    assert near["naive_violates_X"]["id"] == "naive_near"
    assert near["naive_violates_X"]["missed"] == ["sign_flips_often"]
    assert near["sign_flips_often"]["id"] == "flips_far"
    assert near["sign_flips_often"]["distance"] == atlas.distance(rows[1]["values"]) > 0
    rows = [_row("baseline", {}, missed=("sign_flips_often",))]
    assert atlas.nearest_reproducing(rows)["sign_flips_often"] is None


def test_an_invalid_configuration_is_a_recorded_failure():
    row = atlas.evaluate("bad", {**atlas.BASELINE, "gamma_ratio": 0.5}, 2)
    assert row.design == "failed" and "gamma_min" in row.reason
    assert row.error_type == row.error == row.reason.split(":")[0] and not row.runs


def test_smoke_atlas_on_two_workers_resumes_from_its_cache(tmp_path, monkeypatch):
    """4 configurations on a 2-worker LocalCluster; then a rerun reads every row back from
    the per-configuration cache without starting a cluster, and after one cached row is
    lost only that one is recomputed."""
    named = dict((r, v) for r, v in atlas.tasks_for(1, 1))
    tasks = [("sweep: U = conv(Q)", named["sweep: U = conv(Q)"]),
             ("conv_q_dt1", {**named["sweep: U = conv(Q)"], "dt": 1.0}),
             ("bad", {**atlas.BASELINE, "gamma_ratio": 0.5}),
             ("conv_q_hold", {**named["sweep: U = conv(Q)"], "after_exit": "hold",
                              "time_varying": True})]
    out = io.StringIO()
    rows, engine = atlas.run_atlas(tasks, 2, workers=2, cache_dir=tmp_path, out=out)
    assert [r["id"] for r in rows] == [t[0] for t in tasks]
    assert [r["design"] for r in rows] == ["ok", "ok", "failed", "ok"]
    assert "4/4 configurations done" in out.getvalue() and engine["name"] == "dask.distributed"
    for r in (rows[0], rows[1], rows[3]):
        assert r["certificate_min_slack"] >= 0 and len(r["runs"]) == 4
        assert all(run["trials"] == 2 for run in r["runs"])
        assert set(r["claims"]) >= set(atlas.PAPER_CLAIMS)
    json.dumps(atlas.atlas_json(rows, engine, 1))  # serializable as committed

    import dask.distributed

    def no_cluster(*a, **k):
        raise AssertionError("a fully cached atlas must not start a cluster")

    monkeypatch.setattr(dask.distributed, "LocalCluster", no_cluster)
    again, _ = atlas.run_atlas(tasks, 2, workers=2, cache_dir=tmp_path, out=io.StringIO())
    assert again == rows
    monkeypatch.undo()
    assert {r["version"] for r in rows} == {atlas.version()}  # each row says its version
    lost = tmp_path / f"{atlas.row_key(tasks[1][1], 2)}.json"
    lost.unlink()
    out = io.StringIO()
    resumed, _ = atlas.run_atlas(tasks, 2, workers=1, cache_dir=tmp_path, out=out)
    assert "(3 from cache)" in out.getvalue()
    assert [r["runs"] for r in resumed] == [r["runs"] for r in rows]  # seeded: identical


def _naive_rows(violated):
    """Synthetic designed Sobol rows whose naive rule violates X in ``violated(values)`` of
    its 10 trials per tuning (verdict by the claims' rule), plus a claim of coin flips."""
    import numpy as np

    rng = np.random.default_rng(3)
    rows = []
    for i, p in enumerate(atlas.sobol_points(64, 5)):
        k = violated(p)
        runs = [_run(rule, t, violated_X=k if rule == "naive" else 0)
                for rule in ("designed", "naive") for t in ("fast", "slow")]
        rows.append({"id": f"sobol_{i:03d}", "values": p, "design": "ok", "runs": runs,
                     "claims": {"naive_violates_X": claims.count_verdict(2 * k, 20),
                                "noise": claims.REPRODUCED if rng.random() < 0.5 else "x"}})
    return rows


def test_dimension_effects_find_the_dimension_a_claim_depends_on():
    """The naive rule violates in every trial iff dt > 0.5: dt ranks first, with an effect
    near 1 (the bins above 0.5 measure 1, those below 0)."""
    eff = atlas.dimension_effects(_naive_rows(lambda p: 10 * (p["dt"] > 0.5)),
                                  "naive_violates_X")
    assert eff[0]["dimension"] == "dt" and eff[0]["effect"] >= 0.9
    assert all(e["effect"] <= 0.8 for e in eff[1:])


def test_dimension_effects_rank_by_the_measurement_where_no_verdict_differs():
    """'partly' in every configuration (1 to 9 of 10 trials, rising with the start
    distance): the verdicts are all alike, the measurement still ranks the start distance
    first, its quartile bins 0.2 apart (effect 0.6)."""
    unit = {d.name: d for d in atlas.DIMENSIONS}["start_distance"].unit
    rows = _naive_rows(lambda p: 1 + int(8 * unit(p["start_distance"])))
    assert {r["claims"]["naive_violates_X"] for r in rows} == {claims.PARTLY}
    eff = atlas.dimension_effects(rows, "naive_violates_X")
    assert eff[0]["dimension"] == "start_distance"
    assert abs(eff[0]["effect"] - 0.6) <= 0.05 and eff[1]["effect"] < eff[0]["effect"]
    # The aliasing the docstring warns of: at 64 points gamma_ratio's quartiles alternate
    # with start_distance's halves, so it ranks second with a spurious 0.4.
    assert eff[1]["dimension"] == "gamma_ratio" and abs(eff[1]["effect"] - 0.4) <= 0.05


def test_progress_line_says_done_total_and_time_left():
    """The progress line counts configurations and estimates the time left from the ones
    computed in this run (cached ones cost nothing); before the first, it says so."""
    t0 = runner.time.perf_counter() - 120.0  # two minutes ago
    line = runner.progress_line(10, 50, t0, cached=6)  # 4 computed in 2 min: 40 left, ~20 min
    assert "10/50 configurations done (6 from cache)" in line
    left = float(re.search(r"~([0-9.]+) min left", line).group(1))
    assert abs(left - 20.0) < 0.5
    assert "after the first computed configuration" in runner.progress_line(6, 50, t0, cached=6)
    assert "nan" not in runner.progress_line(6, 50, t0, cached=6)
    # By expected cost: the 4 computed cost 40 of the 50 left before them, so 10 remain.
    line = runner.progress_line(10, 50, t0, cached=6, cost_done=40.0, cost_left=10.0)
    assert abs(float(re.search(r"~([0-9.]+) min left", line).group(1)) - 0.5) < 0.05
    assert "[####................] 10/50" in line


def test_a_worker_on_other_code_refuses_the_task(tmp_path):
    """A worker whose code version is not the driver's would cache a row of other code
    under the driver's key: it raises instead (a task error, which is not cached)."""
    with pytest.raises(RuntimeError, match="code version"):
        runner.evaluate_cached("x", dict(atlas.BASELINE), 2, "not-this-code", str(tmp_path))
    assert not list(tmp_path.iterdir())


class _InterruptAfterFirstRow(io.StringIO):
    """A progress stream that raises KeyboardInterrupt (a Ctrl-C) when the first computed
    row is reported, while the other task still runs on the cluster."""

    def write(self, text):
        if "1/2 configurations done" in text:
            raise KeyboardInterrupt
        return super().write(text)


def test_an_interrupted_atlas_keeps_its_rows_and_stops_its_cluster(tmp_path):
    """Ctrl-C during a run: the exception reaches the caller, the row done is cached, the
    running task is cancelled and every worker process of the LocalCluster has stopped."""
    import multiprocessing

    named = dict((r, v) for r, v in atlas.tasks_for(1, 1))
    tasks = [("bad", {**atlas.BASELINE, "gamma_ratio": 0.5}),  # fails in < 1 s
             ("conv_q", named["sweep: U = conv(Q)"])]
    with pytest.raises(KeyboardInterrupt):
        atlas.run_atlas(tasks, 50, workers=1, cache_dir=tmp_path, out=_InterruptAfterFirstRow())
    assert runner.stored_of(tasks, 50, tmp_path) == (1, 2)
    assert (tmp_path / f"{atlas.row_key(tasks[0][1], 50)}.json").exists()
    assert multiprocessing.active_children() == []


def test_the_cli_reports_an_interrupt_and_how_to_resume(tmp_path, monkeypatch, capsys):
    """A SIGTERM in mid-run takes Ctrl-C's way out: the message, exit code 143 (128 +
    SIGTERM), no atlas.json, and the caller's SIGTERM handler back in place."""
    import os

    def terminated(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # delivered to main's handler
        raise AssertionError("SIGTERM did not interrupt the run")

    monkeypatch.setattr(runner, "run_atlas", terminated)
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as stop:
        cli.main(["atlas", "--configurations", "2", "--cache", str(tmp_path),
                    "--out", str(tmp_path / "a.json")])
    total = len(atlas.tasks_for(2, atlas.SEED))
    assert stop.value.code == 128 + signal.SIGTERM and not (tmp_path / "a.json").exists()
    assert f"0 of {total} configurations are stored" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) == before


def test_a_measurement_needs_the_rows_monte_carlo():
    """A row without the runs of a rule measures nothing (an error, not a silent 0)."""
    row = {"id": "r", "values": atlas.BASELINE, "design": "ok", "runs": [],
           "claims": {"naive_violates_X": claims.NOT_REPRODUCED}}
    with pytest.raises(ValueError, match="no runs of the naive rule"):
        atlas.measurement(row, "naive_violates_X")


def test_the_atlas_figure_colours_each_configuration_by_its_measurement():
    """Panel (b) of figures.figure_atlas: one point per designed Sobol row at its values,
    coloured by atlas.measurement (exactly), on the claim's two dimensions."""
    import matplotlib

    matplotlib.use("Agg")
    from softland.study.figures import figure_atlas

    unit = {d.name: d for d in atlas.DIMENSIONS}["start_distance"].unit
    rows = _naive_rows(lambda p: 1 + int(8 * unit(p["start_distance"])))
    data = {"rows": rows, "holds": atlas.holds_fraction(rows),
            "paper_like": atlas.paper_like(rows)}
    dims = {"naive_violates_X": ["start_distance", "dt"]}
    fig = figure_atlas(data, ("naive_violates_X",), dims, {d.name: d for d in atlas.DIMENSIONS})
    points = fig.axes[1].collections[0]
    assert points.get_offsets().shape == (len(rows), 2)
    assert np.allclose(points.get_offsets()[:, 0], [r["values"]["start_distance"] for r in rows])
    assert np.allclose(points.get_array(), [atlas.measurement(r, "naive_violates_X")
                                            for r in rows], atol=0)
    # Axes named for a reader, with units: the dimensions' labels, not their identifiers.
    D = {d.name: d for d in atlas.DIMENSIONS}
    assert (fig.axes[1].get_xlabel(), fig.axes[1].get_ylabel()) == (
        "distance to go at the start [m]", r"sample period $\Delta t$ [s]")
    # Every label is words (no code identifier: no underscore outside the math).
    assert all(d.label and "_" not in re.sub(r"\$[^$]*\$", "", d.label)
               for d in atlas.DIMENSIONS)
    # Four panels: two rows of two (one row of four is unreadable at page width).
    three = ("naive_violates_X", "naive_violates_X_visibly", "naive_leaves_C")
    fig = figure_atlas(data, three, {key: ["start_distance", "dt"] for key in three}, D)
    a, b, c, d = (ax.get_position() for ax in fig.axes[:4])
    assert a.y0 >= c.y1 and b.y0 >= d.y1 and a.x1 <= b.x0 and c.x1 <= d.x0
    # Two factor axes: each point within 0.25 of its level's index, jittered independently
    # on the two axes (not on a diagonal).
    dims = {"naive_violates_X": ["start_speed", "parameter_sampling"]}
    fig = figure_atlas(data, ("naive_violates_X",), dims, {d.name: d for d in atlas.DIMENSIONS})
    xy = fig.axes[1].collections[0].get_offsets()
    index = np.array([[list(D[n].levels).index(r["values"][n]) for n in dims["naive_violates_X"]]
                      for r in rows])
    assert np.all(np.abs(xy - index) <= 0.25)
    assert abs(np.corrcoef(*(xy - index).T)[0, 1]) < 0.5


def _report(atlas_json: dict, start: str, end: str, page: str = "report") -> str:
    """The section from heading ``start`` to ``end`` of the report (or of its appendix
    ``page``), rendered with this atlas (the committed data otherwise)."""
    from softland.study import report

    template = report.TEMPLATE if page == "report" else report.PAGES[page][0]
    text = report.render({**report.load(), "atlas": atlas_json}, template)
    return text[text.index(start):text.index(end)]


def _atlas_section(atlas_json: dict) -> str:
    """The atlas page up to its comparison of W = I's violations with W*'s flips."""
    return _report(atlas_json, "# The claim atlas", "## W = I's violations against", "atlas")


def _flat(text: str) -> str:
    """Prose with its line breaks read as spaces (a sentence may wrap in the template)."""
    return " ".join(text.split())


def test_the_report_states_the_atlas_fractions_and_the_nearest_evidence():
    """The report's atlas section on a written atlas: the fraction reproduced per claim as
    holds_fraction gives it, no paper-like configuration, and the nearest row reproducing
    each claim; the report's atlas sentence."""

    rows = [_row("sobol_000", {}, missed=("naive_violates_X", "sign_flips_often")),
            _row("sobol_001", {"dt": 0.45}, missed=("sign_flips_often",)),
            _row("baseline", {}, missed=("naive_violates_X", "sign_flips_often"))]
    for r in rows:
        r["runs"] = [_run(rule, t, 2) for rule in ("designed", "naive") for t in ("fast", "slow")]
    engine = {"name": "dask.distributed", "version": "x", "scheduler": "s", "trials": 2}
    text = _atlas_section(atlas.atlas_json(rows, engine, 1))
    # Of the Sobol points only: the named baseline row is listed, not counted.
    assert "| W = I violates X in every trial (by any amount) | 50% | 0% | 2 of 2 |" in text
    assert "| `baseline` | the ledger's values |" in text
    flat = _flat(text)
    assert "0 failed to design, 0 were designed but not simulated" in flat
    assert "**No configuration is paper-like**" in flat and "`sobol_001`" in flat
    assert "The closest, `sobol_001` (distance 0.05), misses q_e flips often." in flat
    assert "baseline itself" not in flat and "not drawn yet" in flat
    summary = _flat(_report(atlas.atlas_json(rows, engine, 1), "## The claim atlas",
                            "### The verdict under every reading"))
    assert "W = I violates X in every trial at 1 of 2;" in summary
    assert ("no configuration reproduces every claim of the paper; the closest, `sobol_001`, "
            "misses q_e flips often.") in summary
    text = _atlas_section(atlas.atlas_json(rows[:1], engine, 1))
    flat = _flat(text)
    assert "The closest, `sobol_000` (distance 0.00)" in flat
    assert "Not drawn as a second case study: the atlas's paper-like configuration" in flat
    assert "baseline itself" in flat and "closest the atlas comes" in flat
    assert "| q_e flips often | none | - | - |" in text


def test_the_report_lists_the_configurations_of_a_rare_claim():
    """A claim reproduced in 1 of 2 configurations: its row is listed with every factor's
    level and the naive rule's trials outside X (from its runs): runaways apart from edge
    crossings, whose worst distances are in m and m/s apart; a row of a version that did
    not record them shows its mixed-unit violation and says so."""

    rows = [_row("sobol_000", {}, missed=("naive_violates_X", "sign_flips_often")),
            _row("sobol_001", {"dt": 0.45, "after_exit": "hold"}, missed=("sign_flips_often",))]
    naive = {"fast": dict(violated_X=2, ran_away=1, worst_position_m=0.12,
                          worst_velocity_m_per_s=0.05, max_violation=12.5),
             "slow": dict(violated_X=1, worst_position_m=0.3, worst_velocity_m_per_s=None,
                          max_violation=0.2)}
    rows[0]["runs"] = [_run(rule, t, 2) for rule in ("designed", "naive")
                       for t in ("fast", "slow")]
    rows[1]["runs"] = [_run(rule, t, 2, **(naive[t] if rule == "naive" else {}),
                            sign_flip_fraction=0.25 if t == "fast" else 0.0)
                       for rule in ("designed", "naive") for t in ("fast", "slow")]
    engine = {"name": "dask.distributed", "version": "x", "scheduler": "s", "trials": 2}

    def cells_of(rows):
        text = _atlas_section(atlas.atlas_json(rows, engine, 1))
        assert "W = I violates X in every trial (by any amount) holds at 1 Sobol points:" in text
        assert "q_e flips often holds in" not in text  # reproduced nowhere: no list
        line = next(t for t in text.splitlines() if t.startswith("| `sobol_001` |"))
        return [c.strip() for c in line.strip("|").split("|")]

    cells = cells_of(rows)
    factors = [d.name for d in atlas.DIMENSIONS if d.scale == "factor"]
    assert cells[1:1 + len(factors)] == [str(rows[1]["values"][f]) for f in factors]
    # Slow's crossing cannot be repaired by the velocity alone: no m/s over both tunings.
    assert cells[-2:] == ["1 ran away; 2 crossed the edge by at most 0.3 m / - m/s",
                          "25.0% / 0.0%"]
    for r in rows[1]["runs"]:  # a row written before the distances were recorded
        del r["worst_position_m"], r["worst_velocity_m_per_s"]
    assert cells_of(rows)[-2] == "12.5 (row of an older version: m and m/s mixed)"


def test_the_longest_configurations_run_first(tmp_path):
    """expected_cost falls with dt, and one worker runs the higher priority first: two quick
    failures submitted cheap-first finish expensive-first (their rows' write times)."""
    assert atlas.expected_cost({"dt": 0.1}) > atlas.expected_cost({"dt": 0.5}) \
        > atlas.expected_cost({"dt": 1.0}) > 0
    bad = {**atlas.BASELINE, "gamma_ratio": 0.5}  # fails in < 1 s, whatever dt
    tasks = [("cheap", {**bad, "dt": 1.0}), ("dear", {**bad, "dt": 0.1})]
    atlas.run_atlas(tasks, 2, workers=1, cache_dir=tmp_path, out=io.StringIO())
    written = {name: (tmp_path / f"{atlas.row_key(v, 2)}.json")
               .stat().st_mtime_ns for name, v in tasks}
    assert written["dear"] < written["cheap"]


def _committed_rows() -> list[dict]:
    """The committed atlas's rows: ``atlas.json`` once written, else the stored rows."""
    committed = atlas.load()
    if committed is not None:
        return committed["rows"]
    from softland.study import paths

    stored = (atlas.read_row(paths.ATLAS_ROWS / f"{atlas.row_key(v, atlas.TRIALS)}.json")
              for _, v in atlas.tasks_for(atlas.CONFIGURATIONS, atlas.SEED))
    return [r for r in stored if r is not None]


def test_the_committed_rows_decided_verdicts_are_recomputed_ones():
    """atlas.json stores each row's decided claims and measurements (read by the report,
    the figure and atlas.decided); they are what atlas.verdicts and atlas.measurement give
    for the row now, so stored state cannot drift from the rules."""
    committed = atlas.load()
    if committed is None:
        pytest.skip("no atlas.json committed")
    for r in committed["rows"]:
        bare = {k: v for k, v in r.items() if k not in ("decided", "measurements")}
        assert r["decided"] == atlas.verdicts(bare), r["id"]
        assert r["measurements"] == {c: atlas.measurement(bare, c) for c in r["decided"]}, \
            r["id"]


#: The sample of committed rows recomputed at every test run, by a rule fixed before
#: looking at the recomputations: the cheapest committed row (by its task time) of each
#: kind a reader relies on.
SAMPLE_KINDS = {
    "a designed row with its Monte Carlo": lambda r: r["design"] == "ok" and r["runs"],
    "a failed design": lambda r: r["design"] == "failed",
    "a row where W* flips in >= 10 % of a tuning's steps": lambda r: any(
        run["controller"] == "designed" and run["sign_flip_fraction"] >= 0.10
        for run in r["runs"]),
}


@pytest.mark.parametrize("kind", list(SAMPLE_KINDS))
def test_a_committed_atlas_row_agrees_with_this_code(kind):
    """The committed atlas stands at this code within the tolerances of
    softland.study.atlas.agreement: the sampled row recomputed now from its values has the
    same verdicts, design outcome, error type and Algorithm 1 k, counts within 2 of 50
    trials, flip fractions within 0.02, certificate slacks of the same sign within the
    margin (vertex counts are not compared). A change that moves a verdict fails here; the
    stored rows of an older version are then refreshed (nox -s atlas -- --refresh)."""
    # A task error (a lost worker) is not a result of the code: never committed, skipped.
    rows = [r for r in _committed_rows() if SAMPLE_KINDS[kind](r)
            and not str(r.get("reason") or "").startswith(atlas.TASK_ERROR)]
    assert rows, f"no committed atlas row of kind {kind!r}"
    row = min(rows, key=lambda r: (r.get("seconds", math.inf), r["id"]))
    again = atlas.evaluate(row["id"], row["values"], atlas.TRIALS)
    assert again.version == atlas.version()
    if again.runs:  # the worst case searched per (rule, tuning, reading), as stored
        from softland.study.worst_case import ATLAS_KEYS, READINGS
        assert len(again.worst_case) == 4 * len(READINGS)
        assert all(set(w) == set(ATLAS_KEYS) for w in again.worst_case)
    assert atlas.differences(row, again) == [], row["id"]


def test_differences_name_what_a_reader_would_see_change():
    """The comparison itself: solver-precision moves pass, a verdict or a count past its
    tolerance is named."""
    runs = [_run(r, t, 50, sign_flip_fraction=0.10)
            for t in ("fast", "slow") for r in ("designed", "naive")]
    claims_ = {**{c: claims.REPRODUCED for c in atlas.PAPER_CLAIMS},
               "naive_leaves_C": claims.NOT_REPRODUCED}
    old = {"id": "x", "values": dict(atlas.BASELINE), "design": "ok", "algorithm1_k": 3,
           "certificate_min_slack": 8.5e-4, "max_wWw": 0.86, "C_vertices": 96, "runs": runs,
           "claims": claims_}
    moved = {**old, "C_vertices": 97, "certificate_min_slack": 8.4e-4, "max_wWw": 0.8605,
             "runs": [{**r, "sign_flip_fraction": 0.115} for r in runs]}
    assert atlas.differences(old, moved) == [] and atlas.borderline(old, moved) == {}
    # One naive trial of 100 leaving C: 'not reproduced' -> 'partly', a borderline change.
    grazed = {**old, "runs": [{**r, "left_C": int(r["controller"] == "naive" and r["tuning"] ==
                                                   "slow")} for r in runs],
              "claims": {**claims_, "naive_leaves_C": claims.PARTLY}}
    assert atlas.differences(old, grazed) == []
    assert atlas.borderline(old, grazed) == {
        "naive_leaves_C": [claims.NOT_REPRODUCED, claims.PARTLY]}
    worse = {**moved, "runs": [{**r, "left_C": 3} for r in runs]}
    assert any("left_C: 0 -> 3" in d for d in atlas.differences(old, worse))
    assert any(d.startswith("verdict designed_stays_in_C")
               for d in atlas.differences(old, worse))
    flipped = {**old, "certificate_min_slack": -1e-5}
    assert any("certificate_min_slack" in d for d in atlas.differences(old, flipped))
    verdict = {**old, "claims": {**claims_, "sign_flips_often": claims.PARTLY}}
    assert any(d.startswith("verdict sign_flips_often")
               for d in atlas.differences(old, verdict))
    failed = {"id": "x", "values": old["values"], "design": "failed", "runs": [],
              "error": "InvarianceError", "reason": "InvarianceError: y", "claims": {}}
    # The error type is compared, not the message (its numbers move at solver precision).
    assert atlas.differences(failed, {**failed, "reason": "InvarianceError: z"}) == []
    other = {**failed, "error": "InfeasibleDesignError"}
    assert atlas.differences(failed, other) == [
        "error: 'InvarianceError' -> 'InfeasibleDesignError'",
        "verdict invariant_set_certified: 'not reproduced' -> None",
        "verdict weight_exists: 'reproduced' -> 'not reproduced'"]
    with pytest.raises(ValueError, match="old, new"):
        atlas.differences(old, {**old, "values": {}})


def test_rows_of_another_version_are_kept_and_refreshed_on_request(tmp_path, capsys):
    """A stored row of another code version is read as it is (no cluster, no recompute);
    --refresh recomputes it, records which verdicts changed, and atlas.json lists the
    versions and what the refresh changed."""
    bad = {**atlas.BASELINE, "gamma_ratio": 0.5}  # fails in < 1 s
    path = tmp_path / f"{atlas.row_key(bad, 2)}.json"
    old = {"id": "bad", "values": bad, "version": "an-old-one", "design": "failed",
           "error": "InfeasibleDesignError", "reason": "InfeasibleDesignError: as it was",
           "runs": [], "claims": {}}
    path.write_text(json.dumps(old))
    rows, engine = atlas.run_atlas([("bad", bad)], 2, workers=1, cache_dir=tmp_path,
                                   out=io.StringIO())
    assert rows[0]["version"] == "an-old-one" and engine["code_version"] == atlas.version()
    rows, engine = atlas.run_atlas([("bad", bad)], 2, workers=1, cache_dir=tmp_path,
                                   out=io.StringIO(), refresh=True)
    new = atlas.read_row(path)
    assert new["version"] == atlas.version() == rows[0]["version"]
    assert new["error"] == "ValueError" and new["replaced"]["version"] == "an-old-one"
    # The old row decided "W in E(W*)" (its error); the new one's error decides nothing.
    assert new["replaced"]["verdicts_changed"] == {
        "weight_exists": [claims.NOT_REPRODUCED, None]}
    data = atlas.atlas_json(rows, engine, 1)
    assert data["versions"]["rows"] == {atlas.version(): 1}
    assert data["refreshed"]["rows"] == 1 and data["refreshed"]["verdicts_changed"] == 1
    # A second refresh finds every row current: nothing to compute, no cluster.
    out = io.StringIO()
    atlas.run_atlas([("bad", bad)], 2, workers=1, cache_dir=tmp_path, out=out, refresh=True)
    assert "1/1 configurations done (1 from cache)" in out.getvalue()


def test_a_partial_refresh_leaves_the_rows_that_took_longer(tmp_path):
    """--refresh-within S recomputes only the stale rows whose stored run took <= S
    seconds; a longer one stays a row of its version, read without a cluster."""
    bad = {**atlas.BASELINE, "gamma_ratio": 0.5}  # fails in < 1 s
    path = tmp_path / f"{atlas.row_key(bad, 2)}.json"
    old = {"id": "bad", "values": bad, "version": "an-old-one", "design": "failed",
           "error": "InfeasibleDesignError", "reason": "InfeasibleDesignError: as it was",
           "runs": [], "claims": {}, "seconds": 500.0}
    path.write_text(json.dumps(old))
    out = io.StringIO()
    rows, engine = atlas.run_atlas([("bad", bad)], 2, workers=1, cache_dir=tmp_path,
                                   out=out, refresh=True, refresh_within=100.0)
    assert rows[0]["version"] == "an-old-one" and atlas.read_row(path)["version"] == "an-old-one"
    assert "(1 from cache)" in out.getvalue() and engine["refresh_within_s"] == 100.0
    rows, _ = atlas.run_atlas([("bad", bad)], 2, workers=1, cache_dir=tmp_path,
                              out=io.StringIO(), refresh=True, refresh_within=500.0)
    assert rows[0]["version"] == atlas.version() == atlas.read_row(path)["version"]


def test_refresh_within_needs_refresh_and_a_positive_time(capsys):
    with pytest.raises(SystemExit):
        cli.main(["atlas", "--refresh-within", "60"])
    assert "--refresh-within: only with --refresh" in capsys.readouterr().err
    for bad in ("0", "-5", "nan", "inf"):
        with pytest.raises(SystemExit):
            cli.main(["atlas", "--refresh", "--refresh-within", bad])
        assert "finite number of seconds > 0" in capsys.readouterr().err


def test_fractions_of_the_space_count_failures_against_the_claim_they_disprove():
    """Over the Sobol points only; Algorithm 1 failing at U_0 is "W in E(W*)" not
    reproduced there, Algorithm 2 failing is "C certified" not reproduced, and neither
    enters the Monte Carlo claims' denominators."""
    R, N = claims.REPRODUCED, claims.NOT_REPRODUCED
    designed = {"id": "sobol_000", "design": "ok", "values": {},
                "claims": {"weight_exists": R, "invariant_set_certified": R,
                           "naive_violates_X": N}}
    rows = [designed, {**designed, "id": "sobol_001"},
            {"id": "sobol_002", "design": "failed", "claims": {}, "values": {},
             "error": "InfeasibleDesignError",
             "reason": "InfeasibleDesignError: Algorithm 1 fails at U_0 = conv(Q): ..."},
            {"id": "sobol_003", "design": "failed", "claims": {}, "values": {},
             "error": "InvarianceError",
             "reason": "InvarianceError: Algorithm 2 did not converge in 100 iterations"},
            {"id": "sobol_004", "design": "failed", "claims": {}, "values": {},
             "error": "KilledWorker", "reason": "task error: KilledWorker: x"},
            # Designed, but C reaches no start state: the design claims only, by their rules.
            {"id": "sobol_005", "design": "ok", "claims": {}, "runs": [], "values": {},
             "max_wWw": 1.2,
             "algorithm1_k": 0, "certificate_min_slack": 1e-3, "C_vertices": 20,
             "reason": "ValueError: C (with x_q = 0) does not reach the start positions"},
            # A named row near the baseline is not a point of the space.
            {**designed, "id": "baseline", "claims": {**designed["claims"],
                                                      "naive_violates_X": R}}]
    h = atlas.holds_fraction(rows)
    # sobol_003's Algorithm 1 (last passing U_k, the ledger's) passed before Algorithm 2
    # failed: W in E(W*) holds there by construction; sobol_005's max w'W*w is 1.2.
    assert h["weight_exists"] == {"reproduced": 3 / 5, "partly": 0.0, "count": 3, "of": 5,
                                  "points": 6}
    assert h["invariant_set_certified"]["of"] == 4
    assert h["invariant_set_certified"]["reproduced"] == pytest.approx(3 / 4, abs=1e-12)
    assert h["naive_violates_X"] == {"reproduced": 0.0, "partly": 0.0, "count": 0, "of": 2,
                                     "points": 6}
    assert atlas.verdicts(rows[4]) == {} and atlas.measurement(rows[2], "weight_exists") == 0.0
    # The paper's literal reading returns the first failing U_k: nothing to say about W there.
    literal = {**rows[3], "values": {"relaxed_input": "first_failing"}}
    assert atlas.verdicts(literal) == {"invariant_set_certified": N}


def test_a_named_rows_private_override_counts_in_the_distance():
    """The |x_q| <= 1.0 row differs from the baseline in X_rci: it is not at distance 0."""
    assert atlas.distance(atlas.BASELINE) == 0.0
    assert atlas.distance({**atlas.BASELINE, "_rci_xq_max": 1.0}) == pytest.approx(1.0)
    assert atlas.distance({**atlas.BASELINE, "_rci_xq_max": CaseStudy().rci_xq_max}) == 0.0


def test_the_designed_rule_staying_in_C_is_read_from_the_runs_by_the_claims_rule():
    """'The constraints' read as C for W* too: reproduced where no designed trial left C,
    partly where some did, placed after 'W* keeps X'; its measurement is the fraction of
    designed trials that stayed in C."""
    row = _row("sobol_000", {})
    row["runs"] = [_run(rule, t, left_C=3 if (rule, t) == ("designed", "fast") else 0)
                   for rule in ("designed", "naive") for t in ("fast", "slow")]
    v = atlas.verdicts(row)
    assert v["designed_stays_in_C"] == claims.PARTLY
    assert list(v).index("designed_stays_in_C") == list(v).index("designed_keeps_X") + 1
    assert atlas.measurement(row, "designed_stays_in_C") == pytest.approx(17 / 20)
    for r in row["runs"]:
        r["left_C"] = 0
    assert atlas.verdicts(row)["designed_stays_in_C"] == claims.REPRODUCED


def test_an_atlas_with_task_errors_is_not_written(tmp_path, monkeypatch, capsys):
    """A task error (a lost worker, a worker on other code) is not a result: the CLI names
    it, writes no atlas.json, and exits non-zero, so a rerun retries the task."""
    lost = {"id": "sobol_000", "values": {}, "design": "failed", "runs": [], "claims": {},
            "reason": f"{atlas.TASK_ERROR} KilledWorker: gone"}
    monkeypatch.setattr(runner, "run_atlas", lambda *a, **k: ([lost], {"trials": 1}))
    out = tmp_path / "atlas.json"
    with pytest.raises(SystemExit) as exit_:
        cli.main(["atlas", "--configurations", "1", "--no-named", "--out", str(out)])
    assert exit_.value.code == 1 and not out.exists()
    assert "sobol_000: task error: KilledWorker: gone" in capsys.readouterr().err


def test_atlas_json_rows_carry_what_the_analysis_reads_from_them():
    """Every row of atlas.json states the claims it decides and their measurements, as
    atlas.verdicts and atlas.measurement compute them (a failed design: its one claim)."""
    ok = _row("sobol_000", {}, missed=("naive_violates_X",))
    ok["runs"] = [_run(rule, t, 4, violated_X=1, left_C=2, sign_flip_fraction=0.1)
                  for rule in ("designed", "naive")
                  for t in ("fast", "slow")]
    failed = {"id": "sobol_001", "values": dict(atlas.BASELINE), "design": "failed",
              "claims": {}, "runs": [], "error": "InfeasibleDesignError",
              "reason": "InfeasibleDesignError: Algorithm 1 fails at U_0 = conv(Q)"}
    data = atlas.atlas_json([ok, failed], {"trials": 4}, 1)
    first, second = data["rows"]
    assert first["decided"] == atlas.verdicts(ok) and "designed_stays_in_C" in first["decided"]
    assert first["measurements"]["naive_violates_X"] == pytest.approx(0.25)
    assert first["measurements"]["designed_stays_in_C"] == pytest.approx(0.5)
    assert second["decided"] == {"weight_exists": claims.NOT_REPRODUCED}
    assert second["measurements"] == {"weight_exists": 0.0}


def test_the_atlas_baseline_row_is_the_figures_pipelines_monte_carlo():
    """Two independent computations of the baseline agree: the atlas's row (a dask task
    that designed from scratch) counts exactly what the Monte Carlo of the committed
    design.json (the figures pipeline's, cached and exactly rechecked) gives on the same
    50 seeded trials per rule and tuning, and its flip fraction is theirs to 1e-12."""
    from softland.study import paths
    from softland.study.design import load_design
    from softland.study.montecarlo import run

    row = next(r for r in _committed_rows() if r["id"] == "baseline")
    case = dataclasses.replace(CaseStudy(), monte_carlo=dataclasses.replace(
        CaseStudy().monte_carlo, trials=atlas.TRIALS))
    runs = run(load_design(paths.DESIGN), case)
    for r in row["runs"]:
        ours = RunSummary.of(r["controller"], r["tuning"], runs[(r["controller"], r["tuning"])],
                             case.judging.visible_violation, case.X).to_json()
        floats = ("sign_flip_fraction", "max_violation", "worst_position_m",
                  "worst_velocity_m_per_s")
        assert {k: ours[k] for k in r if k not in floats} == \
            {k: v for k, v in r.items() if k not in floats}
        assert ours["sign_flip_fraction"] == pytest.approx(r["sign_flip_fraction"], abs=1e-12)
        for k in floats[2:]:
            if k in r:
                assert ours[k] == (None if r[k] is None else pytest.approx(r[k], abs=1e-9))
        assert ours["max_violation"] == pytest.approx(r["max_violation"], abs=1e-9)


def test_the_cli_rejects_counts_below_one(tmp_path, capsys):
    """No configuration, no trial or no worker is a usage error naming the option, before
    anything runs or is cached (0 trials used to be cached as a failed design)."""
    for option, value in (("--configurations", "0"), ("--trials", "-3"), ("--workers", "two")):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["atlas", option, value, "--out", str(tmp_path / "a.json"),
                        "--cache", str(tmp_path / "rows")])
        assert exit_.value.code == 2 and option in capsys.readouterr().err
    assert not (tmp_path / "rows").exists() and not (tmp_path / "a.json").exists()


def test_an_unreachable_scheduler_is_a_usage_error_naming_it(tmp_path, monkeypatch, capsys):
    """--scheduler at an address where no dask scheduler answers: exit 2 with the address,
    not a traceback from distributed's connect; nothing is cached."""
    import dask.distributed

    def refuse(address, *a, **k):
        raise OSError(f"Timed out trying to connect to {address} after 30 s")

    monkeypatch.setattr(dask.distributed, "Client", refuse)
    with pytest.raises(SystemExit) as exit_:
        cli.main(["atlas", "--scheduler", "tcp://127.0.0.1:1", "--configurations", "1",
                    "--no-named", "--trials", "1", "--out", str(tmp_path / "a.json"),
                    "--cache", str(tmp_path / "rows")])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "--scheduler" in err and "tcp://127.0.0.1:1" in err
    assert not (tmp_path / "a.json").exists() and not list(tmp_path.glob("rows/*.json"))


def test_a_rewrite_from_stored_rows_keeps_the_last_computing_run(tmp_path):
    """atlas.json rewritten without computing (every row stored) keeps the engine of the
    run that last computed rows, so the refresh's wall time is not lost; a missing or
    broken file gives None."""
    path = tmp_path / "atlas.json"
    assert runner.last_computing_run(path) is None
    run = {"seconds": 3600.0, "refresh": True, "computed": 224}
    path.write_text(json.dumps({"engine": run}))
    assert runner.last_computing_run(path) == run
    path.write_text(json.dumps({"engine": {"seconds": 0.0, "computed": 0,
                                           "last_computing_run": run}}))
    assert runner.last_computing_run(path) == run
    path.write_text("{not json")
    assert runner.last_computing_run(path) is None


def _worst(witness: dict[tuple[str, str], int], starts: int = 6) -> list[dict]:
    """Worst-case rows as softland.study.worst_case.atlas_rows writes them, with
    ``witness[(rule, reading)]`` starts with a witness outside X (0 where not given)."""
    from softland.study.worst_case import ATLAS_KEYS, READINGS

    out = []
    for rule in ("designed", "naive"):
        for tuning in ("fast", "slow"):
            for reading in READINGS:
                w = witness.get((rule, reading), 0)
                row = dict.fromkeys(ATLAS_KEYS)
                row.update(controller=rule, tuning=tuning, reading=reading, starts=starts,
                           witness_X=w, witness_C=w, repeated=w, steps=100, seconds=0.1)
                out.append(row)
    return out


def test_a_row_keeps_its_worst_case_through_its_json():
    """A row with its worst-case search reads back equal from its JSON; a row written
    before the search existed has no such key and reads back with none (LATER)."""
    runs = [_run(r, t, 50) for t in ("fast", "slow") for r in ("designed", "naive")]
    base = {"id": "x", "values": dict(atlas.BASELINE), "design": "ok", "runs": runs,
            "claims": {c: claims.REPRODUCED for c in atlas.PAPER_CLAIMS}}
    searched = atlas.AtlasRow.of({**base, "worst_case": _worst({("naive", "fixed"): 2})})
    again = atlas.AtlasRow.of(json.loads(json.dumps(searched.to_json())))
    assert again == searched and len(again.worst_case) == 12
    older = atlas.AtlasRow.of(base)
    assert older.worst_case is None and "worst_case" not in older.to_json()


def test_the_worst_case_measurements_count_the_starts_with_a_witness():
    """Per reading, the naive rule's measurement is its starts with a witness outside X
    over all its starts (both tunings); the designed rule's, the share of its searches
    (every tuning and reading) without one; a row without a search measures nothing."""
    runs = [_run(r, t, 50) for t in ("fast", "slow") for r in ("designed", "naive")]
    row = {"id": "x", "values": dict(atlas.BASELINE), "design": "ok", "runs": runs,
           "claims": {"naive_violates_X_worst": claims.PARTLY},
           "worst_case": _worst({("naive", "fixed"): 3, ("naive", "varying"): 6,
                                 ("designed", "cover"): 1})}
    assert atlas.measurement(row, "naive_violates_X_worst") == pytest.approx(6 / 12)
    assert atlas.measurement(row, "naive_violates_X_worst_varying") == pytest.approx(1.0)
    assert atlas.measurement(row, "naive_violates_X_worst_cover") == 0.0
    assert atlas.measurement(row, "designed_keeps_X_worst") == pytest.approx(1 - 2 / 6)
    with pytest.raises(ValueError, match="no worst-case search"):
        atlas.measurement({**row, "worst_case": None}, "naive_violates_X_worst")


def test_a_row_before_the_worst_case_differs_only_in_what_both_decide():
    """The refresh compares a row of the older version (no search) with its recomputation:
    the worst-case verdicts only one of them has are not differences; between two searched
    rows a worst-case verdict that moves is one."""
    runs = [_run(r, t, 50) for t in ("fast", "slow") for r in ("designed", "naive")]
    claims_ = {c: claims.REPRODUCED for c in atlas.PAPER_CLAIMS}
    old = {"id": "x", "values": dict(atlas.BASELINE), "design": "ok", "algorithm1_k": 3,
           "certificate_min_slack": 8.5e-4, "max_wWw": 0.86, "runs": runs, "claims": claims_}
    worst = {"naive_violates_X_worst": claims.PARTLY}
    new = {**old, "claims": {**claims_, **worst},
           "worst_case": _worst({("naive", "fixed"): 3})}
    assert atlas.differences(old, new) == []
    moved = {**new, "claims": {**claims_, "naive_violates_X_worst": claims.REPRODUCED}}
    assert atlas.differences(new, moved) == [
        "verdict naive_violates_X_worst: 'partly' -> 'reproduced'"]


def test_no_certified_configuration_has_a_worst_case_witness_for_the_designed_rule():
    """Soundness over the atlas: where C's certificate holds, C is invariant for W* under
    every realization sequence of the cover (Prop. 4), so no search of a committed row
    (corners, per-step greedy in the box and over the cover) may leave C; a witness here
    is a bug in the certificate or in the falsifier."""
    rows = [r for r in _committed_rows() if r.get("worst_case")]
    # Every simulated row searched its worst case (the refresh at this code is complete).
    assert len(rows) == sum(bool(r.get("runs")) for r in _committed_rows()) > 0
    certified = [r for r in rows if (r.get("certificate_min_slack") or -1) >= 0]
    assert certified
    for r in certified:
        left = [(w["tuning"], w["reading"]) for w in r["worst_case"]
                if w["controller"] == "designed" and w["witness_C"]]
        assert left == [], r["id"]


def test_a_refresh_counts_claims_the_older_row_did_not_decide_as_added():
    """A verdict that moved is a change; a claim the older version did not decide (old
    verdict None, such as the worst case's) is an addition, not a change."""
    from softland.study.atlas import refreshed

    rows = [{"id": "a", "replaced": {"version": "old", "verdicts_changed": {
                "naive_violates_X": [claims.PARTLY, claims.REPRODUCED],
                "naive_violates_X_worst": [None, claims.REPRODUCED]}}},
            {"id": "b", "replaced": {"version": "old", "verdicts_changed": {
                "designed_keeps_X_worst": [None, claims.REPRODUCED]}}},
            {"id": "c"}]
    r = refreshed(rows)
    assert r["rows"] == 2 and r["verdicts_changed"] == 1 and r["rows_with_changed_verdicts"] == 1
    assert r["changes"] == {"a": {"naive_violates_X": [claims.PARTLY, claims.REPRODUCED]}}
    assert r["claims_added"] == ["designed_keeps_X_worst", "naive_violates_X_worst"]
    assert r["rows_with_added_claims"] == 2
