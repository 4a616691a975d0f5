"""The robust control invariant set C: Pre (12), Algorithm 2, its certificate, C_xu (13).

For vertex systems (A_i, B_i), relaxed inputs u in U and rounding errors w in the
error polytope W (9), the predecessor operator (12) is

    Pre(Omega) = {x : exists u in U, A_i x + B_i u - B_i w + d in Omega
                      for all i, all w in W and all d in D}.

``D`` is an optional additive box. softland uses it to run Pre on a few vertex
systems while keeping the guarantee for a larger cover: :func:`reduce_cover` writes
every dropped vertex system as a convex combination of the kept ones plus a residual,
and bounds the residual's effect on the successor over a bounded state domain and the
inputs Q by the box D (with D = 0 this is exactly (12)).

Algorithm 2 iterates Omega_{k+1} = Pre(Omega_k) ∩ Omega_k from Omega_0 = X_rci. Every
Pre row is tightened by ``tol.rci_margin``; this margin pays for Qhull's facet merging
(which keeps the facet count bounded) and for stopping at a fixed point met only to
``tol.rci_stop``. The returned set is then checked by an independent certificate: its
vertices are enumerated from its rows in exact arithmetic (adjacency pivots,
:mod:`softland.vertex_enumeration`: a list that cannot miss a vertex, unlike Qhull's),
and for every vertex v an LP finds u in U with H_C (A_i v + B_i u - B_i w) + h_D(H_C)
<= K_C for every i and every vertex w of W; only certified sets are returned.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import highspy
import numpy as np
from scipy.optimize import linprog

from softland.polyhedra import (
    GeometryError,
    Polytope,
    distinct_index,
    distinct_points,
    distinct_rows,
    hull_of_points,
    intersect_halfspaces,
)
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT, Tolerances
from softland.vertex_enumeration import enumerate_vertices

log = logging.getLogger(__name__)


class InvarianceError(RuntimeError):
    """Algorithm 2 did not produce a certified robust control invariant set."""


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """Vertex systems used by Pre, with the additive box D that covers the dropped ones.

    Attributes
    ----------
    systems : PolytopicSystem
        The kept vertex systems.
    D : (n,) array
        Half-widths of the additive box: the successor of any realization of the full
        cover is in conv{A_i x + B_i q : kept i} + [-D, D] for x in the state domain and
        q in the input domain given to :func:`reduce_cover`.
    max_residual : float
        Largest entry of the residual matrices (0 if nothing was dropped).
    """

    systems: PolytopicSystem
    D: np.ndarray
    max_residual: float = 0.0

    @classmethod
    def exact(cls, systems: PolytopicSystem) -> ReducedModel:
        """All systems kept, no residual (D = 0)."""
        return cls(systems, np.zeros(systems.n))

    def to_json(self) -> dict[str, object]:
        """Number of kept systems, the box D and the largest residual, as JSON."""
        return {"n_systems": len(self.systems), "D": self.D.tolist(),
                "max_residual": self.max_residual}


def reduce_cover(cover: PolytopicSystem, keep, state_domain: Polytope,
                 input_domain: Polytope) -> ReducedModel:
    """Keep the vertex systems ``keep`` of ``cover``; bound the others by an additive box.

    Each dropped system j is written as sum_i lambda_ji (A_i, B_i) + (dA_j, dB_j) with
    the residual of least max-norm (an LP); then for x in ``state_domain`` and q in
    ``input_domain`` (both bounded) row r of the successor error is at most
    D_r = max_j max_{+-} [h_X(+-dA_j[r]) + h_Q(+-dB_j[r])].

    Parameters
    ----------
    cover : PolytopicSystem
        All vertex systems of (6).
    keep : sequence of int
        Indices of the systems Pre (12) runs on; keeping all gives D = 0.
    state_domain, input_domain : Polytope
        Bounded sets that contain every state and implemented input the guarantee is
        needed for (X_rci and conv(Q) in the case study).

    Returns
    -------
    ReducedModel
        The kept systems, the box D and the largest residual.
    """
    keep = np.asarray(keep, dtype=int)
    kept = PolytopicSystem(cover.A[keep], cover.B[keep])
    if state_domain.vertices is None or input_domain.vertices is None:
        raise ValueError("reduce_cover needs bounded state and input domains")
    D = np.zeros(cover.n)
    worst = 0.0
    for j in np.setdiff1d(np.arange(len(cover)), keep):
        _, lam = kept.hull_residual(cover.A[j], cover.B[j])
        dA = cover.A[j] - np.tensordot(lam, kept.A, 1)
        dB = cover.B[j] - np.tensordot(lam, kept.B, 1)
        worst = max(worst, float(np.max(np.abs(np.hstack([dA, dB])))))
        for sign in (1.0, -1.0):
            bound = state_domain.support(sign * dA) + input_domain.support(sign * dB)
            D = np.maximum(D, bound)
    return ReducedModel(kept, D, worst)


def _error_support(H: np.ndarray, B: np.ndarray, W: Polytope | None) -> np.ndarray:
    """max over w in W of -H B w, row by row (from the vertices of W; 0 if W is None)."""
    if W is None:
        return np.zeros(len(H))
    return np.max(-(H @ B) @ W.vertices.T, axis=1)


def lift_rows(H: np.ndarray, K: np.ndarray, model: ReducedModel, W: Polytope | None,
              margin: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows in (x, u) of the successors (12) of the state rows H x <= K, then of the
    rows themselves (unit rows): for each vertex system i,
    H A_i x + H B_i u <= K - max_w(-H B_i w) - |H| D - margin, and H x <= K."""
    hD = np.abs(H) @ model.D
    rows, rhs = [], []
    for A, B in zip(model.systems.A, model.systems.B):
        rows.append(np.hstack([H @ A, H @ B]))
        rhs.append(K - _error_support(H, B, W) - hD - margin)
    Al, bl = np.vstack(rows), np.concatenate(rhs)
    norms = np.linalg.norm(Al, axis=1)
    As, bs = _lift_state(H, K, m)
    return np.vstack([Al / norms[:, None], As]), np.r_[bl / norms, bs]


def _lift_state(H: np.ndarray, K: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows H x <= K in (x, u) (unit rows)."""
    norms = np.linalg.norm(H, axis=1)
    return np.hstack([H, np.zeros((len(K), m))]) / norms[:, None], K / norms


def _lift_U(U: Polytope, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of u in U in (x, u) (unit rows)."""
    Al = np.hstack([np.zeros((len(U.b), n)), U.A])
    norms = np.linalg.norm(Al, axis=1)
    return Al / norms[:, None], U.b / norms


def predecessor_lifted(Omega: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
                       margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Rows of {(x, u) : x in Omega, u in U, successors in Omega - margin} in R^{n+m}.

    Pre(Omega) ∩ Omega (12) is the projection of this set onto x. The successor rows of
    every vertex system come first, then U's rows, then Omega's.
    """
    n, m = model.systems.n, model.systems.m
    Al, bl = lift_rows(Omega.A, Omega.b, model, W, margin, m)
    k = len(Omega.b)
    Au, bu = _lift_U(U, n)
    return np.vstack([Al[:-k], Au, Al[-k:]]), np.r_[bl[:-k], bu, bl[-k:]]


def _project(V: np.ndarray, X: Polytope, tol: Tolerances) -> Polytope:
    """The hull of the lifted vertices' x-parts (merged), with the rows of X kept exactly.

    The hull is taken with facet merging ``tol.rci_merge``; the rows of X are appended
    exactly, so the result lies in X whatever the merging did (a hull facet that
    reproduces a row of X is then there twice; :func:`algorithm2` keeps one).
    """
    n = X.dim
    A, b = hull_of_points(V[:, :n], merge=tol.rci_merge, tol=tol)
    A, b = np.vstack([A, X.A]), np.r_[b, X.b]
    # A bounded X (X_rci in Algorithm 2) bounds the result: skip the recession test.
    V, rows = intersect_halfspaces(A, b, tol, check_bounded=X.vertices is None)
    # Keep the rows of X even where Qhull's dual hull calls one redundant because a
    # merged facet nearly coincides with it: then C lies in X exactly.
    rows = np.union1d(rows, np.arange(len(b) - len(X.b), len(b)))
    return Polytope(A[rows], b[rows], V)


def predecessor(Omega: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
                X: Polytope, tol: Tolerances = DEFAULT, margin: float | None = None) -> Polytope:
    """One step of Algorithm 2: Pre(Omega) ∩ Omega with the rows of X kept exactly.

    The lifted polytope's vertices (Qhull halfspace intersection of all its rows) are
    projected onto x and their hull taken with facet merging ``tol.rci_merge``
    (:func:`_project`). :class:`LiftedPolytope` computes the same vertices from the
    previous iterate's; this full intersection is its fallback and its reference.
    """
    margin = tol.rci_margin if margin is None else margin
    Al, bl = predecessor_lifted(Omega, model, U, W, margin)
    # Bounded by construction: the lifted rows include those of Omega and of U.
    V, _ = intersect_halfspaces(Al, bl, tol, rows=False, check_bounded=False)
    return _project(V, X, tol)


def _grid(M: np.ndarray, tol: Tolerances) -> np.ndarray:
    """The rows [a, b] of M rounded to a grid of ``tol.duplicate_row`` (as int64)."""
    return np.round(M / tol.duplicate_row).astype(np.int64)


@dataclass(frozen=True, eq=False)
class LiftedPolytope:
    """The lifted polytope P of an iterate of Algorithm 2, carried to the next iterate.

    P = {(x, u) : x in Omega, u in U, A_i x + B_i u - B_i w + d in Omega - margin for all
    i, w, d} (:func:`predecessor_lifted`) in R^{n+m}, as its rows ``A, b`` (unit rows; the
    first ``bounding`` are U's and X_rci's, which keep every local step bounded), its
    distinct vertices ``V`` and the rows ``[H, K]`` of the Omega rows lifted so far.

    **The update** (:meth:`cut`). If Omega' ⊆ Omega, the set {(x, u) : successors in
    Omega' - margin} lies in the one for Omega (each row is A_i x + B_i u + E ⊆ a halfspace
    of Omega', with E = -B_i W ⊕ D ⊕ margin-ball, a statement about the set Omega' alone,
    monotone in it). So P' = P ∩ S, where S are the rows lifted from the facets of Omega'
    that P does not carry yet: the lifted rows of Omega's other facets are implied.

    The vertices of P ∩ S: a vertex of P that satisfies every row of S stays a vertex
    (its active rows only grow). A new vertex w lies in the relative interior of a face F
    of P with dim F >= 1 (w is not a vertex of P). The rows of S active at w pin w inside
    F, so one of them, s, is not constant on F; s(w) = b_s with w inside F, so s > b_s
    at some point of F, hence at a vertex v of F, which S therefore cuts off. F is cut
    out of P by rows active at v. So w's active rows all lie among: the rows of P active
    at a cut vertex, and S. The polytope L of those rows (with the bounding rows) contains
    P ∩ S, and w is a vertex of L; a vertex of L that satisfies every row of P ∩ S and has
    a row of S active is a vertex of P ∩ S. One halfspace intersection of L (usually a
    few hundred rows about the cut) therefore finds every new vertex; the surviving
    vertices need none.

    Tolerances (``tol.rci_cut``, relative to the vertices' scale at :meth:`full`, held
    while P is carried): a vertex is cut if a row of S exceeds it by more than the
    tolerance, a row is active at a vertex within 100 times it (a looser test only adds
    rows to L, which cannot lose a vertex), and a candidate must satisfy every row
    within it. A face that S cuts by less than the tolerance keeps its old vertex: after
    that step the vertex set's hull contains P ∩ S and lies within the tolerance of it,
    but V is no longer exactly P's vertex set, and from then on the argument above holds
    to the 100-fold activity margin rather than exactly (measured on small plants
    without merging: the iterates stay within ~1 times the tolerance of the full
    intersection's, without growing). The carried per-row counts all use that one
    activity distance. Neither can certify a wrong set: the certificate enumerates C's
    vertices from its rows afresh.

    Omega' ⊆ Omega holds only up to Qhull's facet merging (``tol.rci_merge``): a facet
    of Omega that merging replaced by one slightly outside it keeps its lifted rows, so
    P ∩ S is then slightly smaller than the full intersection of Omega''s lifted rows
    (about the merge radius), never larger. The certificate decides on the final C.
    """

    A: np.ndarray
    b: np.ndarray
    V: np.ndarray
    lifted: np.ndarray
    bounding: int
    #: Per row, the vertices it is active at (within the activity tolerance). A row
    #: (beyond the bounding ones) active at none is redundant, since every facet of a
    #: bounded polytope holds vertices, and is dropped.
    count: np.ndarray
    #: The vertices' scale at :meth:`full`, which the cut and activity tolerances are
    #: relative to; held fixed while P is carried, so every count is taken at one
    #: activity distance (a count made at one and decremented at another could drop a
    #: row that still holds a vertex).
    scale: float

    @classmethod
    def full(cls, Omega: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
             X: Polytope, margin: float, tol: Tolerances = DEFAULT) -> LiftedPolytope:
        """P of ``Omega`` by one halfspace intersection of all its rows (the reference)."""
        n, m = model.systems.n, model.systems.m
        Au, bu = _lift_U(U, n)
        Ax, bx = _lift_state(X.A, X.b, m)
        Ao, bo = lift_rows(Omega.A, Omega.b, model, W, margin, m)
        A, b = np.vstack([Au, Ax, Ao]), np.r_[bu, bx, bo]
        # Omega carries X's rows bit for bit (_project appends them): one copy of each.
        _, first = np.unique(np.c_[A, b], axis=0, return_index=True)
        first = np.sort(first)
        A, b = A[first], b[first]
        # Bounded by construction: the rows include those of X and of U.
        V, _ = intersect_halfspaces(A, b, tol, rows=False, check_bounded=False)
        V = distinct_points(V, tol)
        scale = max(1.0, float(np.max(np.abs(V))))
        _, count = _scan(V, A, b, np.inf, _ACTIVE * tol.rci_cut * scale)
        return cls(A, b, V, np.c_[Omega.A, Omega.b], len(bu) + len(X.b), count,
                   scale)._tidy()

    def activity(self, tol: Tolerances = DEFAULT) -> float:
        """The distance within which a row counts as active at a vertex (see the class)."""
        return _ACTIVE * tol.rci_cut * self.scale

    def _tidy(self) -> LiftedPolytope:
        """Without the redundant rows (beyond the bounding ones): those active at no vertex."""
        keep = (self.count > 0) | (np.arange(len(self.b)) < self.bounding)
        if np.all(keep):
            return self
        return dataclasses.replace(self, A=self.A[keep], b=self.b[keep],
                                   count=self.count[keep])

    def new_rows(self, Omega: Polytope, tol: Tolerances = DEFAULT) -> np.ndarray:
        """Indices of Omega's rows that P has not lifted (equal on a grid of
        ``tol.duplicate_row``; a copy that falls into the next cell is lifted twice, which
        adds rows that cut nothing)."""
        lifted = {row.tobytes() for row in _grid(self.lifted, tol)}
        keys = _grid(np.c_[Omega.A, Omega.b], tol)
        return np.asarray([i for i, row in enumerate(keys) if row.tobytes() not in lifted],
                          dtype=int)

    def cut(self, Omega: Polytope, model: ReducedModel, W: Polytope | None, margin: float,
            tol: Tolerances = DEFAULT) -> tuple[LiftedPolytope | None, dict[str, object]]:
        """P' of ``Omega`` (⊆ the Omega P was lifted from) as P ∩ S (see the class).

        Returns P' and what the step did (``method``: "kept" or "cut"), or None and
        ``method`` "full" with the reason where the caller is to intersect all rows
        afresh: more than ``tol.rci_cut_fraction`` of the vertices are cut (the full
        intersection is then cheaper), or the local intersection fails (Qhull is not
        joggled here: a joggled step can lose vertices).
        """
        new = self.new_rows(Omega, tol)
        m = self.V.shape[1] - Omega.dim
        if len(new) == 0:
            return self, {"method": "kept", "new_rows": 0, "cut_vertices": 0}
        SA, Sb = lift_rows(Omega.A[new], Omega.b[new], model, W, margin, m)
        eps, act = tol.rci_cut * self.scale, self.activity(tol)
        info = {"new_rows": len(new)}
        # A share estimated on every k-th vertex first: a step bound to fall back then
        # skips the full scan (a third of a full intersection's time).
        k = max(1, len(self.V) // _SAMPLE)
        if k > 1:
            share = float(np.mean(_scan(self.V[::k], SA, Sb, eps, act)[0] > eps))
            if share > tol.rci_cut_fraction + 0.1:
                return None, {**info, "method": "full", "cut_share": share,
                              "why": "most vertices cut (estimated on a sample)"}
        over, count_S = _scan(self.V, SA, Sb, eps, act)
        cut = over > eps
        info["cut_vertices"] = int(cut.sum())
        lifted = np.vstack([self.lifted, np.c_[Omega.A[new], Omega.b[new]]])
        A, b = np.vstack([self.A, SA]), np.r_[self.b, Sb]
        if not cut.any():
            P = LiftedPolytope(A, b, self.V, lifted, self.bounding, np.r_[self.count, count_S],
                               self.scale)
            return P._tidy(), {**info, "method": "kept"}
        if cut.sum() > tol.rci_cut_fraction * len(self.V):
            return None, {**info, "method": "full", "why": "most vertices cut"}
        _, on_cut = _scan(self.V[cut], self.A, self.b, np.inf, act)
        local = np.union1d(np.arange(self.bounding), np.flatnonzero(on_cut))
        LA, Lb = np.vstack([self.A[local], SA]), np.r_[self.b[local], Sb]
        try:
            C, _ = intersect_halfspaces(LA, Lb, tol, rows=False, check_bounded=False,
                                        joggle=False)
        except GeometryError as err:
            # Qhull's first line names the error; the rest is its diagnostic dump.
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            return None, {**info, "method": "full", "why": f"local intersection: {first}"}
        C = distinct_points(C, tol)
        C = C[np.max(C @ SA.T - Sb, axis=1) >= -eps]  # some row of S active
        kept = self.V[~cut]
        idx = distinct_index(np.vstack([kept, C]), tol)
        C = C[idx[idx >= len(kept)] - len(kept)]  # not a copy of a kept vertex
        worst, count_C = _scan(C, A, b, eps, act)
        C = C[worst <= eps]  # in P ∩ S (count_C counts these only)
        count = np.r_[self.count - on_cut, count_S] + count_C
        P = LiftedPolytope(A, b, np.vstack([kept, C]), lifted, self.bounding, count,
                           self.scale)
        info.update(method="cut", local_rows=len(Lb), new_vertices=len(C))
        return P._tidy(), info


#: Vertices per block of :func:`_scan` (a block's row values stay in the cache: 5x
#: faster than one product over 30,000 vertices and 1,000 rows) and the sample size of
#: :meth:`LiftedPolytope.cut`'s estimate.
_BLOCK, _SAMPLE = 256, 2048


def _scan(V: np.ndarray, A: np.ndarray, b: np.ndarray, eps: float, act: float
          ) -> tuple[np.ndarray, np.ndarray]:
    """Per point of V the largest row value max(A v - b), and per row the points with
    that value at most ``eps`` at which the row is active (A v - b >= -act)."""
    worst, count = np.empty(len(V)), np.zeros(len(b), dtype=int)
    for i in range(0, len(V), _BLOCK):
        M = V[i:i + _BLOCK] @ A.T
        M -= b
        mx = M.max(axis=1)
        worst[i:i + _BLOCK] = mx
        count += np.count_nonzero((M >= -act) & (mx <= eps)[:, None], axis=0)
    return worst, count


#: A row counts as active at a vertex within this many times ``tol.rci_cut`` (see
#: :class:`LiftedPolytope`: a looser test only adds rows to the local intersection).
_ACTIVE = 100.0


@dataclass(frozen=True, eq=False)
class InvarianceCertificate:
    """Per-vertex slacks of the invariance LP and the containment C in X.

    ``slack[j]`` is the largest s such that some u in U puts every successor of vertex
    ``points[j]`` (all vertex systems, all vertices of W, the box D) inside C with every
    row of C satisfied with margin s (rows of unit norm). C is robust control invariant
    iff ``min_slack >= 0``; ``X_slack`` is min over rows of X of (k - max over C of h'x).

    ``points`` are all vertices of C's rows, found by an exact enumeration
    (``enumeration``: method, count, degeneracy), so the verdict does not rest on a
    floating-point vertex list. ``listing`` says, apart from the verdict, how the vertex
    list C carried (Qhull's) compares with them: how many it missed or merged
    (:meth:`~softland.vertex_enumeration.VertexEnumeration.compare`); None if C carried
    no list.
    """

    slack: np.ndarray
    inputs: np.ndarray
    X_slack: float
    seconds: float
    #: The LP tolerance X_slack is judged with (``Tolerances.lp_roundoff`` of the run).
    roundoff: float = 0.0
    #: The vertices the LPs were solved at (one row per entry of ``slack``).
    points: np.ndarray | None = None
    #: The vertex enumeration's summary (``VertexEnumeration.to_json``).
    enumeration: dict = field(default_factory=dict)
    #: C's own vertex list against the enumeration (``VertexEnumeration.compare``).
    listing: dict | None = None

    @property
    def min_slack(self) -> float:
        """Smallest slack over the vertex LPs (>= 0: C is robust control invariant)."""
        return float(np.min(self.slack))

    @property
    def holds(self) -> bool:
        """True if every vertex LP and the C-in-X test pass."""
        # X_slack is an LP optimum over rows that C shares with X (exactly 0 in exact
        # arithmetic), so only the LP's own tolerance separates it from 0.
        return self.min_slack >= 0.0 and self.X_slack >= -self.roundoff

    def to_json(self) -> dict[str, object]:
        """The certificate's slacks, its vertex enumeration, the listing and timing as JSON.

        ``vertices`` counts the vertices the LPs checked (all of them, by
        ``vertex_enumeration``); ``listed_vertices`` compares C's own list with them.
        """
        return {"min_slack": self.min_slack, "X_slack": self.X_slack,
                "vertices": len(self.slack), "seconds": self.seconds,
                "vertex_enumeration": self.enumeration, "listed_vertices": self.listing}


def _invariance_rows(C: Polytope, model: ReducedModel, W: Polytope | None):
    """G u + s <= R0 - RA v: the rows of the vertex LP, stacked over the vertex systems."""
    hD = np.abs(C.A) @ model.D
    G, R0, RA = [], [], []
    for A, B in zip(model.systems.A, model.systems.B):
        G.append(C.A @ B)
        R0.append(C.b - _error_support(C.A, B, W) - hD)
        RA.append(C.A @ A)
    return np.vstack(G), np.concatenate(R0), np.vstack(RA)


#: Rows of the vertex LP added per round of row generation in :func:`certify` (a cost
#: setting only: the rounds stop when no row outside the working set is violated).
_CERTIFY_ROWS = 12


class _QuietHighs(highspy.Highs):
    """highspy.Highs with its log off before HiGHS is first called.

    highspy's constructor calls ``enableCallbacks``, the first HiGHS method, which prints
    HiGHS's banner while ``output_flag`` still has its default (true): set after the
    constructor the flag comes too late, and the banner landed in the notebooks' outputs
    and the dask workers' logs. Here it is set first.
    """

    def enableCallbacks(self):
        self.setOptionValue("output_flag", False)
        return super().enableCallbacks()


def _highs() -> highspy.Highs:
    """A silent HiGHS instance (also for a highspy whose constructor calls no method)."""
    h = _QuietHighs()
    h.setOptionValue("output_flag", False)
    return h


def _vertex_lp(h: highspy.Highs, G: np.ndarray, b: np.ndarray, U: Polytope
               ) -> tuple[np.ndarray, float] | None:
    """max s s.t. G u + s <= b, U.A u <= U.b in (u, s); (u, s) or None if not optimal."""
    m = G.shape[1]
    A = np.vstack([np.hstack([G, np.ones((len(G), 1))]),
                   np.hstack([U.A, np.zeros((len(U.b), 1))])])
    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = m + 1, A.shape[0]
    lp.col_cost_ = np.r_[np.zeros(m), -1.0]
    lp.col_lower_, lp.col_upper_ = np.full(m + 1, -inf), np.full(m + 1, inf)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.arange(0, A.size + 1, m + 1, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(m + 1, dtype=np.int32), A.shape[0])
    lp.a_matrix_.value_ = A.ravel()
    lp.row_lower_, lp.row_upper_ = np.full(A.shape[0], -inf), np.r_[b, U.b]
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    x = np.asarray(h.getSolution().col_value)
    return x[:m], float(x[m])


def certify(C: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
            X: Polytope, tol: Tolerances = DEFAULT) -> InvarianceCertificate:
    """Independent check that C is robust control invariant and lies in X.

    The vertices of C are enumerated from its rows ``C.A x <= C.b`` in exact arithmetic
    (:func:`~softland.vertex_enumeration.enumerate_vertices`); ``C.vertices`` is not
    used for the verdict, only compared with the enumeration (``listing``, matched
    within ``tol.vertex_match``). Then one LP per vertex v in (u, s): maximize s subject to
    H_C B_i u + s <= K_C - h_W(-B_i' H_C') - h_D(H_C) - H_C A_i v for all i, and u in U.
    The LP has m + 1 variables and thousands of rows of which a handful are active, so
    it is solved by row generation: HiGHS solves it on a working set of rows (the
    ``_CERTIFY_ROWS`` smallest at the previous vertex's input), every row is evaluated
    in numpy at the optimum (u, s), and the violated ones (value < s) join the working
    set until none is. The working-set LP is a relaxation of the full one, so its
    optimum, once feasible for every row, is the full LP's optimum. The slack reported
    is the smallest row value (right-hand side minus H_C B_i u) over all rows,
    recomputed in numpy at u: a witness, not the LP's own s, which HiGHS enforces only
    to its feasibility tolerance (u itself meets U to that tolerance). C in
    X: one LP per row of X.

    Raises
    ------
    ValueError
        If C's rows are not finite (named ``C.A`` or ``C.b``).
    GeometryError
        If C is empty or unbounded (its vertex enumeration fails).
    """
    t0 = time.perf_counter()
    enum = enumerate_vertices(C.A, C.b, name="C")
    listing = None if C.vertices is None else enum.compare(C.vertices, tol.vertex_match)
    slack, inputs = vertex_lps(C, enum.vertices, model, U, W)
    # C inside X: maximize each row of X over C (HiGHS), independent of C's vertices.
    X_slack = np.inf
    for hx, kx in zip(X.A, X.b):
        res = linprog(-hx, A_ub=C.A, b_ub=C.b, bounds=[(None, None)] * C.dim, method="highs")
        X_slack = min(X_slack, kx + res.fun if res.status == 0 else -np.inf)
    return InvarianceCertificate(slack, inputs, float(X_slack), time.perf_counter() - t0,
                                 tol.lp_roundoff, enum.vertices, enum.to_json(), listing)


def vertex_lps(C: Polytope, V: np.ndarray, model: ReducedModel, U: Polytope,
               W: Polytope | None) -> tuple[np.ndarray, np.ndarray]:
    """The vertex LPs of :func:`certify` at the points V: (slack, input) per point.

    A point without any input in U gets slack -inf and input nan.
    """
    G, R0, RA = _invariance_rows(C, model, W)
    m = G.shape[1]
    h = _highs()
    h.setOptionValue("presolve", "off")  # a few dozen rows: presolve costs more than it saves
    h.setOptionValue("threads", 1)  # likewise its thread pool: 0.13 vs 0.45 ms per solve
    slack, inputs = np.empty(len(V)), np.empty((len(V), m))
    u, first = np.zeros(m), min(_CERTIFY_ROWS, len(G) - 1)
    for j, v in enumerate(V):
        b = R0 - RA @ v
        rows = np.argpartition(b - G @ u, first)[:first + 1]
        while True:
            sol = _vertex_lp(h, G[rows], b[rows], U)
            if sol is None:
                break
            u, s = sol
            res = b - G @ u
            outside = np.ones(len(b), dtype=bool)
            outside[rows] = False
            viol = np.flatnonzero(outside & (res < s))
            if len(viol) == 0:
                break
            rows = np.r_[rows, viol[np.argsort(res[viol])[:_CERTIFY_ROWS]]]
        if sol is None:
            slack[j], inputs[j] = -np.inf, np.nan  # no u in U at all: not invariant
            u = np.zeros(m)
            continue
        slack[j], inputs[j] = float(res.min()), u
    return slack, inputs


@dataclass(frozen=True, eq=False)
class RCISet:
    """A certified robust control invariant set and how Algorithm 2 reached it.

    ``margin``, ``merge`` and ``stop`` are the settings the returned C was computed
    with (the ledger's, or the coarse ones after too many facets; see :func:`algorithm2`).
    """

    C: Polytope
    X_rci: Polytope
    certificate: InvarianceCertificate
    iterations: list[dict[str, float]] = field(default_factory=list)
    margin: float = 0.0
    seconds: float = 0.0
    merge: float = 0.0
    stop: float = 0.0
    coarse: bool = False

    def to_json(self) -> dict[str, object]:
        """Iterations, size, settings and certificate of C as JSON."""
        return {"iterations": len(self.iterations), "per_iteration": self.iterations,
                "facets": len(self.C.b), "vertices": len(self.C.vertices),
                "margin": self.margin, "tolerance": self.stop, "merge": self.merge,
                "coarse": self.coarse, "seconds": self.seconds,
                "certificate": self.certificate.to_json()}


def _one_copy(P: Polytope, X: Polytope, tol: Tolerances = DEFAULT) -> Polytope:
    """P without repeated rows (:func:`softland.polyhedra.distinct_rows`), the same set.

    Of the copies of a row of X the one nearest X's own row is kept (X's appended row
    itself, so C still lies in X exactly); the rows keep their order and P its vertices.
    """
    M, MX = np.c_[P.A, P.b], np.c_[X.A, X.b]
    to_X = np.min(np.max(np.abs(M[:, None, :] - MX[None, :, :]), axis=2), axis=1)
    keep = distinct_rows(P.A, P.b, np.argsort(to_X, kind="stable"), tol)
    return Polytope(P.A[keep], P.b[keep], P.vertices)


class _OutgrownError(Exception):
    """Omega_k has more facets than the iteration's cap."""

    def __init__(self, k: int, facets: int, gap: float) -> None:
        super().__init__(k, facets, gap)
        self.k, self.facets, self.gap = k, facets, gap


def _iterate(model: ReducedModel, X_rci: Polytope, U: Polytope, W: Polytope | None,
             tol: Tolerances, margin: float, max_iterations: int, max_facets: int,
             dt: float | None, incremental: bool = True
             ) -> tuple[Polytope, list[dict[str, float]]]:
    """Omega_{k+1} = Pre(Omega_k) ∩ Omega_k from X_rci until the gap is within ``tol.rci_stop``.

    The lifted polytope of Omega_k is the previous one cut by Omega_k's new rows
    (:meth:`LiftedPolytope.cut`), or, with ``incremental`` false, at the first step and
    where the cut falls back, one intersection of all its rows.
    """
    Omega, iterations, gap, P = X_rci, [], np.inf, None
    for k in range(max_iterations):
        t = time.perf_counter()
        try:
            step = {"method": "full"}
            if not incremental:
                new = predecessor(Omega, model, U, W, X_rci, tol, margin)
            else:
                if P is not None:
                    P, step = P.cut(Omega, model, W, margin, tol)
                    if P is None:
                        log.debug("Algorithm 2, iteration %d: full intersection (%s)", k + 1,
                                  step["why"])
                if P is None:
                    P = LiftedPolytope.full(Omega, model, U, W, X_rci, margin, tol)
                new = _project(P.V, X_rci, tol)
        except GeometryError as err:
            raise InvarianceError(
                f"Algorithm 2, iteration {k + 1}: Pre(Omega) ∩ Omega is empty or "
                f"degenerate ({err}); no robust control invariant set inside X_rci") from err
        gap = float(max(0.0, np.max(Omega.vertices @ new.A.T - new.b)))
        iterations.append({"k": k + 1, "facets": len(new.b), "vertices": len(new.vertices),
                           "gap": gap, "seconds": time.perf_counter() - t,
                           **step})
        Omega = new
        if gap <= tol.rci_stop:
            return Omega, iterations
        if len(new.b) > max_facets:
            raise _OutgrownError(k + 1, len(new.b), gap)
    raise InvarianceError(_no_fixed_point(iterations, max_iterations, gap, tol, dt))


def _no_fixed_point(iterations: list[dict[str, float]], max_iterations: int, gap: float,
                    tol: Tolerances, dt: float | None) -> str:
    """Why Algorithm 2 stopped at its cap: the gap left and its trend."""
    gaps = [it["gap"] for it in iterations[-11:]]
    rate = (gaps[-1] / gaps[0]) ** (1.0 / (len(gaps) - 1)) if len(gaps) > 1 and gaps[0] > 0 \
        else 1.0
    ahead = f" ({max_iterations * dt:g} s of look-ahead at dt = {dt:g} s)" if dt else ""
    trend = (f"the gap shrank by a factor {rate:.3f} per iteration over the last "
             f"{len(gaps) - 1}, so about {math.ceil(math.log(tol.rci_stop / gap) / math.log(rate))}"
             f" more iterations would be needed" if rate < 1.0
             else "the gap stopped shrinking")
    return (f"Algorithm 2 reached no fixed point within its cap of {max_iterations} iterations"
            f"{ahead}: Omega still moves by {gap:.3g} > {tol.rci_stop:g}; {trend}")


def _levels(tol: Tolerances) -> list[tuple[Tolerances, int, bool]]:
    """(settings, facet cap, coarse) of Algorithm 2's two levels: the ledger's settings,
    then margin, merge and stop all ``tol.rci_coarse`` times larger."""
    f = tol.rci_coarse
    coarse = dataclasses.replace(tol, rci_margin=f * tol.rci_margin, rci_merge=f * tol.rci_merge,
                                 rci_stop=f * tol.rci_stop)
    return [(tol, tol.rci_max_facets, False), (coarse, tol.rci_max_facets_coarse, True)]


def _level(model: ReducedModel, X_rci: Polytope, U: Polytope, W: Polytope | None,
           run: Tolerances, max_iterations: int, max_facets: int, dt: float | None,
           incremental: bool, coarse: bool
           ) -> tuple[RCISet | None, InvarianceCertificate, float]:
    """One level of :func:`algorithm2`: the iteration to a fixed point and its certificate,
    once more with a doubled margin if it fails.

    Returns the certified set (None if both fail), the last certificate and the margin it
    was computed with; :class:`_OutgrownError` past ``max_facets``.
    """
    margin = run.rci_margin
    for attempt in range(2):
        Omega, iterations = _iterate(model, X_rci, U, W, run, margin, max_iterations,
                                     max_facets, dt, incremental)
        # Omega_0 = X_rci: a hull facet that reproduces a row of X_rci sits beside the
        # copy predecessor() appends; C carries each row once (the iterates are left as
        # they were, so C is the same set with the same vertices).
        Omega = _one_copy(Omega, X_rci, run)
        try:
            cert = certify(Omega, model, U, W, X_rci, run)
        except GeometryError as err:
            raise InvarianceError(f"Algorithm 2: the certificate's exact vertex "
                                  f"enumeration of C failed ({err})") from err
        log.info("Algorithm 2: %d iterations, %d facets, %d vertices (%d listed by "
                 "Qhull), min slack %.2e%s", len(iterations), len(Omega.b),
                 len(cert.slack), len(Omega.vertices), cert.min_slack,
                 " (coarse settings)" if coarse else "")
        if cert.holds:
            return (RCISet(Omega, X_rci, cert, iterations, margin, 0.0, run.rci_merge,
                           run.rci_stop, coarse), cert, margin)
        if attempt == 0:
            log.warning("Algorithm 2: certificate failed (min slack %.2e, X slack "
                        "%.2e) with margin %.1e; recomputing with margin %.1e",
                        cert.min_slack, cert.X_slack, margin, 2 * margin)
            margin *= 2.0
    return None, cert, margin


def algorithm2(model: ReducedModel, X_rci: Polytope, U: Polytope, W: Polytope | None,
               tol: Tolerances = DEFAULT, *, max_iterations: int | None = None,
               dt: float | None = None, incremental: bool = True) -> RCISet:
    """Algorithm 2 from Omega_0 = X_rci, stopped at a certified fixed point.

    Stops when every vertex of Omega_k satisfies the rows of Omega_{k+1} to within
    ``tol.rci_stop`` (Omega_{k+1} ⊆ Omega_k holds by construction). If the certificate
    fails, the iteration is repeated once with a doubled margin, then with the coarse
    settings below (both logged); a set that still does not certify raises
    :class:`InvarianceError`, as does an empty set or reaching ``max_iterations``
    without a fixed point.

    Qhull's cost follows the size of Omega (at small sample periods its facets grow
    by ~20 per iteration over 100+ iterations). When Omega_k passes
    ``tol.rci_max_facets`` facets, the iteration restarts from X_rci with margin, merge
    and stop all ``tol.rci_coarse`` times larger (a logged fallback, recorded in the
    result as ``coarse``): fewer, merged facets, a C smaller by about the larger margin,
    the same certificate. Going on from the ledger level's last iterate instead would be
    sound (it holds the coarse maximal RCI set), but it saves almost no iterations (their
    number follows the look-ahead the set needs, not the start) and carries that
    iterate's hundreds of facets through every coarse iteration (measured at dt = 0.104
    s: 118 iterations against 121, 62 of them full intersections against 44, with 345
    facets from the first iteration against 23). Past
    ``tol.rci_max_facets_coarse`` facets as well, the description of C outgrows the
    method and :class:`InvarianceError` says so.

    Parameters
    ----------
    model : ReducedModel
        The vertex systems Pre (12) runs on and the additive box D for the others.
    X_rci : Polytope
        Omega_0: a bounded subset of X (Algorithm 2 needs bounded polytopes).
    U : Polytope
        Relaxed input set (Algorithm 1's U).
    W : Polytope or None
        Rounding-error set (9); None for no rounding.
    tol : Tolerances
        Margin, merging, stopping and facet settings.
    max_iterations : int, optional
        The look-ahead cap: Omega_k is the set kept in X for k steps; default
        ``tol.rci_max_iterations`` (the case study passes a horizon in seconds over dt).
    dt : float, optional
        The sample period, only to state the look-ahead in seconds in a failure.
    incremental : bool
        Carry the lifted polytope from one iterate to the next (:class:`LiftedPolytope`,
        exact for nested iterates); false intersects all its rows at every iteration
        (:func:`predecessor`, the reference).

    Returns
    -------
    RCISet
        C (vertices and irredundant rows), its certificate, the per-iteration sizes and
        the settings used.
    """
    t0 = time.perf_counter()
    if X_rci.vertices is None:
        raise ValueError("Algorithm 2 starts from a bounded X_rci (intersect X with a box)")
    if U.vertices is None or (W is not None and W.vertices is None):
        raise ValueError("U and the error set W must be bounded polytopes with vertices")
    max_iterations = tol.rci_max_iterations if max_iterations is None else max_iterations
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ValueError(f"max_iterations must be a positive integer; got {max_iterations!r}")
    levels, f = _levels(tol), tol.rci_coarse
    for level, (run, max_facets, coarse) in enumerate(levels):
        last = level + 1 == len(levels)
        try:
            rci, cert, margin = _level(model, X_rci, U, W, run, int(max_iterations),
                                       max_facets, dt, incremental, coarse)
        except _OutgrownError as out:
            if not last:
                log.warning("Algorithm 2: Omega has %d facets > %d at iteration %d (gap %.2e); "
                            "restarting with margin, merge and stop x%g", out.facets,
                            max_facets, out.k, out.gap, f)
                continue
            raise InvarianceError(
                f"Algorithm 2: Omega's description outgrew the method: {out.facets} facets "
                f"(> {max_facets}) at iteration {out.k} with margin, merge and stop x{f:g}, "
                f"still {out.gap:.3g} from a fixed point; each iteration's Qhull "
                f"enumeration grows with the facets") from None
        if rci is not None:
            return dataclasses.replace(rci, seconds=time.perf_counter() - t0)
        if not last:
            log.warning("Algorithm 2: C fails its certificate (min slack %.2e) even with "
                        "margin %.1e; trying margin, merge and stop x%g", cert.min_slack,
                        margin, f)
    raise InvarianceError(f"Algorithm 2 produced a set that fails its certificate "
                          f"(min slack {cert.min_slack:.2e}) even with margin {margin:.1e}")


def admissible_set(C: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
                   tol: Tolerances = DEFAULT) -> Polytope:
    """The admissible set C_xu (13) intersected with C x U, irredundant, in (x, u).

    H_C A_i x + H_C B_i u <= K_C - max_w(-H_C B_i w) - h_D(H_C) for every vertex system i
    (the rounding-error term of (13), which the paper's last display drops); x in C and
    u in U are required by (11c) anyway and make the set bounded (so
    :func:`intersect_halfspaces` skips its recession test).
    """
    Al, bl = predecessor_lifted(C, model, U, W, margin=0.0)
    V, rows = intersect_halfspaces(Al, bl, tol, check_bounded=False)
    return Polytope(Al[rows], bl[rows], V)

