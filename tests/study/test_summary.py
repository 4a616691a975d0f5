"""The run summary: its counts against the trajectories, the sign-flip measure, and its
JSON round trip (what montecarlo.json, baselines.json and the atlas rows store)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from softland.study import montecarlo
from softland.study.summary import RunSummary, by_key, sign_flips, summarize
from softland.study.violations import shift_to
from softland.tolerances import DEFAULT


def test_a_summary_counts_what_its_trajectories_show(design, case):
    """Every count of RunSummary.of against a direct count on the trajectories, with a
    visible-violation threshold that splits the naive rule's violations (or not)."""
    runs = montecarlo.run(design, case, trials=4)
    for visible in (0.0, case.judging.visible_violation):
        for s in summarize(runs, visible, case.X):
            trajs = runs[s.key]
            margins = [np.min(t.margin_X) for t in trajs]
            assert s.trials == 4
            assert s.violated_X == sum(m < 0 for m in margins)
            assert s.violated_X_visible == sum(m < -visible for m in margins)
            assert s.left_C == sum(np.min(t.margin_C) < 0 for t in trajs)
            assert s.reached_target == sum(t.reached_target for t in trajs)
            assert s.max_violation == pytest.approx(max(0.0, -min(margins)), abs=0)
            assert s.fallback_steps == sum(st in ("fallback", "held") for t in trajs
                                           for st in t.status)
            assert s.corrected_steps == sum(st == "corrected" for t in trajs
                                            for st in t.status)
            assert s.steps == sum(len(t.u) for t in trajs)
            landed = [len(t.u) * t.dt for t in trajs if t.reached_target]
            assert s.mean_time_to_target == (pytest.approx(np.mean(landed), rel=1e-12)
                                             if landed else None)
            u = np.concatenate([t.u for t in trajs])[:, 0]
            q = np.concatenate([t.q for t in trajs])[:, 0]
            moving = np.abs(u) > DEFAULT.qp_primal
            direct = (np.sum(np.sign(q[moving]) == -np.sign(u[moving])) / moving.sum()
                      if moving.any() else 0.0)
            assert s.sign_flip_fraction == pytest.approx(direct, abs=1e-15)
            # q_e = 0 counted as a different sign: at least the opposite-sign steps.
            differs = (np.sum(np.sign(q[moving]) != np.sign(u[moving])) / moving.sum()
                       if moving.any() else 0.0)
            assert s.sign_differs_fraction == pytest.approx(differs, abs=1e-15)
            assert s.sign_differs_fraction >= s.sign_flip_fraction
            # A runaway ends outside X by more than the threshold: it violated X visibly.
            assert s.ran_away == sum(t.margin_X[-1] < -visible for t in trajs)
            assert s.ran_away <= s.violated_X_visible
            # Distances in m and m/s: shift_to of every outside state of the edge
            # crossings (not the runaways), one state at a time, taken by hand.
            for axis, worst in ((0, s.worst_position_m), (1, s.worst_velocity_m_per_s)):
                shifts = [shift_to(case.X, x, axis) for t in trajs
                          if np.min(t.margin_X) < 0 and not t.margin_X[-1] < -visible
                          for x in t.x if np.any(case.X.A @ x > case.X.b)]
                repairable = [d for d in shifts if np.isfinite(d)]
                expected = (max(repairable) if repairable else None) if shifts else 0.0
                assert worst == (expected if expected is None
                                 else pytest.approx(expected, abs=1e-12))


def test_sign_flips_leave_out_requests_without_a_sign():
    """Steps with |u_e| within the QP's accuracy of 0 are not counted; none at all is 0."""
    tiny = DEFAULT.qp_primal / 2
    u = np.array([[1.0, 0], [-2.0, 0], [tiny, 0], [3.0, 0]])
    q = np.array([[-1.0, 0], [-1.0, 0], [-1.0, 0], [0.0, 0]])
    assert sign_flips(u, q) == pytest.approx(1 / 3, abs=1e-15)
    # q_e = 0 for u_e = 3 differs in sign, it is not opposite.
    assert sign_flips(u, q, zero_differs=True) == pytest.approx(2 / 3, abs=1e-15)
    assert sign_flips(np.array([[tiny, 0]]), np.array([[-1.0, 0]])) == 0.0
    assert sign_flips(np.array([[tiny, 0]]), np.array([[0.0, 0]]), zero_differs=True) == 0.0
    assert sign_flips(np.zeros((0, 2)), np.zeros((0, 2))) == 0.0


def test_a_summary_round_trips_and_names_what_it_lacks():
    s = RunSummary("naive", "fast", 5, violated_X=2, violated_X_visible=1, left_C=3,
                   reached_target=4, max_violation=0.5, sign_flip_fraction=0.25,
                   fallback_steps=7, corrected_steps=0, steps=90, mean_time_to_target=11.5)
    assert RunSummary.from_json(s.to_json()) == s
    assert json.loads(json.dumps(s.to_json())) == s.to_json()
    old = {k: v for k, v in s.to_json().items() if k not in RunSummary.LATER}
    read = RunSummary.from_json(old)
    assert read.unrecorded == RunSummary.LATER and read.fallback_steps is None
    assert read.to_json() == old  # an older row reads back as it was stored
    with pytest.raises(ValueError, match=r"unknown keys \['rule'\]"):
        RunSummary.from_json({**s.to_json(), "rule": "naive"})
    with pytest.raises(ValueError, match=r"missing \['left_C'\]"):
        RunSummary.from_json({k: v for k, v in s.to_json().items() if k != "left_C"})
    with pytest.raises(ValueError, match="two summaries"):
        by_key([s, s.to_json()])
    assert s.count("left_C") == 3
    with pytest.raises(ValueError, match="not a trial count"):
        s.count("max_violation")
