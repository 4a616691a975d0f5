"""The verdict rules: one function per claim of the paper, read from the data files.

Each rule takes the dictionaries of ``figures/data/design.json`` and/or
``figures/data/montecarlo.json`` (as :func:`softland.study.report.load` reads them) and
returns a :class:`Claim`: what the paper says, where it shows it, what we measured and
the verdict. The report, the README's claims block, the notebooks and the tests all
call these functions, so a verdict is decided in one place only.

Verdicts are ``"reproduced"``, ``"partly"`` or ``"not reproduced"``. The thresholds
that turn the paper's words into numbers ('often', 'partly') are ledger values
(``CaseStudy.often_fraction``, ``CaseStudy.sometimes_fraction``), read from the
parameters recorded in ``design.json``.
"""

from __future__ import annotations

from dataclasses import dataclass

REPRODUCED, PARTLY, NOT_REPRODUCED = "reproduced", "partly", "not reproduced"
TUNINGS = ("fast", "slow")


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


def run_row(mc: dict, rule: str, tuning: str, key: str = "runs") -> dict:
    """The Monte Carlo row of one (rule, tuning) in ``mc[key]``."""
    return next(r for r in mc[key] if r["rule"] == rule and r["tuning"] == tuning)


def _frac(row: dict, key: str) -> str:
    return f"{row[key]}/{row['trials']}"


def weight_exists(design: dict) -> Claim:
    """Corollary 2 / Fig. 1(c): problem (10) has a solution W* and W lies in E(W*)."""
    value = design["max_wWw"]
    return Claim("W* exists and W is inside E(W*) (Corollary 2)", "Fig. 1(c)",
                 f"max w'W*w = {value:.4f} over the vertices of W at k = "
                 f"{design['algorithm1_chosen_k']}",
                 REPRODUCED if value <= 1 else NOT_REPRODUCED)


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
                 measurement, REPRODUCED if slack >= 0 else NOT_REPRODUCED)


def designed_rule_keeps_constraints(mc: dict) -> Claim:
    """Fig. 2(a): with W* no trajectory leaves X (every trial of both tunings)."""
    des = [run_row(mc, "designed", t) for t in TUNINGS]
    return Claim("with W* no trajectory violates the constraints", "Fig. 2(a)",
                 f"violated X: {_frac(des[0], 'violated_X')} (fast), "
                 f"{_frac(des[1], 'violated_X')} (slow)",
                 count_verdict(sum(r["trials"] - r["violated_X"] for r in des),
                               sum(r["trials"] for r in des)))


def naive_rule_violates(mc: dict) -> Claim:
    """Fig. 2(b): with W = I every trajectory leaves X."""
    nai = [run_row(mc, "naive", t) for t in TUNINGS]
    return Claim("with W = I every trajectory violates the constraints", "Fig. 2(b)",
                 f"violated X: {_frac(nai[0], 'violated_X')} (fast), "
                 f"{_frac(nai[1], 'violated_X')} (slow); left C: {_frac(nai[0], 'left_C')}, "
                 f"{_frac(nai[1], 'left_C')}",
                 count_verdict(sum(r["violated_X"] for r in nai), sum(r["trials"] for r in nai)))


def sign_flips_often(design: dict, mc: dict) -> Claim:
    """Fig. 3: q_e 'often' has the opposite sign of u_e (the ledger's thresholds)."""
    flips = [run_row(mc, "designed", t)["electric_sign_flips"] for t in TUNINGS]
    often = design["parameters"]["often_fraction"]
    sometimes = design["parameters"]["sometimes_fraction"]
    verdict = (REPRODUCED if max(flips) >= often
               else PARTLY if max(flips) >= sometimes else NOT_REPRODUCED)
    return Claim("q_e often has the opposite sign of u_e", "Fig. 3",
                 f"{flips[0]:.1%} (fast) and {flips[1]:.1%} (slow) of the steps with "
                 f"u_e != 0; we read 'often' as >= {often:.0%}, 'partly' from {sometimes:.0%}",
                 verdict)


def all_claims(design: dict, mc: dict) -> list[Claim]:
    """Every claim, in the order of the report's claims table."""
    return [weight_exists(design), invariant_set_certified(design),
            designed_rule_keeps_constraints(mc), naive_rule_violates(mc),
            sign_flips_often(design, mc)]


def summary(claims: list[Claim]) -> str:
    """The bullets of the report's summary and of the README's claims block."""
    return "\n".join(c.summary() for c in claims)
