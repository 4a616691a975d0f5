"""Which claims a row decides, and how often each holds over the space.

A simulated row's verdicts, a designed row's design claims, a failed design's
disproved claim (:data:`FAILURE_DECIDES`), and the fractions of the Sobol points
(:func:`holds_fraction`). Reads rows; runs nothing (not part of a row's version).
"""

from __future__ import annotations

from softland.study import claims
from softland.study.atlas.row import OK, AtlasRow
from softland.study.atlas.space import BASELINE, is_sobol
from softland.study.summary import by_key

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
