"""Benchmarks: ``python -m softland.study bench`` (``nox -s bench``) writes bench.json.

- ``offline``: each stage of the offline design, from scratch (no cache), and in
  ``inside_solvers`` how much of a second such design was spent inside Clarabel, Qhull
  and HiGHS (:func:`inside_solvers`, a profile): the part no change to softland's Python
  can remove;
- ``mpc_step``: one online step (QP (11) and rounding (7)) per backend, timed in closed
  loop: on the states of 20 landings (designed rule, slow tuning) from initial states
  spread uniformly over C, replayed in order by a fresh controller (so it sees the
  sequence, and keeps the warm starts, it would see in the loop); median and 90th
  percentile over three passes;
- ``mpc_step_random``: the same on states drawn uniformly from C, in random order (no
  useful warm start);
- ``cvxpy_baseline`` / ``cvxpy_baseline_random``: the same QP re-solved through cvxpy with
  x0 as a Parameter (Clarabel) on the first 200 of the same states, in the same run;
  ``speedup``: the baseline's median over the default backend's;
- ``machine_floor``: the cost of one small ``np.dot`` and one tiny ``daqp.solve`` in the
  same run (:func:`machine_floor`), to read the step times against;
- ``montecarlo``: the 4 x 100 trials of the Monte Carlo;
- ``reference`` (with ``--reference REF``): the offline design of this checkout and of
  the git revision REF side by side, each in a fresh process, interleaved A B A B
  (:func:`time_against`): per-stage medians of both and the median of the per-pair
  ratios, the one speed comparison that stands on a machine whose speed drifts;
- ``baselines``: one step (solve plus rounding) of each controller of
  :mod:`softland.study.baselines` per tuning on the same closed-loop states: median, 90th
  percentile and worst; written also into ``baselines.json``'s ``solve_us_*`` fields.

Timings are measurements, not tests; targets are printed beside them.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import json
import os
import platform
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cvxpy as cp
import numpy as np

from softland import __version__
from softland.mpc import QuantizedMPC
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule
from softland.study import paths
from softland.study.case_study import CaseStudy
from softland.study.cli import UsageError
from softland.study.closed_loop import controller, simulate_vehicle
from softland.study.design import compute_design
from softland.study.montecarlo import run
from softland.study.trials import tunings
from softland.study.vehicle import nominal_model

#: The issues' targets: the offline design <= 10 s (issue 11: the atlas costs it per
#: configuration), one step <= 50 us in closed loop and <= 150 us in random order (issue 10).
TARGETS = {"offline_total_s": 10.0, "mpc_step_median_us": 50.0,
           "mpc_step_random_median_us": 150.0, "montecarlo_s": 60.0}
BACKENDS = ("daqp", "osqp")
BASELINE_STATES = 200  # cvxpy takes ~11 ms a solve


def _percentiles(seconds: list[float]) -> dict[str, float]:
    us = 1e6 * np.asarray(seconds)
    return {"median_us": float(np.median(us)), "p90_us": float(np.percentile(us, 90))}


def uniform_in(C: Polytope, rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` states uniform in the bounded polytope C (rejection from its bounding box)."""
    lo, hi = C.vertices.min(0), C.vertices.max(0)
    out: list[np.ndarray] = []
    while sum(len(o) for o in out) < count:
        P = rng.uniform(lo, hi, (4 * count, len(lo)))
        out.append(P[C.contains(P)])
    return np.vstack(out)[:count]


def closed_loop_states(mpc: QuantizedMPC, design, case: CaseStudy, count: int = 20,
                       seed: int = 0) -> np.ndarray:
    """The states of ``count`` landings (designed rule) from states spread over C, in order."""
    rng = np.random.default_rng(seed)
    rule = RoundingRule(design.Q, design.W_star)
    ctrl = controller(case, mpc, rule)
    return np.vstack([simulate_vehicle(ctrl, case, case.X, design.C, x0,
                                       np.random.default_rng([seed, i]), case.monte_carlo.max_steps,
                                       warm_start=True).x[:-1]
                      for i, x0 in enumerate(uniform_in(design.C, rng, count))])


def time_step(make, rule: RoundingRule, states: np.ndarray, repeats: int = 3) -> list[float]:
    """Wall time of mpc.step + rounding at each state, in order, for a fresh ``make()``
    controller per pass (after one warm-up pass on another controller)."""
    warm = make()
    for x in states[:50]:
        rule(warm.step(x).u0)
    out = []
    for _ in range(repeats):
        mpc = make()
        for x in states:
            t0 = time.perf_counter()
            rule(mpc.step(x).u0)
            out.append(time.perf_counter() - t0)
    return out


def cvxpy_baseline(mpc: QuantizedMPC, states: np.ndarray) -> list[float]:
    """The same condensed QP through cvxpy (x0 a Parameter, Clarabel), for comparison."""
    x0 = cp.Parameter(mpc.n)
    z = cp.Variable(len(mpc.H))
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(mpc.H)) + (mpc.F @ x0) @ z),
                      [mpc.G @ z <= mpc.g + mpc.S @ x0])
    out = []
    for x in states[:BASELINE_STATES]:
        x0.value = x
        t0 = time.perf_counter()
        prob.solve(solver=cp.CLARABEL)
        out.append(time.perf_counter() - t0)
    return out


def time_baselines(design, case: CaseStudy, states: np.ndarray | None = None,
                   passes: int = 3) -> dict[str, dict[str, float]]:
    """Step plus rounding of every (controller, tuning) of the baselines on closed-loop states.

    The controllers take turns: each pass times every controller once (a fresh MPC, its
    working set empty; the MIQP, which keeps no state, in the first pass only), so that
    a drift of the machine's speed over the minutes of a run, measured at up to 2x on this
    VM, falls on all of them alike and the ratios the verdicts read stay comparable.
    """
    from softland.study.baselines import controllers

    ctrls = controllers(design, case)
    A, B = nominal_model(case)
    tuned = tunings(case)
    if states is None:
        states = closed_loop_states(ctrls[("designed", "slow")][0], design, case)
    seconds: dict[str, list[float]] = {f"{n}/{t}": [] for n, t in ctrls}
    for k in range(passes):
        for (name, tname), (ctrl, rule, _) in ctrls.items():
            if name == "miqp" and k:
                continue
            make = (lambda c=ctrl: c) if name == "miqp" else (
                lambda t=tuned[tname]: QuantizedMPC(A, B, case.X, design.U, design.C_xu, t))
            seconds[f"{name}/{tname}"] += time_step(make, rule, states, 1)
    return {key: {**_percentiles(s), "max_us": float(1e6 * max(s)), "states": len(states)}
            for key, s in seconds.items()}


def write_baseline_times(bench_path: Path = paths.BENCH, path: Path = paths.BASELINES) -> None:
    """Put the bench's step times (``bench.json``'s ``baselines``) into baselines.json's rows
    (if that file exists): :func:`softland.study.baselines.with_bench_times`."""
    from softland.study.baselines import with_bench_times

    if path.exists():
        data = with_bench_times(json.loads(path.read_text()), bench_path)
        path.write_text(json.dumps(data, indent=1) + "\n")


def machine_floor(number: int = 20000) -> dict[str, float]:
    """This machine's speed at the time of the run: one ``np.dot`` of a 20 x 20 matrix and a
    vector, and one ``daqp.solve`` of a 2-variable QP (best of 5 batches, microseconds).
    The online step costs a few dozen such calls, and on this VM both were seen to drift
    by 2-3x between runs minutes apart, so the step times are to be read against them."""
    import timeit

    import daqp

    M, v = np.eye(20), np.ones(20)
    H, f, A, b = np.eye(2), np.zeros(2), np.eye(2), np.ones(2)
    lo, sense = -np.ones(2), np.zeros(2, dtype=np.intc)

    def best(call, n: int) -> float:
        return 1e6 * min(timeit.repeat(call, number=n, repeat=5)) / n

    return {"numpy_dot_us": best(lambda: np.dot(M, v), number),
            "daqp_solve_us": best(lambda: daqp.solve(H, f, A, b, lo, sense), number // 10)}


def _solver_of(name: str) -> str | None:
    """The solver a profiled builtin belongs to (cProfile names a builtin by its method and
    type or module): Clarabel's ``DefaultSolver.solve``, HiGHS's ``_core`` functions
    (highspy's own and scipy's ``linprog``'s copy); None for anything else."""
    if "DefaultSolver" in name and "solve" in name:
        return "clarabel"
    if "highspy._core." in name:
        return "highs"
    return None


@contextlib.contextmanager
def inside_solvers():
    """Time spent inside the offline design's solvers while the block runs, by solver.

    Yields a dict filled on exit: ``clarabel_s`` (``clarabel_solves``) and ``highs_s``
    (``highs_calls``: its ``run`` calls) from a cProfile of the block, the time of the
    solvers' compiled entry points that cvxpy, highspy and scipy call (:func:`_solver_of`;
    no library is patched); ``qhull_s`` (``qhull_calls``) times every Qhull halfspace
    intersection and hull softland.polyhedra builds, by wrapping those two names of
    softland.polyhedra for the block: scipy builds them as Cython classes, whose
    construction is no profiler event (the profiler puts that time in the caller). These
    are the costs no change to softland's own Python can remove: the offline design's floor
    for the algorithms and tolerances as they are. The profiler slows softland's own
    Python, not the solvers: time the stages in a run of their own. Clarabel's solver
    object is built (its setup, ~8 % of its time on a small SDP) in a constructor, which is
    no profiler event either: that part counts as cvxpy's, so ``clarabel_s`` is a lower
    bound.
    """
    from softland import polyhedra

    acc = {"clarabel_s": 0.0, "clarabel_solves": 0, "qhull_s": 0.0, "qhull_calls": 0,
           "highs_s": 0.0, "highs_calls": 0}

    def timed(fn):
        def call(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                acc["qhull_s"] += time.perf_counter() - t
                acc["qhull_calls"] += 1
        return call

    names = ("HalfspaceIntersection", "ConvexHull")
    saved = {name: getattr(polyhedra, name) for name in names}
    profile = cProfile.Profile()
    profile.enable()  # first: where another profiler is active, it raises before any patch
    try:
        for name in names:
            setattr(polyhedra, name, timed(saved[name]))
        yield acc
    finally:
        profile.disable()
        for name in names:
            setattr(polyhedra, name, saved[name])
        for (_, _, fn), (_, calls, own_s, _, _) in pstats.Stats(profile).stats.items():
            solver = _solver_of(fn)
            if solver is not None:
                acc[f"{solver}_s"] += own_s
                if solver == "clarabel":
                    acc["clarabel_solves"] += calls
                elif fn.endswith("_core.run>"):
                    acc["highs_calls"] += calls
        acc["solvers_s"] = acc["clarabel_s"] + acc["qhull_s"] + acc["highs_s"]


def time_steps(design, case: CaseStudy) -> dict[str, object]:
    """The step timings of bench.json: both backends, closed loop and random order, cvxpy."""
    A, B = nominal_model(case)
    rule = RoundingRule(design.Q, design.W_star)
    tuning = tunings(case)["slow"]

    def make(backend: str = "daqp"):
        return lambda: QuantizedMPC(A, B, case.X, design.U, design.C_xu, tuning,
                                    backend=backend)

    loop = closed_loop_states(make()(), design, case)
    shuffled = uniform_in(design.C, np.random.default_rng(1), 2000)
    out: dict[str, object] = {"machine_floor": machine_floor(), "mpc_step": {},
                              "mpc_step_random": {}}
    for backend in BACKENDS:
        # OSQP needs thousands of iterations on these QPs (~0.1 s a step): fewer states.
        thin = 1 if backend == "daqp" else max(1, len(loop) // 100)
        repeats = 3 if backend == "daqp" else 1
        for key, states in (("mpc_step", loop), ("mpc_step_random", shuffled)):
            sample = states[::thin] if key == "mpc_step" else states[: len(states) // thin]
            out[key][backend] = {**_percentiles(time_step(make(backend), rule, sample, repeats)),
                                 "states": len(sample), "repeats": repeats}
    default = min(out["mpc_step"], key=lambda k: out["mpc_step"][k]["median_us"])
    mpc = make(default)()
    out["cvxpy_baseline"] = {**_percentiles(cvxpy_baseline(mpc, loop)),
                             "states": min(len(loop), BASELINE_STATES)}
    out["cvxpy_baseline_random"] = {**_percentiles(cvxpy_baseline(mpc, shuffled)),
                                    "states": min(len(shuffled), BASELINE_STATES)}
    out["speedup"] = {
        "closed_loop": out["cvxpy_baseline"]["median_us"] / out["mpc_step"][default]["median_us"],
        "random_order": (out["cvxpy_baseline_random"]["median_us"]
                         / out["mpc_step_random"][default]["median_us"])}
    out["default_backend"] = default
    return out


def slowest_atlas_rows(rows, count: int = 5) -> list[dict]:
    """The ``count`` designed atlas rows whose offline design took longest (their stored
    ``design_s``), of the current code version if any row is (else of any version):
    the configurations the bench times again, alone on the machine."""
    from softland.study.atlas import version

    designed = [r for r in rows if r.get("design") == "ok" and r.get("design_s")]
    current = [r for r in designed if r.get("version") == version()]
    pool = current or designed
    return sorted(pool, key=lambda r: (-r["design_s"], r["id"]))[:count]


def time_slowest_designs(count: int = 5, rows_dir: Path = paths.ATLAS_ROWS) -> list[dict]:
    """The offline design of the slowest atlas configurations (:func:`slowest_atlas_rows`),
    timed again here, one at a time, beside what the atlas's worker recorded."""
    from softland.study.atlas import configure

    rows = [json.loads(p.read_text()) for p in sorted(Path(rows_dir).glob("*.json"))]
    out = []
    for row in slowest_atlas_rows(rows, count):
        t0 = time.perf_counter()
        design = compute_design(configure(row["values"]))
        a2 = design.raw["algorithm2"]
        out.append({"id": row["id"], "dt": row["values"]["dt"], "version": row["version"],
                    "atlas_design_s": row["design_s"], "design_s": time.perf_counter() - t0,
                    "algorithm2_iterations": a2["iterations"], "coarse": a2.get("coarse"),
                    "facets": a2["facets"]})
        print(f"slowest atlas design {row['id']} (dt = {row['values']['dt']:.3f} s): "
              f"{out[-1]['design_s']:.1f} s here, {row['design_s']:.1f} s in the atlas")
    return out


#: One offline design from scratch in a fresh process; prints its stage times as JSON.
_DESIGN_ONCE = (
    "import json, time\n"
    "from softland.study.design import compute_design\n"
    "t = time.perf_counter(); d = compute_design(); wall = time.perf_counter() - t\n"
    "s = {k: v for k, v in d.raw['seconds'].items() if isinstance(v, float)}\n"
    "print(json.dumps({**s, 'wall_s': wall, 'alpha': d.raw['alpha'],\n"
    "                  'k': d.raw['algorithm1_chosen_k']}))\n")


def _design_once(lib: Path) -> dict[str, float]:
    """:data:`_DESIGN_ONCE` with ``lib`` first on the path (single-threaded BLAS)."""
    env = {**os.environ, "PYTHONPATH": str(lib), "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _DESIGN_ONCE], env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def time_against(reference: str, pairs: int = 3, root: Path = paths.ROOT) -> dict:
    """The offline design of this checkout (A) against git revision ``reference`` (B).

    B is checked out in a temporary ``git worktree`` (removed after); A and B each run
    :data:`_DESIGN_ONCE` in a fresh process, in turn, ``pairs`` times (A B A B ...), so
    that both see the same machine. Returns the per-stage medians of both, each pair's
    ratio B/A of the total (a speed-up above 1), their median, and whether alpha* and
    Algorithm 1's k agree in every run.
    """
    if pairs < 1:
        raise ValueError(f"pairs must be at least 1, got {pairs}")
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--verify",
                             f"{reference}^{{commit}}"], capture_output=True, text=True)
    if commit.returncode != 0:
        raise ValueError(f"reference {reference!r} is not a git revision of {root}")
    runs: dict[str, list[dict]] = {"new": [], "reference": []}
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "reference"
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", str(tree),
                        commit.stdout.strip()], check=True, capture_output=True)
        try:
            for i in range(pairs):
                runs["new"].append(_design_once(root / "lib"))
                runs["reference"].append(_design_once(tree / "lib"))
                print(f"reference pair {i + 1}/{pairs}: {runs['new'][-1]['total_s']:.1f} s "
                      f"here, {runs['reference'][-1]['total_s']:.1f} s at {reference}")
        finally:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force",
                            str(tree)], check=False, capture_output=True)
    stages = [k for k in runs["new"][0] if k.endswith("_s") and k in runs["reference"][0]]
    ratios = [b["total_s"] / a["total_s"] for a, b in zip(runs["new"], runs["reference"])]
    same = {(r["alpha"], r["k"]) for r in runs["new"] + runs["reference"]}
    return {"reference": reference, "commit": commit.stdout.strip(), "pairs": pairs,
            "new": {k: float(np.median([r[k] for r in runs["new"]])) for k in stages},
            "at_reference": {k: float(np.median([r[k] for r in runs["reference"]]))
                             for k in stages},
            "speedup_per_pair": ratios, "speedup": float(np.median(ratios)),
            "alpha_and_k_agree": len(same) == 1}


def _print_reference(ref: dict) -> None:
    print(f"{'stage (median of ' + str(ref['pairs']) + ' runs) [s]':<36}{'here':>10}"
          f"{ref['reference'][:12]:>14}")
    for k, v in ref["new"].items():
        print(f"{'  ' + k:<36}{v:>10.2f}{ref['at_reference'][k]:>14.2f}")
    print(f"speed-up over {ref['reference']} (median of per-pair ratios): "
          f"{ref['speedup']:.2f}x; alpha* and k agree: {ref['alpha_and_k_agree']}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study bench``."""
    parser.add_argument("--out", type=Path, default=paths.BENCH)
    parser.add_argument("--slowest", type=int, default=5,
                        help="time the offline design of this many slowest atlas "
                             "configurations again (0: none)")
    parser.add_argument("--reference", metavar="REF",
                        help="also time the offline design against git revision REF, "
                             "interleaved in fresh processes (e.g. a tag or a commit)")
    parser.add_argument("--pairs", type=int, default=3,
                        help="A B pairs of the --reference timing")
    parser.add_argument("--reference-only", action="store_true",
                        help="only the --reference timing, merged into bench.json")
    parser.add_argument("--baselines-only", action="store_true",
                        help="only the baselines' step times (into bench.json and "
                             "baselines.json), on the committed design")


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study bench``: what the module docstring describes."""
    case = CaseStudy()
    if args.reference_only:
        if not args.reference:
            raise UsageError("--reference-only needs --reference REF")
        bench = json.loads(args.out.read_text()) if args.out.exists() else {}
        ref = time_against(args.reference, args.pairs)
        args.out.write_text(json.dumps({**bench, "reference": ref}, indent=1) + "\n")
        _print_reference(ref)
        return
    if args.baselines_only:
        from softland.study.design import load_design

        times = time_baselines(load_design(), case)
        bench = json.loads(args.out.read_text()) if args.out.exists() else {}
        args.out.write_text(json.dumps({**bench, "baselines": times}, indent=1) + "\n")
        write_baseline_times(args.out)
        for k, v in times.items():
            print(f"baseline {k}: median/p90/max {v['median_us']:.0f}/{v['p90_us']:.0f}/"
                  f"{v['max_us']:.0f} us")
        return
    t0 = time.perf_counter()
    design = compute_design(case)
    wall = time.perf_counter() - t0
    # A second design under the profiler (which would slow the stages timed above).
    with inside_solvers() as floor_offline:
        compute_design(case)
    s = design.seconds
    steps = time_steps(design, case)
    default = steps["default_backend"]
    t1 = time.perf_counter()
    runs = run(design, case, backend=default)
    mc_s = time.perf_counter() - t1
    baseline_times = time_baselines(design, case)
    out = {
        "softland_version": __version__, "machine": platform.platform(),
        "python": platform.python_version(), "targets": TARGETS, **steps,
        "offline": {"algorithm1_s": s["algorithm1_s"], "algorithm2_s": s["algorithm2_s"],
                    "certificate_s": s["certificate_s"],
                    "admissible_set_s": s["admissible_set_s"], "total_s": s["total_s"],
                    "wall_s": wall, "inside_solvers": floor_offline},
        "montecarlo": {"trials": sum(len(v) for v in runs.values()),
                       "steps": sum(t.steps for v in runs.values() for t in v),
                       "seconds": mc_s},
        "baselines": baseline_times,
        "slowest_atlas_designs": time_slowest_designs(args.slowest) if args.slowest else [],
    }
    if args.reference:
        out["reference"] = time_against(args.reference, args.pairs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    write_baseline_times(args.out)
    print(f"{'measure':<44}{'value':>14}{'target':>10}")
    print(f"{'offline total [s]':<44}{s['total_s']:>14.1f}{TARGETS['offline_total_s']:>10.0f}")
    for k in ("algorithm1_s", "algorithm2_s", "certificate_s", "admissible_set_s"):
        print(f"{'  ' + k:<44}{s[k]:>14.2f}")
    f = floor_offline
    print(f"{'  of which inside the solvers [s]':<44}{f['solvers_s']:>14.2f}")
    for k, n in (("clarabel", "solves"), ("qhull", "calls"), ("highs", "calls")):
        print(f"{'    ' + k + ' (' + str(f[k + '_' + n]) + ' ' + n + ')':<44}{f[k + '_s']:>14.2f}")
    for key, label, target in (("mpc_step", "closed loop", "mpc_step_median_us"),
                               ("mpc_step_random", "random order", "mpc_step_random_median_us")):
        for backend, v in steps[key].items():
            print(f"{'MPC step ' + backend + ', ' + label + ', median/p90 [us]':<44}"
                  f"{v['median_us']:>7.0f}/{v['p90_us']:<6.0f}"
                  f"{TARGETS[target] if backend == default else '':>10}")
    for key, label in (("cvxpy_baseline", "closed loop"), ("cvxpy_baseline_random", "random")):
        b = steps[key]
        print(f"{'cvxpy baseline, ' + label + ', median/p90 [us]':<44}"
              f"{b['median_us']:>7.0f}/{b['p90_us']:<6.0f}")
    print(f"{'speedup over cvxpy (closed loop / random)':<44}"
          f"{steps['speedup']['closed_loop']:>7.0f}/{steps['speedup']['random_order']:<6.0f}")
    print(f"{'Monte Carlo 4 x 100 trials [s]':<44}{mc_s:>14.1f}{TARGETS['montecarlo_s']:>10.0f}")
    for k, v in baseline_times.items():
        print(f"{'baseline ' + k + ', median/p90/max [us]':<44}"
              f"{v['median_us']:>7.0f}/{v['p90_us']:.0f}/{v['max_us']:.0f}")
    floor = steps["machine_floor"]
    print(f"machine floor: np.dot (20 x 20) {floor['numpy_dot_us']:.2f} us, daqp.solve (2 x 2) "
          f"{floor['daqp_solve_us']:.1f} us")
    print(f"default backend: {default}")
    if args.reference:
        _print_reference(out["reference"])
