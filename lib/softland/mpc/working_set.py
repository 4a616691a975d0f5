"""The working-set solver of the condensed QP (11): exact constraint generation on DAQP.

At each step the QP is solved restricted to a working set of rows (those active since
the last pruning, which happens every ``tol.qp_memory`` steps); the solution is checked
against every row (one mat-vec over the X and U rows, one over the C_xu rows: Cu u_0
against the right side at x_0), the violated rows are added (at most m + 1 of C_xu per
round: they all act on u_0) and the QP is solved again. A solution that violates no row
by more than ``tol.qp_check`` and meets the KKT conditions of its restricted QP
(``tol.qp_kkt``, :meth:`WorkingSetSolver.kkt`) is the unique (R > 0) optimum of the full
QP. After ``tol.qp_rounds`` rounds, or when a solve fails its check, the full QP is
solved from scratch and checked. An infeasible restricted QP implies an infeasible full
QP, but its exit flag is not taken on trust: :mod:`softland.mpc.recovery` certifies it.

The restricted QP lives in one persistent ``daqp.Model``, set up again only when the
working set changes; between steps only f and the right sides change, and DAQP starts
from the last active set (in closed loop most steps take one iteration). A failed or
infeasible step discards the working set and the model's state, then solves from
scratch with ``daqp.solve``.
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np

from softland.mpc import recovery
from softland.mpc.condensed import INF, CondensedQP
from softland.mpc.status import SolverError, Status, StepResult

_dot = np.dot  # faster than the @ operator on the online step's short vectors

#: DAQP's exit flags (DAQP's docs, settings.md "Exit flags"; include/constants.h).
DAQP_EXIT_FLAGS = {2: "soft optimal", 1: "optimal", -1: "infeasible", -2: "cycling detected",
                   -3: "unbounded problem", -4: "iteration limit reached",
                   -5: "nonconvex problem", -6: "initial working set overdetermined",
                   -7: "time limit reached", -8: "unsupported problem"}


def daqp_failure(flag: int, what: str) -> SolverError:
    """The SolverError for DAQP's exit ``flag`` on ``what``, naming the flag's meaning."""
    meaning = DAQP_EXIT_FLAGS.get(int(flag), "an exit flag DAQP does not document")
    return SolverError(f"DAQP failed on {what} (exit flag {int(flag)}: {meaning})")


class WorkingSetSolver:
    """Constraint generation on DAQP for a :class:`~softland.mpc.CondensedQP` (see the
    module docstring), with the working set remembered from step to step.

    Attributes
    ----------
    qp : CondensedQP
        The QP it solves.
    model : daqp.Model
        The persistent DAQP workspace of the restricted QP. Not shared: a copy or an
        unpickled solver gets a fresh one, set up on its first step.
    """

    def __init__(self, qp: CondensedQP) -> None:
        self.qp, self.tol = qp, qp.tol
        # The QP's arrays the online step reads, one attribute lookup each.
        self._H, self._F, self._G, self._gS = qp.H, qp.F, qp.G, qp.gS
        self._MxuT, self._McT, self._Fnorm = qp.Mxu_T, qp.Mc_T, qp.Fnorm
        self._m, self._nxu, self._nw = qp.m, qp.nxu, 1 + qp.n + qp.m
        self._one = np.ones(1)
        self._neg = np.full(len(qp.g), -INF)
        self._zeros = np.zeros(len(qp.g), dtype=np.intc)
        self.reset()

    @property
    def ready(self) -> bool:
        """Whether :attr:`model` holds the QP on the working set (the next step then only
        updates f and the right sides, DAQP starting from the last active set)."""
        return self._ready

    def reset(self) -> None:
        """Discard the warm start (after a failed or infeasible step, and at construction)."""
        self._ws = np.zeros(0, dtype=np.intp)  # the working set: rows active lately
        self._Gw, self._Bw = self._G[self._ws], self._gS[self._ws]
        self._lam = np.zeros(0)  # multipliers at the last optimum, on the working set
        self._seen = np.zeros(0, dtype=bool)  # working-set rows active since the last pruning
        self._t = 0  # verified steps since the reset
        self._new_model()

    def _new_model(self) -> None:
        """A fresh DAQP workspace (no state of an earlier solve), not yet set up."""
        self.model = daqp.Model()
        self.model.settings = {"primal_tol": self.tol.qp_primal}
        self._ready = False  # whether self.model holds the QP on the working set

    def __getstate__(self) -> dict:
        # A daqp.Model cannot be pickled or shared: copies get their own, set up afresh.
        state = self.__dict__.copy()
        del state["model"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._new_model()

    def __copy__(self) -> WorkingSetSolver:
        new = object.__new__(type(self))
        new.__setstate__(self.__getstate__())
        return new

    def kkt(self, z, f, lam, Gw, bw, eps: float) -> bool:
        """True if (z, lam) certify the optimum of the QP restricted to the rows (Gw, bw).

        Given that z meets every row (the caller's check), the KKT conditions are
        stationarity H z + f + Gw' lam = 0, lam >= 0 and a zero duality gap
        lam' (bw - Gw z); each is checked to ``eps``. A non-finite z fails.
        """
        res = _dot(self._H, z) + f
        if lam.size:
            gl = _dot(lam, Gw)
            res += gl
            if not (lam[lam.argmin()] >= -eps and _dot(lam, bw) - _dot(gl, z) <= eps):
                return False
        return bool(_dot(res, res) <= eps * eps)

    def _new_rows(self, v_xu, v_c) -> np.ndarray:
        """The rows violated by more than ``qp_check``, at most m + 1 of them from C_xu.

        All C_xu rows constrain the same u_0 in R^m, so at most m of them are active; a
        poor working set (the first step, a state far from the last) violates hundreds.
        """
        qc, cap = self.tol.qp_check, self._m + 1
        c = np.flatnonzero(v_c > qc)
        if len(c) > cap:
            c = c[np.argpartition(v_c[c], -cap)[-cap:]]
        return np.concatenate((np.flatnonzero(v_xu > qc), c + self._nxu))

    def _remember(self, rows, Gw, Bw, lam) -> bool:
        """Keep the working set for the next step; False if pruning changed it.

        Every ``qp_memory`` steps the rows not active since the last pruning are dropped
        (so a row stays qp_memory to 2 qp_memory - 1 steps after it was last active, at a
        cost per step of a few small vector operations); a model set up on ``rows`` is then
        set up again, its last active rows warm-started.
        """
        self._t += 1
        # Pruning every qp_memory steps keeps the rows active since the last pruning.
        if len(rows) != len(self._seen):
            self._seen = np.r_[self._seen, np.zeros(len(rows) - len(self._seen), dtype=bool)]
        np.logical_or(self._seen, lam, out=self._seen)
        if self._t % self.tol.qp_memory == 0:
            keep = self._seen
            pruned = not keep.all()
            if pruned:
                rows, Gw, Bw, lam = rows[keep], Gw[keep], Bw[keep], lam[keep]
            self._seen = np.zeros(len(rows), dtype=bool)
        else:
            pruned = False
        self._ws, self._Gw, self._Bw, self._lam = rows, Gw, Bw, lam
        return not pruned

    def step(self, x0: np.ndarray, xl: list[float], t0: float) -> StepResult:
        """Solve the QP at a checked state x0 (``xl``: its entries as Python floats; ``t0``:
        the step's start on ``time.perf_counter``).

        Raises
        ------
        InfeasibleStateError
            When (11) has no solution at x0 (to ``qp_check``), certified by
            :mod:`softland.mpc.recovery`.
        """
        w0 = np.concatenate((self._one, x0))
        f = _dot(self._F, x0)
        tol = self.tol
        qc, nw, model = tol.qp_check, self._nw, self.model
        eps = tol.qp_kkt * (1.0 + self._Fnorm * math.hypot(*xl))
        rows, Gw, Bw, lam = self._ws, self._Gw, self._Bw, self._lam
        # The model counts as set up on self._ws only once a step has ended well: an
        # exception in mid-step (rows added, model set up on them) leaves it not ready.
        ready, self._ready = self._ready, False
        its = 0
        for k in range(1, tol.qp_rounds + 1):
            bw = _dot(Bw, w0)
            if ready:
                # DAQP starts from its last active set (no bounds to pass for no rows).
                model.update(f=f, bupper=bw) if len(bw) else model.update(f=f)
            else:
                # Warm start: the rows active at the last optimum (new rows inactive).
                sense = np.zeros(len(rows), dtype=np.intc)
                sense[: len(lam)] = lam != 0.0
                ready = model.setup(self._H, f, Gw, bw, self._neg[: len(rows)], sense)[0] >= 0
                if not ready:
                    break
            z, _, flag, info = model.solve()
            its += info["iterations"]
            lam = info["lam"]
            if flag != 1 or len(lam) != len(rows):
                break  # infeasible or failed restricted QP (or not the rows': a guard)
            w = np.concatenate((w0, z))
            v_xu, v_c = _dot(w, self._MxuT), _dot(w[:nw], self._McT)
            # Every row met (False for a NaN, which argmax picks); v[v.argmax()] was measured
            # 3x faster than ufunc.reduce on these short vectors.
            if v_xu[v_xu.argmax()] <= qc and v_c[v_c.argmax()] <= qc:
                if not self.kkt(z, f, lam, Gw, bw, eps):
                    break
                self._ready = self._remember(rows, Gw, Bw, lam)
                return StepResult(z[: self._m].copy(), Status.OPTIMAL, time.perf_counter() - t0,
                                  its, z, k)
            new = self._new_rows(v_xu, v_c)
            if not new.size:
                break  # a non-finite z
            rows = np.concatenate((rows, new))
            Gw, Bw = np.vstack((Gw, self._G[new])), np.vstack((Bw, self._gS[new]))
            ready = False
        return self._resolve(x0, f, self._gS @ w0, t0, its, eps)

    def _resolve(self, x0, f, upper, t0, its, eps) -> StepResult:
        """No verified optimum from the working sets: certify infeasibility or solve afresh.

        A single C_xu row that no u in U meets is an exact certificate; otherwise the full
        QP (X, U and the live C_xu rows) is solved cold and checked, and if that fails too
        :func:`~softland.mpc.recovery.corrected_step` decides.
        """
        self.reset()
        qp, tol = self.qp, self.tol
        recovery.certify_one_row(qp, x0, upper)
        rows = qp.live_rows(upper)
        Gw, bw = self._G[rows], upper[rows]
        z, _, flag, info = daqp.solve(self._H, f, Gw, bw, self._neg[: len(rows)],
                                      self._zeros[: len(rows)], primal_tol=tol.qp_primal)
        its += info["iterations"]
        if flag == 1:
            w = np.concatenate((self._one, x0, z))
            lam = info["lam"]
            if (np.max(w @ self._MxuT) <= tol.qp_check
                    and np.max(w[: self._nw] @ self._McT) <= tol.qp_check
                    and self.kkt(z, f, lam, Gw, bw, eps)):
                active = lam != 0.0
                self._remember(rows[active], Gw[active], self._gS[rows[active]], lam[active])
                return StepResult(z[: self._m].copy(), Status.OPTIMAL, time.perf_counter() - t0,
                                  its, z, tol.qp_rounds + 1)
        return recovery.corrected_step(qp, x0, upper, t0, its)
