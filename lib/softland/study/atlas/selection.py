"""Which configuration is paper-like, and the nearest evidence for each claim.

The paper-like criterion is written in the readings (``readings.READINGS``) before the
atlas ran: every paper claim reproduced, nearest to the baseline (:func:`paper_like`).
:func:`nearest_reproducing` is descriptive, not a selection.
"""

from __future__ import annotations

from softland.study import claims
from softland.study.atlas.space import distance
from softland.study.atlas.task import PAPER_CLAIMS, configure
from softland.study.case_study import CaseStudy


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
