"""The verdict under every reading: which configurations reproduce every claim.

The atlas's answer rests on three readings of the paper's words (the ledger's
``readings``): "the constraints" (X, X by a visible amount, or C), "often" (a fraction of
the steps with u_e != 0) and "a different sign" (the opposite sign, or also q_e = 0).
:func:`readings_map` decides every claim of every simulated row under each combination,
with the claims' own rules (:mod:`softland.study.claims`), so a reader sees the map
rather than the one verdict of the ledger's reading (marked ``ledger``).

A configuration reproduces every claim under a reading when W* exists with W in E(W*),
C is certified, W* keeps "the constraints" in every trial of both tunings, W = I
violates them in every trial of both tunings, and W*'s sign fraction reaches the 'often'
threshold in at least one tuning (the rule of :func:`claims.sign_flips_often`).
"""

from __future__ import annotations

from softland.study import claims
from softland.study.atlas.row import OK, AtlasRow
from softland.study.case_study import CaseStudy
from softland.study.trials import TUNINGS, by_key

#: The readings of "the constraints": the name of the trial count each one reads.
CONSTRAINTS = {"X": "violated_X", "X visibly": "violated_X_visible", "C": "left_C"}
#: The thresholds of 'often' the map is drawn at (fractions of the steps with u_e != 0).
OFTEN = (0.05, 0.10, 0.15, 0.20, 0.25, 0.33, 0.50)
#: The readings of "a different sign": the run summary's field each one reads.
SIGNS = {"opposite": "sign_flip_fraction", "opposite or q_e = 0": "sign_differs_fraction"}
#: The ledger's reading: X (the claims' default count), ``CaseStudy.often_fraction``, the
#: opposite sign (:func:`softland.study.trials.sign_flips`).
LEDGER = ("X", CaseStudy().often_fraction, "opposite")


def _decided_once(row: AtlasRow | dict) -> tuple[set[str], dict[str, float | None]] | None:
    """What every reading of a row rests on, decided once: the readings of "the
    constraints" under which both rules' claims hold, and W*'s sign fraction (larger
    tuning) per sign reading (None: not recorded). None if a design claim fails or the
    row has no Monte Carlo."""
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
    return held, fractions


def _verdict(decided, constraints: str, often: float, sign: str) -> bool | None:
    if decided is None or constraints not in decided[0]:
        return False
    fraction = decided[1][sign]
    return None if fraction is None else fraction >= often


def reproduces_every_claim(row: AtlasRow | dict, constraints: str, often: float,
                           sign: str) -> bool | None:
    """Whether ``row`` reproduces every claim under one reading (None: the row did not
    record the sign reading's fraction, an atlas row stored before it was counted)."""
    return _verdict(_decided_once(row), constraints, often, sign)


def readings_map(rows: list[dict]) -> dict[str, object]:
    """Every reading's cell: the rows that reproduce every claim (ids), and how many rows
    could not be decided because they did not record the sign reading.

    Returns ``{"ledger": ..., "constraints": [...], "often": [...], "signs": [...],
    "cells": [{"constraints", "often", "sign", "count", "ids", "unrecorded"}]}`` over
    every row given (Sobol points and named rows; a row's id says which).
    """
    decided = [(str(r["id"]), _decided_once(r)) for r in rows]
    cells = []
    for sign in SIGNS:
        for constraints in CONSTRAINTS:
            for often in OFTEN:
                ok = [(i, _verdict(d, constraints, often, sign)) for i, d in decided]
                ids = sorted(i for i, v in ok if v)
                cells.append({"constraints": constraints, "often": often, "sign": sign,
                              "count": len(ids), "ids": ids,
                              "unrecorded": sum(v is None for _, v in ok)})
    return {"ledger": {"constraints": LEDGER[0], "often": LEDGER[1], "sign": LEDGER[2]},
            "constraints": list(CONSTRAINTS), "often": list(OFTEN), "signs": list(SIGNS),
            "rows": len(rows), "cells": cells}
