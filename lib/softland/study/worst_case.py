"""The vehicle's worst case: the falsifier (:mod:`softland.falsify`) on both rounding rules.

For each rule (W*, W = I) and tuning, from the Monte Carlo's initial states, three
searches for a trajectory that leaves X, one per reading of "every trajectory":

- ``fixed``: one (m, b, k_a, k_e) per trial: the 16 corners of Sec. 4's box, then
  differential evolution inside the box where no corner left X;
- ``varying``: (m, b, k_a, k_e) redrawn every step among the box's corners, by the greedy
  adversary and a beam search;
- ``cover``: the cover's vertex systems (6) per step, the certificate's own reading.

A constant realization is one sequence of the time-varying reading, so a start with a
fixed witness counts for ``varying`` too (the JSON says which search found it). The
budgets (:data:`SEARCH`) are fixed here, before any result was looked at, and recorded in
``worst_case.json`` with the steps each search used.
"""

from __future__ import annotations

import itertools
import json
import logging
import time
from pathlib import Path

import numpy as np

from softland.falsify import Falsifier, PlantFamily, SearchResult
from softland.mpc import QuantizedMPC
from softland.rounding import RoundingRule
from softland.study import provenance, violations
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import controller, in_target, initial_states
from softland.study.design import Design
from softland.study.montecarlo import rule_weight
from softland.study.trials import RULES, TUNINGS, tunings
from softland.study.vehicle import discrete_model, nominal_model

#: The searches of each reading and their budgets: differential evolution's generations
#: after the first and population factor (4 parameters: 8 per generation, 32 trials), the
#: beam's width. With :data:`STARTS`, what one core does in about five minutes at the
#: baseline (a trial is ~100-600 MPC steps of ~0.3 ms, a soft fallback step ~10x more),
#: so that CI can recompute it; the bench searches longer.
SEARCH = {
    "fixed": {"maxiter": 3, "popsize": 2, "seed": 0},
    "varying": ({"width": 1, "depth": 0}, {"width": 4, "depth": 0}),
    "cover": ({"width": 1, "depth": 0}, {"width": 4, "depth": 0}),
}
READINGS = tuple(SEARCH)
#: The starts searched from: the first of the Monte Carlo's initial states (its seed).
STARTS = 40
#: How the share of the box that breaks W = I is estimated: at the first ``starts``
#: starts, the fraction of ``points`` scrambled Sobol points whose fixed plant leaves X.
SHARE = {"starts": 10, "points": 256, "seed": 0}
#: The atlas's budget per configuration (fixed before any atlas row was searched): the
#: first ``starts`` Monte Carlo starts; one plant per trial among the box's 16 corners
#: (no optimizer); per step the greedy adversary over the corners and over the cover.
#: These are the cheap searches of :data:`SEARCH` (at the baseline the fixed search's 48
#: trials per start took 12 times the steps of both per-step searches together), so that
#: the atlas can afford a search per row; the baseline's own verdict uses :data:`SEARCH`.
ATLAS = {"starts": 6, "search": {"fixed": {"optimize": False},
                                 "varying": ({"width": 1, "depth": 0},),
                                 "cover": ({"width": 1, "depth": 0},)}}
#: What an atlas row keeps of a :func:`summary` row (no per-start witnesses).
ATLAS_KEYS = ("controller", "tuning", "reading", "starts", "witness_X", "witness_C",
              "repeated", "earliest_exit_X_step", "worst_position_m",
              "worst_velocity_m_per_s", "min_margin_X", "min_margin_C", "steps", "seconds")


def box_family(case: CaseStudy) -> PlantFamily:
    """Sec. 4's parameter box (m, b, k_a, k_e) with the exact ZOH of (1)+(14)."""
    lo = [v[0] for v in case.intervals.values()]
    hi = [v[1] for v in case.intervals.values()]
    return PlantFamily.box(lo, hi, lambda p: discrete_model(case, *p))


def falsifiers(design: Design, case: CaseStudy, rule: str, tuning: str
               ) -> dict[str, Falsifier]:
    """The falsifier of each reading for one (rule, tuning): the Monte Carlo's closed loop
    (the nominal MPC, the rule, the policy of ``case.after_exit``), its step limit and its
    stop rule (the target set)."""
    mpc = QuantizedMPC(*nominal_model(case), case.X, design.U, design.C_xu,
                       tunings(case)[tuning])
    ctrl = controller(case, mpc, RoundingRule(design.Q, rule_weight(design, rule)))
    box, cover = box_family(case), PlantFamily.cover(design.systems)
    stop = lambda x: in_target(case, x)  # noqa: E731
    return {reading: Falsifier(ctrl, cover if reading == "cover" else box, case.X, design.C,
                               case.monte_carlo.max_steps, stop=stop) for reading in READINGS}


def search_start(f: dict[str, Falsifier], x0: np.ndarray, search: dict | None = None
                 ) -> dict[str, SearchResult]:
    """Every reading's search from one start (budgets ``search``, default :data:`SEARCH`);
    per reading the result whose witness goes furthest (an exit of X before one of C
    only), the steps of all its searches summed."""
    search = SEARCH if search is None else search
    out = {}
    fixed = f["fixed"].fixed(x0, **search["fixed"])
    fixed.methods = {"fixed": _found(fixed)}
    out["fixed"] = fixed
    for reading in ("varying", "cover"):
        own = {_label(opts): f[reading].varying(x0, **opts) for opts in search[reading]}
        # A constant sequence is a time-varying one: the fixed search's witness counts
        # (its steps are the fixed reading's, not counted again).
        results = {**own, "fixed": fixed} if reading == "varying" else own
        best = min(results.values(), key=_rank)
        out[reading] = SearchResult(best.start, reading, best.witness,
                                    sum(r.steps for r in own.values()),
                                    sum(r.trials for r in own.values()),
                                    min(r.min_margin_X for r in results.values()),
                                    min(r.min_margin_C for r in results.values()),
                                    best.found_at_step,
                                    {name: _found(r) for name, r in results.items()},
                                    best.parameters, best.path)
    return out


def _label(opts: dict) -> str:
    return "greedy" if opts == {"width": 1, "depth": 0} else \
        f"beam(width={opts['width']}, depth={opts['depth']})"


def _found(r: SearchResult) -> bool:
    """Whether a search found a witness that leaves X."""
    return r.witness is not None and r.witness.exit_X_step is not None


def _rank(r: SearchResult) -> tuple:
    w = r.witness
    if w is None:
        return (2, r.min_margin_C, r.min_margin_X)
    return (0 if w.exit_X_step is not None else 1, w.worst_margin_X, 0.0)


def run(design: Design, case: CaseStudy, trials: int | None = None,
        rules=RULES, shares: bool = True, search: dict | None = None) -> dict[str, object]:
    """The worst case of every (rule, tuning, reading) from the first ``trials`` Monte
    Carlo starts (default :data:`STARTS`) with the budgets ``search`` (default
    :data:`SEARCH`), as ``worst_case.json``."""
    trials = STARTS if trials is None else trials
    search = SEARCH if search is None else search
    x0s = initial_states(case, design.C, np.random.default_rng(case.monte_carlo.seed), trials)
    rows = []
    for rule in rules:
        for tuning in TUNINGS:
            t0 = time.perf_counter()
            f = falsifiers(design, case, rule, tuning)
            per_start = [search_start(f, x0, search) for x0 in x0s]
            seconds = time.perf_counter() - t0
            for reading in READINGS:
                results = [s[reading] for s in per_start]
                rows.append(summary(rule, tuning, reading, results, case, design, seconds))
    box_share = {}
    if shares and "naive" in rules:
        for tuning in TUNINGS:
            f = falsifiers(design, case, "naive", tuning)["fixed"]
            got = [f.share(x0, SHARE["points"], SHARE["seed"]) for x0 in x0s[:SHARE["starts"]]]
            box_share[tuning] = {"points": SHARE["points"], "share": [g[0] for g in got],
                                 "steps": sum(g[1] for g in got)}
    return {"seed": case.monte_carlo.seed, "starts": trials,
            "max_steps": case.monte_carlo.max_steps,
            "box": [list(v) for v in case.intervals.values()],
            "search": {k: v if isinstance(v, dict) else list(v) for k, v in search.items()},
            "share_settings": SHARE,
            "exit_tolerance": falsifiers(design, case, rules[0], TUNINGS[0])["fixed"].eps,
            "rows": rows, "shares": box_share}


def atlas_rows(design: Design, case: CaseStudy) -> list[dict[str, object]]:
    """The worst case of an atlas configuration: :func:`run` on :data:`ATLAS`'s budget,
    each row cut to :data:`ATLAS_KEYS`."""
    wc = run(design, case, ATLAS["starts"], shares=False, search=ATLAS["search"])
    return [{k: r[k] for k in ATLAS_KEYS} for r in wc["rows"]]


def _closest(r: SearchResult, reading: str) -> dict[str, object]:
    """The adversary's best trajectory from one start, witness or not: one parameter row
    (a fixed plant), or the candidates' indices per step (``systems`` for the cover,
    ``candidates`` into the box's corners)."""
    out: dict[str, object] = {"start": r.start.tolist()}
    if r.path is None:
        out["parameters"] = np.atleast_2d(r.parameters).tolist()
    else:
        out["systems" if reading == "cover" else "candidates"] = list(r.path)
    return {**out, "min_margin_X": r.min_margin_X, "min_margin_C": r.min_margin_C}


def summary(rule: str, tuning: str, reading: str, results: list[SearchResult],
            case: CaseStudy, design: Design, seconds: float) -> dict[str, object]:
    """One row of ``worst_case.json``: the counts (in all, and per search of the reading),
    the earliest exit, the distance outside X in m and m/s of the witnesses' first states
    outside X (:func:`softland.study.violations.components`), the steps simulated, the
    seconds of the (rule, tuning)'s three readings together, and per start the witness or
    None and the adversary's closest approach."""
    wit = [r.witness for r in results if r.witness is not None]
    out_X = [w for w in wit if w.exit_X_step is not None]
    states = np.vstack([w.trajectory.x for w in out_X]) if out_X else np.zeros((0, 3))
    position, velocity = violations.components(case.X, states) if out_X else (0.0, 0.0)
    return {
        "controller": rule, "tuning": tuning, "reading": reading, "starts": len(results),
        "witness_X": len(out_X), "witness_C": len(wit),
        "repeated": sum(w.repeated for w in wit),
        "earliest_exit_X_step": min((w.exit_X_step for w in out_X), default=None),
        "worst_position_m": violations.finite(position),
        "worst_velocity_m_per_s": violations.finite(velocity),
        "min_margin_X": min(r.min_margin_X for r in results),
        "min_margin_C": min(r.min_margin_C for r in results),
        "witness_X_by_search": {name: sum(r.methods.get(name, False) for r in results)
                                for name in results[0].methods},
        "steps": sum(r.steps for r in results), "seconds": seconds,
        "steps_to_first_witness": _to_first(results),
        "witnesses": [r.witness.to_json() if r.witness is not None else None
                      for r in results],
        "closest": [_closest(r, reading) for r in results],
    }


def _to_first(results: list[SearchResult]) -> int | None:
    """Steps simulated, over the starts in order, until the first witness that left X."""
    total = 0
    for r in results:
        w = r.witness
        if w is not None and w.exit_X_step is not None:
            return total + (r.found_at_step or r.steps)
        total += r.steps
    return None


log = logging.getLogger(__name__)

#: Imported for documentation or for the recording only: not inputs of the file.
NOT_CODE = ("softland.study.readings", "softland.study.recording")


def input_hash(design: Design, case: CaseStudy) -> str:
    """Hash of what ``worst_case.json`` depends on: the design's own input hash, the case's
    parameters (online ones too: tunings, starts, step limit), the budgets and the code."""
    return provenance.digest({"design": design.raw["input_hash"], "case": case.parameters(),
                              "search": SEARCH, "share": SHARE, "starts": STARTS,
                              "code": provenance.code_version([__name__], exclude=NOT_CODE)
                              })[:16]


def write(path: Path, design: Design, case: CaseStudy, force: bool = False) -> dict:
    """``worst_case.json`` at ``path``, recomputed unless its input hash is current."""
    path, key = Path(path), input_hash(design, case)
    if not force and path.exists():
        old = json.loads(path.read_text())
        if old.get("input_hash") == key:
            log.info("worst case cache hit: %s (hash %s)", path, key)
            return old
    t0 = time.perf_counter()
    data = {"input_hash": key, **run(design, case)}
    data["seconds"] = time.perf_counter() - t0
    path.write_text(json.dumps(data, indent=1) + "\n")
    log.info("wrote %s in %.0f s", path, data["seconds"])
    return data


def replay(design: Design, case: CaseStudy, wc: dict, reading: str = "varying"
           ) -> dict[tuple[str, str], list]:
    """(rule, tuning) -> the trials of ``worst_case.json`` re-simulated from their starts
    under the adversary's plants: the witness where one was found, else the search's
    closest approach to leaving C (what the worst-case Fig. 2 draws)."""
    out = {}
    for row in wc["rows"]:
        if row["reading"] != reading:
            continue
        f = falsifiers(design, case, row["controller"], row["tuning"])[reading]
        trajs = []
        for w, c in zip(row["witnesses"], row["closest"]):
            trajs.append(f.replay((w or c)["start"], realizations(f, w or c)))
        out[(row["controller"], row["tuning"])] = trajs
    return out


def realizations(f: Falsifier, entry: dict) -> np.ndarray:
    """The parameter rows of a witness or closest approach of ``worst_case.json``: its
    ``parameters``, or its candidates' (``candidates``, ``systems``) looked up."""
    for key in ("systems", "candidates"):
        if key in entry:
            return f.family.candidates[np.asarray(entry[key], dtype=int)]
    return np.asarray(entry["parameters"], dtype=float)


def shown_witness(wc: dict, worst: dict[tuple[str, str], list], reading: str = "varying"):
    """The witness the recording plots its plant for, by a rule fixed before any was
    seen: W = I, fast tuning, the per-step reading, the earliest exit of X (the first
    start on a tie); None without one. Its parameters per step scaled to the box."""
    from softland.study.recording import Witness

    row = next(r for r in wc["rows"] if (r["controller"], r["tuning"], r["reading"])
               == ("naive", "fast", reading))
    found = [(w["exit_X_step"], i) for i, w in enumerate(row["witnesses"])
             if w is not None and w["exit_X_step"] is not None]
    if not found:
        return None
    _, i = min(found)
    w, tr = row["witnesses"][i], worst[("naive", "fast")][i]
    lo, hi = np.array(wc["box"], dtype=float).T
    corners = np.array(list(itertools.product(*wc["box"])), dtype=float)
    P = corners[w["candidates"]] if "candidates" in w else np.asarray(w["parameters"], float)
    P = P[np.minimum(np.arange(tr.steps), len(P) - 1)]
    scaled = (P - lo) / np.where(hi > lo, hi - lo, 1.0)
    return Witness(f"(naive, fast, start {i}, exit at step {w['exit_X_step']})", tr,
                   {n: scaled[:, j] for j, n in enumerate(("m", "b", "k_a", "k_e"))})
