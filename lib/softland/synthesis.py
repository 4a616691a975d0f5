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

import copy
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
    #: Vertex systems whose LMIs (10b) are active at alpha* (within ``tol.sdp_active``).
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


@dataclass(frozen=True)
class _SlicedSolution:
    """Clarabel's primal answer to a sliced problem, as the full compiled problem's.

    It carries what cvxpy's Clarabel interface reads when it maps a solution back to
    the variables (:meth:`cvxpy.Problem.unpack_results`). The duals are left out
    (``z = None``): (10) only needs X, Y, Z, and mapping the duals of ~70 PSD cones
    back to matrices cost more than Clarabel's solve.
    """

    status: object
    x: np.ndarray
    z: None
    obj_val: float
    solve_time: float
    iterations: int


class Template10:
    """Problem (10) compiled once for every vertex system; U's rows and alpha are parameters.

    cvxpy compiles problem (10) with all N LMIs (10b) and ``capacity`` slots for LMIs
    (10d), whose rows (g, l^2) of U are cvxpy Parameters (unused slots are sliced away,
    so their value is immaterial), into Clarabel's conic data once. A solve for a
    working set of vertex systems and of rows of U then keeps only the rows of those
    cones (:meth:`solve`):
    the sliced data are, cone for cone, what compiling the reduced problem gives, at
    the cost of one parameter update instead of a compilation (0.15-0.65 s, five to
    eight times per run of Algorithm 1). Templates are interchangeable: a solve does not
    depend on the capacity or on what the template solved before (both tested).

    Parameters
    ----------
    systems : PolytopicSystem
        Vertex systems (A_i, B_i) of (6).
    X : Polytope
        State constraint set; one constraint (10c) per row.
    capacity : int
        Largest number of rows of U a solve may use.
    """

    def __init__(self, systems: PolytopicSystem, X: Polytope, capacity: int = 16) -> None:
        self.systems, self.Xset = systems, X
        self._compile(int(capacity))

    def reserve(self, rows: int) -> None:
        """Make room for ``rows`` rows of U (recompiled with twice that many slots if needed)."""
        if rows > self.capacity:
            log.debug("Template10: %d rows of U, recompiling with %d slots", rows, 2 * rows)
            self._compile(2 * rows)

    def _compile(self, capacity: int) -> None:
        systems, X = self.systems, self.Xset
        n, m, N = systems.n, systems.m, len(systems)
        self.capacity = capacity
        self.alpha = cp.Parameter(nonneg=True, value=0.5)
        self.G = cp.Parameter((self.capacity, m), value=np.zeros((self.capacity, m)))
        self.l2 = cp.Parameter(self.capacity, nonneg=True, value=np.ones(self.capacity))
        self.X = cp.Variable((n, n), symmetric=True)
        self.Y = cp.Variable((m, m), symmetric=True)
        self.Z = cp.Variable((m, n))
        cons = [blk >> 0 for blk in _lmi_blocks(systems, self.X, self.Y, self.Z, self.alpha,
                                                range(N))]
        cons += [h @ self.X @ h <= k**2 for h, k in zip(X.A, X.b)]
        GZ = self.G @ self.Z
        cons += [cp.bmat([[cp.reshape(self.l2[r], (1, 1), order="F"), GZ[r][None, :]],
                          [GZ[r][:, None], self.X]]) >> 0 for r in range(self.capacity)]
        self.problem = cp.Problem(cp.Maximize(cp.log_det(self.Y)), cons)
        data, _, _ = self.problem.get_problem_data(cp.CLARABEL)
        dims = data["dims"]
        # The PSD cones in row order: log det's (2m), the N LMIs (10b), the rows of U (10d).
        expected = [2 * m] + [2 * n + m] * N + [n + 1] * self.capacity
        if list(dims.psd) != expected:
            raise RuntimeError(f"cvxpy ordered the cones of problem (10) as {dims.psd}, not "
                               f"{expected}: the slicing of Template10 does not apply")
        start = dims.zero + dims.nonneg + sum(dims.soc)
        sizes = [d * (d + 1) // 2 for d in dims.psd]
        offsets = start + np.r_[0, np.cumsum(sizes)]
        self._cone_rows = [np.arange(offsets[j], offsets[j + 1]) for j in range(len(sizes))]
        self._rows = int(data["A"].shape[0])

    def solve(self, alpha: float, U: Polytope, working, rows, opts: dict):
        """Solve (10) at ``alpha`` with the LMIs (10b) of ``working`` and (10d) of ``rows`` of U.

        Returns ``(value, (X, Y, Z), status)`` with cvxpy's status string; the solution
        is None when Clarabel returned none. ``opts`` are Clarabel's settings.
        """
        N, r = len(self.systems), len(rows)
        if r > self.capacity:
            raise ValueError(f"{r} rows of U asked for; this template holds {self.capacity}")
        self.alpha.value = alpha
        G = np.zeros((self.capacity, self.systems.m))
        G[:r] = U.A[list(rows)]
        l2 = np.ones(self.capacity)
        l2[:r] = U.b[list(rows)] ** 2
        self.G.value, self.l2.value = G, l2
        data, chain, inverse = self.problem.get_problem_data(cp.CLARABEL, solver_opts=opts)
        dropped = [1 + i for i in range(N) if i not in set(working)]
        dropped += [1 + N + j for j in range(r, self.capacity)]
        keep = np.ones(self._rows, dtype=bool)
        for j in dropped:
            keep[self._cone_rows[j]] = False
        dims = copy.copy(data["dims"])
        dims.psd = [d for j, d in enumerate(data["dims"].psd) if j not in set(dropped)]
        sliced = {**data, "A": data["A"][keep], "b": data["b"][keep], "dims": dims}
        raw = chain.solver.solve_via_data(sliced, False, False, opts)
        full = _SlicedSolution(raw.status, np.asarray(raw.x), None, raw.obj_val,
                               raw.solve_time, raw.iterations)
        self.problem.unpack_results(full, chain, inverse)
        status = str(self.problem.status)
        if self.Y.value is None:
            return -math.inf, None, status
        return float(self.problem.value), (self.X.value, self.Y.value, self.Z.value), status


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
    ``tol.sdp_active`` of active; each later solve starts from the LMIs active at the
    nearest solved alphas on either side and grows from there. The LMIs (10d) of the rows
    of U have a working set too (``rows``, all rows if None), checked and grown the
    same way. The reduced problems are slices of one compiled :class:`Template10`.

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
    rows : sequence of int, optional
        The rows of U whose LMIs (10d) are handed to the solver first.
    template : Template10, optional
        The compiled problem to slice (Algorithm 1 passes one for all its U_k); one is
        compiled if None, and recompiled larger when a working set of rows of U outgrows
        it (:meth:`Template10.reserve`).
    """

    def __init__(self, systems: PolytopicSystem, X: Polytope, U: Polytope,
                 tol: Tolerances = DEFAULT, working=None, rows=None,
                 template: Template10 | None = None) -> None:
        n, m = systems.n, systems.m
        if X.dim != n or U.dim != m:
            raise ValueError(f"X must live in R^{n} and U in R^{m}; got R^{X.dim}, R^{U.dim}")
        for name, S in (("X", X), ("U", U)):
            if not (np.all(np.isfinite(S.A)) and np.all(np.isfinite(S.b))):
                raise ValueError(f"problem (10): the rows of {name} must be finite")
            if np.min(S.b) <= 0.0:
                raise ValueError(f"problem (10) needs 0 in the interior of {name} (all b > 0)")
        if template is not None and (template.systems is not systems or template.Xset is not X):
            raise ValueError("template was compiled for other vertex systems or another X")
        self.systems, self.Xset, self.Uset, self.tol = systems, X, U, tol
        everything = tuple(range(len(systems)))
        self.working = everything if working is None else _indices("working", working,
                                                                   len(systems))
        all_rows = tuple(range(len(U.b)))
        self.rows = all_rows if rows is None else _indices("rows", rows, len(U.b))
        self.template = Template10(systems, X) if template is None else template
        #: The LMIs (10b) and rows of U (10d) active at each certified alpha.
        self._active: dict[float, tuple[tuple[int, ...], tuple[int, ...]]] = {}
        self._AB = np.concatenate([systems.A, systems.B], axis=2)  # (N, n, n + m)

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
        if not (math.isfinite(alpha) and 0.0 < alpha < 1.0):
            # (10b) needs 1 - alpha > 0 and alpha > 0: at alpha = 0 the LMI still has a
            # finite log det Y on small problems, a value of no design.
            raise ValueError(f"problem (10) needs alpha in (0, 1); got alpha = {alpha!r}")
        everything = tuple(range(len(self.systems)))
        all_rows = tuple(range(len(self.Uset.b)))
        if self._active:
            # Start from the LMIs active at the nearest solved alphas on either side:
            # the active set moves with alpha, and a set grown over the whole line search
            # (17 of 44 LMIs) costs Clarabel twice what the local one does.
            below = [a for a in self._active if a <= alpha]
            above = [a for a in self._active if a >= alpha]
            near = ([max(below)] if below else []) + ([min(above)] if above else [])
            self.working = tuple(sorted(set().union(*(self._active[a][0] for a in near))))
            self.rows = tuple(sorted(set().union(*(self._active[a][1] for a in near))))
        before = self.working, self.rows
        while True:
            value, sol, status = self._solve_working(alpha)
            if sol is None:
                if self.working == everything and self.rows == all_rows:
                    # A failed alpha (Clarabel's numerical trouble near alpha = 1) says
                    # nothing about which LMIs are active elsewhere: keep the old sets,
                    # or every later solve of the line search would carry all of them.
                    self.working, self.rows = before
                    return value, sol, status
                self.working, self.rows = everything, all_rows
                continue
            cert = sol[3]
            out = np.setdiff1d(everything, self.working)
            violated = out[cert.invariance[out] < 0.0]
            out_rows = np.setdiff1d(all_rows, self.rows)
            violated_rows = out_rows[cert.input[out_rows] < 0.0]
            if len(violated) or len(violated_rows):
                self.working = tuple(sorted(set(self.working) | set(violated.tolist())))
                self.rows = tuple(sorted(set(self.rows) | set(violated_rows.tolist())))
                continue
            if cert.margin < -self.tol.lmi_margin:
                return -math.inf, None, "certificate_failed"
            self._active[alpha] = (
                tuple(np.flatnonzero(cert.invariance < self.tol.sdp_active).tolist()),
                tuple(np.flatnonzero(cert.input < self.tol.sdp_active).tolist()))
            if self.working == everything:
                self.working = self._active[alpha][0]
            if self.rows == all_rows:
                self.rows = self._active[alpha][1]
            return value, sol, status

    def active(self, alpha: float) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """The LMIs (10b) and rows of U (10d) active at a certified ``alpha`` already solved.

        (The working sets after the last solve belong to the last alpha the line search
        tried, not necessarily to alpha*.)
        """
        if alpha not in self._active:
            raise ValueError(f"alpha = {alpha!r} has no certified solution to report on")
        return self._active[alpha]

    def _solve_working(self, alpha: float) -> tuple[float, tuple | None, str]:
        """Solve the problem of the current working set; certificate over all LMIs."""
        eps = self.tol.sdp_solver_eps
        base = {"max_iter": self.tol.sdp_max_iter, "tol_gap_abs": eps, "tol_gap_rel": eps,
                "tol_feas": eps}
        attempts = (
            ("optimal", base),
            ("optimal_after_retry",
             {**base, "max_step_fraction": self.tol.sdp_retry_step_fraction}),
        )
        self.template.reserve(len(self.rows))
        status = "failed"
        for label, opts in attempts:
            try:
                with warnings.catch_warnings():  # an inaccurate solve is judged below
                    warnings.simplefilter("ignore", UserWarning)
                    value, sol, status = self.template.solve(alpha, self.Uset, self.working,
                                                             self.rows, opts)
            except cp.error.SolverError:
                status = "solver_error"
                continue
            if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or sol is None:
                continue
            cert = self.certificate(alpha, *sol)
            # Violations outside the working set are handled by the caller.
            if min(cert.invariance[list(self.working)], default=np.inf) < -self.tol.lmi_margin \
                    or cert.state.min() < -self.tol.lmi_margin \
                    or min(cert.input[list(self.rows)], default=np.inf) < -self.tol.lmi_margin:
                status = "certificate_failed"
                continue
            return value, (*sol, cert), label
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


def _indices(name: str, values, size: int) -> tuple[int, ...]:
    """Sorted distinct indices in range(size), or a ValueError naming ``name``."""
    idx = sorted({int(v) for v in values})
    if idx and (idx[0] < 0 or idx[-1] >= size):
        raise ValueError(f"{name} must index range({size}); got {idx}")
    return tuple(idx)


#: Rows of U whose support ratio under the previous design reaches this start in the
#: working set of (10d) (a cost setting only: a violated row joins at the first solve).
_INPUT_SCREEN = 0.8


def likely_active_rows(U: Polytope, previous: EllipsoidalDesign) -> tuple[int, ...]:
    """Rows g'u <= l of U that the previous design's F E(P) nearly reaches (10d).

    h(g) = max over x'Px <= 1 of g'F x = sqrt(g' F P^-1 F' g); rows with h/l at least
    ``_INPUT_SCREEN`` times the largest h/l over the rows (so at least one row) start the
    working set of the next solve.
    """
    FPF = previous.F @ np.linalg.solve(previous.P, previous.F.T)
    ratio = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", U.A, FPF, U.A), 0.0)) / U.b
    rows = np.flatnonzero(ratio >= _INPUT_SCREEN * ratio.max())
    return tuple(rows.tolist())


def _rel_min_eig(M: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue over spectral norm (max |eigenvalue|) of symmetric matrices."""
    M = 0.5 * (M + np.swapaxes(M, -1, -2))
    ev = np.linalg.eigvalsh(M)
    return ev[..., 0] / np.maximum(np.max(np.abs(ev), axis=-1), 1e-300)


def _hint_bracket(g, alpha_hint: float, lo: float, hi: float, r: float):
    """The points hint +- r, extended by r while the best is an end: (grid, values, best).

    ``g`` is log det Y of (10) at an alpha (memoized); the points stay in [lo, hi].
    """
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
    return np.array(pts), [g(a) for a in pts], best


def _grid_bracket(g, lo: float, hi: float, count: int):
    """log det Y of (10) on ``count`` equispaced alphas in [lo, hi]: (grid, values, best)."""
    grid = np.linspace(lo, hi, count)
    # Middle first: the first solve, with every LMI, then leaves the small working set
    # of a typical alpha (near alpha = lo most LMIs are active). Same values either way.
    for a in sorted(grid, key=lambda a: abs(a - 0.5 * (lo + hi))):
        g(float(a))
    values = [g(float(a)) for a in grid]
    return grid, values, int(np.argmax(values))


def _golden_section(g, a: float, b: float, alpha_tol: float) -> None:
    """Golden-section search for the maximum of log det Y on [a, b], to width alpha_tol.

    log det Y is taken unimodal on the bracket; the evaluations land in ``g``'s memo.
    """
    invphi = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - invphi * (b - a), a + invphi * (b - a)
    while b - a > alpha_tol:
        if g(c) >= g(d):
            b, d = d, c
            c = b - invphi * (b - a)
        else:
            a, c = c, d
            d = a + invphi * (b - a)


def _best_design(cache: dict, prob: Problem10, t0: float) -> EllipsoidalDesign:
    """W* = Y^-1, P* = X^-1, F* = Z X^-1 at the best solved alpha, with the curve."""
    alpha_star = max(cache, key=lambda k: cache[k][0])
    value, sol, _ = cache[alpha_star]
    Xs, Ys, Zs, cert = sol  # only certified solutions enter the cache as finite values
    P, W = np.linalg.inv(Xs), np.linalg.inv(Ys)
    curve = [{"alpha": k, "logdet_Y": v[0] if math.isfinite(v[0]) else None, "status": v[2]}
             for k, v in sorted(cache.items())]
    return EllipsoidalDesign(
        alpha=alpha_star, W=0.5 * (W + W.T), P=0.5 * (P + P.T), F=Zs @ P, logdet_Y=value,
        certificate=cert, alpha_curve=curve, solves=len(cache),
        seconds=time.perf_counter() - t0, working=prob.active(alpha_star)[0])


def design_weight(systems: PolytopicSystem, X: Polytope, U: Polytope,
                  tol: Tolerances = DEFAULT, alpha_hint: float | None = None,
                  working_hint=None, template: Template10 | None = None,
                  rows_hint=None) -> EllipsoidalDesign:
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
    template : Template10, optional
        The compiled problem (10) to slice (Algorithm 1 passes one for all its U_k); it
        changes the cost, not the optimum.
    rows_hint : sequence of int, optional
        The first working set of rows of U for the LMIs (10d) (Algorithm 1 passes
        :func:`likely_active_rows`); it changes the cost, not the optimum.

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
    prob = Problem10(systems, X, U, tol, working_hint, rows_hint, template)
    cache: dict[float, tuple[float, tuple | None, str]] = {}

    def g(alpha: float) -> float:
        if alpha not in cache:
            cache[alpha] = prob.solve(alpha)
        return cache[alpha][0]

    lo, hi = tol.alpha_bounds
    grid, values, best = None, None, -1
    if alpha_hint is not None:
        grid, values, best = _hint_bracket(g, alpha_hint, lo, hi, tol.alpha_hint_radius)
    if grid is None or not 0 < best < len(grid) - 1 or not math.isfinite(values[best]):
        grid, values, best = _grid_bracket(g, lo, hi, tol.alpha_grid)
    if not math.isfinite(values[best]):
        raise InfeasibleDesignError(
            f"problem (10) is infeasible (or failed) for every alpha on the grid {grid.round(3)}; "
            "the constraints X and U leave no room for an invariant ellipsoid")
    # Bracket the best point by its neighbours and refine.
    _golden_section(g, float(grid[max(best - 1, 0)]), float(grid[min(best + 1, len(grid) - 1)]),
                    tol.alpha_tol)
    return _best_design(cache, prob, t0)
