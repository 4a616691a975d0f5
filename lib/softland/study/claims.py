"""The verdict rules: one function per claim of the paper, read from the data files.

The design's rules take the dictionary of ``figures/data/design.json`` (as
:func:`softland.study.report.load` reads it), or its numbers (:func:`weight_verdict`,
:func:`certificate_verdict`); the Monte Carlo's rules take the runs' counts: a mapping
(controller, tuning) -> :class:`~softland.study.summary.RunSummary` (:func:`runs` reads it
from ``montecarlo.json``, the atlas's rows carry it), and the name of the count that
reads "violates the constraints" (``violated_X`` by default; the atlas also reads
``violated_X_visible`` and ``left_C``). Each returns a :class:`Claim`: what the paper
says, where it shows it, what we measured and the verdict. The report, the README's
claims block, the notebooks, the atlas and the tests all call these functions, so a
verdict is decided in one place only.

Verdicts are ``"reproduced"``, ``"partly"`` or ``"not reproduced"``. The thresholds
that turn the paper's words into numbers ('often', 'partly') are ledger values
(``CaseStudy.often_fraction``, ``CaseStudy.sometimes_fraction``), read from the
parameters recorded in ``design.json``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from softland.study.summary import RunSummary, by_key
from softland.study.trials import TUNINGS

REPRODUCED, PARTLY, NOT_REPRODUCED = "reproduced", "partly", "not reproduced"
#: The runs the Monte Carlo claims read: (controller, tuning) -> summary.
Runs = Mapping[tuple[str, str], RunSummary]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper with our measurement and verdict.

    Attributes
    ----------
    claim : str
        The paper's claim, in our words.
    evidence : str
        Where the paper shows it (a figure).
    measurement : str
        What we measured, with the numbers (from the data files).
    verdict : str
        ``"reproduced"``, ``"partly"`` or ``"not reproduced"``.
    """

    claim: str
    evidence: str
    measurement: str
    verdict: str

    @property
    def reproduced(self) -> bool:
        """True if the verdict is 'reproduced'."""
        return self.verdict == REPRODUCED

    def row(self) -> list[str]:
        """The claim as a row of the report's claims table."""
        return [self.claim, self.evidence, self.measurement, self.verdict]

    def summary(self) -> str:
        """The claim as a bullet of the report's summary and the README."""
        return f"- **{self.verdict}** — {self.claim}: {self.measurement}."


def count_verdict(count: int, total: int) -> str:
    """'reproduced' if the claim holds in all ``total`` trials, 'partly' in some, else not.

    Examples
    --------
    >>> count_verdict(200, 200), count_verdict(1, 200), count_verdict(0, 200)
    ('reproduced', 'partly', 'not reproduced')
    """
    return REPRODUCED if count == total else (PARTLY if count > 0 else NOT_REPRODUCED)


def runs(mc: dict, key: str = "runs") -> dict[tuple[str, str], RunSummary]:
    """The runs of ``montecarlo.json`` (``mc[key]``: ``runs`` or ``runs_time_varying``) as
    the claims' rules read them."""
    return by_key(mc[key])


def _frac(run: RunSummary, count: str) -> str:
    return f"{run.count(count)}/{run.trials}"


def weight_verdict(max_wWw: float) -> str:
    """Corollary 2's test on its number: W inside E(W*) iff max w'W*w <= 1."""
    return REPRODUCED if max_wWw <= 1 else NOT_REPRODUCED


def certificate_verdict(min_slack: float) -> str:
    """Prop. 4's test on its number: C certified iff the certificate's least slack >= 0."""
    return REPRODUCED if min_slack >= 0 else NOT_REPRODUCED


def weight_exists(design: dict) -> Claim:
    """Corollary 2 / Fig. 1(c): problem (10) has a solution W* and W lies in E(W*)."""
    value = design["max_wWw"]
    return Claim("W* exists and W is inside E(W*) (Corollary 2)", "Fig. 1(c)",
                 f"max w'W*w = {value:.4f} over the vertices of W at k = "
                 f"{design['algorithm1_chosen_k']}", weight_verdict(value))


def invariant_set_certified(design: dict) -> Claim:
    """Prop. 4: Algorithm 2's C is robust control invariant (its certificate's slack >= 0)."""
    a2 = design["algorithm2"]
    cert = a2["certificate"]
    slack = cert["min_slack"]
    if cert.get("vertex_enumeration"):  # every vertex of C's rows, enumerated exactly
        measurement = (f"certificate smallest slack {slack:.2e} over all {cert['vertices']} "
                       "vertices (exact enumeration)")
    else:  # a certificate over Qhull's vertex list (before softland.vertex_enumeration)
        measurement = f"certificate smallest slack {slack:.2e} over {a2['vertices']} vertices"
    exact = design.get("exact_certificate")
    if exact:  # the rational recheck of softland.exact, over C's exact vertex set
        measurement += (f"; exact recheck: {'invariant' if exact['invariant'] else 'NOT invariant'}"
                     f" at all {exact['vertices']} exact vertices (least slack "
                     f"{exact['min_slack']:.2e})")
        slack = min(slack, exact["min_slack"])
    return Claim("C is a robust control invariant set (Prop. 4)", "Fig. 2 (a plot)",
                 measurement, certificate_verdict(slack))


def designed_rule_keeps_constraints(runs: Runs, count: str = "violated_X") -> Claim:
    """Fig. 2(a): with W* no trajectory violates the constraints (every trial of both
    tunings); ``count`` names the trials that violate them."""
    des = [runs[("designed", t)] for t in TUNINGS]
    return Claim("with W* no trajectory violates the constraints", "Fig. 2(a)",
                 f"{_READ.get(count, count)}: {_frac(des[0], count)} (fast), "
                 f"{_frac(des[1], count)} (slow)",
                 count_verdict(sum(r.trials - r.count(count) for r in des),
                               sum(r.trials for r in des)))


def naive_rule_violates(runs: Runs, count: str = "violated_X") -> Claim:
    """Fig. 2(b): with W = I every trajectory violates the constraints; ``count`` names the
    trials that violate them."""
    nai = [runs[("naive", t)] for t in TUNINGS]
    return Claim("with W = I every trajectory violates the constraints", "Fig. 2(b)",
                 f"{_READ.get(count, count)}: {_frac(nai[0], count)} (fast), "
                 f"{_frac(nai[1], count)} (slow); left C: {_frac(nai[0], 'left_C')}, "
                 f"{_frac(nai[1], 'left_C')}",
                 count_verdict(sum(r.count(count) for r in nai), sum(r.trials for r in nai)))


#: How a measurement names the count it reads.
_READ = {"violated_X": "violated X", "violated_X_visible": "violated X visibly",
         "left_C": "left C"}


def sign_flips_often(design: dict, runs: Runs) -> Claim:
    """Fig. 3: q_e 'often' has the opposite sign of u_e (the ledger's thresholds)."""
    flips = [runs[("designed", t)].sign_flip_fraction for t in TUNINGS]
    often = design["parameters"]["often_fraction"]
    sometimes = design["parameters"]["sometimes_fraction"]
    verdict = (REPRODUCED if max(flips) >= often
               else PARTLY if max(flips) >= sometimes else NOT_REPRODUCED)
    return Claim("q_e often has the opposite sign of u_e", "Fig. 3",
                 f"{flips[0]:.1%} (fast) and {flips[1]:.1%} (slow) of the steps with "
                 f"u_e != 0; we read 'often' as >= {often:.0%}, 'partly' from {sometimes:.0%}",
                 verdict)


#: The readings of "every trajectory" a worst-case claim names, in the report's words.
WORST_READINGS = {"fixed": "one plant per trial", "varying": "a plant per step in the box",
                  "cover": "the cover's vertex systems per step"}


def _wc(wc: dict, rule: str, tuning: str, reading: str) -> dict:
    return next(r for r in wc["rows"] if r["controller"] == rule and r["tuning"] == tuning
                and r["reading"] == reading)


def designed_rule_worst_case(design: dict, wc: dict) -> Claim:
    """Fig. 2(a) in the worst case: with W* no trajectory leaves X under any realization.
    Proven by the certificate (Prop. 4) for every realization sequence of the cover, and
    unfalsified by the worst-case search (:mod:`softland.study.worst_case`) under every
    reading; a witness would contradict the certificate: 'not reproduced'."""
    rows = [r for r in wc["rows"] if r["controller"] == "designed"]
    left_C = sum(r["witness_C"] for r in rows)
    steps = sum(r["steps"] for r in rows)
    certified = design["algorithm2"]["certificate"]["min_slack"] >= 0
    verdict = REPRODUCED if certified and left_C == 0 else NOT_REPRODUCED
    return Claim("with W* no trajectory violates the constraints, in the worst case",
                 "Fig. 2(a)", f"certificate {'holds' if certified else 'fails'}; the search "
                 f"found no realization that leaves C from any of {rows[0]['starts']} starts "
                 f"under any of {len(WORST_READINGS)} readings ({steps:,} steps simulated)"
                 if left_C == 0 else f"{left_C} searches left C", verdict)


def naive_rule_worst_case(wc: dict, reading: str = "fixed") -> Claim:
    """Fig. 2(b) in the worst case: with W = I every trajectory violates the constraints,
    read as "from every start some realization of ``reading`` drives it out of X":
    reproduced when a witness exists from every start of both tunings, partly from some."""
    rows = [_wc(wc, "naive", t, reading) for t in TUNINGS]
    found = [f"{r['witness_X']}/{r['starts']}" for r in rows]
    others = "; ".join(
        f"{WORST_READINGS[g]}: " + ", ".join(f"{_wc(wc, 'naive', t, g)['witness_X']}/"
                                             f"{_wc(wc, 'naive', t, g)['starts']}"
                                             for t in TUNINGS)
        for g in WORST_READINGS if g != reading)
    return Claim("with W = I every trajectory violates the constraints, in the worst case",
                 "Fig. 2(b)", f"starts from which a realization ({WORST_READINGS[reading]}) "
                 f"leaves X: {found[0]} (fast), {found[1]} (slow); {others}",
                 count_verdict(sum(r["witness_X"] for r in rows),
                               sum(r["starts"] for r in rows)))


#: Each worst-case claim's name (the atlas's and the readings map's) -> the rule it is
#: about and the reading of "every trajectory" it is judged under (None: the designed
#: rule's claim, which every reading's witness contradicts).
WORST_CASE_CLAIMS = {
    "designed_keeps_X_worst": ("designed", None),
    **{f"naive_violates_X_worst{'' if reading == 'fixed' else '_' + reading}": ("naive", reading)
       for reading in WORST_READINGS},
}


def worst_case_verdicts(design: dict, wc: dict) -> dict[str, str]:
    """The verdict of every claim of :data:`WORST_CASE_CLAIMS`, by name."""
    return {name: (designed_rule_worst_case(design, wc) if rule == "designed"
                   else naive_rule_worst_case(wc, reading)).verdict
            for name, (rule, reading) in WORST_CASE_CLAIMS.items()}


def worst_case_claims(design: dict, wc: dict | None) -> list[Claim]:
    """The two claims about every trajectory, judged in the worst case (none without
    ``worst_case.json``)."""
    if wc is None:
        return []
    return [designed_rule_worst_case(design, wc), naive_rule_worst_case(wc)]


def all_claims(design: dict, mc: dict) -> list[Claim]:
    """Every claim, in the order of the report's claims table, from ``design.json`` and
    ``montecarlo.json``'s fixed-realization runs."""
    fixed = runs(mc)
    return [weight_exists(design), invariant_set_certified(design),
            designed_rule_keeps_constraints(fixed), naive_rule_violates(fixed),
            sign_flips_often(design, fixed)]


def summary(claims: list[Claim]) -> str:
    """The bullets of the report's summary and of the README's claims block."""
    return "\n".join(c.summary() for c in claims)
