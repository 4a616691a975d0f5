"""W = I's violations of X against W*'s sign flips over the atlas (``atlas.json``'s
``exclusion``): the counts, their correlation, the groups by the size of U and by
k_e/k_a, and how W = I leaves X where it violates it in every trial."""

from __future__ import annotations

import numpy as np

from softland.study.atlas.row import OK, AtlasRow
from softland.study.atlas.space import BASELINE, is_sobol
from softland.study.case_study import CaseStudy
from softland.study.summary import by_key
from softland.study.trials import TUNINGS

#: A second flip threshold beside the ledger's 'often': flips in a tenth of the steps are
#: frequent enough to see in a Fig. 3 trial, so the contrast is not an artefact of where
#: 'often' sits.
SOME_FLIPS = 0.10
#: Below this |correlation| the report calls the two fractions hardly related (the usual
#: "weak" band of a Pearson coefficient).
WEAK_CORRELATION = 0.3


def naive_crossings_and_flips(row: AtlasRow | dict) -> tuple[float, float] | None:
    """(fraction of W = I's trials, both tunings, that violate X; W*'s sign-flip fraction,
    the larger of the two tunings): the two numbers whose claims no row holds together.
    None for a row without a Monte Carlo."""
    row = AtlasRow.of(row)
    if row.design != OK or not row.runs:
        return None
    runs = by_key(row.runs)
    naive = [runs[("naive", t)] for t in TUNINGS]
    return (sum(r.violated_X for r in naive) / sum(r.trials for r in naive),
            max(runs[("designed", t)].sign_flip_fraction for t in TUNINGS))


def exclusion(rows: list[dict], often: float | None = None) -> dict[str, object]:
    """Why the claims exclude each other, in numbers over the simulated Sobol points.

    How many rows have W = I violate X in some trial and in every trial, how many have W*
    flip at least ``often`` (default: the ledger's) and 10 % of the steps, how many both;
    the correlation of the two fractions over the rows; and both fractions' means over the
    rows (means of per-row fractions) per level of Algorithm 1's k (the size of U) and per
    quartile of k_e/k_a (an empty group has None).
    """
    often = CaseStudy().judging.often_fraction if often is None else often
    # The Sobol points only, as holds_fraction: the named rows sit near the baseline.
    pairs = [(r, p) for r in rows
             if is_sobol(r) and (p := naive_crossings_and_flips(r)) is not None]
    if not pairs:
        return {"rows": 0}
    x = np.array([p[0] for _, p in pairs])
    y = np.array([p[1] for _, p in pairs])
    k = np.array([np.nan if (v := AtlasRow.of(r).algorithm1_k) is None else v
                  for r, _ in pairs], dtype=float)
    ratio = np.array([float({**BASELINE, **r["values"]}["k_e_over_k_a"]) for r, _ in pairs])

    def means(mask) -> dict[str, float | None]:
        if not mask.any():  # an empty group has no mean
            return {"rows": 0, "naive_violates_X": None, "flips": None}
        return {"rows": int(mask.sum()), "naive_violates_X": float(x[mask].mean()),
                "flips": float(y[mask].mean())}

    edges = np.quantile(ratio, [0.25, 0.5, 0.75])
    quart = np.searchsorted(edges, ratio, side="right")
    small_U, known = k <= 1, np.isfinite(k)  # a row without k is in neither group
    return {"rows": len(pairs), "often": often, "some_flips": SOME_FLIPS,
            "weak_correlation": WEAK_CORRELATION,
            "naive_violates_X_some": int(np.sum(x > 0)),
            "naive_violates_X_every": int(np.sum(x == 1)),
            "flips_often": int(np.sum(y >= often)), "flips_10": int(np.sum(y >= SOME_FLIPS)),
            "both_some_and_10": int(np.sum((x > 0) & (y >= SOME_FLIPS))),
            "both_every_and_10": int(np.sum((x == 1) & (y >= SOME_FLIPS))),
            # Undefined (NaN) for fewer than 3 points or a constant fraction.
            "correlation": (float(np.corrcoef(x, y)[0, 1])
                            if len(x) > 2 and x.std() > 0 and y.std() > 0 else float("nan")),
            "by_U": {"k <= 1": means(known & small_U), "k >= 2": means(known & ~small_U)},
            "by_k_e_over_k_a": {f"quartile {q + 1}": means(quart == q) for q in range(4)},
            "k_e_over_k_a_quartile_edges": edges.tolist(),
            "naive_violates_X_every_rows": [naive_outside_X(r) for r, p in pairs if p[0] == 1]}


def naive_outside_X(row: AtlasRow | dict) -> dict[str, object]:
    """W = I's trials outside X in a row (both tunings): how many, how many of them ran
    away, and the edge crossings' worst distance in m and in m/s, with the row's
    after-exit policy. A distance is None where that coordinate alone re-enters X from
    none of the crossings' states; ``distances_recorded`` (``runaways_recorded``) is
    false for a row of a version that did not record them (they are None then too)."""
    row = AtlasRow.of(row)
    runs = by_key(row.runs)
    naive = [runs[("naive", t)] for t in TUNINGS]
    away = all("ran_away" not in r.unrecorded for r in naive)
    dist = away and all("worst_position_m" not in r.unrecorded for r in naive)
    crossing = [r for r in naive if dist and r.violated_X > r.ran_away]

    def worst(key: str) -> float | None:
        values = [getattr(r, key) for r in crossing]
        if not dist or any(v is None for v in values):
            return None
        return max(values, default=0.0)

    return {"id": row.id, "after_exit": {**BASELINE, **row.values}["after_exit"],
            "violated_X": sum(r.violated_X for r in naive),
            "runaways_recorded": away, "distances_recorded": dist,
            "ran_away": sum(r.ran_away for r in naive) if away else None,
            "worst_position_m": worst("worst_position_m"),
            "worst_velocity_m_per_s": worst("worst_velocity_m_per_s")}
