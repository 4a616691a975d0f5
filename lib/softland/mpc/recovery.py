"""Recovery when a step of (11) has no verified optimum: certify, project, or fall back.

- :func:`certify_one_row` and :func:`certify_infeasible` decide infeasibility with a
  certificate (a row of (11d) that no u in U meets; a Farkas multiplier of an LP), never
  on a solver's exit flag;
- :func:`project_admissible` and :func:`corrected_step` turn an unverified answer at a
  feasible state into an admissible input (status "corrected");
- :func:`fallback` is the soft-constrained (11) for a state where it is infeasible
  (status "fallback").

Each takes the :class:`~softland.mpc.CondensedQP` it works on; :class:`QuantizedMPC`
offers them as methods.
"""

from __future__ import annotations

import logging
import time

import daqp
import numpy as np
from scipy.optimize import linprog

from softland.mpc.condensed import INF, CondensedQP, _vector
from softland.mpc.status import InfeasibleStateError, Status, StepResult

log = logging.getLogger(__name__)


def certify_one_row(qp: CondensedQP, x0, upper) -> None:
    """Raise InfeasibleStateError if a row of (11d) at right sides ``upper`` is met by no
    u in U (cb - Cx x0 < min over U of Cu u, to ``qp_check``): an exact certificate."""
    r = upper[qp.nxu:]
    if np.any(r < qp.lU_tol):
        i = int(np.argmax(qp.lU - r))
        raise InfeasibleStateError(f"no u in U meets row {i} of C_xu at x0 = {x0}")


def certify_infeasible(qp: CondensedQP, x0, upper=None) -> np.ndarray:
    """A point of the QP's feasible set at x0, or InfeasibleStateError with a certificate.

    Solves the LP  min s  s.t.  G z - s <= upper  (HiGHS) over the X, U and live C_xu
    rows. A returned z that meets every row to ``qp_check`` is returned. Otherwise the
    LP's multipliers y >= 0 bound the violation of every z with |z|_inf <= z_max (all
    z with u_k in U, to ``qp_check``):
    max_i (G z - upper)_i >= (-upper'y - |G'y|_1 z_max) / sum(y). If that bound
    exceeds ``qp_check`` (a Farkas certificate, checked here) no input meets (11).

    Raises
    ------
    ValueError
        If x0 is not a finite vector of length n.
    InfeasibleStateError
        When no z meets every row to ``qp_check``: certified by the bound above, or,
        when the bound is inconclusive (x0 within the LP's tolerance of the boundary
        of the feasible set), because the LP found none.
    """
    x0 = qp.state(x0)
    if upper is None:
        upper = qp.g + qp.S @ x0
    rows = qp.live_rows(upper)
    G, b = qp.G[rows], upper[rows]
    nz = G.shape[1]
    res = linprog(np.r_[np.zeros(nz), 1.0], A_ub=np.hstack([G, -np.ones((len(b), 1))]),
                  b_ub=b, bounds=[(None, None)] * (nz + 1), method="highs")
    if res.status != 0:
        raise InfeasibleStateError(f"the feasibility LP failed at x0 = {x0}: {res.message}")
    z = res.x[:nz]
    if np.max(G @ z - b) <= qp.tol.qp_check:
        return z
    y = np.maximum(-res.ineqlin.marginals, 0.0)
    bound = (-(b @ y) - np.sum(np.abs(G.T @ y)) * qp.zmax) / max(np.sum(y), 1e-300)
    if bound > qp.tol.qp_check:
        raise InfeasibleStateError(
            f"(11) is infeasible at x0 = {x0}: every input violates a row by at least "
            f"{bound:.3g} (Farkas certificate of the LP)")
    raise InfeasibleStateError(
        f"(11) has no solution to {qp.tol.qp_check:g} at x0 = {x0} (least violation "
        f"{res.x[-1]:.3g}: x0 is at the boundary of its feasible set)")


def project_admissible(qp: CondensedQP, x0, u0) -> np.ndarray:
    """Nearest u to u0 with (x0, u) in C_xu and u in U (a 2-variable DAQP QP), checked.

    Raises
    ------
    ValueError
        If x0 or u0 is not a finite vector of the right length.
    InfeasibleStateError
        If no admissible input exists at x0 (certified by :func:`certify_infeasible`).
    """
    x0, u0 = qp.state(x0), _vector(u0, "u0", qp.m)
    G = np.vstack([qp.Cu, qp.U.A])
    b = np.r_[qp.cb - qp.Cx @ x0, qp.U.b] - qp.tol.qp_check
    u, _, flag, _ = daqp.solve(np.eye(qp.m), -u0, G, b, np.full(len(b), -INF),
                               np.zeros(len(b), dtype=np.intc), primal_tol=qp.tol.qp_primal)
    u = np.asarray(u, dtype=float)
    if flag >= 0 and np.isfinite(u).all() and qp.violation(x0, u) <= qp.tol.qp_check:
        return u
    # The projection failed its check: an admissible point, if one exists, from the LP.
    z = certify_infeasible(qp, x0)
    return np.asarray(z[: qp.m], dtype=float)


def corrected_step(qp: CondensedQP, x0, upper, t0: float, its: int) -> StepResult:
    """No solver's answer verified at x0: raise if (11) is certified infeasible there, else
    the admissible input nearest the LP's point, marked "corrected" (``t0``: the step's
    start, ``its``: the iterations spent so far)."""
    z = certify_infeasible(qp, x0, upper)
    u0 = project_admissible(qp, x0, z[: qp.m])
    return StepResult(u0, Status.CORRECTED, time.perf_counter() - t0, its, z, 0)


def fallback(qp: CondensedQP, x0) -> StepResult:
    """Soft-constrained (11) for a state outside the feasible set (e.g. after naive rounding).

    The X and C_xu rows become soft (DAQP sense 8) with the U rows kept hard, so the
    QP always has a solution; the step is recorded as "fallback". Every DAQP solve here
    runs at ``qp_primal`` (DAQP's default tolerance let a hard U row be violated by
    1.8e-7 where two rows of U are nearly parallel). Its u0 is checked to be finite and
    in U (to ``qp_check``); if not, the nearest point of U is returned, and if that fails
    its check too, u0 is scaled towards 0 (interior to U) until it is in U: the request
    keeps its direction (a braking request stays one), where an input of 0 would coast.

    Raises
    ------
    ValueError
        If x0 is not a finite vector of length n.
    """
    t0 = time.perf_counter()
    x0 = qp.state(x0)
    tol, U = qp.tol, qp.U
    upper = qp.g + qp.S @ x0  # all rows: the soft ones may need to be violated
    sense = np.full(len(upper), 8, dtype=np.intc)  # soft: X rows and C_xu rows
    sense[qp.rows_u] = 0  # hard: u_k in U
    z, _, flag, _ = daqp.solve(qp.H, qp.F @ x0, qp.G, upper, np.full(len(upper), -INF), sense,
                               primal_tol=tol.qp_primal)
    z = np.asarray(z, dtype=float)
    u0 = z[: qp.m].copy()
    if flag < 0 or not np.isfinite(u0).all() or np.max(U.A @ u0 - U.b) > tol.qp_check:
        base = np.where(np.isfinite(u0), u0, 0.0) if flag >= 0 else np.zeros(qp.m)
        u0, _, flag, _ = daqp.solve(np.eye(qp.m), -base, U.A, U.b - tol.qp_check,
                                    np.full(len(U.b), -INF), np.zeros(len(U.b), dtype=np.intc),
                                    primal_tol=tol.qp_primal)
        u0 = np.asarray(u0, dtype=float)
        if flag < 0 or not np.isfinite(u0).all() or np.max(U.A @ u0 - U.b) > tol.qp_check:
            u0 = _into_U(U, base if flag < 0 or not np.isfinite(u0).all() else u0, tol)
    return StepResult(u0, Status.FALLBACK, time.perf_counter() - t0, 0, z)


def _into_U(U, u, tol) -> np.ndarray:
    """u scaled towards 0 (interior to U, checked at construction) until it meets every
    row of U with ``qp_check`` to spare: exact, in closed form, whatever a solver did."""
    log.warning("fallback: the soft QP's input and its projection are outside U; the "
                "input is scaled into U instead")
    reach = U.A @ u
    room = np.maximum(U.b - tol.qp_check, 0.0)  # a row with b <= qp_check: scale to 0
    scale = min([1.0, *(room[reach > room] / reach[reach > room])])
    return scale * u
