"""Monte Carlo of the closed loop: rounding rules x tunings, seeded, and its JSON summary.

The paper's two rules (:data:`~softland.study.trials.RULES`) on
:func:`softland.study.trials.run_paired`'s trials: every (rule, tuning) pair sees the
same initial states and the same true parameters (trial i draws them from
``np.random.default_rng([seed, i])``), so the rules are compared on paired trials. Each
pair is a :class:`~softland.study.summary.RunSummary` in ``montecarlo.json``'s ``runs``
(its ``controller`` is the rule's name).
"""

from __future__ import annotations

import time

import numpy as np

from softland.controller import QuantizedController
from softland.mpc import QuantizedMPC
from softland.rounding import RoundingRule
from softland.simulation import Trajectory
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import controller
from softland.study.design import Design
from softland.study.summary import summarize
from softland.study.trials import RULES, run_paired, tunings
from softland.study.vehicle import nominal_model
from softland.tolerances import DEFAULT

__all__ = ["RULES", "coverage", "loops", "montecarlo_json", "rule_error_sets", "rule_weight",
           "run", "tunings"]


def rule_weight(design: Design, rule: str) -> np.ndarray:
    """W* for the designed rule (7), the identity for the naive rule."""
    if rule == "designed":
        return design.W_star
    if rule == "naive":
        return np.eye(design.Q.shape[1])
    raise ValueError(f"unknown rounding rule {rule!r}; use 'designed' or 'naive'")


def coverage(design: Design, W: np.ndarray) -> dict[str, float | bool]:
    """The error set (9) of the rule (7) with weight W on U, against the design's guarantee.

    ``max_wWw`` is the largest w'W*w over its vertices (at most 1 means inside E(W*),
    Corollary 2), ``outside_error_set`` the largest violation of the rows of the designed
    error set W, for which C and C_xu (13) were computed; ``covered`` (that violation at
    most ``tolerances.geometry``) means the invariance guarantee covers the rule's errors.
    """
    V = RoundingRule(design.Q, W).error_set(design.U).vertices
    out = float(np.max(V @ design.error_set.A.T - design.error_set.b))
    return {"max_wWw": float(np.max(np.einsum("ij,jk,ik->i", V, design.W_star, V))),
            "outside_error_set": out, "covered": bool(out <= DEFAULT.geometry)}


def rule_error_sets(design: Design) -> dict[str, dict[str, float]]:
    """:func:`coverage` of each rule of :data:`RULES` (its ``max_wWw`` and
    ``outside_error_set``)."""
    return {rule: {k: v for k, v in coverage(design, rule_weight(design, rule)).items()
                   if k != "covered"} for rule in RULES}


def loops(design: Design, case: CaseStudy, rules=RULES, backend: str = "daqp"
          ) -> dict[tuple[str, str], QuantizedController]:
    """(rule, tuning) -> the controller: the MPC (11) of each tuning, shared by the rules
    that round its request (for each tuning, the rules in order), with the policy of
    ``case.after_exit``."""
    A, B = nominal_model(case)
    out: dict[tuple[str, str], QuantizedController] = {}
    for tname, tuning in tunings(case).items():
        mpc = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning, backend=backend)
        for rule in rules:
            out[(rule, tname)] = controller(
                case, mpc, RoundingRule(design.Q, rule_weight(design, rule)))
    return out


def run(design: Design, case: CaseStudy, trials: int | None = None,
        time_varying: bool = False, backend: str = "daqp",
        rules=RULES) -> dict[tuple[str, str], list[Trajectory]]:
    """All trials of every (rule, tuning) pair (:func:`softland.study.trials.run_paired`)."""
    return run_paired(loops(design, case, rules, backend), case, design.C, trials,
                      time_varying)


def montecarlo_json(design: Design, case: CaseStudy, backend: str = "daqp"):
    """Run the Monte Carlo (fixed and per-step realizations); return (json, fixed runs,
    per-step runs)."""
    from softland.study.cache import cached

    t0 = time.perf_counter()
    # Through the cache with the arguments of the Fig. 2 notebook: computed once for both.
    fixed = cached(run, design, case, backend=backend)
    t1 = time.perf_counter()
    varying = cached(run, design, case, time_varying=True, backend=backend)
    t2 = time.perf_counter()
    visible = case.judging.visible_violation
    data = {
        "seed": case.monte_carlo.seed,
        "settings": {"trials": case.monte_carlo.trials,
                     "max_steps": case.monte_carlo.max_steps, "dt": case.dt,
                     "horizon": case.horizon, "backend": backend,
                     "start_positions": list(case.monte_carlo.start_positions),
                     "target_velocity_tol": case.target_velocity_tol,
                     "tunings": {k: {"Q": list(v.Q), "R": list(v.R)}
                                 for k, v in tunings(case).items()},
                     "realization": "fixed per trial (runs); redrawn every step "
                                    "(runs_time_varying)"},
        "rules": rule_error_sets(design),
        "runs": [r.to_json() for r in summarize(fixed, visible, case.X)],
        "runs_time_varying": [r.to_json() for r in summarize(varying, visible, case.X)],
        "seconds": {"fixed": t1 - t0, "time_varying": t2 - t1},
    }
    return data, fixed, varying
