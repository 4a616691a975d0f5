"""How an online step of the MPC (11) ended: its status, its result, its errors."""

from __future__ import annotations

from enum import StrEnum
from typing import NamedTuple

import numpy as np


class Status(StrEnum):
    """How a step's u0 was obtained. A str: the values are those the JSON summaries store.

    OPTIMAL
        u0 is the verified optimum of (11).
    CORRECTED
        The solver gave no verified optimum at a feasible state; u0 is admissible (in
        C_xu (13) and U) but not optimal (:func:`softland.mpc.recovery.corrected_step`).
    FALLBACK
        (11) is infeasible; u0 is the soft QP of :func:`softland.mpc.recovery.fallback`.
    HELD
        (11) is infeasible and the controller holds its last input instead (a controller
        without a soft fallback, the case study's ``after_exit = "hold"``). The MPC itself
        never returns it; a wrapper that holds does (``softland.study.closed_loop``).

    Examples
    --------
    >>> Status.HELD == "held", Status.HELD in FALLBACK_STATUSES
    (True, True)
    """

    OPTIMAL = "optimal"
    CORRECTED = "corrected"
    FALLBACK = "fallback"
    HELD = "held"


#: The statuses of a step where (11) was infeasible and something else answered.
FALLBACK_STATUSES = frozenset({Status.FALLBACK, Status.HELD})


class StepResult(NamedTuple):
    """One MPC step: the requested input u0 and how it was obtained (immutable).

    ``status`` is a :class:`Status` (or its string value: "optimal", "corrected",
    "fallback", "held"). ``iterations`` are DAQP's
    (summed over the rounds of constraint generation) or OSQP's, ``rounds`` the number of
    restricted QPs solved. A named tuple: built in every online step, where a frozen
    dataclass's construction was measured at a few microseconds.
    """

    u0: np.ndarray
    status: Status | str
    seconds: float
    iterations: int = 0
    z: np.ndarray | None = None  # the stacked inputs u_0..u_{N-1} of the QP
    rounds: int = 0


class InfeasibleStateError(RuntimeError):
    """The QP (11) has no solution at this state (x0 outside the feasible set of C_xu)."""


class SolverError(RuntimeError):
    """A solver failed without deciding the problem (an iteration limit, cycling, a wrong
    answer): nothing is known about the state, so unlike :class:`InfeasibleStateError` the
    closed loop does not answer it with a fallback."""
