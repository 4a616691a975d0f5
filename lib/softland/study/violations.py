"""How far a state outside X is, in metres and in metres per second apart.

X's rows mix position and velocity (the cone S of (4): gamma_min (x_min - y) <= y' <=
gamma_max (x_max - y)), so a row's violation is in neither unit. Here a state outside X
is measured twice: how far its position must move at its velocity to re-enter X (m), and
how far its velocity must move at its position (m/s); either may be infinite (no shift of
that coordinate alone re-enters X: a position far beyond the target needs a velocity the
cone's other edge forbids).
"""

from __future__ import annotations

import numpy as np

from softland.polyhedra import Polytope
from softland.study.trials import ran_away


def shift_to(X: Polytope, x: np.ndarray, axis: int) -> float:
    """The smallest |t| with x + t e_axis in X (0 inside X, inf if no t works)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (X.dim,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x must be a finite state of length {X.dim}; got {x!r}")
    a, slack = X.A[:, axis], X.b - X.A @ x  # row i needs t a_i <= slack_i
    lo, hi = -np.inf, np.inf
    for ai, si in zip(a, slack):
        if ai > 0:
            hi = min(hi, si / ai)
        elif ai < 0:
            lo = max(lo, si / ai)
        elif si < 0:
            return np.inf  # a row this coordinate does not enter is violated
    if lo > hi:
        return np.inf
    return 0.0 if lo <= 0.0 <= hi else float(min(abs(lo), abs(hi)))


def components(X: Polytope, states: np.ndarray) -> tuple[float, float]:
    """The worst position shift (m) and velocity shift (m/s) over ``states`` outside X,
    each the largest over the states that coordinate alone can repair (0 if none is
    outside; inf if it repairs none of them)."""
    outside = [x for x in np.atleast_2d(states) if np.any(X.A @ x > X.b)]
    if not outside:
        return 0.0, 0.0
    out = []
    for axis in (0, 1):
        finite = [d for d in (shift_to(X, x, axis) for x in outside) if np.isfinite(d)]
        out.append(float(max(finite)) if finite else np.inf)
    return out[0], out[1]


def summary(runs, X: Polytope, visible: float) -> list[dict[str, object]]:
    """Per (controller, tuning): the trials outside X, those that end beyond it by more
    than ``visible`` (runaways) apart from the others (edge crossings), and the edge
    crossings' worst distance outside X in m (position shift) and in m/s (velocity
    shift), each over the states that coordinate alone can repair (None: it repairs
    none)."""
    out = []
    for (rule, tuning), trajs in runs.items():
        crossed = [t for t in trajs if np.any(np.asarray(t.margin_X) < 0.0)]
        away = [ran_away(t.margin_X, visible) for t in crossed]
        runaway = [t for t, a in zip(crossed, away) if a]
        # A runaway's distance grows with the trial's length: its count says enough.
        worst = [components(X, t.x) for t, a in zip(crossed, away) if not a]
        out.append({"controller": rule, "tuning": tuning, "trials": len(trajs),
                    "outside_X": len(crossed), "ran_away": len(runaway),
                    "edge_crossings": len(crossed) - len(runaway),
                    "worst_position_m": _finite(max((w[0] for w in worst), default=0.0)),
                    "worst_velocity_m_per_s": _finite(max((w[1] for w in worst),
                                                          default=0.0))})
    return out


def _finite(value: float) -> float | None:
    """JSON has no infinity: None where no shift of that coordinate alone re-enters X
    from any of the states."""
    return None if np.isinf(value) else value
