"""The paper's figures where the atlas finds their claims: three selection rules.

The rules are written in the ledger's ``readings`` (the entry "Fig. 2(b) and Fig. 3: the
paper's figures, where the atlas finds their claims") before any of these cases was
drawn. Each picks one designed and simulated atlas row; ties go to the nearest row to the
baseline (:func:`softland.study.atlas.space.distance`), then to the smaller id:

- ``fig2_as_printed``: W* keeps X in every trial of both tunings, and W = I crosses X's
  edge visibly (by more than ``visible_violation``) in the most trials, runaways (trials
  that end beyond X by that much) not counted as crossings;
- ``fig3_as_printed``: W* keeps X in every trial, and W*'s sign-flip fraction (the larger
  tuning's) is the largest;
- ``every_claim``: a row that reproduces every claim under the most permissive reading of
  the readings map (the reading with the most such rows; among equally many the ledger's
  reading of "the constraints" first, then the higher 'often', then the opposite sign),
  the nearest to the baseline.

A rule that finds no row (no visible crossing, no flip, no reading with a row) says so
in ``why``; rows that did not record what a rule reads (``ran_away`` before it was
recorded) are counted in ``unrecorded`` and not chosen.
"""

from __future__ import annotations

from softland.study import claims
from softland.study.atlas.readings_map import CONSTRAINTS, LEDGER, SIGNS
from softland.study.atlas.row import OK, AtlasRow
from softland.study.atlas.space import distance
from softland.study.atlas.task import PAPER_CLAIMS
from softland.study.summary import by_key
from softland.study.trials import TUNINGS

#: The rules, in the order the report shows them, with what each figure must show.
RULES = {
    "fig2_as_printed": "W* keeps X; W = I crosses X's edge visibly in the most trials "
                       "(runaways not counted)",
    "fig3_as_printed": "W* keeps X and its q_e has the opposite sign to u_e in the largest "
                       "share of the steps",
    "every_claim": "every claim reproduced under the most permissive reading of the "
                   "readings map",
}


def _keeps_X(row: AtlasRow) -> bool:
    return (row.claims.get("weight_exists") == claims.REPRODUCED
            and row.claims.get("invariant_set_certified") == claims.REPRODUCED
            and claims.designed_rule_keeps_constraints(by_key(row.runs),
                                                       "violated_X").reproduced)


def _edge_crossings(row: AtlasRow) -> int | None:
    """W = I's trials that cross X visibly and do not run away (both tunings); None if
    the row did not record its runaways."""
    runs = [row.run("naive", t) for t in TUNINGS]
    if any(r.ran_away is None for r in runs):
        return None
    return sum(r.violated_X_visible - r.ran_away for r in runs)


def _flips(row: AtlasRow) -> float:
    return max(row.run("designed", t).sign_flip_fraction for t in TUNINGS)


def _entry(rule: str, row: AtlasRow | None, score, eligible: int, unrecorded: int,
           why: str | None, reading: dict | None = None) -> dict[str, object]:
    out: dict[str, object] = {"rule": rule, "criterion": RULES[rule], "id": None,
                              "values": None, "distance": None, "score": score,
                              "eligible": eligible, "unrecorded": unrecorded, "why": why,
                              "reading": reading, "shows": [], "misses": [],
                              "version": None}
    if row is not None:
        out.update(id=row.id, values=dict(row.values), distance=distance(dict(row.values)),
                   version=row.version,
                   shows=[c for c in PAPER_CLAIMS if row.claims.get(c) == claims.REPRODUCED],
                   misses=[c for c in PAPER_CLAIMS if row.claims.get(c) != claims.REPRODUCED])
    return out


def _best(candidates: list[tuple[float, AtlasRow]]) -> tuple[float, AtlasRow] | None:
    """The highest score, then the nearest to the baseline, then the smaller id."""
    if not candidates:
        return None
    return min(candidates, key=lambda c: (-c[0], distance(dict(c[1].values)), c[1].id))


def fig2_as_printed(rows) -> dict[str, object]:
    """Rule (a): W* keeps X, W = I crosses X's edge visibly in the most trials."""
    keep = [r for r in map(AtlasRow.of, rows) if r.simulated and _keeps_X(r)]
    scored = [(_edge_crossings(r), r) for r in keep]
    unrecorded = sum(s is None for s, _ in scored)
    best = _best([(s, r) for s, r in scored if s])
    if best is None:
        return _entry("fig2_as_printed", None, None, len(keep), unrecorded,
                      f"in none of the {len(keep) - unrecorded} rows where W* keeps X (and "
                      "the runaways are recorded) does W = I cross X's edge visibly")
    return _entry("fig2_as_printed", best[1], {"edge_crossings": int(best[0])}, len(keep),
                  unrecorded, None)


def fig3_as_printed(rows) -> dict[str, object]:
    """Rule (b): W* keeps X and flips the sign of q_e most."""
    keep = [r for r in map(AtlasRow.of, rows) if r.simulated and _keeps_X(r)]
    best = _best([(_flips(r), r) for r in keep if _flips(r) > 0.0])
    if best is None:
        return _entry("fig3_as_printed", None, None, len(keep), 0,
                      f"W*'s q_e never has the opposite sign to u_e in the {len(keep)} rows "
                      "where W* keeps X")
    return _entry("fig3_as_printed", best[1], {"sign_flip_fraction": best[0]}, len(keep), 0,
                  None)


def every_claim(rows, readings: dict) -> dict[str, object]:
    """Rule (c): every claim under the most permissive reading of :func:`readings_map`."""
    order = list(CONSTRAINTS)
    ledger_first = [LEDGER[0]] + [c for c in order if c != LEDGER[0]]
    signs = list(SIGNS)
    # The rule as written (2026-12-19) ranges over the Monte Carlo's readings; the
    # worst-case readings of 'every trajectory', added after, do not enter the selection.
    cells = [c for c in readings["cells"] if c["count"] > 0
             and c.get("trajectories", "sampled") == "sampled"]
    by_id = {r.id: r for r in map(AtlasRow.of, rows)}
    if not cells:
        return _entry("every_claim", None, None, 0, 0,
                      "no configuration reproduces every claim under any reading of the map")
    cell = min(cells, key=lambda c: (-c["count"], ledger_first.index(c["constraints"]),
                                     -c["often"], signs.index(c["sign"])))
    chosen = min((by_id[i] for i in cell["ids"]),
                 key=lambda r: (distance(dict(r.values)), r.id))
    reading = {k: cell[k] for k in ("constraints", "often", "sign")}
    return _entry("every_claim", chosen, {"rows": cell["count"]}, cell["count"], 0, None,
                  reading)


def figure_cases(rows, readings: dict) -> dict[str, dict[str, object]]:
    """Every rule's pick (``atlas.json``'s ``cases``)."""
    rows = [r for r in rows if AtlasRow.of(r).design == OK]
    return {"fig2_as_printed": fig2_as_printed(rows), "fig3_as_printed": fig3_as_printed(rows),
            "every_claim": every_claim(rows, readings)}
