"""The atlas's analysis: verdicts, fractions of the space, effects, nearest configurations.

Reads rows (:class:`~softland.study.atlas.row.AtlasRow`, or their JSON as
:func:`softland.study.atlas.task.evaluate` builds and the runner stores them; ``atlas.json``
holds them as JSON) and computes what
the report, the figure and ``atlas.json`` show; it runs nothing, so its code is not part
of a row's version: editing it only rewrites ``atlas.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from softland.study import claims, paths
from softland.study.atlas import readings_map
from softland.study.atlas.contrast import exclusion
from softland.study.atlas.figure_cases import figure_cases
from softland.study.atlas.row import OK, AtlasRow
from softland.study.atlas.schedule import scale_out
from softland.study.atlas.space import BASELINE, DIMENSIONS, NOT_VARIED, distance, is_sobol
from softland.study.atlas.task import PAPER_CLAIMS, configure, version
from softland.study.case_study import CaseStudy
from softland.study.trials import by_key


def paper_like(rows: list[dict]) -> dict[str, object]:
    """The paper-like configuration by the criterion written in the ledger beforehand.

    Qualifying: every claim of :data:`PAPER_CLAIMS` reproduced; among those the nearest
    to the baseline. If none qualifies: the row with the fewest claims missed, then the
    nearest, with the claims it misses.
    """
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]

    def missed(r):
        return [c for c in PAPER_CLAIMS if r["claims"].get(c) != claims.REPRODUCED]

    qualifying = sorted((r for r in ok if not missed(r)), key=lambda r: distance(r["values"]))
    if qualifying:
        best = qualifying[0]
        return {"qualifies": True, "id": best["id"], "values": best["values"],
                "distance": distance(best["values"]), "missed": [],
                "qualifying": [r["id"] for r in qualifying]}
    if not ok:
        return {"qualifies": False, "id": None, "values": None, "distance": None,
                "missed": list(PAPER_CLAIMS), "qualifying": []}
    best = min(ok, key=lambda r: (len(missed(r)), distance(r["values"])))
    return {"qualifies": False, "id": best["id"], "values": best["values"],
            "distance": distance(best["values"]), "missed": missed(best), "qualifying": []}


def is_baseline(values: dict | None) -> bool:
    """Whether a configuration is the ledger baseline's own case study (as configured, and
    with the baseline's realization: parameters fixed per trial)."""
    return (values is not None and configure(values) == CaseStudy()
            and not values.get("time_varying", False))


def nearest_reproducing(rows: list[dict]) -> dict[str, dict[str, object] | None]:
    """For each claim of :data:`PAPER_CLAIMS`: the designed configuration nearest to the
    baseline (:func:`distance`) in which that claim is reproduced, with the paper's claims it
    misses there (None if no row reproduces it).

    Descriptive, not a selection (the paper-like case is :func:`paper_like`'s): where the
    atlas's nearest evidence for each claim lies, when no configuration reproduces all.
    """
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]
    out: dict[str, dict[str, object] | None] = {}
    for c in PAPER_CLAIMS:
        held = [r for r in ok if r["claims"].get(c) == claims.REPRODUCED]
        if not held:
            out[c] = None
            continue
        r = min(held, key=lambda r: distance(r["values"]))
        out[c] = {"id": r["id"], "distance": distance(r["values"]),
                  "missed": [m for m in PAPER_CLAIMS
                             if r["claims"].get(m) != claims.REPRODUCED]}
    return out


#: A failed design that decides a claim, by its error. InfeasibleDesignError: Algorithm 1
#: found no U_k to return (W_0 not inside E(W_0*) at U_0 = conv(Q), or problem (10)
#: infeasible for every alpha), so "W in E(W*)" is not reproduced. InvarianceError:
#: Algorithm 2 gave no certified C (no convergence in its iteration budget, an empty
#: Pre(Omega), or a set failing its certificate), so "C certified" is not reproduced.
FAILURE_DECIDES = {"InfeasibleDesignError": "weight_exists",
                   "InvarianceError": "invariant_set_certified"}
#: The readings of Algorithm 1's returned U whose U_k passed its test W_k in E(W_k*) by
#: construction: where Algorithm 2 failed after them, "W in E(W*)" is reproduced.
_RETURNS_A_PASSING_U = ("last_passing", "conv_q")


def verdicts(row: AtlasRow | dict) -> dict[str, str]:
    """The claims a row decides: a simulated row's recorded verdicts (and "W* stays in C"
    from its runs); a designed row without a Monte Carlo (no start state in C) its two
    design claims; a failed design the claim its failure disproves
    (:data:`FAILURE_DECIDES`) and, where Algorithm 2 failed after an Algorithm 1 that
    returns only a passing U_k, "W in E(W*)" reproduced; a task error nothing."""
    row = AtlasRow.of(row)
    if row.design == OK:
        if row.claims:
            # "The constraints" read as C for the designed rule too (the row records it for
            # the naive rule): the same rule, on the trials that left C.
            out = {}
            for c, v in row.claims.items():
                out[c] = v
                if c == "designed_keeps_X" and row.runs:
                    out["designed_stays_in_C"] = claims.designed_rule_keeps_constraints(
                        by_key(row.runs), "left_C").verdict
            return out
        # Designed, not simulated (no start state in C): the design claims by their rules,
        # on the design's numbers the row recorded.
        return {"weight_exists": claims.weight_verdict(row.max_wWw),
                "invariant_set_certified": claims.certificate_verdict(
                    row.certificate_min_slack)}
    claim = FAILURE_DECIDES.get(row.error_type)
    out = {claim: claims.NOT_REPRODUCED} if claim else {}
    if claim == "invariant_set_certified" and \
            {**BASELINE, **row.values}["relaxed_input"] in _RETURNS_A_PASSING_U:
        out = {"weight_exists": claims.REPRODUCED, **out}
    return out


def error_type(row: AtlasRow | dict) -> str | None:
    """The error type of a failed row (its ``error``; None for a designed row)."""
    return AtlasRow.of(row).error_type


def decided(row: AtlasRow | dict) -> dict[str, str]:
    """:func:`verdicts` of a row, read from the row where :func:`atlas_json` stored them."""
    return row["decided"] if isinstance(row, dict) and "decided" in row else verdicts(row)


def holds_fraction(rows: list[dict]) -> dict[str, dict[str, float]]:
    """For each claim: the fraction of the space in which it is reproduced and partly.

    Over the Sobol points only (the named rows sit near the baseline and would weight it),
    each claim out of the points that decide it (:func:`verdicts`: a failed design counts
    against the claim its failure disproves, so Algorithm 1 failing at U_0 lowers "W in
    E(W*)"); ``of`` is that count, ``count`` the points reproducing it, and ``points``
    the Sobol points in all.
    """
    sobol = [r for r in rows if is_sobol(r)]
    # verdicts, not the stored `decided`: the atlas notebook checks atlas.json's fractions
    # by recomputing them from the rows.
    by_row = [verdicts(r) for r in sobol]
    # Every claim any row decides, in first-seen order: rows of an older version lack the
    # worst-case claims, and each claim is counted over the rows that decide it.
    names = list(dict.fromkeys(c for r, v in zip(sobol, by_row) if r.get("claims")
                               for c in v))
    out = {}
    for c in names:
        vs = [v[c] for v in by_row if c in v]
        count = vs.count(claims.REPRODUCED)
        out[c] = {"reproduced": count / len(vs) if vs else 0.0,
                  "partly": vs.count(claims.PARTLY) / len(vs) if vs else 0.0,
                  "count": count, "of": len(vs), "points": len(sobol)}
    return out


#: The run field each Monte Carlo claim counts, and whose trials (the claims' rules).
MEASURED = {"designed_keeps_X": ("designed", "violated_X"),
             "designed_stays_in_C": ("designed", "left_C"),
             "naive_violates_X": ("naive", "violated_X"),
             "naive_violates_X_visibly": ("naive", "violated_X_visible"),
             "naive_leaves_C": ("naive", "left_C")}
#: The worst-case search's field each worst-case claim counts, and whose searches under
#: which reading of 'every trajectory' (softland.study.worst_case.ATLAS_KEYS).
WORST_MEASURED = {"designed_keeps_X_worst": ("designed", "fixed", "witness_X"),
                  "naive_violates_X_worst": ("naive", "fixed", "witness_X"),
                  "naive_violates_X_worst_varying": ("naive", "varying", "witness_X"),
                  "naive_violates_X_worst_cover": ("naive", "cover", "witness_X")}


def measurement(row: AtlasRow | dict, claim: str) -> float:
    """A claim's measurement in one configuration, in [0, 1], larger where it holds better.

    The fraction of trials (both tunings) behind a Monte Carlo claim (for "the designed
    rule keeps X": the fraction that keep it); for "q_e flips often" the larger of the two
    tunings' flip fractions over the ledger's ``often_fraction`` (capped at 1); for a
    worst-case claim the fraction of starts (both tunings) from which the search found a
    witness outside X (for the designed rule under every reading: the fraction without);
    for the design claims, 1 if reproduced else 0.
    """
    if claim in WORST_MEASURED:
        return _worst_measurement(AtlasRow.of(row), claim)
    if claim not in MEASURED and claim != "sign_flips_often":
        return float(decided(row)[claim] == claims.REPRODUCED)
    row = AtlasRow.of(row)
    rule, count = MEASURED.get(claim, ("designed", None))
    mine = [r for r in row.runs if r.controller == rule]
    if not mine:  # not a zero: a row without its Monte Carlo measures nothing
        raise ValueError(f"row {row.id!r} has no runs of the {rule} rule to "
                         f"measure {claim!r}")
    if count is None:
        flips = max(r.sign_flip_fraction for r in mine)
        return min(1.0, flips / configure(row.values).often_fraction)
    frac = sum(r.count(count) for r in mine) / sum(r.trials for r in mine)
    return 1.0 - frac if claim.startswith("designed_") else frac


def _worst_measurement(row: AtlasRow, claim: str) -> float:
    rule, reading, count = WORST_MEASURED[claim]
    mine = [w for w in row.worst_case or () if w["controller"] == rule
            and (rule == "designed" or w["reading"] == reading)]
    if not mine:
        raise ValueError(f"row {row.id!r} has no worst-case search of the {rule} rule to "
                         f"measure {claim!r}")
    if rule == "designed":  # a witness under any reading counts against it
        return 1.0 - sum(w[count] > 0 for w in mine) / len(mine)
    return sum(w[count] for w in mine) / sum(w["starts"] for w in mine)


def dimension_effects(rows: list[dict], claim: str, bins: int = 4) -> list[dict[str, object]]:
    """How much each dimension moves a claim: the dimensions ranked by effect.

    For each dimension the Sobol configurations that decide the claim (:func:`verdicts`: a
    failed design for the claim its failure disproves) are split into ``bins`` equal
    ranges of its unit scale (a factor: its levels) and the claim's :func:`measurement`
    is averaged per bin; the effect is the largest minus the smallest of those means (bins
    with fewer than 4 configurations left out). The measurement, not the verdict: where a
    claim is rarely reproduced, every bin's fraction reproduced is ~0 and the ranking
    would be ties. A transparent, marginal measure: it ranks what to plot, it is not a
    model of interactions, and on few Sobol points two dimensions can alias (at 64 points
    the quartile bins of the 2nd dimension, gamma_ratio, alternate with the halves of the
    8th, start_distance: a test shows it), so the plot, not the rank, is the evidence.
    """
    ok = [r for r in rows if is_sobol(r) and claim in decided(r)]
    scores = [measurement(r, claim) for r in ok]
    out = []
    for d in DIMENSIONS:
        groups: dict[object, list[float]] = {}
        for r, score in zip(ok, scores):
            v = r["values"][d.name]
            key = v if d.scale == "factor" else min(int(d.unit(v) * bins), bins - 1)
            groups.setdefault(key, []).append(score)
        means = {str(k): float(np.mean(g)) for k, g in sorted(groups.items(), key=str)
                 if len(g) >= 4}
        effect = max(means.values()) - min(means.values()) if means else 0.0
        out.append({"dimension": d.name, "effect": effect, "means": means})
    return sorted(out, key=lambda e: -e["effect"])


def load(path: Path | None = None) -> dict | None:
    """``figures/data/atlas.json`` as ``python -m softland.study atlas`` writes it (None if not
    run yet)."""
    path = paths.ATLAS if path is None else Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def dimensions_table() -> str:
    """The dimensions, two lines each: range or levels, scale, baseline; then what it is
    (its reason up to the first ': ', the part that says what it is; the rest, with
    why this range, is in ``DIMENSIONS`` and the report)."""
    def what(d):
        return d.why.split(": ")[0]

    return "\n".join(
        f"{d.name:>22}: " + (f"{list(d.levels)}" if d.scale == "factor" else
                             f"[{d.low:g}, {d.high:g}] ({d.scale})")
        + f"; baseline {d.baseline!r}\n{'':>24}{what(d)}" for d in DIMENSIONS)


def claims_table(rows: list[dict]) -> str:
    """Per claim: the fraction reproduced and partly, and the three dimensions that move it
    most (:func:`dimension_effects`)."""
    lines = []
    for c, h in holds_fraction(rows).items():
        top = ", ".join(f"{e['dimension']} ({e['effect']:.2f})"
                        for e in dimension_effects(rows, c)[:3] if e["effect"] > 0) or "none"
        lines.append(f"{c:>26}: reproduced {h['reproduced']:5.0%}, partly {h['partly']:5.0%} "
                     f"of {h['of']}; moved most by {top}")
    return "\n".join(lines)


def figure_choice(rows: list[dict], count: int = 3) -> dict[str, list[str]]:
    """The claims the atlas figure shows (those of Fig. 2-3 that do not hold everywhere, in
    the order naive violates X, the same in the worst case with one plant per trial,
    flips, naive leaves C, designed keeps X) and, for each, its two most effective
    dimensions."""
    holds = holds_fraction(rows)
    shown = [c for c in ("naive_violates_X", "naive_violates_X_worst", "sign_flips_often",
                         "naive_leaves_C", "designed_keeps_X")
             if c in holds and holds[c]["reproduced"] < 1.0]
    return {c: [e["dimension"] for e in dimension_effects(rows, c)[:2]]
            for c in shown[:count]}


def atlas_json(rows: list[dict], engine: dict, seed: int) -> dict[str, object]:
    """The atlas as ``figures/data/atlas.json``."""
    # The rows' own task times: the atlas's cost, whichever run (or resumed runs) made them;
    # engine["seconds"] is only the last run's wall time.
    engine = {**engine, "task_seconds": float(sum(r.get("seconds") or 0.0 for r in rows))}
    # Each row as computed, with what the analysis reads from it: the claims it decides
    # (atlas.verdicts) and each one's measurement (atlas.measurement).
    rows = [{**r, "decided": v, "measurements": {c: measurement(r, c) for c in v}}
            for r, v in ((r, verdicts(r)) for r in rows)]
    holds = holds_fraction(rows)

    readings = readings_map.readings_map(rows)
    return {"dimensions": [d.to_json() for d in DIMENSIONS], "not_varied": NOT_VARIED,
            "engine": engine, "seed": seed, "versions": versions(rows),
            "refreshed": refreshed(rows), "readings": readings,
            "cases": figure_cases(rows, readings),
            "exclusion": exclusion(rows), "scale_out": scale_out(rows),
            "rows": rows,
            "failed": sum(r.get("design") != "ok" for r in rows),
            "holds": holds, "paper_like": paper_like(rows),
            "nearest_reproducing": nearest_reproducing(rows),
            "effects": {c: dimension_effects(rows, c)[:4] for c in holds}}


def versions(rows: list[dict]) -> dict[str, object]:
    """The code versions the rows were computed by: the current one, and each version's
    row count (a row stored before rows recorded theirs counts as 'unrecorded')."""
    counts: dict[str, int] = {}
    for r in rows:
        v = str(r.get("version") or "unrecorded")
        counts[v] = counts.get(v, 0) + 1
    return {"current": version(), "rows": dict(sorted(counts.items(), key=lambda kv: -kv[1])),
            "current_rows": counts.get(version(), 0)}


def refreshed(rows: list[dict]) -> dict[str, object]:
    """What refreshes changed: the rows recomputed over a row of another version, and those
    whose verdicts changed (id, claim: [old, new]); a claim the older row did not decide
    (a claim added since, such as the worst case's) is counted as added, not changed."""
    done = [r for r in rows if r.get("replaced")]
    moved = {r["id"]: r["replaced"].get("verdicts_changed") or {} for r in done}
    changed = {i: {c: v for c, v in ch.items() if v[0] is not None} for i, ch in moved.items()}
    changed = {i: ch for i, ch in changed.items() if ch}
    added = {c for ch in moved.values() for c, v in ch.items() if v[0] is None}
    return {"rows": len(done), "rows_with_changed_verdicts": len(changed),
            "verdicts_changed": sum(len(v) for v in changed.values()), "changes": changed,
            "claims_added": sorted(added),
            "rows_with_added_claims": sum(any(v[0] is None for v in ch.values())
                                          for ch in moved.values())}

