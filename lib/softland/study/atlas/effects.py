"""A claim's measurement per configuration, and the dimensions that move it most.

:func:`measurement` puts every claim on [0, 1] (larger where it holds better);
:func:`dimension_effects` ranks the dimensions by how much they move it;
:func:`figure_choice` picks what the atlas figure shows. Reads rows; runs nothing.
"""

from __future__ import annotations

import numpy as np

from softland.study import claims
from softland.study.atlas.row import AtlasRow
from softland.study.atlas.space import DIMENSIONS, is_sobol
from softland.study.atlas.task import configure
from softland.study.atlas.verdicts import decided, holds_fraction

#: The run field each Monte Carlo claim counts, and whose trials (the claims' rules).
MEASURED = {"designed_keeps_X": ("designed", "violated_X"),
             "designed_stays_in_C": ("designed", "left_C"),
             "naive_violates_X": ("naive", "violated_X"),
             "naive_violates_X_visibly": ("naive", "violated_X_visible"),
             "naive_leaves_C": ("naive", "left_C")}



def measurement(row: AtlasRow | dict, claim: str) -> float:
    """A claim's measurement in one configuration, in [0, 1], larger where it holds better.

    The fraction of trials (both tunings) behind a Monte Carlo claim (for "the designed
    rule keeps X": the fraction that keep it); for "q_e flips often" the larger of the two
    tunings' flip fractions over the ledger's ``often_fraction`` (capped at 1); for a
    worst-case claim the fraction of starts (both tunings) from which the search found a
    witness outside X (for the designed rule under every reading: the fraction without);
    for the design claims, 1 if reproduced else 0.
    """
    if claim in claims.WORST_CASE_CLAIMS:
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
        return min(1.0, flips / configure(row.values).judging.often_fraction)
    frac = sum(r.count(count) for r in mine) / sum(r.trials for r in mine)
    return 1.0 - frac if claim.startswith("designed_") else frac


def _worst_measurement(row: AtlasRow, claim: str) -> float:
    rule, reading = claims.WORST_CASE_CLAIMS[claim]
    mine = [w for w in row.worst_case or () if w["controller"] == rule
            and reading in (None, w["reading"])]
    if not mine:
        raise ValueError(f"row {row.id!r} has no worst-case search of the {rule} rule to "
                         f"measure {claim!r}")
    if rule == "designed":  # a witness under any reading counts against it
        return 1.0 - sum(w["witness_X"] > 0 for w in mine) / len(mine)
    return sum(w["witness_X"] for w in mine) / sum(w["starts"] for w in mine)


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
    # A row of atlas.json carries its measurements (atlas_json stores them).
    scores = [r["measurements"][claim] if claim in r.get("measurements", {})
              else measurement(r, claim) for r in ok]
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
