"""Benchmarks: ``python -m softland.study.benchmark`` (``nox -s bench``) writes figures/data/bench.json.

- ``offline``: each stage of the offline design, from scratch (no cache);
- ``mpc_step``: one online step (QP (11) and rounding (7)) per backend, timed on the
  states of closed-loop trials, median and 90th percentile;
- ``cvxpy_baseline``: the same QP re-solved through cvxpy with x0 as a Parameter;
- ``montecarlo``: the 4 x 100 trials of the Monte Carlo.

Timings are measurements, not tests; targets are printed beside them.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import cvxpy as cp
import numpy as np

from softland import __version__
from softland.study import paths
from softland.study.case_study import CaseStudy
from softland.study.design import compute_design
from softland.study.vehicle import nominal_model
from softland.study.montecarlo import run, tunings
from softland.mpc import QuantizedMPC
from softland.rounding import RoundingRule

TARGETS = {"offline_total_s": 30.0, "mpc_step_median_us": 50.0, "montecarlo_s": 60.0}
BACKENDS = ("daqp", "osqp")


def _percentiles(seconds: list[float]) -> dict[str, float]:
    us = 1e6 * np.asarray(seconds)
    return {"median_us": float(np.median(us)), "p90_us": float(np.percentile(us, 90))}


def _states(design, case: CaseStudy, count: int = 20) -> np.ndarray:
    runs = run(design, case, trials=count, rules=("designed",))
    return np.vstack([t.x[:-1] for trajs in runs.values() for t in trajs])


def time_step(mpc: QuantizedMPC, rule: RoundingRule, states: np.ndarray,
              repeats: int = 3) -> list[float]:
    """Wall time of mpc.step + rounding at each state (after one warm-up pass)."""
    for x in states[:10]:
        rule(mpc.step(x).u0[None])
    out = []
    for _ in range(repeats):
        for x in states:
            t0 = time.perf_counter()
            rule(mpc.step(x).u0[None])
            out.append(time.perf_counter() - t0)
    return out


def cvxpy_baseline(mpc: QuantizedMPC, states: np.ndarray) -> list[float]:
    """The same condensed QP through cvxpy (x0 a Parameter, Clarabel), for comparison."""
    x0 = cp.Parameter(mpc.n)
    z = cp.Variable(len(mpc.H))
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(mpc.H)) + (mpc.F @ x0) @ z),
                      [mpc.G @ z <= mpc.g + mpc.S @ x0])
    out = []
    for x in states[:200]:
        x0.value = x
        t0 = time.perf_counter()
        prob.solve(solver=cp.CLARABEL)
        out.append(time.perf_counter() - t0)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=paths.BENCH)
    args = parser.parse_args(argv)
    case = CaseStudy()
    t0 = time.perf_counter()
    offline = compute_design(case)
    wall = time.perf_counter() - t0
    s = offline.seconds
    design = offline
    states = _states(design, case)
    A, B = nominal_model(case)
    rule = RoundingRule(design.Q, design.W_star)
    tuning = tunings(case)["slow"]
    mpc_step = {}
    for backend in BACKENDS:
        mpc = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning, backend=backend)
        # OSQP needs thousands of iterations on these QPs (~0.1 s a step): fewer states.
        sample = states if backend == "daqp" else states[:: max(1, len(states) // 100)]
        mpc_step[backend] = {**_percentiles(time_step(mpc, rule, sample,
                                                      3 if backend == "daqp" else 1)),
                             "states": len(sample)}
    default = min(mpc_step, key=lambda k: mpc_step[k]["median_us"])
    mpc = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning, backend=default)
    baseline = _percentiles(cvxpy_baseline(mpc, states))
    t1 = time.perf_counter()
    runs = run(design, case, backend=default)
    mc_s = time.perf_counter() - t1
    out = {
        "softland_version": __version__, "machine": platform.platform(),
        "python": platform.python_version(), "targets": TARGETS,
        "default_backend": default, "mpc_step": mpc_step,
        "cvxpy_baseline": {"median_us": baseline["median_us"], "p90_us": baseline["p90_us"]},
        "offline": {"algorithm1_s": s["algorithm1_s"], "algorithm2_s": s["algorithm2_s"],
                    "certificate_s": s["certificate_s"],
                    "admissible_set_s": s["admissible_set_s"], "total_s": s["total_s"],
                    "wall_s": wall},
        "montecarlo": {"trials": sum(len(v) for v in runs.values()),
                       "steps": sum(t.steps for v in runs.values() for t in v),
                       "seconds": mc_s},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{'measure':<34}{'value':>12}{'target':>10}")
    print(f"{'offline total [s]':<34}{s['total_s']:>12.1f}{TARGETS['offline_total_s']:>10.0f}")
    for k in ("algorithm1_s", "algorithm2_s", "certificate_s", "admissible_set_s"):
        print(f"{'  ' + k:<34}{s[k]:>12.2f}")
    for backend, v in mpc_step.items():
        print(f"{'MPC step ' + backend + ' median/p90 [us]':<34}"
              f"{v['median_us']:>6.0f}/{v['p90_us']:<5.0f}{TARGETS['mpc_step_median_us']:>10.0f}")
    print(f"{'cvxpy baseline median [us]':<34}{baseline['median_us']:>12.0f}")
    print(f"{'Monte Carlo 4 x 100 trials [s]':<34}{mc_s:>12.1f}{TARGETS['montecarlo_s']:>10.0f}")
    print(f"default backend: {default}")


if __name__ == "__main__":
    main()
