"""Closed-loop simulation of a quantized MPC on a true plant: (11), then (7), then (6).

At every step the controller (:class:`softland.controller.QuantizedController`) sees the
state x, requests a relaxed input u (the first input of (11)) and implements q = q(u) in Q
by the rounding rule (7); the true plant, chosen by the caller for this step, moves:
x+ = A x + B q. The caller gives the plant (a function of the step index: fixed
realizations return the same (A, B), time-varying ones a new draw) and the stop rule (for
example "the target set is reached"). Where (11) is infeasible (only outside its feasible
set, e.g. after a rounding error the guarantee does not cover), the controller's policy
answers and the step carries its status ("fallback", "held").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from softland.mpc import FALLBACK_STATUSES
from softland.polyhedra import Polytope

#: The true plant at step k: (A, B) of x+ = A x + B q.
Plant = Callable[[int], tuple[np.ndarray, np.ndarray]]
#: The caller's stop rule: True ends the trial at this state.
StopRule = Callable[[np.ndarray], bool]


@dataclass
class Trajectory:
    """Arrays of one closed-loop trial (T steps: x has T+1 rows, inputs T rows).

    ``margin_X`` and ``margin_C`` are :func:`margin` of every state to the given sets
    (all +inf when no set was given); ``params`` is whatever the caller recorded about the
    plant at each step (an empty (T, 0) array when nothing).
    """

    x: np.ndarray
    u: np.ndarray
    q: np.ndarray
    w: np.ndarray
    margin_X: np.ndarray
    margin_C: np.ndarray
    status: list[str]
    solve_s: np.ndarray
    params: np.ndarray
    dt: float
    reached_target: bool
    extra: dict = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of inputs applied."""
        return len(self.u)

    @property
    def time(self) -> np.ndarray:
        """Sample times of the states [s]."""
        return self.dt * np.arange(len(self.x))

    @property
    def violated_X(self) -> bool:
        """True if some state of the trial lies outside X."""
        return bool(np.min(self.margin_X) < 0.0)

    @property
    def left_C(self) -> bool:
        """True if some state of the trial lies outside C."""
        return bool(np.min(self.margin_C) < 0.0)

    @property
    def fallback_steps(self) -> int:
        """Steps at which (11) was infeasible and the controller's fallback answered: the
        soft QP ("fallback") or the held last input ("held")."""
        return sum(s in FALLBACK_STATUSES for s in self.status)


def margin(P: Polytope | None, x: np.ndarray) -> np.ndarray:
    """min over rows of b - A x for each row of x (unit rows: a signed distance; < 0 outside).

    Examples
    --------
    >>> box = Polytope.from_halfspaces(np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]))
    >>> margin(box, np.array([[0.5], [2.0]])).tolist()
    [0.5, -1.0]
    """
    x = np.atleast_2d(x)
    if P is None:
        return np.full(len(x), np.inf)
    return np.min(P.b - x @ P.A.T, axis=1)


def simulate(controller, x0, plant: Plant, steps: int, *,
             stop: StopRule | None = None, X: Polytope | None = None,
             C: Polytope | None = None, dt: float = 1.0,
             record: Callable[[int], np.ndarray] | None = None,
             warm_start: bool = False) -> Trajectory:
    """One closed-loop trial from ``x0`` for at most ``steps`` steps.

    Parameters
    ----------
    controller : QuantizedController
        The MPC, the rule and the policy in series: ``step(x) -> ControlStep`` (q, u,
        status, seconds) and ``reset(warm_start)``, called once before the trial.
    x0 : array_like, shape (n,)
        Initial state.
    plant : callable
        ``plant(k) -> (A, B)``: the true dynamics applied at step k.
    steps : int
        Step limit.
    stop : callable, optional
        ``stop(x) -> bool``: the trial ends at the first state for which it is True
        (checked at x0 too); ``reached_target`` records whether it fired.
    X, C : Polytope, optional
        Sets whose margins are recorded (state constraints, invariant set).
    dt : float
        Sample period, for :attr:`Trajectory.time`.
    record : callable, optional
        ``record(k) -> array``: what to store about the plant of step k (``params``).
    warm_start : bool
        Keep the MPC's working set from the controller's last trial
        (:meth:`QuantizedController.reset`): the trial then depends at solver precision on
        what ran before it. False (default): every trial starts cold.

    Examples
    --------
    A scalar integrator, an MPC that always requests 0.7, rounding to {-1, 0, 1}, and a
    stop rule at x >= 2:

    >>> from softland.controller import QuantizedController
    >>> from softland.mpc import StepResult
    >>> from softland.rounding import RoundingRule
    >>> class Const:
    ...     def step(self, x):
    ...         return StepResult(np.array([0.7]), "optimal", 0.0)
    >>> rule = RoundingRule(np.array([[-1.0], [0.0], [1.0]]), np.eye(1))
    >>> tr = simulate(QuantizedController(Const(), rule), [0.0],
    ...               lambda k: (np.eye(1), np.eye(1)), 5, stop=lambda x: x[0] >= 2.0)
    >>> tr.q.ravel().tolist(), tr.x.ravel().tolist(), tr.reached_target
    ([1.0, 1.0], [0.0, 1.0, 2.0], True)
    """
    x = np.asarray(x0, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be a finite vector, got {x0!r}")
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    controller.reset(warm_start=warm_start)
    xs, us, qs, status, solve_s, ps = [x], [], [], [], [], []
    reached = bool(stop(x)) if stop is not None else False
    for k in range(steps):
        if reached:
            break
        s = controller.step(x)
        A, B = plant(k)
        if record is not None:
            ps.append(np.atleast_1d(record(k)))
        x = A @ x + B @ s.q
        xs.append(x)
        us.append(s.u)
        qs.append(s.q)
        status.append(s.status)
        solve_s.append(s.seconds)
        reached = bool(stop(x)) if stop is not None else False
    xs = np.array(xs)
    m = controller.m
    u = np.array(us).reshape(-1, m)
    q = np.array(qs).reshape(-1, m)
    params = np.array(ps) if ps else np.zeros((len(u), 0))
    return Trajectory(xs, u, q, u - q, margin(X, xs), margin(C, xs), status,
                      np.array(solve_s), params, dt, reached)
