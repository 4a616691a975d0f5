"""When two computations of an atlas row agree: what a reader relies on, within tolerances.

A row computed by another code version is kept (:mod:`softland.study.atlas.runner`) as
long as a recomputation at the current code agrees with it by :func:`differences`; a
test recomputes a fixed sample of committed rows and asserts no difference, so that a
change which moves results only at solver precision leaves the atlas standing and a
change of a verdict fails. The tolerances live here, each with its reason; none of them
is a bit-for-bit comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

from softland.study import claims
from softland.study.atlas import effects
from softland.study.atlas.row import AtlasRow
from softland.study.atlas.verdicts import verdicts
from softland.study.summary import RunSummary, by_key
from softland.tolerances import DEFAULT

#: The counts of a run compared within ``count`` (out of its trials).
COUNTS = ("violated_X", "violated_X_visible", "left_C", "reached_target")


@dataclass(frozen=True)
class RowAgreement:
    """Tolerances of :func:`differences`. Compared exactly: the design's outcome and error
    type, Algorithm 1's chosen k, every verdict the row decides (but a
    :func:`borderline` one: a count within its tolerance across the claim's threshold),
    each run's trial count.
    Not compared: C's vertex count (degenerate vertices make it move by one or two when C's
    facets move at solver precision: 96 vs 97 was seen), the maximum violation (the worst
    state of a runaway trial, which mixes metres and m/s), timings."""

    #: Trials of one run (rule x tuning, 50 trials) a count may differ by: a trial whose
    #: state grazes X's edge or C's boundary at solver precision may turn over; two of 50
    #: is 4 %, below any 'often' threshold step of the readings (5 %).
    count: int = 2
    #: A sign-flip fraction (share of the steps with u_e != 0) may differ by this: a few
    #: steps whose u_e sits at a Voronoi boundary round the other way.
    flip_fraction: float = 0.02
    #: The certificate's least slack (Algorithm 2 tightens every row by ``rci_margin``, so
    #: the slack is of that size and moves with the facets by less than the margin); the
    #: signs must be equal.
    certificate_slack: float = DEFAULT.rci_margin
    #: max w'W*w over the error set (Corollary 2's test): W* is stable to ~1e-4 at the SDP
    #: solver's precision, and the error vertices are of unit scale.
    max_wWw: float = 1e-3


#: The tolerances a new code version's rows are held to.
AGREEMENT = RowAgreement()


def _runs(row: AtlasRow) -> dict[tuple[str, str], RunSummary]:
    return by_key(row.runs)


#: The claims whose verdict may be borderline, and the run field each is decided by
#: (rule, field): the naive rule's counts and the flip fraction. Not the design claims
#: (no count decides them) nor "W* keeps X / stays in C", which C's certificate
#: guarantees: one designed trial leaving C is a bug, never a tolerance.
_DECIDED_BY = {**{c: rf for c, rf in effects.MEASURED.items() if rf[0] == "naive"},
               "sign_flips_often": ("designed", "sign_flip_fraction")}
#: Verdicts one level apart: a count crossing one threshold of the claim's rule.
_ADJACENT = {frozenset({claims.PARTLY, claims.NOT_REPRODUCED}),
             frozenset({claims.PARTLY, claims.REPRODUCED})}


def borderline(old: AtlasRow | dict, new: AtlasRow | dict, tol: RowAgreement = AGREEMENT
               ) -> dict[str, list]:
    """The verdicts that changed only because a count moved within its tolerance across the
    claim's threshold: {claim: [old, new]}.

    A verdict read off a count is as stable as the count: "every naive trial violates X"
    turns from 'not reproduced' to 'partly' when one trial of 100 grazes X's edge (seen:
    `sobol_214`, whose C has 291 vertices on one machine and 236 on another at the same
    code, so one naive trial ends 0.25 m instead of 0.036 m outside X). Such a change is
    one level (partly and a neighbour), a count the claim reads moved, and none by more
    than ``tol.count`` trials (a flip fraction by more than ``tol.flip_fraction``). It is not a
    difference, and it is not silent: a refresh records it in the row and the report
    counts it."""
    old, new = AtlasRow.of(old), AtlasRow.of(new)
    va, vb = verdicts(old), verdicts(new)
    ra, rb = _runs(old), _runs(new)
    out = {}
    for c, (rule, field) in _DECIDED_BY.items():
        if va.get(c) == vb.get(c) or frozenset({va.get(c), vb.get(c)}) not in _ADJACENT:
            continue
        keys = [k for k in ra.keys() & rb.keys() if k[0] == rule]
        limit = tol.flip_fraction if field == "sign_flip_fraction" else tol.count
        moves = [abs(getattr(ra[k], field) - getattr(rb[k], field)) for k in keys]
        # The count moved (a verdict change over equal counts is a changed rule, not a
        # tolerance), and by no more than its tolerance.
        if moves and max(moves) > 0 and max(moves) <= limit:
            out[c] = [va.get(c), vb.get(c)]
    return out


def differences(old: AtlasRow | dict, new: AtlasRow | dict, tol: RowAgreement = AGREEMENT
                ) -> list[str]:
    """What differs between two computations of one configuration beyond ``tol`` (an
    empty list when they agree), each as a sentence naming the field and both values.
    A :func:`borderline` verdict change is not a difference. ``old`` and ``new`` are
    :class:`~softland.study.atlas.row.AtlasRow` or their JSON."""
    out: list[str] = []
    if not all(isinstance(r, (AtlasRow, dict)) for r in (old, new)):
        raise TypeError(f"old, new: two rows (AtlasRow or dicts), got {type(old).__name__} "
                        f"and {type(new).__name__}")
    old, new = AtlasRow.of(old), AtlasRow.of(new)
    if old.values != new.values:
        raise ValueError("old, new: rows of different configurations")
    if old.design != new.design:
        out.append(f"design: {old.design!r} -> {new.design!r}")
    if old.error_type != new.error_type:
        out.append(f"error: {old.error_type!r} -> {new.error_type!r}")
    if old.algorithm1_k != new.algorithm1_k:
        out.append(f"algorithm1_k: {old.algorithm1_k} -> {new.algorithm1_k}")
    va, vb = verdicts(old), verdicts(new)
    soft = borderline(old, new, tol)
    # A row written before the worst case was searched decides none of its claims: their
    # absence is the older version's, not a difference (AtlasRow.LATER).
    unsearched = set(claims.WORST_CASE_CLAIMS) if None in (old.worst_case, new.worst_case) \
        else set()
    for c in sorted((set(va) | set(vb)) - unsearched):
        if va.get(c) != vb.get(c) and c not in soft:
            out.append(f"verdict {c}: {va.get(c)!r} -> {vb.get(c)!r}")
    sa, sb = old.certificate_min_slack, new.certificate_min_slack
    if (sa is None) != (sb is None):
        out.append(f"certificate_min_slack: {sa} -> {sb}")
    elif sa is not None and ((sa >= 0) != (sb >= 0) or abs(sa - sb) > tol.certificate_slack):
        out.append(f"certificate_min_slack: {sa:.3e} -> {sb:.3e} (sign, or more than "
                   f"{tol.certificate_slack:g} apart)")
    wa, wb = old.max_wWw, new.max_wWw
    if (wa is None) != (wb is None) or (wa is not None and abs(wa - wb) > tol.max_wWw):
        out.append(f"max_wWw: {wa} -> {wb}")
    ra, rb = _runs(old), _runs(new)
    if ra.keys() != rb.keys():
        out.append(f"runs: {sorted(ra)} -> {sorted(rb)}")
    for k in sorted(ra.keys() & rb.keys()):
        a, b = ra[k], rb[k]
        name = "/".join(k)
        if a.trials != b.trials:
            out.append(f"{name} trials: {a.trials} -> {b.trials}")
        for c in COUNTS:
            if abs(a.count(c) - b.count(c)) > tol.count:
                out.append(f"{name} {c}: {a.count(c)} -> {b.count(c)} (more than {tol.count} "
                           "apart)")
        fa, fb = a.sign_flip_fraction, b.sign_flip_fraction
        if abs(fa - fb) > tol.flip_fraction:
            out.append(f"{name} sign_flip_fraction: {fa:.4f} -> {fb:.4f} (more than "
                       f"{tol.flip_fraction:g} apart)")
    return out
