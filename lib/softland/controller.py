"""The paper's controller (Sec. 3): the MPC (11) and the rounding rule (7) in series.

At every sample the controller measures x, solves (11) for the relaxed input u0 in U and
implements q = q(u0) in Q by the rule (7). Inside C the QP (11) is feasible (Prop. 4 and
(11d)); outside C, where no guarantee holds, a named policy answers:

- ``"soft"``: the soft-constrained (11) of :func:`softland.mpc.recovery.fallback`;
- ``"hold"``: the last relaxed input requested at a feasible state (zero before the first),
  what a controller without a soft fallback does;
- ``"raise"``: :class:`~softland.mpc.InfeasibleStateError` reaches the caller.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import numpy as np

from softland.mpc import InfeasibleStateError, QuantizedMPC, Status, StepResult, Tuning
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT, Tolerances

#: The policies where (11) is infeasible.
FALLBACKS = ("soft", "hold", "raise")


class ControlStep(NamedTuple):
    """One sample of the controller: the implemented q, the relaxed u it came from, how.

    ``status`` is the MPC's (optimal, corrected) or the policy's (fallback, held);
    ``mpc`` the MPC's own :class:`~softland.mpc.StepResult` (None for a held input).
    """

    q: np.ndarray
    u: np.ndarray
    status: Status | str
    seconds: float
    mpc: StepResult | None = None


def nominal_model(model, xi=None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of (11b): the pair itself, or A(xi_hat), B(xi_hat) of a polytopic system (6).

    For a :class:`~softland.systems.PolytopicSystem` the estimate ``xi`` defaults to the
    uniform weights (the vertex systems' mean): the paper fixes xi_hat in Xi but not which.
    """
    if isinstance(model, PolytopicSystem):
        xi = np.full(len(model), 1.0 / len(model)) if xi is None else xi
        return model.realization(xi)
    if xi is not None:
        raise ValueError("xi is the estimate of a PolytopicSystem's parameter; the model "
                         "given is a pair (A, B)")
    try:
        A, B = model
    except (TypeError, ValueError) as err:
        raise ValueError("model must be a PolytopicSystem or a pair (A, B), got "
                         f"{type(model).__name__}") from err
    return np.asarray(A, dtype=float), np.asarray(B, dtype=float)


class QuantizedController:
    """The MPC (11), the rounding rule (7) and a policy where (11) is infeasible.

    Parameters
    ----------
    mpc
        The MPC: ``step(x) -> StepResult`` raising InfeasibleStateError where (11) is
        infeasible, ``fallback(x) -> StepResult`` (a :class:`~softland.mpc.QuantizedMPC`,
        or a controller with the same protocol such as :class:`softland.miqp.MixedIntegerMPC`).
    rule : RoundingRule
        The rule (7) mapping u0 into Q.
    fallback : {"soft", "hold", "raise"}
        The policy outside the feasible set of (11) (module docstring).

    Raises
    ------
    ValueError
        On an unknown policy or a rule whose dimension is not the MPC's input's.

    Examples
    --------
    A scalar integrator x+ = x + u, |x| <= 2, commands {-1, 0, 1}; C_xu: |x| <= 2 and
    |x + u| <= 1.5:

    >>> X = Polytope.from_halfspaces([[1.0], [-1.0]], [2.0, 2.0])
    >>> U = Polytope.from_halfspaces([[1.0], [-1.0]], [1.5, 1.5])
    >>> C_xu = Polytope.from_halfspaces([[1, 0], [-1, 0], [1, 1], [-1, -1]], [2, 2, 1.5, 1.5])
    >>> rule = RoundingRule(np.array([[-1.0], [0.0], [1.0]]), np.eye(1))
    >>> ctrl = QuantizedController.build(([[1.0]], [[1.0]]), X, U, C_xu,
    ...                                  Tuning((1.0,), (0.1,), 3), rule)
    >>> s = ctrl.step([1.2])
    >>> s.q.tolist(), s.status
    ([-1.0], <Status.OPTIMAL: 'optimal'>)
    """

    def __init__(self, mpc, rule: RoundingRule, fallback: str = "soft") -> None:
        if fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {FALLBACKS}, got {fallback!r}")
        if not isinstance(rule, RoundingRule):
            raise ValueError(f"rule must be a RoundingRule, got {type(rule).__name__}")
        m = getattr(mpc, "m", rule.m)
        if rule.m != m:
            raise ValueError(f"rule rounds inputs of dimension {rule.m}, the MPC's input has "
                             f"dimension {m}")
        self.mpc, self.rule, self.fallback = mpc, rule, fallback
        self._last = np.zeros(rule.m)

    @classmethod
    def build(cls, model, X: Polytope, U: Polytope, C_xu: Polytope, tuning: Tuning,
              rule: RoundingRule, *, fallback: str = "soft", xi=None, backend: str = "daqp",
              tol: Tolerances = DEFAULT) -> QuantizedController:
        """The controller on a new :class:`~softland.mpc.QuantizedMPC`.

        ``model`` is (A, B) of (11b) or a :class:`~softland.systems.PolytopicSystem`, whose
        realization at ``xi`` is then the nominal model (:func:`nominal_model`).
        """
        A, B = nominal_model(model, xi)
        return cls(QuantizedMPC(A, B, X, U, C_xu, tuning, backend=backend, tol=tol), rule,
                   fallback)

    @property
    def m(self) -> int:
        """The input dimension."""
        return self.rule.m

    def step(self, x) -> ControlStep:
        """Solve (11) at x, round its u0 by (7); outside (11)'s feasible set, the policy.

        Raises
        ------
        ValueError
            If x is not a finite vector of the MPC's state dimension.
        InfeasibleStateError
            Where (11) is infeasible and the policy is ``"raise"``.
        """
        try:
            res = self.mpc.step(x)
        except InfeasibleStateError:
            if self.fallback == "raise":
                raise
            if self.fallback == "hold":
                u = self._last.copy()
                return ControlStep(self.rule(u), u, Status.HELD, 0.0)
            res = self.mpc.fallback(x)
        else:
            self._last = res.u0
        return ControlStep(self.rule(res.u0), res.u0, res.status, res.seconds, res)

    def reset(self, warm_start: bool = False) -> None:
        """Start a new trial: the held input is zero and, unless ``warm_start``, the MPC's
        solver forgets its working set, so a trial's inputs depend on its own states only.

        ``warm_start=True`` keeps the working set of the last trial: its answers agree to
        ``qp_check`` either way (each is a verified optimum), but at solver precision they
        depend on what was solved before, so a search whose verdict must not depend on the
        order of its trials resets cold.
        """
        self._last = np.zeros(self.rule.m)
        if not warm_start:
            solver = getattr(self.mpc, "solver", None)
            if hasattr(solver, "reset"):
                solver.reset()

    def __copy__(self) -> QuantizedController:
        # A copy steps on its own MPC solver (shared QP) and its own held input.
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.mpc = copy.copy(self.mpc)
        new._last = self._last.copy()
        return new
