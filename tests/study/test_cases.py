"""Which case study the pipeline and notebooks run (softland.study.cases), without the atlas.

A fake ``atlas.json`` whose paper-like values are the atlas baseline stands in for the
atlas run; the pipeline's wiring is checked with its expensive stages replaced by fakes.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from softland.study import atlas, cases, cli, paths, pipeline, trial_picks
from softland.study.case_study import CaseStudy
from softland.tolerances import DEFAULT

ROOT = Path(__file__).resolve().parents[2]
FIGURE_NOTEBOOKS = ("fig1_rounding.py", "fig2_closed_loop.py", "fig3_inputs.py")


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """paths pointed at an empty figures tree in tmp_path; SOFTLAND_CASE unset."""
    figures = tmp_path / "figures"
    monkeypatch.setattr(paths, "FIGURES", figures)
    monkeypatch.setattr(paths, "DATA", figures / "data")
    monkeypatch.setattr(paths, "ATLAS", figures / "data" / "atlas.json")
    monkeypatch.setattr(paths, "RECORDING", figures / "closed_loop.rrd")
    monkeypatch.delenv(cases.ENV_VAR, raising=False)
    (figures / "data").mkdir(parents=True)
    return figures


def write_atlas(figures: Path, paper_like: dict) -> Path:
    path = figures / "data" / "atlas.json"
    # Through JSON as the atlas writes it: booleans, integers and strings survive.
    path.write_text(json.dumps({"rows": [], "paper_like": paper_like}))
    return path


#: A configuration away from the baseline (the baseline's own is no second case).
NEAR = {**atlas.BASELINE, "dt": 0.25}


def paper_like_entry(values=None, **extra) -> dict:
    values = dict(NEAR) if values is None else values
    return {"qualifies": True, "id": "sobol_000", "values": values,
            "distance": atlas.distance(values), "missed": [], "qualifying": ["sobol_000"],
            **extra}


def trial(flip: float, steps: int = 20) -> dict:
    """A synthetic trial: u_e = +1 every step, q_e = -1 in ``flip`` of them (else +1)."""
    k = round(flip * steps)
    u = np.column_stack([np.ones(steps), np.zeros(steps)])
    q = np.column_stack([np.r_[-np.ones(k), np.ones(steps - k)], np.zeros(steps)])
    return {"u": u, "q": q}


# -- selecting a case -------------------------------------------------------------------

def test_baseline_is_the_default_and_keeps_todays_files(tree):
    chosen = cases.selected()
    assert chosen.name == "baseline" and chosen.study == CaseStudy()
    assert chosen.atlas_id is None
    assert chosen.paths.DATA == paths.DATA and chosen.paths.FIGURES == paths.FIGURES
    assert chosen.paths.DESIGN == paths.DATA / "design.json"
    assert chosen.paths.MONTECARLO == paths.DATA / "montecarlo.json"
    assert chosen.paths.TRAJECTORIES == paths.DATA / "trajectories.npz"
    assert chosen.paths.figure("fig1") == paths.FIGURES / "fig1.png"
    assert chosen.paths.figure("fig2", "pdf") == paths.FIGURES / "fig2.pdf"
    # Fig. 3: the Fig. 3 reading's trial, as for every case.
    runs = {("designed", "fast"): [trial(f, steps=10) for f in (0.4, 0.1, 0.2)]}
    assert chosen.fig3_trial(runs) == ("designed", "fast", 2)
    assert chosen.fig2_limits({}) == ((-55.0, 4.0), (-1.2, 9.0))


def test_unchanged_module_paths_for_the_real_tree():
    """for_case('baseline') is exactly today's files (the committed numbers' places)."""
    base = paths.for_case("baseline")
    assert (base.DATA, base.DESIGN, base.MONTECARLO, base.TRAJECTORIES) == (
        paths.DATA, paths.DESIGN, paths.MONTECARLO, paths.TRAJECTORIES)
    assert base.figure("fig3") == paths.figure("fig3")
    pl = paths.for_case("paper_like")
    assert pl.DATA == paths.DATA / "paper_like" and pl.FIGURES == paths.FIGURES / "paper_like"


def test_paper_like_from_the_atlas(tree, monkeypatch):
    write_atlas(tree, paper_like_entry())
    monkeypatch.setenv(cases.ENV_VAR, "paper_like")
    chosen = cases.selected()
    assert chosen.name == "paper_like" and chosen.atlas_id == "sobol_000"
    near = atlas.configure(NEAR)
    assert chosen.study == dataclasses.replace(
        near, monte_carlo=dataclasses.replace(near.monte_carlo, trials=atlas.TRIALS))
    assert chosen.study.dt == 0.25
    assert chosen.qualifies is True and chosen.values == NEAR
    assert chosen.paths.DATA == tree / "data" / "paper_like"
    assert chosen.paths.FIGURES == tree / "paper_like"
    assert chosen.paths.DESIGN == tree / "data" / "paper_like" / "design.json"
    assert chosen.paths.MONTECARLO == tree / "data" / "paper_like" / "montecarlo.json"
    assert chosen.paths.TRAJECTORIES == tree / "data" / "paper_like" / "trajectories.npz"
    assert chosen.paths.figure("fig1") == tree / "paper_like" / "fig1.png"
    assert chosen.paths.figure("fig3", "pdf") == tree / "paper_like" / "fig3.pdf"
    # The argument wins over the environment.
    assert cases.selected("baseline").study == CaseStudy()


def test_paper_like_is_the_case_the_atlas_evaluated(tree):
    """Values away from the baseline, and the named rows' private _rci_xq_max override."""
    values = {**atlas.BASELINE, "gamma_ratio": 0.2 / 0.15, "dt": 0.25, "N": 12,
              "start_speed": "upper_boundary", "_rci_xq_max": 1.0}
    write_atlas(tree, paper_like_entry(values, id="|x_q| <= 1.0"))
    chosen = cases.selected("paper_like")
    expected = atlas.configure({k: v for k, v in values.items() if k != "_rci_xq_max"})
    assert chosen.study.rci_xq_max == 1.0 and expected.rci_xq_max == 1.5
    assert chosen.study == dataclasses.replace(
        expected, rci_xq_max=1.0,
        monte_carlo=dataclasses.replace(expected.monte_carlo, trials=atlas.TRIALS))
    assert chosen.study.gamma_max == 0.2 and chosen.study.horizon == 12
    assert chosen.study.monte_carlo.max_steps == 1200  # the atlas's 300 s at dt = 0.25 s
    assert chosen.atlas_id == "|x_q| <= 1.0"


def test_a_closest_configuration_that_does_not_qualify_is_usable_and_says_so(tree, caplog):
    write_atlas(tree, paper_like_entry(qualifies=False, missed=["naive_violates_X"],
                                       qualifying=[]))
    chosen = cases.selected("paper_like")
    assert chosen.qualifies is False and chosen.missed == ("naive_violates_X",)
    assert "naive_violates_X" in caplog.text


@pytest.mark.parametrize("qualifies", [True, False])
def test_the_baselines_own_configuration_is_no_second_case(tree, qualifies):
    """Whether it qualifies or is only the closest: the baseline's values give the
    baseline's figures, so the paper-like case is not available, and says why."""
    assert cases.unavailable("paper_like") is not None  # no atlas yet
    write_atlas(tree, paper_like_entry(dict(atlas.BASELINE), id="baseline",
                                       qualifies=qualifies))
    with pytest.raises(cases.CaseNotAvailableError, match="baseline itself"):
        cases.selected("paper_like")
    assert "baseline itself" in cases.unavailable("paper_like")
    write_atlas(tree, paper_like_entry(qualifies=qualifies))
    assert cases.unavailable("paper_like") is None and cases.unavailable("baseline") is None


def test_a_configuration_scored_with_per_step_parameters_is_drawn_so(tree):
    """A configuration the atlas scored with the true parameters redrawn every step is a
    case of its own (not the baseline, though configure() cannot tell them apart), and its
    figures show the per-step runs."""
    values = {**atlas.BASELINE, "time_varying": True}
    assert atlas.configure(values) == CaseStudy() and not atlas.is_baseline(values)
    write_atlas(tree, paper_like_entry(values, id="sobol_100", qualifies=False))
    case = cases.selected("paper_like")
    assert case.time_varying and case.runs_key == "runs_time_varying"
    assert cases.unavailable("paper_like") is None
    assert not cases.selected("baseline").time_varying
    assert cases.selected("baseline").runs_key == "runs"


def test_a_selection_rules_pick_is_a_case(tree):
    """atlas.json's cases[name] is read like the paper-like entry; a rule that found no
    row says why."""
    entry = {"rule": "fig2_as_printed", "criterion": "W* keeps X", "id": "sobol_001",
             "values": dict(NEAR), "distance": 1.0, "misses": ["sign_flips_often"],
             "why": None}
    none = {"rule": "fig3_as_printed", "id": None, "values": None,
            "why": "W*'s q_e never has the opposite sign"}
    path = tree / "data" / "atlas.json"
    path.write_text(json.dumps({"cases": {"fig2_as_printed": entry,
                                          "fig3_as_printed": none}}))
    case = cases.selected("fig2_as_printed")
    assert case.atlas_id == "sobol_001" and case.missed == ("sign_flips_often",)
    assert case.criterion == "W* keeps X" and case.paths.DATA == tree / "data" / \
        "fig2_as_printed"
    with pytest.raises(cases.CaseNotAvailableError, match="never has the opposite sign"):
        cases.selected("fig3_as_printed")
    assert "no configuration" in cases.unavailable("every_claim")


def test_a_configuration_two_rules_pick_is_drawn_once(tree):
    """(b) picks (a)'s row: drawn as (a), not again (the report says (b) is (a)'s); a
    different row, or the same id with other values (another run's Sobol design), is
    drawn."""
    entry = {"rule": "fig2_as_printed", "id": "sobol_001", "values": dict(NEAR),
             "distance": 1.0, "misses": [], "why": None}
    path = tree / "data" / "atlas.json"
    path.write_text(json.dumps({"cases": {"fig2_as_printed": entry,
                                          "fig3_as_printed": {**entry,
                                                              "rule": "fig3_as_printed"}}}))
    assert cases.selected("fig2_as_printed").atlas_id == "sobol_001"
    with pytest.raises(cases.CaseNotAvailableError, match="same configuration as "
                                                          "'fig2_as_printed'"):
        cases.selected("fig3_as_printed")
    other = {**entry, "rule": "fig3_as_printed", "values": {**NEAR, "dt": 0.45}}
    path.write_text(json.dumps({"cases": {"fig2_as_printed": entry,
                                          "fig3_as_printed": other}}))
    assert cases.selected("fig3_as_printed").atlas_id == "sobol_001"


def test_the_case_notebooks_are_the_figure_notebooks_of_nox_in_their_order():
    """The cases run the Fig. 1-3 notebooks nox runs for the baseline, in its order (Fig.
    1's computes what Fig. 2's loads)."""
    import ast

    from softland.study.case_figures import CASE_NOTEBOOKS

    tree_ = ast.parse((Path(__file__).parents[2] / "noxfile.py").read_text())
    (node,) = [n for n in ast.walk(tree_) if isinstance(n, ast.Assign)
               and any(getattr(t, "id", None) == "NOTEBOOKS" for t in n.targets)]
    notebooks = ast.literal_eval(node.value)
    assert [nb for nb in notebooks if nb in CASE_NOTEBOOKS] == list(CASE_NOTEBOOKS)
    assert paths.FIGURE_CASES == paths.CASES[2:]


def test_missing_atlas_is_a_clear_error(tree):
    with pytest.raises(cases.CaseNotAvailableError, match=r"atlas\.json.*does not exist"):
        cases.selected("paper_like")


@pytest.mark.parametrize("entry", [None, {}, {"qualifies": False, "id": None, "values": None,
                                               "missed": ["weight_exists"]}])
def test_an_atlas_without_paper_like_values_is_a_clear_error(tree, entry):
    path = tree / "data" / "atlas.json"
    path.write_text(json.dumps({"rows": []} if entry is None else {"paper_like": entry}))
    with pytest.raises(cases.CaseNotAvailableError, match="no configuration for the case"):
        cases.selected("paper_like")


def test_unknown_case_names(tree, monkeypatch):
    with pytest.raises(ValueError, match="unknown case"):
        cases.selected("paperlike")
    monkeypatch.setenv(cases.ENV_VAR, "nope")
    with pytest.raises(ValueError, match="SOFTLAND_CASE"):
        cases.selected()
    with pytest.raises(ValueError, match="unknown case"):
        paths.for_case("nope")


# -- Fig. 3's trial by the ledger's rule ------------------------------------------------

def test_flip_fractions_are_the_reports_measure():
    assert trial_picks.flip_fractions([trial(0.1), trial(0.5), trial(0.3)]) == pytest.approx(
        [0.1, 0.5, 0.3])


@pytest.mark.parametrize(("flips", "picked"), [
    ([0.1, 0.5, 0.3], 2),              # odd count: the middle value
    ([0.1, 0.5, 0.3, 0.2], 3),         # even count: the lower median (0.2)
    ([0.3, 0.1, 0.3], 0),              # the median value twice: the lowest index
    ([0.0, 0.0, 0.0, 0.0], 0),         # slow-tuning-like trials without a flip
    ([0.45], 0),
])
def test_median_flip_trial(flips, picked):
    assert trial_picks.median_flip_trial([trial(f) for f in flips]) == picked


def test_median_flip_trial_accepts_trajectory_objects():
    objs = [SimpleNamespace(**trial(f)) for f in (0.2, 0.6, 0.4, 0.8, 0.0)]
    assert trial_picks.median_flip_trial(objs) == 2  # sorted 0, .2, .4, .6, .8: 0.4 is trial 2


def test_median_flip_trial_needs_trials():
    with pytest.raises(ValueError, match="no trials"):
        trial_picks.median_flip_trial([])


def test_paper_like_fig3_picks_the_designed_fast_median(tree):
    write_atlas(tree, paper_like_entry())
    chosen = cases.selected("paper_like")
    runs = {("designed", "fast"): [trial(f) for f in (0.1, 0.5, 0.3)],
            ("naive", "fast"): [trial(f) for f in (0.9, 0.0, 0.2)],
            ("designed", "slow"): [trial(0.0)] * 3}
    assert chosen.fig3_trial(runs) == ("designed", "fast", 2)
    with pytest.raises(KeyError, match="designed, fast"):
        chosen.fig3_trial({("designed", "slow"): runs[("designed", "slow")]})


def test_fig3_readings_reason_is_true_of_the_committed_monte_carlo(case):
    """The Fig. 3 reading's reason against the baseline's data: the slow tuning does
    request u_a outside conv(Q) (728 of its 5,417 steps when this was written; the claim is
    only 'some'), and none of its designed-rule trials flips q_e (montecarlo.json). The
    trials are recomputed from the committed design with the pipeline's seeds (no
    trajectories.npz is committed) and must be the committed ones: same steps and flips."""
    from softland.study import montecarlo
    from softland.study.design import load_design
    from softland.study.readings import READINGS
    from softland.study.summary import RunSummary

    (reason,) = [r["reason"] for r in READINGS if r["passage"].startswith("Fig. 3: ")]
    design = load_design(paths.DESIGN)
    stored = {(r["controller"], r["tuning"]): r
              for r in json.loads(paths.MONTECARLO.read_text())["runs"]}
    slow = montecarlo.run(design, case, rules=("designed",))[("designed", "slow")]
    again = RunSummary.of("designed", "slow", slow, case.judging.visible_violation, case.X)
    assert again.steps == stored[("designed", "slow")]["steps"]
    assert again.sign_flip_fraction == stored[("designed", "slow")]["sign_flip_fraction"]
    u_a = np.concatenate([t.u for t in slow])[:, 1]  # u = [u_e, u_a]
    # conv(Q)'s u_a range, widened by the QP's accepted violation.
    beyond = np.abs(u_a) > np.max(np.abs(design.Q[:, 1])) + DEFAULT.qp_check
    assert beyond.mean() > 0.0 and "requests u_a outside conv(Q) too" in reason
    assert "never" not in reason
    assert stored[("designed", "slow")]["sign_flip_fraction"] == 0.0
    assert "none of its designed-rule trials in the baseline Monte Carlo flips" in reason


# -- the pipeline's wiring (expensive stages faked) -------------------------------------

def _fake_trajectory(flip: float, x0: float) -> SimpleNamespace:
    t = trial(flip, steps=10)
    x = np.column_stack([np.linspace(x0, 0.0, 10), np.linspace(2.0, 0.0, 10), np.zeros(10)])
    return SimpleNamespace(**t, x=x, margin_X=np.ones(10), margin_C=np.ones(10),
                           reached_target=True)


@pytest.fixture
def fake_stages(monkeypatch):
    """pipeline with design, Monte Carlo and recording replaced by recorders."""
    calls: dict[str, list] = {"design": [], "montecarlo": [], "recording": [],
                              "worst_case": []}

    def write_design(path, case, force=False):
        calls["design"].append((Path(path), case))
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text("{}")
        return {}

    def montecarlo_json(design, case):
        calls["montecarlo"].append(case)
        fixed = {(r, t): [_fake_trajectory(f, -case.monte_carlo.start_positions[0])
                          for f in (0.4, 0.1, 0.2, 0.3)]
                 for r in ("designed", "naive") for t in ("fast", "slow")}
        rows = [{"controller": r, "tuning": t, "trials": case.monte_carlo.trials,
                 "violated_X": 0, "left_C": 0,
                 "reached_target": case.monte_carlo.trials} for (r, t) in fixed]
        return {"runs": rows, "runs_time_varying": rows}, fixed, fixed

    def write_recording(path, runs, *planes, selected, worst=None, witness=None):
        calls["recording"].append((Path(path), selected))

    def write_worst_case(path, design, case, force=False):
        calls["worst_case"].append(Path(path))
        Path(path).write_text('{"rows": []}')  # the file the real stage writes
        return {"rows": []}

    monkeypatch.setattr(pipeline, "write_design", write_design)
    monkeypatch.setattr(pipeline, "load_design", lambda path: SimpleNamespace(X_rci=None, C=None))
    monkeypatch.setattr(pipeline, "montecarlo_json", montecarlo_json)
    monkeypatch.setattr(pipeline, "write_recording", write_recording)
    monkeypatch.setattr(pipeline, "phase_plane", lambda X, C: (None, None))
    monkeypatch.setattr(pipeline, "worst_case", SimpleNamespace(
        write=write_worst_case, replay=lambda *a: {}, shown_witness=lambda *a: None))
    return calls


def test_pipeline_paper_like_writes_into_its_own_directory(tree, fake_stages, capsys):
    write_atlas(tree, paper_like_entry())
    cli.main(["pipeline", "--case", "paper_like"])
    data = tree / "data" / "paper_like"
    assert [p for p, _ in fake_stages["design"]] == [data / "design.json"]
    near = atlas.configure(NEAR)
    assert fake_stages["montecarlo"] == [dataclasses.replace(
        near, monte_carlo=dataclasses.replace(near.monte_carlo, trials=atlas.TRIALS))]
    assert fake_stages["recording"] == []  # the recording is the baseline's only
    assert fake_stages["worst_case"] == []  # so is the worst case
    assert (data / "montecarlo.json").exists() and (data / "trajectories.npz").exists()
    assert (tree / "paper_like").is_dir()  # where the notebooks save the figures
    assert not (tree / "data" / "montecarlo.json").exists()
    case = json.loads((data / "case.json").read_text())
    # designed/fast flips 0.4, 0.1, 0.2, 0.3: lower median 0.2 -> trial 2.
    assert case["fig3_trial"] == ["designed", "fast", 2]
    assert case["atlas_id"] == "sobol_000" and case["values"] == NEAR
    assert case["trials"] == atlas.TRIALS  # the atlas row's seeded trials
    stored = pipeline.load_trajectories(data / "trajectories.npz")
    assert len(stored[("designed", "fast")]) == 4
    assert "case paper_like (atlas row sobol_000)" in capsys.readouterr().out


def test_pipeline_case_from_the_environment(tree, fake_stages, monkeypatch):
    write_atlas(tree, paper_like_entry())
    monkeypatch.setenv(cases.ENV_VAR, "paper_like")
    cli.main(["pipeline"])
    assert fake_stages["design"][0][0] == tree / "data" / "paper_like" / "design.json"


def test_pipeline_baseline_is_unchanged(tree, fake_stages):
    cli.main(["pipeline"])
    assert [p for p, _ in fake_stages["design"]] == [tree / "data" / "design.json"]
    assert fake_stages["montecarlo"] == [CaseStudy()]
    # designed/fast flips 0.4, 0.1, 0.2, 0.3: the lower median 0.2 is trial 2.
    assert fake_stages["recording"] == [(tree / "closed_loop.rrd", ("designed", "fast", 2))]
    assert fake_stages["worst_case"] == [tree / "data" / "worst_case.json"]  # baseline only
    assert (tree / "data" / "montecarlo.json").exists()
    case = json.loads((tree / "data" / "case.json").read_text())
    assert case["case"] == "baseline" and case["fig3_trial"] == ["designed", "fast", 2]
    assert not (tree / "data" / "paper_like").exists()


def test_pipeline_paper_like_without_atlas_fails_before_computing(tree, fake_stages, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["pipeline", "--case", "paper_like"])
    assert exit_.value.code == 2
    assert "atlas.json, which does not exist" in capsys.readouterr().err
    assert fake_stages["design"] == []


# -- the notebooks read the case --------------------------------------------------------

@pytest.mark.parametrize("name", FIGURE_NOTEBOOKS)
def test_figure_notebooks_use_the_selected_case(name):
    text = (ROOT / "notebooks" / name).read_text()
    assert "chosen = cases.selected()" in text
    assert "case, paths = chosen.study, chosen.paths" in text
    # Never the module's paths nor the bare ledger: those are the baseline's.
    assert "from softland.study import cases, claims" in text
    assert "CaseStudy()" not in text and "import paths" not in text
    if name != "fig1_rounding.py":
        assert "design_for(case, tol, paths.DESIGN)" in text


def test_fig3_notebook_uses_the_cases_rule():
    text = (ROOT / "notebooks" / "fig3_inputs.py").read_text()
    assert "chosen.fig3_trial(stored_runs)" in text and "case.fig3_trial" not in text


def test_compare_trials_accepts_solver_precision_and_a_boundary_parting_only():
    x = np.arange(12.0).reshape(4, 3)
    u = np.array([[0.5, 0.2], [0.1, -0.3], [0.7, 0.0]])
    q = np.array([[1.0, 0.0], [0.0, -0.5], [1.0, 0.0]])
    stored = {"x": x, "u": u, "q": q}
    assert trial_picks.compare_trials(stored, dict(stored))["agree"]
    near = {"x": x + 1e-9, "u": u - 1e-9, "q": q}
    assert trial_picks.compare_trials(stored, near)["parted_at"] is None
    assert trial_picks.compare_trials(stored, near)["agree"]
    # Step 1 rounded the other way from a request 1e-9 away: agree, parted at 1.
    parted = {"x": np.r_[x[:2], x[2:] + 5.0], "u": u + 1e-9, "q": q.copy()}
    parted["q"][1, 1] = 0.0
    out = trial_picks.compare_trials(stored, parted)
    assert out["agree"] and out["parted_at"] == 1
    # A request far from the stored one at the parting step: a real difference.
    far = {**parted, "u": u + np.array([[0.0, 0.0], [0.0, 1e-3], [0.0, 0.0]])}
    assert not trial_picks.compare_trials(stored, far)["agree"]
    # States apart before any q differs: a real difference too.
    assert not trial_picks.compare_trials(stored, {**stored, "x": x + 1e-3})["agree"]
    assert not trial_picks.compare_trials(stored, {"x": x[:3], "u": u[:2], "q": q[:2]})["agree"]


def _inside(x: np.ndarray, out_from: int | None = None) -> dict:
    """A trial of states ``x``, inside X (margin 1) up to sample ``out_from``."""
    margin = np.ones(len(x))
    if out_from is not None:
        margin[out_from:] = -1.0
    return {"x": x, "margin_X": margin, "margin_C": margin}


def test_fig2_limits_follow_the_starts_and_the_designed_rule_not_a_runaway(tree):
    write_atlas(tree, paper_like_entry())
    case = cases.selected("paper_like")
    start = np.array([[-40.0, 5.0, 0.0], [-20.0, 10.0, 0.0], [0.0, 0.0, 0.0]])
    runaway = np.array([[-40.0, 5.0, 0.0], [-8000.0, 30.0, 0.0]])
    runs = {("designed", "fast"): [_inside(start)], ("naive", "fast"): [_inside(runaway)]}
    (x0, x1), (v0, v1) = case.fig2_limits(runs)
    assert x0 == pytest.approx(1.1 * min(case.study.monte_carlo.start_positions[0], -40.0))
    assert x1 == 4.0 and v0 == -1.2  # no trial overshoots the target here
    assert v1 == pytest.approx(11.0)  # 10 % above the designed rule's fastest sample


def test_fig2_limits_show_where_a_trial_leaves_X_not_where_it_runs_to(tree):
    """The view reaches a naive trial's first sample outside X (past the target, plus 5 %
    of the start distance) and stops short of the runaway that follows it."""
    write_atlas(tree, paper_like_entry())
    case = cases.selected("paper_like")
    landing = np.array([[-40.0, 5.0, 0.0], [0.5, 0.0, 0.0]])
    leaves = np.array([[-40.0, 5.0, 0.0], [6.0, 1.0, 0.0], [19.0, 3.0, 0.0]])
    runs = {("designed", "fast"): [_inside(landing)], ("naive", "fast"): [_inside(leaves, 1)]}
    far = min(case.study.monte_carlo.start_positions[0], -40.0)
    (_, x1), _ = case.fig2_limits(runs)
    assert x1 == pytest.approx(6.0 - 0.05 * far)
    assert x1 < 19.0
    bad = np.array([[-40.0, 5.0, 0.0], [np.nan, 1.0, 0.0]])
    with pytest.raises(ValueError, match="trajectories: a trial has non-finite states"):
        case.fig2_limits({("designed", "fast"): [_inside(bad)]})


def test_a_case_figure_names_its_case_row_choices_and_farthest_values(tree):
    """The caption of an atlas case names the case, its row, every factor that differs
    from the baseline and the CAPTION_DIMENSIONS continuous values farthest from it."""
    values = {**atlas.BASELINE, "dt": 0.25, "after_exit": "hold"}
    write_atlas(tree, paper_like_entry(values))
    lines = cases.selected("paper_like").caption().split("\n")
    assert lines[0] == "case paper_like (atlas row sobol_000)"
    label = {d.name: d.label for d in atlas.DIMENSIONS}
    assert lines[1] == f"{label['after_exit']} = hold"
    assert lines[2] == f"{label['dt'].rpartition(' [')[0]} = 0.25 s"
    assert cases.selected("baseline").caption() == "case baseline: the ledger's values"
    # A named row's override (no dimension) is named; a row at the baseline says so.
    write_atlas(tree, paper_like_entry({**atlas.BASELINE, "_rci_xq_max": 1.0}))
    assert cases.selected("paper_like").caption() == (
        "case paper_like (atlas row sobol_000)\nrci_xq_max = 1")


def test_compare_trials_of_trials_without_a_step():
    x = np.zeros((1, 3))
    none = {"x": x, "u": np.zeros((0, 2)), "q": np.zeros((0, 2))}
    assert trial_picks.compare_trials(none, dict(none))["agree"]
    assert not trial_picks.compare_trials(none, {**none, "x": x + 1.0})["agree"]


def test_unlanded_counts_sign_changes_between_nonzero_commands():
    q = np.zeros((50, 2))
    q[-6:, 0] = [1, 0, -1, 0, -1, 1]  # two changes of sign, four of value
    t = SimpleNamespace(reached_target=False, x=np.zeros((51, 3)), u=np.zeros((50, 2)), q=q)
    (u,) = pipeline.unlanded({("naive", "fast"): [t]}, CaseStudy())
    assert u["q_e_sign_changes"] == 2 and u["outside_T_positions"] == 0.0


def test_the_tracking_score_is_the_mean_rounding_error_per_channel():
    """pipeline.tracking: q = u scores 0; nearest-level rounding of requests inside
    conv(Q) errs at most half the channel's spacing (the scale it reports), and the
    channels are Q's columns in order (e, a)."""
    from softland.study import pipeline

    Q = CaseStudy().Q
    rng = np.random.default_rng(0)
    u = rng.uniform(-1.0, 1.0, (200, 2))
    levels = [np.unique(Q[:, j]) for j in range(2)]
    q = np.column_stack([lv[np.argmin(np.abs(u[:, [j]] - lv[None, :]), axis=1)]
                         for j, lv in enumerate(levels)])
    score = pipeline.tracking([{"u": u, "q": q}, {"u": u[:50], "q": u[:50]}], Q)
    assert score["e"]["half_spacing"] == 0.5 and score["a"]["half_spacing"] == 0.25
    for name, j in (("e", 0), ("a", 1)):
        assert score[name]["steps"] == 250
        assert 0.0 < score[name]["mean_abs_error"] <= score[name]["half_spacing"]
        assert score[name]["mean_abs_error"] == pytest.approx(
            np.abs(u[:, j] - q[:, j]).sum() / 250, rel=1e-12)
    assert pipeline.tracking([{"u": u, "q": u}], Q)["a"]["mean_abs_error"] == 0.0
