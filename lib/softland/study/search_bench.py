"""The worst-case search against what a user would use instead, on one budget of trials.

Where W = I leaves X is a search problem over the fixed reading's six numbers: the plant
(m, b, k_a, k_e) in Sec. 4's box and the start (y0 in the Monte Carlo's start positions,
s in [0, 1] placing v0 in C's velocity interval at y0, the filter at rest). Three ways to
search it, each for a budget of closed-loop trials (one trial: one start, one plant,
run until the target, the step limit or the first exit of X):

- ``uniform``: uniform sampling of the six numbers (the Monte Carlo's own reading, with
  the start drawn uniformly too);
- ``psy-taliro``: psy-taliro 3.2's DualAnnealing on a blackbox model and the RTAMT
  specification ``always (mX >= 0)`` (mX: the state's margin to X), as a new user would
  set it up;
- ``falsifier``: :class:`softland.falsify.Falsifier` from the Monte Carlo's starts in
  order, the box's 16 corners per start (its fixed reading without the optimizer).

Per method and seed: trials and steps to the first witness, witnesses per 1,000 trials
and per second. Then W*: the falsifier's fixed search with its optimizer over as many
starts as the budget allows, which must find no witness. ``nox -s bench`` runs it
(``python -m softland.study search-bench``) into ``figures/data/search_bench.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from softland.falsify import Falsifier
from softland.mpc import QuantizedMPC
from softland.rounding import RoundingRule
from softland.simulation import margin, simulate
from softland.study import paths
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import controller, in_target, initial_states, velocity_interval
from softland.study.design import Design, load_design
from softland.study.montecarlo import rule_weight
from softland.study.trials import tunings
from softland.study.vehicle import discrete_model, nominal_model
from softland.study.worst_case import box_family

#: The RTAMT specification psy-taliro falsifies: the margin to X is never negative.
SPEC = "always (mX >= 0)"


class Loop:
    """One rule's closed loop on the six numbers: a trial from (m, b, k_a, k_e, y0, s)."""

    def __init__(self, design: Design, case: CaseStudy, rule: str, tuning: str) -> None:
        mpc = QuantizedMPC(*nominal_model(case), case.X, design.U, design.C_xu,
                           tunings(case)[tuning])
        self.ctrl = controller(case, mpc, RoundingRule(design.Q, rule_weight(design, rule)))
        self.case, self.design = case, design
        self.eps = Falsifier(self.ctrl, box_family(case), case.X).eps
        lo = [v[0] for v in case.intervals.values()] + [case.monte_carlo.start_positions[0], 0.0]
        hi = [v[1] for v in case.intervals.values()] + [case.monte_carlo.start_positions[1], 1.0]
        self.lower, self.upper = np.array(lo), np.array(hi)
        self.trials = self.steps = 0

    def start(self, y0: float, s: float) -> np.ndarray | None:
        interval = velocity_interval(self.design.C, y0)
        if interval is None:
            return None
        return np.array([y0, interval[0] + s * (interval[1] - interval[0]), 0.0])

    def margins(self, p) -> np.ndarray:
        """The margins to X of the trial at the six numbers ``p`` (one state if the start
        slice of C is empty: its margin, no trial)."""
        x0 = self.start(p[4], p[5])
        if x0 is None:
            return np.array([np.inf])
        A, B = discrete_model(self.case, *p[:4])
        case, eps = self.case, self.eps
        tr = simulate(self.ctrl, x0, lambda k: (A, B), case.monte_carlo.max_steps, X=case.X,
                      stop=lambda x: in_target(case, x) or margin(case.X, x)[0] < -eps)
        self.trials += 1
        self.steps += tr.steps
        return tr.margin_X


def _first(costs: list[float], eps: float) -> int | None:
    hits = [i for i, c in enumerate(costs) if c < -eps]
    return hits[0] + 1 if hits else None


def _record(name: str, seed: int, costs: list[float], steps: int, seconds: float, eps: float
            ) -> dict[str, object]:
    hits = sum(c < -eps for c in costs)
    return {"method": name, "seed": seed, "trials": len(costs), "steps": steps,
            "seconds": seconds, "trials_to_first_witness": _first(costs, eps),
            "witnesses": int(hits), "witnesses_per_1000_trials": 1000.0 * hits / len(costs),
            "witnesses_per_second": hits / seconds}


def uniform(loop: Loop, budget: int, seed: int) -> dict[str, object]:
    """Uniform sampling of the six numbers, ``budget`` trials."""
    rng = np.random.default_rng(seed)
    t0, s0 = time.perf_counter(), loop.steps
    costs = [float(loop.margins(rng.uniform(loop.lower, loop.upper)).min())
             for _ in range(budget)]
    return _record("uniform", seed, costs, loop.steps - s0, time.perf_counter() - t0, loop.eps)


def taliro(loop: Loop, budget: int, seed: int) -> dict[str, object]:
    """psy-taliro's DualAnnealing on a blackbox model of the loop, ``budget`` evaluations."""
    from staliro import TestOptions, blackbox, models, staliro
    from staliro.optimizers import DualAnnealing
    from staliro.specifications import rtamt

    names = ("m", "b", "k_a", "k_e", "y0", "s")

    @blackbox(step_size=1.0)
    def model(inputs):
        mX = loop.margins([inputs.static[n] for n in names])
        if len(mX) < 2:  # RTAMT's discrete monitor needs two states
            mX = np.r_[mX, mX]
        return models.Trace(times=[float(k) for k in range(len(mX))],
                            states=[{"mX": float(v)} for v in mX])

    options = TestOptions(static_inputs={n: (lo, hi) for n, lo, hi in
                                         zip(names, loop.lower, loop.upper)},
                          iterations=budget, runs=1, seed=seed + 1)
    t0, s0 = time.perf_counter(), loop.steps
    (run,) = staliro(model, rtamt.parse_discrete(SPEC), DualAnnealing(), options)
    costs = [float(e.cost) for e in run.evaluations]
    return _record("psy-taliro", seed, costs, loop.steps - s0, time.perf_counter() - t0,
                   loop.eps)


def falsifier(loop: Loop, budget: int, seed: int) -> dict[str, object]:
    """The falsifier's corners from the Monte Carlo's starts (seeded by ``seed``), in
    order, until ``budget`` trials."""
    case, design = loop.case, loop.design
    f = Falsifier(loop.ctrl, box_family(case), case.X, design.C, case.monte_carlo.max_steps,
                  stop=lambda x: in_target(case, x))
    per_start = len(f.family.candidates)
    starts = initial_states(case, design.C, np.random.default_rng(seed),
                            -(-budget // per_start))
    t0, costs, steps = time.perf_counter(), [], 0
    for x0 in starts:
        for p in f.family.candidates:
            AB = f.family.model(p)
            tr = simulate(loop.ctrl, x0, lambda k, AB=AB: AB, case.monte_carlo.max_steps, X=case.X,
                          stop=f._ends)
            costs.append(float(tr.margin_X.min()))
            steps += tr.steps
    return _record("falsifier", seed, costs[:budget], steps, time.perf_counter() - t0,
                   loop.eps)


def designed_unfalsified(design: Design, case: CaseStudy, trials: int) -> dict[str, object]:
    """W*: the falsifier's fixed search (corners, then differential evolution) from the
    Monte Carlo's starts until ``trials`` trials; any witness is a failure."""
    out = {}
    for tuning in ("fast", "slow"):
        loop = Loop(design, case, "designed", tuning)
        f = Falsifier(loop.ctrl, box_family(case), case.X, design.C, case.monte_carlo.max_steps,
                      stop=lambda x: in_target(case, x))
        t0, done, found, starts = time.perf_counter(), 0, 0, 0
        rng = np.random.default_rng(case.monte_carlo.seed)
        while done < trials:
            (x0,) = initial_states(case, design.C, rng, 1)
            r = f.fixed(x0, maxiter=4, popsize=4, seed=starts)
            done, starts = done + r.trials, starts + 1
            found += r.witness is not None
        out[tuning] = {"trials": done, "starts": starts, "witnesses": found,
                       "seconds": time.perf_counter() - t0}
    return out


def run(design: Design, case: CaseStudy, budget: int, seeds: int,
        designed_trials: int) -> dict[str, object]:
    """Every method on W = I (fast tuning) for ``seeds`` seeds, then W*."""
    loop = Loop(design, case, "naive", "fast")
    rows = []
    for method in (uniform, taliro, falsifier):
        for seed in range(seeds):
            rows.append(method(loop, budget, seed))
            r = rows[-1]
            print(f"{r['method']:>10} seed {seed}: first witness at trial "
                  f"{r['trials_to_first_witness']}, {r['witnesses']} in {r['trials']} trials, "
                  f"{r['seconds']:.0f} s", flush=True)
    summary = {}
    for name in ("uniform", "psy-taliro", "falsifier"):
        mine = [r for r in rows if r["method"] == name]
        firsts = [r["trials_to_first_witness"] for r in mine]
        # A seed without a witness took more than the budget: censored at infinity, so the
        # median is None when more than half the seeds found none.
        median = float(np.median([np.inf if f is None else f for f in firsts]))
        summary[name] = {
            "median_trials_to_first_witness": median if np.isfinite(median) else None,
            "seeds_without_witness": firsts.count(None),
            "witnesses_per_1000_trials": float(np.mean([r["witnesses_per_1000_trials"]
                                                        for r in mine])),
            "witnesses_per_second": float(np.mean([r["witnesses_per_second"] for r in mine]))}
    return {"rule": "naive", "tuning": "fast", "budget_trials": budget, "seeds": seeds,
            "spec": SPEC, "rows": rows, "summary": summary,
            "designed": designed_unfalsified(design, case, designed_trials)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study search-bench``."""
    parser.add_argument("--budget", type=int, default=1000, help="trials per method and seed")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--designed-trials", type=int, default=10000,
                        help="W*'s trials per tuning (both tunings: twice this)")
    parser.add_argument("--out", type=Path, default=paths.DATA / "search_bench.json")


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study search-bench``: what the module docstring describes."""
    case = CaseStudy()
    data = run(load_design(paths.DESIGN), case, args.budget, args.seeds, args.designed_trials)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(json.dumps(data["summary"], indent=1), json.dumps(data["designed"], indent=1))
