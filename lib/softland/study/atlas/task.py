"""The atlas's task: one configuration's design, paired Monte Carlo and claims (the hashed unit).

:func:`evaluate` is a pure function of (configuration, trial count): the offline design
with its certificate (or a recorded failure with its error type), a paired Monte Carlo per
(rounding rule, tuning) and every claim's verdict by the rules of
:mod:`softland.study.claims`, the same the report uses, under three readings of "the
constraints" (X violated at all, X violated beyond the ledger's ``visible_violation``, C
left).

:func:`version` is what a stored row records as the code that computed it
(:mod:`softland.study.provenance`): this module and every softland module it imports, with
the values it reads from the atlas's space (:data:`BASELINE`) hashed as values, so that a
new named row or a reworded ``why`` leaves the stored rows current.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time

import numpy as np

import softland
from softland.study import claims, provenance
from softland.study.atlas.space import BASELINE
from softland.study.case_study import CaseStudy
from softland.study.claims import TUNINGS
from softland.study.montecarlo import RULES
from softland.tolerances import DEFAULT

#: The modules a row runs: this task and, through its imports, the offline design, the
#: closed loop, the Monte Carlo, the claims' rules and the core modules they import.
TASK_MODULES = ("softland.study.atlas.task",)
#: Imported by the task, not hashed as code: the space, whose values the task reads are
#: hashed as values (:data:`BASELINE`), and the readings, documentation only (data, no
#: function or class; a test checks it).
NOT_CODE = ("softland.study.atlas.space", "softland.study.readings")


@functools.cache
def version() -> str:
    """The code version of a row (16 hex digits): :data:`TASK_MODULES` without
    :data:`NOT_CODE`, and the baseline's values. Hashed once per process: the code it has
    imported (an edit on disk during a run does not change what a worker computes)."""
    return provenance.code_version(TASK_MODULES, exclude=NOT_CODE,
                                   values={"BASELINE": BASELINE})


#: Monte Carlo duration cap [s]: ten times the slowest baseline landing (ledger max_steps).
HORIZON_S = 300.0


def configure(values: dict[str, object], base: CaseStudy | None = None) -> CaseStudy:
    """The case study at an atlas point (every dimension in ``values``, others as ``base``).

    gamma_max is gamma_min times ``gamma_ratio``; the key ``_rci_xq_max`` (a named row's)
    sets X_rci's filter bound.
    """
    base = CaseStudy() if base is None else base
    v = {**BASELINE, **values}
    nom = base.nominal
    k_a = nom["k_a"]
    k_e = v["k_e_over_k_a"] * k_a

    def interval(center: float, rel: float) -> tuple[float, float]:
        return center * (1.0 - rel), center * (1.0 + rel)

    m_lo, m_hi = interval(nom["m"], v["m_width"])
    b_lo, b_hi = interval(nom["b"], v["b_width"])
    ka_lo, ka_hi = interval(k_a, v["gain_width"])
    ke_lo, ke_hi = interval(k_e, v["gain_width"])
    q_v = base.tuning_slow[0][1]
    re = math.sqrt(v["R_e_over_R_a"])
    R = (v["R"] * re, v["R"] / re)
    d = v["start_distance"]
    case = dataclasses.replace(
        # Rounded to 1e-12: the named rows' ratios then give the ledger's values exactly.
        base, gamma_min=v["gamma_min"], gamma_max=round(v["gamma_min"] * v["gamma_ratio"], 12),
        relaxed_input=v["relaxed_input"], m_min=m_lo, m_max=m_hi, b_min=b_lo, b_max=b_hi,
        k_a_min=ka_lo, k_a_max=ka_hi, k_e_min=ke_lo, k_e_max=ke_hi, tau_a=v["tau_a"],
        dt=v["dt"], horizon=v["N"],
        tuning_fast=(base.tuning_fast[0], R),
        tuning_slow=((v["position_over_velocity"] * q_v, q_v, 0.0), R),
        start_positions=(-d, -0.6 * d), rci_y_min=-max(100.0, 2.0 * d),
        start_speed=v["start_speed"], parameter_sampling=v["parameter_sampling"],
        after_exit=v["after_exit"],
        max_steps=math.ceil(HORIZON_S / v["dt"]))
    # A named row's private override of a ledger value that is not a dimension.
    if "_rci_xq_max" in v:
        case = dataclasses.replace(case, rci_xq_max=v["_rci_xq_max"])
    return case



def _run_summary(trajs, rule: str, tuning: str, visible: float) -> dict[str, object]:
    """One (rule, tuning)'s trials as the counts the claims' rules read."""
    from softland.study.montecarlo import sign_flips

    u = np.concatenate([t.u for t in trajs])
    q = np.concatenate([t.q for t in trajs])
    return {"rule": rule, "tuning": tuning, "trials": len(trajs),
            "violated_X": sum(t.violated_X for t in trajs),
            "violated_X_visible": sum(bool(t.margin_X.min() < -visible) for t in trajs),
            "left_C": sum(t.left_C for t in trajs),
            "max_violation": float(max(0.0, -min(t.margin_X.min() for t in trajs))),
            "reached_target": sum(t.reached_target for t in trajs),
            "sign_flip_fraction": sign_flips(u, q) if len(u) else 0.0}


def _verdicts(design: dict, runs: list[dict]) -> dict[str, str]:
    """Each claim's verdict by the report's rules, under the three readings of 'violate'."""
    def mc(key: str) -> dict:
        return {"runs": [{**r, "violated_X": r[key],
                          "electric_sign_flips": r["sign_flip_fraction"]} for r in runs]}

    return {
        "weight_exists": claims.weight_exists(design).verdict,
        "invariant_set_certified": claims.invariant_set_certified(design).verdict,
        "designed_keeps_X": claims.designed_rule_keeps_constraints(mc("violated_X")).verdict,
        "naive_violates_X": claims.naive_rule_violates(mc("violated_X")).verdict,
        "naive_violates_X_visibly": claims.naive_rule_violates(
            mc("violated_X_visible")).verdict,
        "naive_leaves_C": claims.naive_rule_violates(mc("left_C")).verdict,
        "sign_flips_often": claims.sign_flips_often(design, mc("violated_X")).verdict,
    }


#: The claims the paper makes, by the primary reading (X violated at all).
PAPER_CLAIMS = ("weight_exists", "invariant_set_certified", "designed_keeps_X",
                "naive_violates_X", "sign_flips_often")


def evaluate(row_id: str, values: dict[str, object], trials: int) -> dict[str, object]:
    """One configuration: the design with its certificate, the paired Monte Carlo, the
    claims. Never raises: a failure is a row with ``design == "failed"`` and its reason."""
    from softland.study.design import compute_design
    from softland.study.montecarlo import run

    t0 = time.perf_counter()
    row: dict[str, object] = {"id": row_id, "values": values, "version": version(),
                              "softland_version": softland.__version__, "design": "failed",
                              "error": None, "reason": None, "certificate_min_slack": None,
                              "algorithm1_k": None, "runs": [], "claims": {}}
    try:
        case = configure(values)
        design = compute_design(case, DEFAULT)
        raw = design.raw
        row.update(design="ok", certificate_min_slack=raw["algorithm2"]["certificate"][
            "min_slack"], algorithm1_k=raw["algorithm1_chosen_k"],
            algorithm1_stop=raw["algorithm1_stop_reason"], max_wWw=raw["max_wWw"],
            C_vertices=raw["algorithm2"]["vertices"], design_s=raw["seconds"]["total_s"])
        # "C certified" rests on every vertex of an exact enumeration of C's rows, not on
        # Qhull's list (C_vertices above, which may miss degenerate vertices).
        cert = raw["algorithm2"]["certificate"]
        row.update(certificate_vertices=cert.get("vertices"),
                   certificate_enumeration=cert.get("vertex_enumeration"))
        mc_case = dataclasses.replace(case, trials=trials)
        trajs = run(design, mc_case, trials, time_varying=bool(values.get(
            "time_varying", False)))
        row["runs"] = [_run_summary(trajs[(r, t)], r, t, case.visible_violation)
                       for t in TUNINGS for r in RULES]
        row["claims"] = _verdicts(raw, row["runs"])
    except Exception as err:  # every failure is recorded, none is fatal
        row["error"] = type(err).__name__  # what the analysis reads: the type
        row["reason"] = f"{type(err).__name__}: {err}"  # what a reader reads
    row["seconds"] = time.perf_counter() - t0
    return row

