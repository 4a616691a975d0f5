"""Sensitivity sweep: when does the paper's claim about the naive rule hold?

The paper claims that with W* no trajectory violates the constraints and with W = I
every one does. The sweep reruns the whole design and a (smaller) Monte Carlo for
variations of the choices that matter: the relaxed input set (Algorithm 1's U or
conv(Q)), the cone gammas, the width of the parameter intervals and the sample period.
Each configuration is a full offline design; a configuration whose design fails is
recorded with the reason, not skipped.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path

from softland.invariance import InvarianceError
from softland.study.case_study import CaseStudy
from softland.study.design import compute_design
from softland.study.montecarlo import run, summarize
from softland.synthesis import InfeasibleDesignError
from softland.tolerances import DEFAULT

log = logging.getLogger(__name__)


def _scaled(case: CaseStudy, factor: float) -> CaseStudy:
    """Every interval of m, b, k_a, k_e with its own half-width times ``factor``.

    (Until 0.1.0 every interval was set to nominal +- the same relative width, which
    quartered b's +-20 % in "+-5 %" and shrank it in "+-15 %".)
    """
    kw = {}
    for name, (lo, hi) in case.intervals.items():
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * factor
        kw[f"{name}_min"], kw[f"{name}_max"] = mid - half, mid + half
    return dataclasses.replace(case, **kw)


def configurations(case: CaseStudy) -> list[tuple[str, CaseStudy, bool, str]]:
    """(label, case study, use Algorithm 1's U, why) for every configuration of the sweep.

    Each variation moves one choice of the ledger that the paper does not fix, by an
    amount large enough to change the design visibly and small enough to keep the
    case study's character; the baseline is the ledger itself.
    """
    return [
        ("baseline", case, True, "the ledger's values"),
        ("U = conv(Q)", case, False,
         "Algorithm 1 stopped at U_0: the paper's point is that growing U matters"),
        ("gamma_max = 0.4", dataclasses.replace(case, gamma_max=0.4), True,
         "a narrower cone (upper edge 0.6 -> 0.4 1/s): less room for rounding errors"),
        ("gamma_min = 0.25", dataclasses.replace(case, gamma_min=0.25), True,
         "a narrower cone from below (lower edge 0.15 -> 0.25 1/s)"),
        ("intervals x 0.5", _scaled(case, 0.5), True,
         "half the model uncertainty: every interval's half-width halved (m, k_a, k_e "
         "+-5 %, b +-10 %)"),
        ("intervals x 1.5", _scaled(case, 1.5), True,
         "more model uncertainty: every half-width times 1.5 (m, k_a, k_e +-15 %, b +-30 %)"),
        ("dt = 0.25 s", dataclasses.replace(case, dt=0.25), True,
         "half the sample period: rounding errors act for a shorter time"),
        ("dt = 1 s", dataclasses.replace(case, dt=1.0), True,
         "twice the sample period: each rounding error acts for longer"),
    ]


def sweep(case: CaseStudy) -> list[dict[str, object]]:
    """Run every configuration: its design, then the Monte Carlo; one row per configuration."""
    rows = []
    for label, c, alg1, why in configurations(case):
        t0 = time.perf_counter()
        tol = DEFAULT if alg1 else dataclasses.replace(DEFAULT, max_algorithm1_iterations=1)
        row: dict[str, object] = {"config": label, "why": why,
                                  "U": "algorithm1" if alg1 else "conv(Q)",
                                  "gamma_min": c.gamma_min, "gamma_max": c.gamma_max,
                                  "dt": c.dt, "intervals": c.intervals}
        try:
            offline = compute_design(c, tol)
        except (InfeasibleDesignError, InvarianceError) as err:
            row.update(design="failed", reason=str(err), seconds=time.perf_counter() - t0)
            rows.append(row)
            log.info("sweep %s: design failed (%s)", label, err)
            continue
        design = offline
        c_mc = dataclasses.replace(c, trials=c.sweep_trials)
        row.update(design="ok", max_wWw=design.raw["max_wWw"], C_facets=len(design.C.b),
                   C_min_position=float(design.C.vertices[:, 0].min()))
        try:
            row["runs"] = summarize(run(design, c_mc))
        except ValueError as err:  # C does not reach the start positions
            row["runs"], row["reason"] = [], str(err)
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        log.info("sweep %s: %s", label, [(r["rule"], r["tuning"], r["violated_X"], r["left_C"])
                                         for r in row["runs"]] or row.get("reason"))
    return rows


def write_sweep(path: Path, case: CaseStudy) -> list[dict[str, object]]:
    """Run the sweep and write it to ``path`` (``sweep.json``)."""
    rows = sweep(case)
    Path(path).write_text(json.dumps({"trials_per_run": case.sweep_trials, "seed": case.seed,
                                      "rows": rows}, indent=1) + "\n")
    return rows
