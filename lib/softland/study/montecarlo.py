"""Monte Carlo of the closed loop: rounding rules x tunings, seeded, and its JSON summary.

Every (rule, tuning) pair sees the same initial states and the same true parameters
(trial i draws them from ``np.random.default_rng([seed, i])``), so the rules are
compared on paired trials.
"""

from __future__ import annotations

import time

import numpy as np

from softland.mpc import QuantizedMPC, Tuning
from softland.rounding import RoundingRule
from softland.simulation import Trajectory
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import initial_states, simulate_vehicle
from softland.study.design import Design
from softland.study.vehicle import nominal_model
from softland.tolerances import DEFAULT, Tolerances

RULES = ("designed", "naive")


def tunings(case: CaseStudy) -> dict[str, Tuning]:
    """The two tunings of (11a) named as in the paper's Fig. 2 discussion."""
    return {
        "fast": Tuning("fast", *case.tuning_fast, case.horizon),
        "slow": Tuning("slow", *case.tuning_slow, case.horizon),
    }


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


def run(design: Design, case: CaseStudy, trials: int | None = None,
        time_varying: bool = False, backend: str = "daqp",
        rules=RULES) -> dict[tuple[str, str], list[Trajectory]]:
    """All trials of every (rule, tuning) pair."""
    trials = case.trials if trials is None else trials
    x0s = initial_states(case, design.C, np.random.default_rng(case.seed), trials)
    A, B = nominal_model(case)
    out: dict[tuple[str, str], list[Trajectory]] = {}
    for tname, tuning in tunings(case).items():
        mpc = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning, backend=backend)
        for rule in rules:
            rr_rule = RoundingRule(design.Q, rule_weight(design, rule))
            out[(rule, tname)] = [
                simulate_vehicle(mpc, rr_rule, case, case.X, design.C, x0,
                         np.random.default_rng([case.seed, i]), case.max_steps, time_varying)
                for i, x0 in enumerate(x0s)]
    return out


def summarize(runs: dict[tuple[str, str], list[Trajectory]]) -> list[dict[str, object]]:
    """One row per (rule, tuning): counts of violations, exits from C, fallbacks, landings."""
    rows = []
    for (rule, tname), trajs in runs.items():
        reached = [t for t in trajs if t.reached_target]
        rows.append({
            "rule": rule, "tuning": tname, "trials": len(trajs),
            "violated_X": sum(t.violated_X for t in trajs),
            "max_violation": float(max(0.0, -min(t.margin_X.min() for t in trajs))),
            "left_C": sum(t.left_C for t in trajs),
            "fallback_steps": sum(t.fallback_steps for t in trajs),
            "corrected_steps": sum(s == "corrected" for t in trajs for s in t.status),
            "reached_target": len(reached),
            "mean_time_to_target": (float(np.mean([t.steps * t.dt for t in reached]))
                                    if reached else None),
            "steps": sum(t.steps for t in trajs),
            # Fig. 3's observation: q_e of opposite sign to a nonzero request u_e.
            "electric_sign_flips": sign_flips(np.concatenate([t.u for t in trajs]),
                                              np.concatenate([t.q for t in trajs])),
        })
    return rows


def sign_flips(u: np.ndarray, q: np.ndarray, channel: int = 0,
               tol: Tolerances = DEFAULT) -> float:
    """Fraction of steps with ``u[:, channel] != 0`` whose ``q[:, channel]`` has the opposite sign.

    Fig. 3's observation, for the electric command (channel 0 of q = [q_e, q_a]). A
    request within the QP's accuracy (``tolerances.qp_primal``) of zero has no sign and is
    left out.
    """
    u, q = np.asarray(u)[:, channel], np.asarray(q)[:, channel]
    moving = np.abs(u) > tol.qp_primal
    return float(np.mean(np.sign(q[moving]) == -np.sign(u[moving]))) if moving.any() else 0.0


def montecarlo_json(design: Design, case: CaseStudy, backend: str = "daqp"):
    """Run the Monte Carlo (fixed and per-step realizations); return (json, fixed runs)."""
    from softland.study.cache import cached

    t0 = time.perf_counter()
    # Through the cache with the arguments of the Fig. 2 notebook: computed once for both.
    fixed = cached(run, design, case, backend=backend)
    t1 = time.perf_counter()
    varying = run(design, case, time_varying=True, backend=backend)
    t2 = time.perf_counter()
    data = {
        "seed": case.seed,
        "settings": {"trials": case.trials, "max_steps": case.max_steps, "dt": case.dt,
                     "horizon": case.horizon, "backend": backend,
                     "start_positions": list(case.start_positions),
                     "target_velocity_tol": case.target_velocity_tol,
                     "tunings": {k: {"Q": list(v.Q), "R": list(v.R)}
                                 for k, v in tunings(case).items()},
                     "realization": "fixed per trial (runs); redrawn every step "
                                    "(runs_time_varying)"},
        "rules": rule_error_sets(design),
        "runs": summarize(fixed),
        "runs_time_varying": summarize(varying),
        "seconds": {"fixed": t1 - t0, "time_varying": t2 - t1},
    }
    return data, fixed
