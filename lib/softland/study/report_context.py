"""The facts the report's template states, computed from the data files; no words.

:func:`context` turns what :func:`softland.study.report.load` read from
``figures/data/`` into the values ``paper/report.template.md`` (a Jinja2 template) reads:
the data files themselves under short names, the claims' verdicts, and the facts a
sentence needs that no file holds as such (a median over starts, a count of witnesses at
a bound, whether a trial that never landed is a limit cycle). The template holds every
word; :data:`FILTERS` format numbers for it.
"""

from __future__ import annotations

import math

import numpy as np

from softland.study import claims
from softland.study.trials import TUNINGS

#: The plant parameters of Sec. 4's box, in the order of ``worst_case.json``'s ``box``.
PARAMETERS = ("m", "b", "k_a", "k_e")


def fmt(value, spec: str = "g") -> str:
    """``format(value, spec)``; an en dash for a missing value."""
    return "–" if value is None else format(value, spec)


def num(value) -> str:
    """Three significant digits, an en dash for a missing value."""
    return fmt(value, ".3g")


def cell(value) -> str:
    """A markdown table cell: a pipe in the text is escaped, not a separator."""
    return str(value).replace("|", "\\|")


#: The template's number formats: ``{{ x|fmt(".4f") }}``, ``{{ x|num }}``, ``{{ s|cell }}``.
FILTERS = {"fmt": fmt, "num": num, "cell": cell}


def _run(runs: list[dict], rule: str, tuning: str) -> dict:
    return next(r for r in runs if r["controller"] == rule and r["tuning"] == tuning)


def runs_by_key(runs: list[dict]) -> dict[str, dict]:
    """A run list as ``{"designed/fast": run, ...}`` for the template's lookups."""
    return {f"{r['controller']}/{r['tuning']}": r for r in runs}


def unlanded_facts(unlanded: list[dict] | None) -> list[dict]:
    """Each trial that never landed, with where it ended: ``inside`` the target's
    positions, ``swings`` (its velocity changes sign over the tail) and ``cycle`` (both:
    a limit cycle of the rounding around the target)."""
    out = []
    for u in unlanded or ():
        inside = u["outside_T_positions"] == 0.0
        swings = u["y_dot"][0] < 0.0 < u["y_dot"][1]
        out.append({**u, "inside": inside, "swings": swings, "cycle": inside and swings})
    return out


def worst_case_facts(wc: dict | None, mc: dict) -> dict | None:
    """The worst-case search's rows and what the report says of them: per parameter the
    bound most of W = I's fixed-plant witnesses sit at (``plants``: name, ``upper`` or
    ``lower``, how many of ``witnesses``), and per tuning the share of the box whose fixed
    plant drives W = I out of X over the first starts (median, largest, the violations a
    uniform draw per trial expects in the Monte Carlo's trials and those it saw)."""
    if wc is None:
        return None
    fixed = [r for r in wc["rows"] if r["controller"] == "naive" and r["reading"] == "fixed"]
    plants = [w["parameters"][0] for r in fixed for w in r["witnesses"]
              if w is not None and w["exit_X_step"] is not None]
    lo, hi = [iv[0] for iv in wc["box"]], [iv[1] for iv in wc["box"]]
    at = []
    for i, name in enumerate(PARAMETERS):
        up, down = (sum(p[i] == bound[i] for p in plants) for bound in (hi, lo))
        at.append({"name": name, "side": "upper" if up >= down else "lower",
                   "count": max(up, down)})
    shares = []
    for tuning, sh in (wc.get("shares") or {}).items():
        mc_row = _run(mc["runs"], "naive", tuning)
        shares.append({"tuning": tuning, "starts": len(sh["share"]), "points": sh["points"],
                       "median": float(np.median(sh["share"])), "largest": max(sh["share"]),
                       "expected": float(np.mean(sh["share"])) * mc_row["trials"],
                       "trials": mc_row["trials"], "seen": mc_row["violated_X"]})
    naive = {g: [r for r in wc["rows"] if r["controller"] == "naive" and r["reading"] == g]
             for g in claims.WORST_READINGS}
    found, starts = (sum(r[k] for r in naive["fixed"]) for k in ("witness_X", "starts"))
    return {**wc, "witnesses": len(plants), "plants": at if plants else [],
            "dominant": [p for p in at if 2 * p["count"] > len(plants)],
            "naive": naive, "naive_fixed_every": found == starts, "naive_fixed_some": found > 0,
            "designed_witnesses": sum(r["witness_C"] for r in wc["rows"]
                                      if r["controller"] == "designed"),
            "box_named": list(zip(PARAMETERS, wc["box"])), "share_rows": shares}


def baselines_facts(bl: dict | None) -> dict | None:
    """The baselines' rows with their paired relative cost and its standard error, the
    verdict rules' ties, and the verdicts (``softland.study.baselines.verdicts``)."""
    if not bl:
        return None
    from softland.study.baselines import COST_TIE, SPEED_TIE, TIME_TIE, relative_cost, verdicts

    rows = []
    for r in bl["rows"]:
        rc, se = relative_cost(bl, r["controller"], r["tuning"], r["time_varying"])
        rows.append({**r, "relative_cost": rc, "relative_cost_se": se,
                     "solve_us_max": r.get("solve_us_max", math.nan)})
    return {**bl, "rows": rows, "cost_tie": COST_TIE, "time_tie": TIME_TIE,
            "speed_tie": SPEED_TIE, "verdicts": verdicts(bl)}


def discussion_facts(d: dict, mc: dict, atlas: dict | None, bench: dict | None) -> dict:
    """What the discussion of the claims that do not reproduce rests on: the designed
    rule's trials that left C, the named atlas rows where the naive rule violated X
    (``named_violations``: id, tuning, count, trials) and whether W* kept X in all of
    them, the online step's corrected and total steps, and the step time against its
    targets (``speed``: None when both are met)."""
    both = (*mc["runs"], *mc["runs_time_varying"])
    named = [r for r in (atlas or {}).get("rows", [])
             if not str(r["id"]).startswith("sobol_") and r.get("runs")]
    violations = [{"id": r["id"], "tuning": t, "count": v["violated_X"], "trials": v["trials"]}
                  for r in named for t in TUNINGS
                  if (v := _run(r["runs"], "naive", t))["violated_X"]]
    speed = None
    if bench:
        be = bench["default_backend"]
        step, target = bench["mpc_step"][be]["median_us"], bench["targets"]["mpc_step_median_us"]
        rnd = (bench.get("mpc_step_random") or {}).get(be)
        t_rnd = bench["targets"].get("mpc_step_random_median_us")
        if step > target or (rnd and t_rnd and rnd["median_us"] > t_rnd):
            speed = {"backend": be, "step_us": step, "target_us": target,
                     "random_us": rnd["median_us"] if rnd and t_rnd else None,
                     "random_target_us": t_rnd, "cvxpy_ms": bench["cvxpy_baseline"]["median_us"]
                     / 1000, "floor": bench.get("machine_floor")}
    return {
        "designed_left_C": sum(r["left_C"] for r in both if r["controller"] == "designed"),
        "naive_violated_X": sum(r["violated_X"] for r in mc["runs"]
                                if r["controller"] == "naive"),
        "named": bool(named), "named_violations": violations,
        "named_designed_safe": all(_run(r["runs"], "designed", t)["violated_X"] == 0
                                   for r in named for t in TUNINGS),
        "atlas_trials": (atlas or {}).get("engine", {}).get("trials"),
        "corrected": sum(r["corrected_steps"] for r in both),
        "steps": sum(r["steps"] for r in both), "speed": speed}


def context(files: dict) -> dict:
    """Everything the template reads, from :func:`softland.study.report.load`'s files."""
    d, mc = files["design"], files["montecarlo"]
    found = claims.all_claims(d, mc) + claims.worst_case_claims(d, files.get("worst_case"))
    return {
        "d": d, "mc": mc, "claims": found, "case": files.get("case") or {},
        "runs": runs_by_key(mc["runs"]), "runs_tv": runs_by_key(mc["runs_time_varying"]),
        "discussion": discussion_facts(d, mc, files.get("atlas"), files.get("bench")),
        "tunings": TUNINGS,
        "readings": claims.WORST_READINGS,
        "unlanded": unlanded_facts(files.get("unlanded")),
        "wc": worst_case_facts(files.get("worst_case"), mc),
        "sb": files.get("search_bench"),
        "bl": baselines_facts(files.get("baselines")),
    }
