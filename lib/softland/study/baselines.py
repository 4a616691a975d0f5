"""What a practitioner would use instead: four controllers on the same paired Monte Carlo.

- ``designed``: the MPC (11), then the rule (7) with W* (the paper's method);
- ``naive``: the MPC (11), then nearest-neighbour rounding (W = I);
- ``hessian``: the MPC (11), then rounding in the metric of the QP's Hessian on u_0 (the
  Schur complement, :func:`softland.rounding.hessian_weight`: finite-control-set MPC's
  sphere-decoding choice), one weight per tuning;
- ``miqp``: the mixed-integer MPC (M) of :mod:`softland.miqp` (u_0 in Q by DAQP's branch
  and bound, (x_0, q_0) in C_xq), whose q_0 the loop applies as is.

All four run on :func:`softland.study.trials.run_paired`'s trials, as the Monte Carlo's
rules do: the same initial states and the same true parameters per trial index, fixed per
trial or redrawn every step.
``covered_by_guarantee`` says whether C's invariance covers the controller: for the three
rounding rules, whether their error set (9) on U lies in the designed error set W for
which C and C_xu (13) were computed (as :func:`montecarlo.rule_error_sets` measures);
for the MIQP by construction (its q_0 satisfies C_xq, no rounding error enters).

``python -m softland.study baselines`` writes ``figures/data/baselines.json``. Its step
times (``solve_us_*``) are those ``nox -s bench`` measured (``bench.json``'s
``baselines``: solve plus rounding on the same closed-loop states for every controller,
one per (controller, tuning), so the fixed and time-varying rows carry the same times);
until the bench has run they are the Monte Carlo's own solve times (rounding not
included), and ``solve_times`` says which.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np

from softland.invariance import admissible_set
from softland.miqp import MixedIntegerMPC
from softland.mpc import QuantizedMPC, Tuning
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule, hessian_weight
from softland.simulation import Trajectory
from softland.study import paths, timings
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import controller
from softland.study.design import Design
from softland.study.montecarlo import coverage
from softland.study.summary import RunSummary
from softland.study.trials import run_paired, tunings
from softland.study.vehicle import nominal_model

CONTROLLERS = ("designed", "naive", "hessian", "miqp")


def exact_input_set(design: Design) -> Polytope:
    """C_xq: the admissible set (13) of C with no rounding error (the MIQP's constraint)."""
    return admissible_set(design.C, design.reduced, design.U, None)


def controllers(design: Design, case: CaseStudy, C_xq: Polytope | None = None
                ) -> dict[tuple[str, str], tuple[object, RoundingRule, dict]]:
    """(controller name, tuning) -> (controller, rule of the loop, coverage record)."""
    A, B = nominal_model(case)
    C_xq = exact_input_set(design) if C_xq is None else C_xq
    naive = RoundingRule(design.Q, np.eye(design.Q.shape[1]))
    out = {}
    for tname, tuning in tunings(case).items():
        mpc = QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning)
        W_H = hessian_weight(mpc.H, mpc.m)
        out[("designed", tname)] = (mpc, design.rule, coverage(design, design.W_star))
        out[("naive", tname)] = (mpc, naive, coverage(design, naive.W))
        out[("hessian", tname)] = (mpc, RoundingRule(design.Q, W_H),
                                   {**coverage(design, W_H), "W": W_H.tolist()})
        # The MIQP applies q_0 in Q: the naive rule maps every point of Q to itself.
        out[("miqp", tname)] = (MixedIntegerMPC(A, B, case.X, design.U, C_xq, design.Q,
                                                tuning), naive,
                                {"covered": True, "why": "q_0 in Q with (x_0, q_0) in C_xq: "
                                 "no rounding error, C's invariance applies directly"})
    return out


def closed_loop_cost(traj: Trajectory, tuning: Tuning) -> float:
    """The stage cost of (11a) summed over a trial on the true plant: sum x'Qx + q'Rq."""
    Qx, R = tuning.matrices()
    x, q = traj.x[:-1], traj.q
    return float(np.einsum("ki,ij,kj->", x, Qx, x) + np.einsum("ki,ij,kj->", q, R, q))


def coverage_text(ctrls: dict) -> str:
    """One line per (controller, tuning) of :func:`controllers`: its coverage record."""
    lines = [f"{'controller':>10} {'tuning':>6} {'outside W':>10} {'max wW*w':>9}  covered"]
    lines += [(f"{n:>10} {t:>6} {c['outside_error_set']:>10.3f} {c['max_wWw']:>9.3f}  "
               f"{c['covered']}") if "outside_error_set" in c else
              f"{n:>10} {t:>6} {'-':>10} {'-':>9}  {c['covered']} (no rounding error)"
              for (n, t), (_, _, c) in ctrls.items()]
    return "\n".join(lines)


def counts(data: dict) -> list[tuple]:
    """The integer outcome of every row (what a rerun must reproduce exactly)."""
    return [(r["controller"], r["tuning"], r["time_varying"], r["trials"], r["violated_X"],
             r["left_C"], r["reached_target"]) for r in data["rows"]]


def text_table(data: dict) -> str:
    """The rows of ``baselines.json`` as plain text (the notebook prints it)."""
    lines = [f"{'controller':>10} {'tuning':>6} {'xi':>7} {'X':>4} {'C':>4} {'cost':>9} "
             f"{'t [s]':>6} {'median us':>9}"]
    lines += [f"{r['controller']:>10} {r['tuning']:>6} "
              f"{'varying' if r['time_varying'] else 'fixed':>7} {r['violated_X']:>4} "
              f"{r['left_C']:>4} {r['cost_mean']:>9.1f} "
              f"{r['mean_time_to_target'] or float('nan'):>6.1f} {r['solve_us_median']:>9.0f}"
              for r in data["rows"]]
    return "\n".join(lines)


def run(design: Design, case: CaseStudy, trials: int | None = None,
        time_varying: bool = False, names=CONTROLLERS, C_xq: Polytope | None = None
        ) -> dict[tuple[str, str], list[Trajectory]]:
    """The paired trials of every (controller, tuning) (:func:`trials.run_paired`, the
    Monte Carlo's seeds)."""
    loops = {k: controller(case, ctrl, rule) for k, (ctrl, rule, _) in
             controllers(design, case, C_xq).items() if k[0] in names}
    return run_paired(loops, case, design.C, trials, time_varying)


def summarize(runs, case: CaseStudy, time_varying: bool, cover: dict) -> list[dict]:
    """One row per (controller, tuning) in the ``baselines.json`` schema: its
    :class:`~softland.study.summary.RunSummary` (the counts ``montecarlo.json`` and the
    atlas rows record, in the same words) and what only the baselines compare.

    ``cost_vs_designed`` is the mean over trials of cost / (the designed rule's cost on the
    same trial) - 1, with its standard error ``cost_vs_designed_se``: paired, so the spread
    of the initial states and plants cancels.
    """
    tun = tunings(case)
    costs = {k: np.array([closed_loop_cost(t, tun[k[1]]) for t in trajs])
             for k, trajs in runs.items()}
    rows = []
    for (name, tname), trajs in runs.items():
        us = 1e6 * np.concatenate([t.solve_s for t in trajs])
        rel = costs[(name, tname)] / costs[("designed", tname)] - 1.0
        rows.append({
            **RunSummary.of(name, tname, trajs, case.judging.visible_violation, case.X).to_json(),
            "time_varying": time_varying,
            "cost_mean": float(np.mean(costs[(name, tname)])),
            "cost_vs_designed": float(np.mean(rel)),
            "cost_vs_designed_se": float(np.std(rel, ddof=1) / np.sqrt(len(rel))
                                         if len(rel) > 1 else 0.0),
            "solve_us_median": float(np.median(us)), "solve_us_p90": float(np.percentile(us, 90)),
            "solve_us_max": float(np.max(us)),
            "covered_by_guarantee": bool(cover[(name, tname)]["covered"]),
        })
    return rows


def baselines_json(design: Design, case: CaseStudy, trials: int | None = None) -> dict:
    """The comparison as ``figures/data/baselines.json``."""
    t0 = time.perf_counter()
    C_xq = exact_input_set(design)
    ctrls = controllers(design, case, C_xq)
    cover = {k: v[2] for k, v in ctrls.items()}
    rows, seconds = [], {}
    for tv in (False, True):
        t1 = time.perf_counter()
        runs = run(design, case, trials, tv, C_xq=C_xq)
        rows += summarize(runs, case, tv, cover)
        seconds["time_varying" if tv else "fixed"] = time.perf_counter() - t1
    return {
        "seed": case.monte_carlo.seed,
        "trials": case.monte_carlo.trials if trials is None else trials,
        "controllers": {
            "designed": "MPC (11) + rule (7) with W*",
            "naive": "MPC (11) + nearest neighbour (W = I)",
            "hessian": "MPC (11) + nearest neighbour in the Schur complement of the QP "
                       "Hessian on u_0 (FCS-MPC), per tuning",
            "miqp": "mixed-integer MPC (M): u_0 in Q (DAQP branch and bound), "
                    "(x_0, q_0) in C_xq, later inputs relaxed in U"},
        "coverage": {f"{n}/{t}": c for (n, t), c in cover.items()},
        "C_xq_rows": len(C_xq.b),
        "solve_times": "the solve of every step of these Monte Carlo runs (QP or MIQP, "
                       "rounding not included), us",
        "rows": rows,
        "seconds": {**seconds, "total": time.perf_counter() - t0},
    }


def _row(data: dict, name: str, tuning: str, tv: bool) -> dict:
    return next(r for r in data["rows"] if (r["controller"], r["tuning"], r["time_varying"])
                == (name, tuning, tv))


def relative_cost(data: dict, name: str, tuning: str, tv: bool) -> tuple[float, float]:
    """Paired mean of cost / designed cost - 1 over the trials, and its standard error."""
    r = _row(data, name, tuning, tv)
    return r["cost_vs_designed"], r["cost_vs_designed_se"]


#: A paired cost difference is a tie when it is within COST_TIE_SE standard errors of 0
#: (two: a 95 % band of the paired mean) or below COST_TIE (0.1 %: a difference no user of
#: the vehicle would notice).
COST_TIE_SE = 2.0
COST_TIE = 1e-3
#: A mean-time-to-target ratio within this fraction of 1 is a tie (5 %: one sample of 0.5 s
#: in a 10 s landing).
TIME_TIE = 0.05
#: A step-time ratio within this factor is a tie (timings on a shared 2-core host vary so).
SPEED_TIE = 1.25


def verdicts(data: dict) -> list[str]:
    """Where the paper's rule wins and where it loses against each alternative, per tuning,
    from the numbers of ``baselines.json`` (used by the notebook and the report).

    Guarantee: whether this C (computed for W*'s error set) covers the controller, a
    sufficient test; safety: the trials leaving C or X over both realizations, either
    way; landing: the trials that did not reach the target; cost: the paired relative cost
    (11a) until the target, the mean over both realizations, a tie within two standard
    errors ((se1 + se2) / 2: the realizations share initial states) or :data:`COST_TIE`;
    time to target: the mean over each controller's landed trials, a tie within
    :data:`TIME_TIE`; speed: the median step time, a tie within a factor :data:`SPEED_TIE`.
    """
    out = []
    for name in ("naive", "hessian", "miqp"):
        for tuning in ("fast", "slow"):
            rows = [_row(data, name, tuning, tv) for tv in (False, True)]
            des = [_row(data, "designed", tuning, tv) for tv in (False, True)]
            trials = sum(r["trials"] for r in rows)
            wins, loses, ties = [], [], []
            if not rows[0]["covered_by_guarantee"]:
                wins.append("guarantee (not covered by this C, computed for W*'s error "
                            "set; no invariant set was computed for it)")
            left = {k: sum(r[k] for r in rows) for k in ("violated_X", "left_C")}
            left_d = {k: sum(d[k] for d in des) for k in ("violated_X", "left_C")}
            if left != left_d:
                # Leaving C breaks the guarantee; leaving X breaks a constraint: both count,
                # and are named apart.
                worse = (left["violated_X"], left["left_C"]) > (left_d["violated_X"],
                                                                left_d["left_C"])
                (wins if worse else loses).append(
                    f"safety (trials that left X: {name} {left['violated_X']}, designed "
                    f"{left_d['violated_X']}; left C: {name} {left['left_C']}, designed "
                    f"{left_d['left_C']}; of {trials} each, both realizations pooled)")
            unlanded = sum(r["trials"] - r["reached_target"] for r in rows)
            unlanded_d = sum(d["trials"] - d["reached_target"] for d in des)
            if unlanded != unlanded_d:
                (wins if unlanded > unlanded_d else loses).append(
                    f"landing (trials not reaching the target: {name} {unlanded}, designed "
                    f"{unlanded_d}; of {trials} each, both realizations pooled)")
            pairs = [relative_cost(data, name, tuning, tv) for tv in (False, True)]
            rc = float(np.mean([p[0] for p in pairs]))
            # The two realizations share initial states: the conservative (se1 + se2) / 2.
            se = float(np.mean([p[1] for p in pairs]))
            band = max(COST_TIE, COST_TIE_SE * se)
            # Three digits: a difference just beyond the band must not print as inside it.
            (ties if abs(rc) < band else wins if rc > 0 else loses).append(
                f"cost ({name} {rc:+.3%} +- {se:.3%}, tie band +-{band:.3%})")
            t_o = [r["mean_time_to_target"] for r in rows]
            t_d = [d["mean_time_to_target"] for d in des]
            if None not in t_o + t_d:
                tr = float(np.mean(t_o) / np.mean(t_d))
                (ties if abs(tr - 1.0) < TIME_TIE else wins if tr > 1 else loses).append(
                    f"time to target ({name} {np.mean(t_o):.1f} s vs {np.mean(t_d):.1f} s)")
            ratio = (np.median([r["solve_us_median"] for r in rows])
                     / np.median([d["solve_us_median"] for d in des]))
            (ties if 1 / SPEED_TIE < ratio < SPEED_TIE else wins if ratio > 1 else loses
             ).append(f"step time ({name} x{ratio:.1f})")
            out.append(f"vs {name}, {tuning} tuning: the paper's rule wins on "
                       + (", ".join(wins) or "nothing") + "; loses on "
                       + (", ".join(loses) or "nothing") + "; ties on "
                       + (", ".join(ties) or "nothing") + ".")
    return out


def with_bench_times(data: dict, bench_path=None) -> dict:
    """``data`` with the step times ``nox -s bench`` measured (``bench.json``'s
    ``baselines``), if it has: the timings the figure and the report show."""
    bench_path = paths.BENCH if bench_path is None else bench_path
    bench = json.loads(bench_path.read_text()).get("baselines") if bench_path.exists() else None
    if not bench or any(f"{r['controller']}/{r['tuning']}" not in bench for r in data["rows"]):
        return data
    rows = []
    for r in data["rows"]:
        t = bench[f"{r['controller']}/{r['tuning']}"]
        rows.append({**r, "solve_us_median": t["median_us"], "solve_us_p90": t["p90_us"],
                     "solve_us_max": t["max_us"]})
    states = next(iter(bench.values()))["states"]
    return {**data, "rows": rows,
            "solve_times": f"nox -s bench: solve plus rounding on {states} closed-loop states "
                           "(20 designed-rule landings), one measurement per controller and "
                           "tuning, us"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study baselines``."""
    parser.add_argument("--trials", type=int, default=None)


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study baselines``: what the module docstring describes."""
    from softland.study.cache import cached
    from softland.study.design import design_for

    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    case = CaseStudy()
    # Through the cache with the notebook's arguments: computed once for both.
    design = design_for(case)
    data = (cached(baselines_json, design, case) if args.trials is None
            else baselines_json(design, case, args.trials))
    data = with_bench_times(data)
    timings.write(paths.BASELINES, data)
    for r in data["rows"]:
        print(f"{r['controller']:>9} {r['tuning']:>5} tv={r['time_varying']!s:5}: X "
              f"{r['violated_X']}/{r['trials']}, left C {r['left_C']}, cost "
              f"{r['cost_mean']:.4g}, t {r['mean_time_to_target']}, "
              f"{r['solve_us_median']:.0f} us, covered {r['covered_by_guarantee']}")
