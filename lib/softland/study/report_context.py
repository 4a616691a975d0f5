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
import re
from pathlib import Path

import numpy as np

from softland.study import claims, paths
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


def finite(value) -> bool:
    """Whether a number is finite (a NaN correlation of too few points is not)."""
    return value is not None and math.isfinite(value)


#: The template's number formats: ``{{ x|fmt(".4f") }}``, ``{{ x|num }}``, ``{{ s|cell }}``,
#: ``{% if r|finite %}``.
FILTERS = {"fmt": fmt, "num": num, "cell": cell, "finite": finite}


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
    naive_mc = [r for r in mc["runs"] if r["controller"] == "naive"]
    return {**wc, "witnesses": len(plants), "plants": at if plants else [],
            "mc_violations": sum(r["violated_X"] for r in naive_mc),
            "mc_trials": sum(r["trials"] for r in naive_mc),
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
    from softland.study.baselines import (
        COST_TIE,
        COST_TIE_SE,
        SPEED_TIE,
        TIME_TIE,
        relative_cost,
        verdicts,
    )

    rows = []
    for r in bl["rows"]:
        rc, se = relative_cost(bl, r["controller"], r["tuning"], r["time_varying"])
        rows.append({**r, "relative_cost": rc, "relative_cost_se": se,
                     "solve_us_max": r.get("solve_us_max", math.nan)})
    return {**bl, "rows": rows, "cost_tie": COST_TIE, "cost_tie_se": COST_TIE_SE,
            "time_tie": TIME_TIE,
            "speed_tie": SPEED_TIE, "verdicts": verdicts(bl)}


def discussion_facts(d: dict, mc: dict, atlas: dict | None, bench: dict | None) -> dict:
    """What the discussion of the claims that do not reproduce rests on: the designed
    rule's trials that left C, the named atlas rows where the naive rule violated X
    (``named_violations``: id, tuning, count, trials) and whether W* kept X in all of
    them, the online step's corrected and total steps, and the step time against its
    targets (``speed``: None when both are met)."""
    both = (*mc["runs"], *mc["runs_time_varying"])
    from softland.study.atlas.space import is_sobol

    named = [r for r in (atlas or {}).get("rows", []) if not is_sobol(r) and r.get("runs")]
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
        "peer_version": peer_version() if files.get("search_bench") else None,
        "bl": baselines_facts(files.get("baselines")),
        "bench": files.get("bench"), "sessions": files.get("sessions"),
        "atlas": atlas_facts(files.get("atlas"), files.get("atlas_progress"),
                             files.get("paper_like_case"), files.get("cases")),
    }


def peer_version(lock: Path | None = None) -> str:
    """The psy-taliro version ``nox -s bench`` installs: its pin in requirements/bench.lock
    (the committed search_bench.json is that session's, so a lock bumped without a rerun
    of the bench would misname it; search_bench.json does not record it)."""
    lock = paths.ROOT / "requirements" / "bench.lock" if lock is None else lock
    pins = re.findall(r"^psy-taliro==(\S+)$", lock.read_text(), re.M)
    if len(pins) != 1:
        raise ValueError(f"lock {lock}: expected one psy-taliro pin, found {pins}")
    return pins[0]


# -- the claim atlas ---------------------------------------------------------------------
#: A claim reproduced in at most this many atlas configurations is listed row by row.
RARE = 10
#: The claims a rare-claim table is drawn for.
RARE_CLAIMS = ("naive_violates_X", "sign_flips_often")
#: The claims the summary's atlas sentence counts (the paper's, and W* in C).
SUMMARY_CLAIMS = ("weight_exists", "invariant_set_certified", "designed_keeps_X",
                  "designed_stays_in_C", "naive_violates_X", "sign_flips_often")


def naive_outside(row: dict) -> dict | None:
    """W = I's trials outside X in a row's runs (both tunings):
    :func:`softland.study.atlas.contrast.naive_outside_X` with the edge crossings apart
    from the runaways (None if the row has no naive runs); a row of a version that did not
    record the distances has its largest row violation (``worst``, m and m/s mixed)."""
    from softland.study.atlas.contrast import naive_outside_X

    if not any(x["controller"] == "naive" for x in row["runs"]):
        return None
    d = naive_outside_X(row)
    worst = max(x["max_violation"] for x in row["runs"] if x["controller"] == "naive")
    return {**d, "edge": d["violated_X"] - d["ran_away"], "worst": worst}


def _not_decided(row: dict) -> str:
    """Why a named row does not decide a claim: ``design`` (no design), ``start`` (no
    start state in C) or ``simulated`` (not simulated)."""
    if row.get("design") != "ok":
        return "design"
    return "start" if "does not reach the start" in str(row.get("reason")) else "simulated"


def _is_drawn(entry: dict, drawn: dict | None) -> bool:
    """Whether the pipeline's case files are of this pick (its row and its values: an id
    of another run's Sobol design names other values)."""
    from softland.study.atlas.space import same_configuration

    case = (drawn or {}).get("case") or {}
    return same_configuration(entry, {"id": case.get("atlas_id"), "values": case.get("values")})


def atlas_facts(atlas: dict | None, progress: list[int] | None,
                paper_like_case: dict | None, drawn: dict | None) -> dict:
    """Everything the atlas sections state, from ``atlas.json`` and the drawn cases."""
    if not atlas:
        done, total = progress or (0, 0)
        return {"present": False, "done": done, "total": total}
    from softland.study import cases
    from softland.study.atlas import is_baseline, is_sobol, named_rows, version
    from softland.study.atlas.space import differences, same_configuration

    rows = atlas["rows"]
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]
    points = sum(map(is_sobol, rows))
    v = atlas.get("versions")
    current = version()  # the code's version now, not the one atlas.json was written at
    versions = None if not v else {
        "rows": list(v["rows"].items()), "current": current,
        "older": len(rows) - v["rows"].get(current, 0)}
    run = atlas["engine"] if atlas["engine"].get("computed", 1) else \
        atlas["engine"].get("last_computing_run")
    plan = atlas.get("scale_out")
    scale = None
    if plan:
        longest = max(rows, key=lambda r: r.get("seconds") or 0.0)
        floor = (longest.get("seconds") or 0.0) / 3600.0
        scale = {"plan": plan, "longest": longest["id"], "floor_h": floor,
                 "dt": float(longest["values"].get("dt", math.nan)),
                 "at_floor": next((p["workers"] for p in plan
                                   if p["hours"] <= floor * (1 + 1e-9)), None)}
    why = {row_id: text for row_id, _, text in named_rows()}
    named = [{"id": r["id"], "why": why.get(r["id"], ""),
              "cells": [r["decided"].get(c) or _not_decided(r) for c in atlas["holds"]]}
             for r in rows if not is_sobol(r)]
    pl = atlas["paper_like"]
    why_not = None if pl.get("values") is None else cases.not_drawn(pl)
    pl_row = next((r for r in rows if r["id"] == pl.get("id")), None)
    pl_drawn = (why_not is None and paper_like_case is not None
                and _is_drawn(pl, paper_like_case))
    pl_case = None
    if pl_drawn:
        tv = paper_like_case["case"].get("time_varying")
        mc = paper_like_case.get("montecarlo")
        pl_case = {"time_varying": tv, "fig3_trial": paper_like_case["case"].get("fig3_trial"),
                   "runs": (mc or {}).get("runs_time_varying" if tv else "runs")}
    factors = [d["name"] for d in atlas.get("dimensions", []) if d.get("scale") == "factor"]
    rare = []
    for c in RARE_CLAIMS:
        held = [r for r in ok if is_sobol(r) and r["claims"].get(c) == claims.REPRODUCED]
        if 0 < len(held) <= RARE:
            shared = [(f, held[0]["values"].get(f)) for f in factors
                      if len({str(r["values"].get(f)) for r in held}) == 1]
            rare.append({"claim": c, "rows": [
                {"id": r["id"], "factors": [r["values"].get(f) for f in factors],
                 "naive": naive_outside(r),
                 "flips": [x["sign_flip_fraction"] for x in r["runs"]
                           if x["controller"] == "designed"]} for r in held],
                # From 3 points on: two points of a 2-3 level factor agree by chance.
                "shared": shared if len(held) >= 3 else []})
    figure_cases = []
    for name in ("fig2_as_printed", "fig3_as_printed", "every_claim"):
        e = (atlas.get("cases") or {}).get(name) or {}
        case = (drawn or {}).get(name)
        same = next((f["name"] for f in figure_cases if same_configuration(e, f)), None)
        differs = [(d.name, d.value, d.baseline)
                   for d in differences(e.get("values") or {}) if d.label is not None]
        entry = {"name": name, **e, "same_as": same, "differs": differs,
                 "drawn": _is_drawn(e, case),
                 "stale": e.get("version") != (atlas.get("versions") or {}).get("current")}
        if entry["drawn"]:
            mc = case.get("montecarlo") or {}
            key = "runs_time_varying" if case["case"].get("time_varying") else "runs"
            far = {(x["controller"], x["tuning"]): x for x in case.get("violations") or []}
            entry.update(fig3_trial=case["case"].get("fig3_trial"),
                         trials=(mc.get("settings") or {}).get("trials"),
                         runs=[{**r, "far": far.get((r["controller"], r["tuning"]))}
                               for r in mc.get(key) or []])
        figure_cases.append(entry)
    readings = atlas.get("readings") or {}
    ledger = readings.get("ledger") or {}
    other_cells = [c for c in readings.get("cells", [])
                   if any(c.get(k, "sampled") != ledger.get(k, "sampled")
                          for k in ("constraints", "often", "sign", "trajectories"))]
    others = {i for c in other_cells for i in c["ids"]}
    # Of those, the ones some reading with the Monte Carlo's random trials reproduces.
    others_sampled = {i for c in other_cells if c.get("trajectories", "sampled") == "sampled"
                      for i in c["ids"]}
    # Corollary 2 is sufficient, not necessary: W outside E(W*), C certified all the same.
    outside = [r for r in rows if is_sobol(r)
               and (r.get("decided") or {}).get("weight_exists") == claims.NOT_REPRODUCED
               and r["decided"].get("invariant_set_certified") == claims.REPRODUCED]
    sufficient = {"count": len(outside),
                  "keep_X": sum(r["decided"].get("designed_keeps_X") == claims.REPRODUCED
                                for r in outside)}
    return {"present": True, "atlas": atlas, "rows": len(rows), "points": points,
            "sufficient": sufficient,
            "other_readings": len(others), "other_readings_sampled": len(others_sampled),
            "ok": len(ok), "not_simulated": len(rows) - atlas["failed"] - len(ok),
            "versions": versions, "refreshed": atlas.get("refreshed") or {},
            "last_run": run if run and run.get("seconds") else None, "scale": scale,
            "named": named, "pl": pl, "why_not": why_not,
            "pl_is_baseline": is_baseline(pl.get("values")),
            "pl_runs": (pl_row or {}).get("runs") if why_not else None,
            "pl_case": pl_case, "pl_drawn": pl_drawn, "factors": factors, "rare": rare,
            "summary_claims": [c for c in SUMMARY_CLAIMS if c in atlas["holds"]],
            "summary_points": next(iter(atlas["holds"].values()), {}).get("points", 0),
            "figure_cases": figure_cases if "cases" in atlas else None}
