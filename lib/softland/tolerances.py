"""Every numerical threshold and solver default of softland, in one place.

Each field of :class:`Tolerances` carries, in its metadata, what it guards and why it
has the size it has, and whether the offline design depends on it (stage);
:func:`ledger` lists them for the report. Algorithms take a :class:`Tolerances`
argument (default :data:`DEFAULT`) instead of bare literals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields


def _offline(value, reason: str):
    """A threshold of the offline design (the cover, problem (10), Algorithms 1 and 2)."""
    return field(default=value, metadata={"reason": reason, "stage": "offline"})


def _online(value, reason: str):
    """A threshold of the online QP (11) only: changing it does not change the design."""
    return field(default=value, metadata={"reason": reason, "stage": "closed_loop"})


@dataclass(frozen=True)
class Tolerances:
    """Thresholds used by the geometry, the SDP (10), Algorithms 1 and 2 and the QP (11).

    Every field's reason is in its metadata (see :func:`ledger`).
    """

    geometry: float = _offline(
        1e-9,
        "Slack allowed in A x <= b when a point is declared inside a polytope "
        "(vertices and facets from Qhull are exact to ~1e-12 on the unit-scale sets "
        "used here; 1e-9 leaves three orders of margin).")
    duplicate: float = _offline(
        1e-11,
        "Relative distance below which two vertices reported by Qhull are one point.")
    duplicate_row: float = _offline(
        1e-11,
        "Distance (max-norm of [a, b], unit-norm a, relative to max(1, |b|)) below which two "
        "rows of an H-representation are one inequality and one is dropped. Algorithm 2 "
        "appends X's rows to a hull that reproduces some of them: the copies agree to "
        "7e-16 (tutorial) and 3e-15 (case study), distinct rows of the case study's C differ "
        "by 2e-4 or more.")
    interior: float = _offline(
        1e-9,
        "Minimum Chebyshev radius for '0 lies in the interior of conv(Q)'.")
    hull_lp: float = _offline(
        1e-9,
        "Residual allowed in the LP that writes a matrix as a convex combination of "
        "vertex matrices (HiGHS primal feasibility is 1e-7 by default; entries of the "
        "case-study matrices are of order 1e-3 to 1).")
    lmi_margin: float = _offline(
        1e-7,
        "Smallest eigenvalue, relative to the matrix norm, accepted for an LMI of "
        "problem (10) when it is re-evaluated at the returned solution. Clarabel solves "
        "to ~1e-8 relative gap; -1e-7 flags a solve that is wrong, not one that is "
        "merely on the boundary.")
    sdp_solver_eps: float = _offline(
        1e-9,
        "Clarabel's tol_gap_abs/tol_gap_rel/tol_feas.")
    sdp_active: float = _offline(
        1e-6,
        "Relative smallest eigenvalue below which an LMI (10b) counts as active at a "
        "solution of (10) and stays in the solver's working set (Problem10). Only the "
        "cost depends on it: an LMI outside the set is checked at every solution and "
        "added if violated (< 0). Active LMIs sit at ~-1e-10 at Clarabel's optimum, the "
        "nearest inactive ones at 3e-6 to 3e-5 on the case study.")
    sdp_retry_step_fraction: float = _offline(
        0.9,
        "Clarabel's max_step_fraction (default 0.99) for the one retry of a solve that "
        "stopped with a numerical error: the shorter step recovered every such alpha seen "
        "(e.g. 0.13 on the case study).")
    sdp_max_iter: int = _offline(
        200,
        "Clarabel iteration cap: a good alpha converges in ~20 iterations, so a run "
        "reaching 200 is a failed (infeasible or ill-posed) alpha.")
    alpha_grid: int = _offline(
        9,
        "Points of the coarse alpha grid that brackets the maximum of log det Y.")
    alpha_tol: float = _offline(
        5e-3,
        "Width of the final golden-section bracket on alpha (log det Y moves by ~1e-3 "
        "over 5e-3 of alpha near the optimum of the case study).")
    alpha_hint_radius: float = _offline(
        0.1,
        "Half-width of the first bracket around a hinted alpha (Algorithm 1 passes the "
        "previous alpha*, which moved by < 0.12 between iterations).")
    alpha_bounds: tuple[float, float] = _offline(
        (0.01, 0.99),
        "The open interval (0, 1) of (10b), kept away from its ends where one of the "
        "diagonal blocks of (10b) vanishes and the LMI has no interior.")
    containment: float = _offline(
        1e-9,
        "Slack in the test W inside E(W*) of Algorithm 1 (max w' W* w <= 1 + "
        "slack).")
    fixed_point: float = _offline(
        1e-6,
        "Algorithm 1 stops when U_{k+1} and U_k differ by less than this in Hausdorff "
        "distance (the inputs are of unit scale).")
    max_algorithm1_iterations: int = _offline(
        20,
        "Cap on Algorithm 1; the case study needs about five.")
    cover_safety: float = _offline(
        1e-3,
        "Relative enlargement of the curvature term of the polytopic cover (6), "
        "absorbing floating-point error in the second derivatives it uses (their "
        "finite-difference check agrees to ~1e-7 relative).")
    rci_margin: float = _offline(
        1e-3,
        "Tightening of every Pre row in Algorithm 2 (unit-norm rows, so metres or "
        "command units). It pays for the facet merging and the stopping tolerance "
        "below; measured certificate slack ~8e-4 with these three values.")
    rci_merge: float = _offline(
        5e-5,
        "Qhull centrum merge radius ('C' option) for the projected hull. Merged facets "
        "were measured to move by up to ~5x this; 2e-4 broke the certificate, no "
        "merging grew C to 870 facets.")
    rci_stop: float = _offline(
        5e-4,
        "Algorithm 2 stops when Omega_k lies within this of Omega_{k+1}.")
    rci_cut: float = _offline(
        1e-9,
        "Algorithm 2's incremental step (LiftedPolytope.cut), relative to the lifted "
        "vertices' scale: a vertex is cut off by a new row that exceeds it by more, a "
        "candidate vertex must satisfy every row to it, and a row counts as active at a "
        "vertex within 100 times it (looser only adds rows to the local intersection). "
        "Qhull's lifted vertices satisfy their rows to ~1e-12 relative; a face cut by "
        "less keeps its old vertex, a hull error far below rci_merge.")
    rci_cut_fraction: float = _offline(
        0.5,
        "Share of the lifted vertices cut off past which Algorithm 2 intersects all rows "
        "afresh instead of locally (the local intersection then has most of the rows).")
    rci_max_iterations: int = _offline(
        100,
        "Default cap on Algorithm 2's iterations for a caller that gives none; the case "
        "study gives a look-ahead horizon in seconds instead (CaseStudy.rci_horizon).")
    rci_max_facets: int = _offline(
        800,
        "Facets of Omega_k past which Algorithm 2 restarts with the coarse settings "
        "(rci_coarse): Qhull's time per iteration follows Omega's size (0.07 s at 175 "
        "facets, ~1 s at 1,000, 3-8 s at 2,800, measured at dt = 0.11 s, where the "
        "ledger's settings reach 800 facets in ~20 of the ~115 iterations needed); the "
        "baseline's C stays well below it (its count: design.json, algorithm2.facets).")
    rci_max_facets_coarse: int = _offline(
        2000,
        "Facets past which the coarse iteration gives up: Omega's description outgrows "
        "the method (measured: the coarse iteration at dt = 0.11 s reached its fixed "
        "point at ~1,300 facets).")
    rci_coarse: float = _offline(
        10.0,
        "Factor on rci_margin, rci_merge and rci_stop for the coarse iteration: the same "
        "ratios as the ledger's (so the certificate has the same headroom), and about half "
        "the facets at dt = 0.11 s (merging at 5e-4 against 5e-5), for a C smaller by "
        "about 1 cm (or 0.01 m/s).")
    lp_roundoff: float = _offline(
        1e-7,
        "Error accepted in an LP optimum that is exactly zero in exact arithmetic (C in "
        "X, where C carries the rows of X): HiGHS's primal feasibility tolerance is "
        "1e-7, and optima off by -5e-15 to -7e-9 were seen.")
    vertex_match: float = _offline(
        1e-9,
        "Distance, relative to max(1, max |x|), within which a vertex of Qhull's list is "
        "taken for an exact vertex of C when the certificate states whether that list was "
        "complete (VertexEnumeration.compare). Only that statement depends on it, not the "
        "verdict: the certificate checks the exact enumeration's vertices. On the case "
        "study's C (scale ~78) Qhull's vertices lie within 1.6e-11 of exact ones, and the "
        "exact vertices it misses are either within 1e-14 of a listed one (a merged "
        "near-duplicate, 9e-16 apart at the closest) or 0.6 m and more away (on a nearly "
        "straight edge).")
    qp_primal: float = _online(
        1e-9,
        "DAQP primal feasibility tolerance for the online QP (11).")
    osqp_eps: float = _online(
        1e-5,
        "OSQP absolute/relative tolerance (OSQP is first order: 1e-5 is already slow).")
    osqp_max_iter: int = _online(
        4000,
        "OSQP iteration cap: the case study's degenerate QPs needed ~3000 iterations; a "
        "capped iterate is checked and corrected like any other u0.")
    qp_check: float = _online(
        1e-9,
        "Violation of C_xu or U accepted in a returned u0 before it is corrected.")
    falsify_exit: float = _online(
        1e-7,
        "How far outside X or C (the margin, a distance for unit rows) a state of a "
        "worst-case search must lie to count as an exit (softland.falsify): a hundred times "
        "qp_check, by which a returned (x0, u0) may violate C_xu, so that a witness is a "
        "violation of the design and not of the QP's accuracy.")
    qp_kkt: float = _online(
        1e-8,
        "Residual of the KKT conditions (stationarity H z + f + G'lam = 0, lam >= 0, "
        "complementarity) accepted in a DAQP solution, relative to 1 + |F| |x0| (a bound on "
        "|f| = |F x0|, spectral and Euclidean norms): DAQP's "
        "active-set solutions meet them to ~1e-12 relative; a wrong answer misses by O(1).")
    qp_rounds: int = _online(
        12,
        "Cap on the rounds of constraint generation in one MPC step before the full QP is "
        "solved from scratch (exact either way): with the working set of qp_memory, 97-99 % "
        "of the case study's steps need 1-2 rounds (closed loop and random order, both "
        "tunings); the most seen was 8.")
    qp_memory: int = _online(
        50,
        "Pruning period of the MPC's working set: every qp_memory steps the rows not active "
        "since the last pruning leave it, so a row stays qp_memory to 2 qp_memory - 1 steps "
        "after it was last active (measured on the case study, slow tuning, rounds per "
        "step / rows kept: 1 step 1.4 / 12 in closed loop and 4.0 / 18 on states of C in "
        "random order; 50 steps 1.07 / 52 and 1.13 / 74; for ever 1.02 / 105 and 1.01 / "
        "137: a round costs about what 60 rows do, and 50 was fastest for both tunings).")
    simplex: float = _offline(
        1e-12,
        "Error allowed in sum(xi) = 1 for a point xi of the simplex of (6) (weights are "
        "built by the caller; 1e-12 admits round-off of a few dozen terms).")
    hull_lp_solver: float = _offline(
        1e-10,
        "HiGHS primal and dual feasibility tolerances of the LP that measures the distance "
        "of a model to the hull of the vertex systems: a hundred times tighter than "
        "hull_lp, which the LP's result is compared with.")
    monotone_slack: float = _offline(
        1e-12,
        "Slack in the test that F''(a) at the middle of the ratio box lies between its "
        "values at the ends (the cover's monotonicity argument); the entries are of unit "
        "scale and computed to ~1e-15.")
    symmetry: float = _offline(
        1e-10,
        "Relative asymmetry allowed in a user's weight W of the rule (7) (a W computed as "
        "an inverse is symmetric to ~1e-15 relative).")
    structural_zero: float = _offline(
        1e-12,
        "Relative size below which a second derivative of the ZOH in the cover is "
        "rounding noise of an exactly a-independent entry (seen: 5.6e-17 / 0.25).")

    #: The one threshold that may be 0: no facet merging in Algorithm 2's hulls.
    MAY_BE_ZERO = ("rci_merge",)

    def __post_init__(self) -> None:
        # A threshold <= 0 or NaN would not fail where it is read: it would make a test
        # never (or always) pass, or a log of it fail deep inside Algorithm 2.
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "alpha_bounds":
                lo, hi = value
                if not 0.0 < lo < hi < 1.0:
                    raise ValueError(f"alpha_bounds must satisfy 0 < lo < hi < 1; got {value!r}")
                continue
            floor_ok = value >= 0 if f.name in self.MAY_BE_ZERO else value > 0
            if isinstance(value, bool) or not (math.isfinite(value) and floor_ok):
                need = ">= 0" if f.name in self.MAY_BE_ZERO else "> 0"
                raise ValueError(f"tolerance {f.name} must be finite and {need}; got {value!r}")
            if isinstance(f.default, int) and int(value) != value:
                raise ValueError(f"tolerance {f.name} must be an integer; got {value!r}")


DEFAULT = Tolerances()


def ledger(tol: Tolerances = DEFAULT) -> list[dict[str, object]]:
    """Every tolerance with its value, stage and reason, in declaration order."""
    return [{"name": f.name, "value": getattr(tol, f.name), **f.metadata} for f in fields(tol)]


def offline(tol: Tolerances = DEFAULT) -> dict[str, object]:
    """The tolerances the offline design depends on (the inputs of its cache hash)."""
    return {f.name: getattr(tol, f.name) for f in fields(tol) if f.metadata["stage"] == "offline"}
