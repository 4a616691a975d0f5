"""The verdict under every reading: which configurations reproduce every claim.

The atlas's answer rests on four readings of the paper's words (the ledger's
``readings``): "the constraints" (X, X by a visible amount, or C), "often" (a fraction of
the steps with u_e != 0), "a different sign" (the opposite sign, or also q_e = 0) and
"every trajectory" (the Monte Carlo's random plants, or the worst case of the search,
:mod:`softland.study.worst_case`, under each of its readings: one plant per trial, a
plant per step in the box, the cover's vertex systems per step).
:func:`readings_map` decides every claim of every simulated row under each combination,
with the claims' own rules (:mod:`softland.study.claims`), so a reader sees the map
rather than the one verdict of the ledger's reading (marked ``ledger``).

A configuration reproduces every claim under a reading when W* exists with W in E(W*),
C is certified, W* keeps "the constraints" in every trial of both tunings, W = I
violates them in every trial of both tunings, and W*'s sign fraction reaches the 'often'
threshold in at least one tuning (the rule of :func:`claims.sign_flips_often`). In the
worst case, "every trial" reads "from every start of the search": W = I leaves the
constraints (X or C) under some realization from every start of both tunings, and no
search of W* leaves them under any reading; the worst case does not record the visible
reading of X.
"""

from __future__ import annotations

from softland.study import claims
from softland.study.atlas.row import OK, AtlasRow
from softland.study.case_study import CaseStudy
from softland.study.claims import WORST_READINGS
from softland.study.summary import by_key
from softland.study.trials import TUNINGS

#: The readings of "the constraints": the name of the trial count each one reads.
CONSTRAINTS = {"X": "violated_X", "X visibly": "violated_X_visible", "C": "left_C"}
#: The thresholds of 'often' the map is drawn at (fractions of the steps with u_e != 0).
OFTEN = (0.05, 0.10, 0.15, 0.20, 0.25, 0.33, 0.50)
#: The readings of "a different sign": the run summary's field each one reads.
SIGNS = {"opposite": "sign_flip_fraction", "opposite or q_e = 0": "sign_differs_fraction"}
#: The readings of "every trajectory": the Monte Carlo's sampled plants, or the worst case
#: under each reading of the search (:data:`softland.study.claims.WORST_READINGS`).
TRAJECTORIES = ("sampled", *WORST_READINGS)
#: The readings of "the constraints" the worst case records: the search's field for each.
WORST_CONSTRAINTS = {"X": "witness_X", "C": "witness_C"}
#: The ledger's reading: X (the claims' default count), ``CaseStudy.often_fraction``, the
#: opposite sign (:func:`softland.study.summary.sign_flips`), the sampled plants.
LEDGER = ("X", CaseStudy().judging.often_fraction, "opposite", "sampled")


def _worst_held(row: AtlasRow) -> dict[str, set[str]] | None:
    """Per worst-case reading, the readings of "the constraints" under which W* is never
    driven out and W = I is from every start of both tunings; None for a row without
    its search."""
    if not row.worst_case:
        return None
    designed = [w for w in row.worst_case if w["controller"] == "designed"]
    out = {}
    for reading in WORST_READINGS:
        naive = [w for w in row.worst_case
                 if w["controller"] == "naive" and w["reading"] == reading]
        out[reading] = {name for name, field in WORST_CONSTRAINTS.items()
                        if naive and all(w[field] == w["starts"] for w in naive)
                        and not any(w[field] for w in designed)}
    return out


def _decided_once(row: AtlasRow | dict) -> tuple[set[str], dict[str, float | None],
                                                dict[str, set[str]] | None] | None:
    """What every reading of a row rests on, decided once: the readings of "the
    constraints" under which both rules' claims hold in the Monte Carlo, W*'s sign
    fraction (larger tuning) per sign reading (None: not recorded), and the same per
    worst-case reading (:func:`_worst_held`). None if a design claim fails or the row has
    no Monte Carlo."""
    row = AtlasRow.of(row)
    if row.design != OK or not row.runs:
        return None
    if row.claims.get("weight_exists") != claims.REPRODUCED or \
            row.claims.get("invariant_set_certified") != claims.REPRODUCED:
        return None
    runs = by_key(row.runs)
    held = {name for name, count in CONSTRAINTS.items()
            if claims.designed_rule_keeps_constraints(runs, count).reproduced
            and claims.naive_rule_violates(runs, count).reproduced}
    fractions = {}
    for sign, field in SIGNS.items():
        f = [getattr(runs[("designed", t)], field) for t in TUNINGS]
        fractions[sign] = None if any(v is None for v in f) else max(f)
    return held, fractions, _worst_held(row)


def _verdict(decided, constraints: str, often: float, sign: str,
             trajectories: str = "sampled") -> bool | None:
    if decided is None:
        return False
    if trajectories == "sampled":
        held = decided[0]
    elif decided[2] is None:  # a row stored before the worst case was searched
        return None
    else:
        held = decided[2][trajectories]
    if constraints not in held:
        return False
    fraction = decided[1][sign]
    return None if fraction is None else fraction >= often


def reproduces_every_claim(row: AtlasRow | dict, constraints: str, often: float,
                           sign: str, trajectories: str = "sampled") -> bool | None:
    """Whether ``row`` reproduces every claim under one reading (None: the row did not
    record what the reading needs: the sign reading's fraction, or the worst case)."""
    return _verdict(_decided_once(row), constraints, often, sign, trajectories)


def readings_map(rows: list[dict]) -> dict[str, object]:
    """Every reading's cell: the rows that reproduce every claim (ids), and how many rows
    could not be decided because they did not record the reading (the sign reading's
    fraction, or the worst case). The worst-case readings have a cell for the readings of
    "the constraints" the search records (:data:`WORST_CONSTRAINTS`).

    Returns ``{"ledger": ..., "constraints": [...], "often": [...], "signs": [...],
    "trajectories": [...], "cells": [{"trajectories", "constraints", "often", "sign",
    "count", "ids", "unrecorded"}]}`` over every row given (Sobol points and named rows; a
    row's id says which).
    """
    decided = [(str(r["id"]), _decided_once(r)) for r in rows]
    cells = []
    for sign in SIGNS:
        for trajectories in TRAJECTORIES:
            for constraints in (CONSTRAINTS if trajectories == "sampled"
                                else WORST_CONSTRAINTS):
                for often in OFTEN:
                    ok = [(i, _verdict(d, constraints, often, sign, trajectories))
                          for i, d in decided]
                    ids = sorted(i for i, v in ok if v)
                    cells.append({"trajectories": trajectories, "constraints": constraints,
                                  "often": often, "sign": sign, "count": len(ids),
                                  "ids": ids, "unrecorded": sum(v is None for _, v in ok)})
    return {"ledger": dict(zip(("constraints", "often", "sign", "trajectories"), LEDGER)),
            "constraints": list(CONSTRAINTS), "often": list(OFTEN), "signs": list(SIGNS),
            "trajectories": list(TRAJECTORIES), "rows": len(rows), "cells": cells}
