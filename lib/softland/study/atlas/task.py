"""The atlas's task: one configuration's design, paired Monte Carlo and claims (the hashed unit).

:func:`evaluate` is a pure function of (configuration, trial count): the offline design
with its certificate (or a recorded failure with its error type), a paired Monte Carlo per
(rounding rule, tuning) and every claim's verdict by the rules of
:mod:`softland.study.claims`, the same the report uses, under three readings of "the
constraints" (X violated at all, X violated beyond the ledger's ``visible_violation``, C
left), as an :class:`~softland.study.atlas.row.AtlasRow`.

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

import softland
from softland.study import claims, provenance
from softland.study.atlas.row import FAILED, OK, AtlasRow
from softland.study.atlas.space import BASELINE
from softland.study.case_study import CaseStudy
from softland.study.summary import by_key, summarize
from softland.tolerances import DEFAULT

#: The modules a row runs: this task and, through its imports, the offline design, the
#: closed loop, the Monte Carlo, the claims' rules and the core modules they import.
TASK_MODULES = ("softland.study.atlas.task",)
#: Imported by the task, not hashed as code: the space, whose values the task reads are
#: hashed as values (:data:`BASELINE`), the readings, documentation only (data, no
#: function or class; a test checks it), and the recording, which the worst case imports
#: for the figures pipeline's witness only.
NOT_CODE = ("softland.study.atlas.space", "softland.study.readings",
            "softland.study.recording")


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
        rci_y_min=-max(100.0, 2.0 * d), after_exit=v["after_exit"],
        monte_carlo=dataclasses.replace(
            base.monte_carlo, start_positions=(-d, -0.6 * d), start_speed=v["start_speed"],
            parameter_sampling=v["parameter_sampling"],
            max_steps=math.ceil(HORIZON_S / v["dt"])))
    # A named row's private override of a ledger value that is not a dimension.
    if "_rci_xq_max" in v:
        case = dataclasses.replace(case, rci_xq_max=v["_rci_xq_max"])
    return case



def _verdicts(design: dict, runs: claims.Runs, worst: list[dict] | None = None
              ) -> dict[str, str]:
    """Each claim's verdict by the report's rules, under the three readings of 'violate'
    (the count each reading names), and the two claims about every trajectory in the
    worst case (``worst``: the search's rows), the naive rule's under each reading of
    'every trajectory'."""
    in_the_worst_case = claims.worst_case_verdicts(design, {"rows": worst}) if worst else {}
    return {
        "weight_exists": claims.weight_exists(design).verdict,
        "invariant_set_certified": claims.invariant_set_certified(design).verdict,
        "designed_keeps_X": claims.designed_rule_keeps_constraints(runs).verdict,
        "naive_violates_X": claims.naive_rule_violates(runs).verdict,
        "naive_violates_X_visibly": claims.naive_rule_violates(
            runs, "violated_X_visible").verdict,
        "naive_leaves_C": claims.naive_rule_violates(runs, "left_C").verdict,
        "sign_flips_often": claims.sign_flips_often(design, runs).verdict,
        **in_the_worst_case,
    }


#: The claims the paper makes, by the primary reading (X violated at all).
PAPER_CLAIMS = ("weight_exists", "invariant_set_certified", "designed_keeps_X",
                "naive_violates_X", "sign_flips_often")


def evaluate(row_id: str, values: dict[str, object], trials: int) -> AtlasRow:
    """One configuration: the design with its certificate, the paired Monte Carlo
    (:func:`softland.study.montecarlo.run`, one
    :class:`~softland.study.summary.RunSummary` per (rule, tuning)), the worst-case search
    (:func:`softland.study.worst_case.atlas_rows`), the claims. Never raises: a failure
    is a row with ``design == "failed"`` and its error type."""
    from softland.study import worst_case
    from softland.study.design import compute_design
    from softland.study.montecarlo import run

    t0 = time.perf_counter()
    found: dict[str, object] = {"design": FAILED}
    try:
        case = configure(values)
        cpu0 = time.process_time()
        design = compute_design(case, DEFAULT)
        design_cpu_s = time.process_time() - cpu0
        raw = design.raw
        cert = raw["algorithm2"]["certificate"]
        # "C certified" rests on every vertex of an exact enumeration of C's rows, not on
        # Qhull's list (C_vertices, which may miss degenerate vertices).
        found.update(design=OK, certificate_min_slack=cert["min_slack"],
                     certificate_vertices=cert.get("vertices"),
                     certificate_enumeration=cert.get("vertex_enumeration"),
                     algorithm2_margin=raw["algorithm2"]["margin"],
                     algorithm1_k=raw["algorithm1_chosen_k"],
                     algorithm1_stop=raw["algorithm1_stop_reason"], max_wWw=raw["max_wWw"],
                     C_vertices=raw["algorithm2"]["vertices"],
                     design_s=raw["seconds"]["total_s"], design_cpu_s=design_cpu_s)
        mc_case = dataclasses.replace(
            case, monte_carlo=dataclasses.replace(case.monte_carlo, trials=trials))
        trajs = run(design, mc_case, trials, time_varying=bool(values.get(
            "time_varying", False)))
        runs = summarize(trajs, case.judging.visible_violation, case.X)
        found.update(runs=tuple(runs))
        worst = worst_case.atlas_rows(design, case)
        found.update(worst_case=tuple(worst), claims=_verdicts(raw, by_key(runs), worst))
    except Exception as err:  # every failure is recorded, none is fatal
        found.update(error=type(err).__name__,  # what the analysis reads: the type
                     reason=f"{type(err).__name__}: {err}")  # what a reader reads
    return AtlasRow(id=row_id, values=values, version=version(),
                    softland_version=softland.__version__, seconds=time.perf_counter() - t0,
                    **found)
