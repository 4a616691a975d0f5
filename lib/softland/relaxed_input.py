"""Algorithm 1: the relaxed input set U that the MPC may request.

    U_0 = conv(Q)
    repeat
        W_k*  <- problem (10) with U = U_k
        W_k   <- error set (9) of the rule with weight W_k* on U_k
        U_{k+1} = conv(Q + W_k)
    until W_k not inside E(W_k*)

As printed the algorithm returns the U of the failing iteration; we return the last
U_k that passes ``W_k in E(W_k*)`` (Corollary 2 holds for it), and stop also at a
fixed point or after ``tol.max_algorithm1_iterations`` (see ``readings.READINGS``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from softland.polyhedra import Polytope
from softland.rounding import RoundingRule, validate_input_set
from softland.synthesis import (
    EllipsoidalDesign,
    InfeasibleDesignError,
    Template10,
    design_weight,
    likely_active_rows,
)
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT, Tolerances

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Iteration:
    """One pass of Algorithm 1."""

    k: int
    U: Polytope
    design: EllipsoidalDesign
    error_set: Polytope
    max_wWw: float
    contained: bool
    seconds: float

    def to_json(self) -> dict[str, object]:
        """The iteration as JSON (alpha*, log det Y, max w'W*w, containment)."""
        return {
            "k": self.k,
            "alpha": self.design.alpha,
            "logdet_Y": self.design.logdet_Y,
            "max_wWw": self.max_wWw,
            "contained": self.contained,
            "certificate_margin": self.design.certificate.margin,
            "sdp_solves": self.design.solves,
            "seconds": self.seconds,
            "U_vertices": self.U.vertices.tolist(),
            "W_star": self.design.W.tolist(),
            "alpha_curve": self.design.alpha_curve,
        }


@dataclass(frozen=True, eq=False)
class RelaxedInputSet:
    """Result of Algorithm 1: the chosen iteration and the full history."""

    Q: np.ndarray
    chosen: Iteration
    history: list[Iteration]
    stop_reason: str
    seconds: float

    @property
    def U(self) -> Polytope:
        """The relaxed input set U returned by Algorithm 1."""
        return self.chosen.U

    @property
    def design(self) -> EllipsoidalDesign:
        """The solution of problem (10) for the returned U (W*, P*, F*)."""
        return self.chosen.design

    @property
    def error_set(self) -> Polytope:
        """The error set (9) of the rule (7) with W* on the returned U."""
        return self.chosen.error_set

    @property
    def rule(self) -> RoundingRule:
        """The designed rounding rule (7) with W = W*."""
        return RoundingRule(self.Q, self.design.W)


def minkowski_hull(Q: np.ndarray, E: Polytope) -> Polytope:
    """conv(Q + E) for a finite Q and a polytope E: the hull of all sums of vertices."""
    return Polytope.from_vertices((Q[:, None, :] + E.vertices[None, :, :]).reshape(-1, Q.shape[1]))


def _excess(outer: Polytope, inner: Polytope) -> float:
    """Largest violation of ``outer``'s (unit-normal) rows by ``inner``'s vertices (>= 0)."""
    return float(max(0.0, np.max(inner.vertices @ outer.A.T - outer.b)))


def algorithm1(Q, systems: PolytopicSystem, X: Polytope,
               tol: Tolerances = DEFAULT) -> RelaxedInputSet:
    """Run Algorithm 1 and return the last relaxed input set that passes Corollary 2.

    Parameters
    ----------
    Q : array_like, shape (|Q|, m)
        The finite input set; 0 must lie in the interior of conv(Q).
    systems : PolytopicSystem
        Vertex systems (A_i, B_i) of the polytopic model (6).
    X : Polytope
        State constraint set (5); may be unbounded (only its rows enter (10)).
    tol : Tolerances
        Thresholds of the SDP (10), its line search and the containment test.

    Returns
    -------
    RelaxedInputSet
        Every iteration (U_k, the solution of (10), the error set (9) W_k and whether
        W_k lies in E(W_k*)), the chosen k and the reason the iteration stopped; ``U``,
        ``design`` and ``error_set`` are those of the chosen k, and ``rule`` is the
        rounding rule (7) with its W*.

    Raises
    ------
    InfeasibleDesignError
        If already U_0 = conv(Q) fails: the error set W_0 is not inside E(W_0*), or
        problem (10) is infeasible, so the paper's design gives no guarantee for Q.
    """
    t0 = time.perf_counter()
    Q = validate_input_set(Q, tol)
    U = Polytope.from_vertices(Q, tol)
    history: list[Iteration] = []
    stop = "max_iterations"
    template = Template10(systems, X)  # problem (10) compiled once for every U_k
    for k in range(tol.max_algorithm1_iterations):
        t = time.perf_counter()
        try:
            prev = history[-1].design if history else None
            design = design_weight(systems, X, U, tol,
                                   alpha_hint=prev.alpha if prev else None,
                                   working_hint=prev.working if prev else None,
                                   template=template,
                                   rows_hint=likely_active_rows(U, prev) if prev else None)
        except InfeasibleDesignError:
            if k == 0:
                raise
            stop = "sdp_infeasible"
            break
        E = RoundingRule(Q, design.W).error_set(U)
        contained, value = design.contains_errors(E.vertices, tol)
        history.append(Iteration(k, U, design, E, value, contained,
                                 time.perf_counter() - t))
        log.info("Algorithm 1, k=%d: alpha*=%.4f, log det Y=%.4f, max w'W*w=%.4f, contained=%s",
                 k, design.alpha, design.logdet_Y, value, contained)
        if not contained:
            stop = "error_set_not_contained"
            break
        U_next = minkowski_hull(Q, E)
        if _excess(U, U_next) <= tol.fixed_point:
            stop = "fixed_point"
            break
        U = U_next
    passing = [it for it in history if it.contained]
    if not passing:
        first = history[0]
        raise InfeasibleDesignError(
            f"Algorithm 1 fails at U_0 = conv(Q): max over the error set of w'W_0*w is "
            f"{first.max_wWw:.4f} > 1, so W_0 is not inside E(W_0*) (Corollary 2 does not apply)")
    return RelaxedInputSet(Q, passing[-1], history, stop, time.perf_counter() - t0)
