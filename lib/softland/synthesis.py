"""Design of the rounding weight W* by the SDP (10) and a line search on alpha.

For vertex systems (A_i, B_i), a polyhedral state set X = {h' x <= k} and relaxed
input set U = {g' u <= l}, and a fixed alpha in (0, 1), problem (10) reads, in
X = P^-1, Y = W^-1, Z = F X,

    maximize    log det Y                                                   (10a)
    subject to  [[(1-alpha) X, 0,         (A_i X + B_i Z)'],
                 [0,           alpha Y,   (B_i Y)'        ],
                 [A_i X + B_i Z, B_i Y,    X               ]] >= 0   for all i  (10b)
                h' X h <= k^2                for each row of X              (10c)
                [[k^2, g' Z], [Z' g, X]] >= 0  for each row of U            (10d)

(10b) is the S-procedure certificate of x+' P x+ <= (1-alpha) x'Px + alpha w'Ww for
x+ = (A_i + B_i F) x + B_i w; with x'Px <= 1 and w'Ww <= 1 it keeps x+'Px+ <= 1.
(10c) puts E(P) = {x'Px <= 1} inside X and (10d) puts F E(P) inside U. The optimal
E(W*) = {w' W* w <= 1} is the largest ellipsoid of rounding errors that a linear
law u = F x rejects inside the constraints (Theorem 1).
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from softland.polyhedra import Polytope
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT, Tolerances

log = logging.getLogger(__name__)


class InfeasibleDesignError(RuntimeError):
    """No alpha in the search interval makes problem (10) feasible."""


@dataclass(frozen=True, eq=False)
class Certificate:
    """Re-evaluation of every constraint of (10) at a returned solution.

    ``invariance`` holds the smallest eigenvalue of each (10b) matrix divided by its
    norm, ``state`` the relative slack 1 - h'Xh/k^2 of each (10c) row, ``input`` the
    smallest eigenvalue (relative) of each (10d) matrix. ``margin`` is the smallest
    of all; the design is accepted when ``margin >= -tol.lmi_margin``.
    """

    invariance: np.ndarray
    state: np.ndarray
    input: np.ndarray

    @property
    def margin(self) -> float:
        """Smallest relative eigenvalue over the LMIs of (10) at the solution."""
        return float(min(self.invariance.min(), self.state.min(), self.input.min()))

    def to_json(self) -> dict[str, object]:
        """W*, P*, F*, alpha, log det Y and the certificate as JSON."""
        return {
            "margin": self.margin,
            "invariance_min_eig_rel": self.invariance.tolist(),
            "state_slack_rel": self.state.tolist(),
            "input_min_eig_rel": self.input.tolist(),
        }


@dataclass(frozen=True, eq=False)
class EllipsoidalDesign:
    """Solution of (10) at the best alpha: W*, P*, F* with the certificate and the curve."""

    alpha: float
    W: np.ndarray
    P: np.ndarray
    F: np.ndarray
    logdet_Y: float
    certificate: Certificate
    alpha_curve: list[dict[str, object]] = field(default_factory=list)
    solves: int = 0
    seconds: float = 0.0
    #: Vertex systems whose LMIs (10b) were in the solver's working set at the end.
    working: tuple[int, ...] = ()

    def contains_errors(self, points, tol: Tolerances = DEFAULT) -> tuple[bool, float]:
        """Whether all ``points`` lie in E(W*), and max of w' W* w over them."""
        w = np.atleast_2d(points)
        value = float(np.max(np.einsum("ij,jk,ik->i", w, self.W, w)))
        return value <= 1.0 + tol.containment, value


def _lmi_blocks(systems: PolytopicSystem, X, Y, Z, alpha, index):
    """The matrices of (10b) for the vertex systems ``index``, as cvxpy expressions."""
    n, m = systems.n, systems.m
    blocks = []
    for i in index:
        A, B = systems.A[i], systems.B[i]
        AXBZ = A @ X + B @ Z
        BY = B @ Y
        blocks.append(cp.bmat([
            [(1 - alpha) * X, np.zeros((n, m)), AXBZ.T],
            [np.zeros((m, n)), alpha * Y, BY.T],
            [AXBZ, BY, X],
        ]))
    return blocks


@dataclass(frozen=True, eq=False)
class _Compiled:
    """Problem (10) with the LMIs (10b) of a working set of vertex systems."""

    problem: cp.Problem
    alpha: cp.Parameter
    X: cp.Variable
    Y: cp.Variable
    Z: cp.Variable


class Problem10:
    """Problem (10) with alpha as a cvxpy Parameter (DPP), solved by Clarabel.

    Only a working set of the LMIs (10b) is handed to the solver: at the optimum a
    handful of the vertex systems are active (4 of 44 on the case study) and the
    others have slack. Every solution is checked against all LMIs (:meth:`certificate`);
    a (10b) LMI outside the working set that is violated there (smallest eigenvalue
    < 0) joins the set and the problem is solved again. The reduced problem is a
    relaxation of (10), so a solution that satisfies every LMI is an optimum of (10)
    itself. The working set starts as ``working`` (all systems if None) and, after the
    first certified solution with all systems, shrinks to those within
    ``tol.sdp_active`` of active; afterwards it only grows.

    Parameters
    ----------
    systems : PolytopicSystem
        Vertex systems (A_i, B_i) of (6).
    X : Polytope
        State constraint set, ``X.A x <= X.b`` with ``X.b > 0`` (0 in the interior).
    U : Polytope
        Relaxed input set, ``U.A u <= U.b`` with ``U.b > 0``.
    tol : Tolerances
        Solver tolerances, certificate margin and the working-set threshold.
    working : sequence of int, optional
        The vertex systems whose LMIs (10b) are handed to the solver first.
    """

    def __init__(self, systems: PolytopicSystem, X: Polytope, U: Polytope,
                 tol: Tolerances = DEFAULT, working=None) -> None:
        n, m = systems.n, systems.m
        if X.dim != n or U.dim != m:
            raise ValueError(f"X must live in R^{n} and U in R^{m}; got R^{X.dim}, R^{U.dim}")
        for name, S in (("X", X), ("U", U)):
            if np.min(S.b) <= 0.0:
                raise ValueError(f"problem (10) needs 0 in the interior of {name} (all b > 0)")
        self.systems, self.Xset, self.Uset, self.tol = systems, X, U, tol
        everything = tuple(range(len(systems)))
        self.working = everything if working is None else tuple(sorted(set(working)))
        self._compiled: dict[tuple[int, ...], _Compiled] = {}
        self._AB = np.concatenate([systems.A, systems.B], axis=2)  # (N, n, n + m)

    def _problem(self, index: tuple[int, ...]) -> _Compiled:
        if index not in self._compiled:
            n, m = self.systems.n, self.systems.m
            alpha = cp.Parameter(nonneg=True, value=0.5)
            Xv = cp.Variable((n, n), symmetric=True)
            Yv = cp.Variable((m, m), symmetric=True)
            Zv = cp.Variable((m, n))
            cons = [blk >> 0 for blk in _lmi_blocks(self.systems, Xv, Yv, Zv, alpha, index)]
            cons += [h @ Xv @ h <= k**2 for h, k in zip(self.Xset.A, self.Xset.b)]
            cons += [cp.bmat([[np.array([[k**2]]), (g @ Zv)[None, :]],
                              [(g @ Zv)[:, None], Xv]]) >> 0
                     for g, k in zip(self.Uset.A, self.Uset.b)]
            self._compiled[index] = _Compiled(cp.Problem(cp.Maximize(cp.log_det(Yv)), cons),
                                              alpha, Xv, Yv, Zv)
        return self._compiled[index]

    def solve(self, alpha: float) -> tuple[float, tuple | None, str]:
        """Solve at one alpha: returns (log det Y, (X, Y, Z, certificate), status).

        Clarabel sometimes stops with a numerical error at an alpha that is feasible
        (seen at alpha = 0.13 on the case study); such a solve is retried once with a
        shorter interior-point step (``max_step_fraction``), which recovered every such
        case seen. A reduced problem that fails is solved again with all LMIs. A
        solution is accepted only if its certificate (over all LMIs of (10)) holds (so
        an "optimal_inaccurate" that certifies is kept); anything else is an infeasible
        alpha (log det Y = -inf), never an exception.
        """
        everything = tuple(range(len(self.systems)))
        before = self.working
        while True:
            value, sol, status = self._solve_working(alpha)
            if sol is None:
                if self.working == everything:
                    # A failed alpha (Clarabel's numerical trouble near alpha = 1) says
                    # nothing about which LMIs are active elsewhere: keep the old set,
                    # or every later solve of the line search would carry all of them.
                    self.working = before
                    return value, sol, status
                self.working = everything
                continue
            inv = sol[3].invariance
            out = np.setdiff1d(everything, self.working)
            violated = out[inv[out] < 0.0]
            if len(violated):
                self.working = tuple(sorted(set(self.working) | set(violated.tolist())))
                continue
            if sol[3].margin < -self.tol.lmi_margin:
                return -math.inf, None, "certificate_failed"
            if self.working == everything:
                self.working = tuple(np.flatnonzero(inv < self.tol.sdp_active).tolist())
            return value, sol, status

    def _solve_working(self, alpha: float) -> tuple[float, tuple | None, str]:
        """Solve the problem of the current working set; certificate over all LMIs."""
        P = self._problem(self.working)
        P.alpha.value = alpha
        eps = self.tol.sdp_solver_eps
        attempts = (
            ("optimal", {}),
            ("optimal_after_retry", {"max_step_fraction": self.tol.sdp_retry_step_fraction}),
        )
        status = "failed"
        for label, extra in attempts:
            try:
                with warnings.catch_warnings():  # an inaccurate solve is judged below
                    warnings.simplefilter("ignore", UserWarning)
                    P.problem.solve(solver=cp.CLARABEL, max_iter=self.tol.sdp_max_iter,
                                    tol_gap_abs=eps, tol_gap_rel=eps, tol_feas=eps, **extra)
            except cp.error.SolverError:
                status = "solver_error"
                continue
            status = str(P.problem.status)
            if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.Y.value is None:
                continue
            sol = (P.X.value, P.Y.value, P.Z.value)
            cert = self.certificate(alpha, *sol)
            # Violations outside the working set are handled by the caller.
            if np.min(cert.invariance[list(self.working)]) < -self.tol.lmi_margin or \
                    min(cert.state.min(), cert.input.min()) < -self.tol.lmi_margin:
                status = "certificate_failed"
                continue
            return float(P.problem.value), (*sol, cert), label
        log.debug("alpha=%.4f: no certified solution (%s)", alpha, status)
        return -math.inf, None, status

    def certificate(self, alpha: float, Xs, Ys, Zs) -> Certificate:
        """Smallest eigenvalues of every LMI of (10), re-evaluated in numpy."""
        n, m = self.systems.n, self.systems.m
        N = len(self.systems)
        AXBZ = self._AB @ np.vstack([Xs, Zs])                   # A_i X + B_i Z
        BY = self.systems.B @ Ys
        M = np.zeros((N, 2 * n + m, 2 * n + m))
        M[:, :n, :n] = (1 - alpha) * Xs
        M[:, n:n + m, n:n + m] = alpha * Ys
        M[:, n + m:, :n] = AXBZ
        M[:, n + m:, n:n + m] = BY
        M[:, :n, n + m:] = AXBZ.transpose(0, 2, 1)
        M[:, n:n + m, n + m:] = BY.transpose(0, 2, 1)
        M[:, n + m:, n + m:] = Xs
        inv = _rel_min_eig(M)
        state = np.array([1.0 - h @ Xs @ h / k**2 for h, k in zip(self.Xset.A, self.Xset.b)])
        gZ = self.Uset.A @ Zs
        L = np.zeros((len(gZ), 1 + n, 1 + n))
        L[:, 0, 0] = self.Uset.b**2
        L[:, 0, 1:], L[:, 1:, 0], L[:, 1:, 1:] = gZ, gZ, Xs
        return Certificate(inv, state, _rel_min_eig(L))


def _rel_min_eig(M: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue over spectral norm (max |eigenvalue|) of symmetric matrices."""
    M = 0.5 * (M + np.swapaxes(M, -1, -2))
    ev = np.linalg.eigvalsh(M)
    return ev[..., 0] / np.maximum(np.max(np.abs(ev), axis=-1), 1e-300)


def design_weight(systems: PolytopicSystem, X: Polytope, U: Polytope,
                  tol: Tolerances = DEFAULT, alpha_hint: float | None = None,
                  working_hint=None) -> EllipsoidalDesign:
    """W*, P*, F* of problem (10) with a line search on alpha.

    The search evaluates a coarse grid of ``tol.alpha_grid`` points in
    ``tol.alpha_bounds``, brackets the best feasible one by its neighbours and
    refines by golden section until the bracket is narrower than ``tol.alpha_tol``
    (log det Y is taken unimodal in alpha on the bracket; the evaluated curve is
    returned so that this can be inspected). A failed solve is an infeasible alpha.
    With ``alpha_hint`` (the alpha* of a neighbouring problem, as in Algorithm 1) the
    bracket is first tried as hint +- ``tol.alpha_hint_radius`` and moved outward while
    its best point is an end; the full grid is used if that finds no interior maximum.

    Parameters
    ----------
    systems : PolytopicSystem
        Vertex systems (A_i, B_i) of (6); one LMI (10b) each.
    X : Polytope
        State constraints; one constraint (10c) per row.
    U : Polytope
        Relaxed input set; one LMI (10d) per row.
    tol : Tolerances
        Solver tolerances, certificate margin and line-search settings.
    alpha_hint : float, optional
        Where to start the search on alpha.
    working_hint : sequence of int, optional
        The first working set of LMIs (10b) (see :class:`Problem10`); Algorithm 1 passes
        the previous iteration's. It changes the cost, not the optimum.

    Returns
    -------
    EllipsoidalDesign
        W* = Y^-1, P* = X^-1, F* = Z X^-1, alpha*, log det Y, the certificate of every
        LMI at the solution and the evaluated (alpha, log det Y) curve.

    Raises
    ------
    InfeasibleDesignError
        If no alpha gives a feasible, certified solution.
    """
    t0 = time.perf_counter()
    prob = Problem10(systems, X, U, tol, working_hint)
    cache: dict[float, tuple[float, tuple | None, str]] = {}

    def g(alpha: float) -> float:
        if alpha not in cache:
            cache[alpha] = prob.solve(alpha)
        return cache[alpha][0]

    lo, hi = tol.alpha_bounds
    grid, values, best = None, None, -1
    if alpha_hint is not None:
        r = tol.alpha_hint_radius
        pts = [max(lo, alpha_hint - r), alpha_hint, min(hi, alpha_hint + r)]
        # Walk outward while the best point is an end of the bracket (and not a bound).
        while True:
            best = int(np.argmax([g(a) for a in pts]))
            if best == 0 and pts[0] > lo and math.isfinite(g(pts[0])):
                pts.insert(0, max(lo, pts[0] - r))
            elif best == len(pts) - 1 and pts[-1] < hi and math.isfinite(g(pts[-1])):
                pts.append(min(hi, pts[-1] + r))
            else:
                break
        grid, values = np.array(pts), [g(a) for a in pts]
    if grid is None or not 0 < best < len(grid) - 1 or not math.isfinite(values[best]):
        grid = np.linspace(lo, hi, tol.alpha_grid)
        # Middle first: the first solve, with every LMI, then leaves the small working set
        # of a typical alpha (near alpha = lo most LMIs are active). Same values either way.
        for a in sorted(grid, key=lambda a: abs(a - 0.5 * (lo + hi))):
            g(float(a))
        values = [g(float(a)) for a in grid]
        best = int(np.argmax(values))
    if not math.isfinite(values[best]):
        raise InfeasibleDesignError(
            f"problem (10) is infeasible (or failed) for every alpha on the grid {grid.round(3)}; "
            "the constraints X and U leave no room for an invariant ellipsoid")
    a, b = float(grid[max(best - 1, 0)]), float(grid[min(best + 1, len(grid) - 1)])
    invphi = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - invphi * (b - a), a + invphi * (b - a)
    while b - a > tol.alpha_tol:
        if g(c) >= g(d):
            b, d = d, c
            c = b - invphi * (b - a)
        else:
            a, c = c, d
            d = a + invphi * (b - a)
    alpha_star = max(cache, key=lambda k: cache[k][0])
    value, sol, _ = cache[alpha_star]
    Xs, Ys, Zs, cert = sol  # only certified solutions enter the cache as finite values
    P, W = np.linalg.inv(Xs), np.linalg.inv(Ys)
    curve = [{"alpha": k, "logdet_Y": v[0] if math.isfinite(v[0]) else None, "status": v[2]}
             for k, v in sorted(cache.items())]
    return EllipsoidalDesign(
        alpha=alpha_star, W=0.5 * (W + W.T), P=0.5 * (P + P.T), F=Zs @ P, logdet_Y=value,
        certificate=cert, alpha_curve=curve, solves=len(cache),
        seconds=time.perf_counter() - t0, working=prob.working)
