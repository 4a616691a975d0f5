"""The figures mark what the claims count (samples outside X and C in Fig. 2, per tuning)
and keep their legends and labels where a reader can use them."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from softland.polyhedra import Polytope
from softland.study.figures import fig2_counts, figure2


def _trial(leave_C: bool, leave_X: bool) -> dict:
    x = np.column_stack([np.linspace(-40.0, 0.0, 9), np.linspace(4.0, 0.0, 9), np.zeros(9)])
    margin_C, margin_X = np.ones(9), np.ones(9)
    margin_C[3:5] = -0.1 if leave_C else 1.0
    margin_X[4] = -0.01 if leave_X else 1.0
    return {"x": x, "margin_C": margin_C, "margin_X": margin_X}


def test_fig2_counts_and_marks_the_trials_that_leave_X_and_C():
    """(a) no exit; (b) two of three trials leave C (at 2 samples each), one also leaves X
    (at 1): the titles count trials, the markers are exactly the samples outside."""
    box = Polytope.from_vertices(np.array([[-50.0, -1.0], [5.0, -1.0], [5.0, 9.0],
                                           [-50.0, 9.0]]))
    runs = {("designed", "fast"): [_trial(False, False)] * 2,
            ("naive", "fast"): [_trial(True, False), _trial(False, False)],
            ("naive", "slow"): [_trial(True, True)]}
    fig = figure2(runs, box, box)
    a, b = fig.axes
    assert a.get_title().endswith("\nfast: left X 0/2, left C 0/2")
    assert b.get_title().endswith("\nfast: left X 0/2, left C 1/2; slow: left X 1/1, left C 1/1")
    assert fig2_counts(runs)[("naive", "slow")] == {"trials": 1, "violated_X": 1, "left_C": 1}
    markers = {line.get_marker(): 0 for line in b.lines}
    for line in b.lines:
        if line.get_marker() in ("o", "x"):
            markers[line.get_marker()] += len(line.get_xdata())
    assert markers["o"] == 4 and markers["x"] == 1
    labels = b.get_legend_handles_labels()[1]
    assert labels.count("outside C (in 3-D: inside its projection too)") == 1
    assert labels.count("outside X") == 1


def test_fig2_has_one_legend_off_both_panels():
    """The legend lists X, C, both tunings and both markers once, and its box meets
    neither panel (inside, it covered the wedge of X outside C, where C's exits are)."""
    box = Polytope.from_vertices(np.array([[-50.0, -1.0], [5.0, -1.0], [5.0, 9.0],
                                           [-50.0, 9.0]]))
    runs = {("designed", "fast"): [_trial(False, False)],
            ("naive", "slow"): [_trial(True, True)]}
    from softland.study.case_study import CaseStudy
    from softland.study.figures import tuning_labels

    labels = tuning_labels(CaseStudy())
    fig = figure2(runs, box, box, labels=labels)
    fig.canvas.draw()
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        r"$\mathcal{X}$ (projected)", r"$\mathcal{C}$ (projected)", labels["fast"],
        labels["slow"], "outside C (in 3-D: inside its projection too)", "outside X"]
    # The legend is the case's weights, not a fixed description.
    q = CaseStudy().tuning_slow[0]
    assert labels["slow"].startswith(f"slow tuning (Q: position {q[0]:.3g}, velocity {q[1]:.3g};")
    box_px = legend.get_window_extent()
    assert not any(box_px.overlaps(ax.get_window_extent()) for ax in fig.axes)
    # A case's long weights (the paper-like case's) still fit inside the figure.
    long = {t: f"{t} tuning (Q: position 67.5, velocity 10; R 0.00304, 0.0178)"
            for t in ("fast", "slow")}
    fig = figure2(runs, box, box, labels=long)
    fig.canvas.draw()
    (legend,) = fig.legends
    box_px = legend.get_window_extent()
    assert fig.bbox.x0 <= box_px.x0 and box_px.x1 <= fig.bbox.x1


def test_fig3_names_rule_tuning_and_trial_and_counts_its_flips():
    """The title names what is shown and gives the trial's flip fraction (one of four
    nonzero requests u_e met by a q_e of the opposite sign; q_e = 0 is no sign); both
    axes say that the commands are normalized."""
    from softland.study.figures import figure3

    u = np.array([[1.0, 0.2], [-1.0, 0.2], [1.0, 0.2], [0.5, 0.2]])
    q = np.array([[-1.0, 0.0], [-1.0, 0.0], [0.0, 0.5], [1.0, 0.0]])
    fig = figure3({"u": u, "q": q}, 0.5, "naive", "fast", 7)
    title = fig.get_suptitle()
    assert title.startswith("Monte Carlo trial 7, naive rule $W = I$, fast tuning")
    assert title.endswith("in 25% of its 4 steps")
    assert all("(normalized command)" in ax.get_ylabel() for ax in fig.axes)


def test_fig3_scores_both_channels_and_names_its_case():
    """With the tracking scores of pipeline.tracking, each panel's title carries its own
    channel's mean |u - q| (pneumatic above, electric below) and the caption heads the
    figure, above the trial's line."""
    from softland.study.figures import figure3
    from softland.study.pipeline import tracking

    u = np.array([[1.0, 0.2], [-1.0, 0.2], [1.0, 0.2], [0.5, 0.3]])
    q = np.array([[-1.0, 0.0], [-1.0, 0.0], [0.0, 0.5], [1.0, 0.0]])
    Q = np.array([[e, a] for e in (-1.0, 0.0, 1.0) for a in (-1.0, -0.5, 0.0, 0.5, 1.0)])
    scores = tracking([{"u": u, "q": q}], Q)
    # |u_a - q_a| = 0.2, 0.2, 0.3, 0.3; |u_e - q_e| = 2, 0, 1, 0.5.
    assert scores["a"]["mean_abs_error"] == pytest.approx(0.25)
    assert scores["e"]["mean_abs_error"] == pytest.approx(0.875)
    fig = figure3({"u": u, "q": q}, 0.5, "naive", "fast", 7, caption="case x (atlas row y)",
                  tracking=scores)
    pneumatic, electric = fig.axes
    assert pneumatic.get_title().startswith("pneumatic: mean $|u_a - q_a|$ = 0.25 (half")
    assert electric.get_title().startswith("electric: mean $|u_e - q_e|$ = 0.88 (half")
    assert "0.25)" in pneumatic.get_title() and "0.50)" in electric.get_title()
    assert fig.get_suptitle().startswith("case x (atlas row y)\nMonte Carlo trial 7")


def test_baselines_labels_its_time_ticks_and_says_what_the_bars_mean():
    """Over a time range inside one decade (120-900 us) the log axis still has labelled
    ticks (plain numbers); the caption under the panels says what height, bar and line are,
    and the legend with it meets neither panel."""
    from softland.study.figures import BASELINES_CAPTION, figure_baselines

    rows = [{"tuning": tuning, "controller": c, "time_varying": False, "trials": 10,
             "cost_vs_designed": 0.001 * k, "cost_vs_designed_se": 0.0005,
             "solve_us_median": 120.0 * (k + 1), "solve_us_p90": 150.0 * (k + 1) + 300.0,
             "left_C": int(c == "naive"), "violated_X": 0}
            for tuning in ("fast", "slow")
            for k, c in enumerate(("designed", "naive", "hessian", "miqp"))]
    fig = figure_baselines({"rows": rows, "trials": 10})
    fig.canvas.draw()
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        shown = [t.get_text() for t in ax.get_xticklabels()
                 if lo <= t.get_position()[0] <= hi and t.get_text()]
        assert len(shown) >= 3 and all(float(s) > 0 for s in shown)
    (legend,) = fig.legends
    assert legend.get_title().get_text().replace("\n", " ") == BASELINES_CAPTION
    assert all(w in BASELINES_CAPTION for w in ("standard error", "median", "90th percentile"))
    assert not any(legend.get_window_extent().overlaps(ax.get_window_extent())
                   for ax in fig.axes)
