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


def ran_away(margin_X: np.ndarray, visible: float) -> bool:
    """True if a trial's last state is beyond X by more than ``visible``: it left C and
    did not come back within the visibility threshold before the trial ended (a runaway,
    not a crossing of X's edge that comes back). Only the last state is read.

    >>> ran_away(np.array([1.0, -0.5, -2.0]), 0.1), ran_away(np.array([1.0, -0.5, 0.2]), 0.1)
    (True, False)
    """
    margin_X = np.asarray(margin_X)
    return bool(margin_X.size and margin_X[-1] < -visible)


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


def edge_crossings(trajs, X: Polytope, visible: float) -> tuple[float, float]:
    """The worst position shift (m) and velocity shift (m/s) outside X over the trials
    that crossed X's edge and did not run away (:func:`ran_away`): :func:`components` of
    all their states (0 if none crossed; inf if that coordinate alone repairs none of
    them). A runaway's distance grows with the trial's length, so it is counted apart,
    not measured."""
    crossing = [np.atleast_2d(t.x) for t in trajs
                if np.any(np.asarray(t.margin_X) < 0.0) and not ran_away(t.margin_X, visible)]
    return components(X, np.vstack(crossing)) if crossing else (0.0, 0.0)


def summary(runs, X: Polytope, visible: float) -> list[dict[str, object]]:
    """Per (controller, tuning): the trials outside X, those that end beyond it by more
    than ``visible`` (runaways) apart from the others (edge crossings), and the edge
    crossings' worst distance outside X in m (position shift) and in m/s (velocity
    shift) by :func:`edge_crossings` (None: that coordinate alone repairs none)."""
    out = []
    for (rule, tuning), trajs in runs.items():
        crossed = [t for t in trajs if np.any(np.asarray(t.margin_X) < 0.0)]
        runaway = sum(ran_away(t.margin_X, visible) for t in crossed)
        position, velocity = edge_crossings(trajs, X, visible)
        out.append({"controller": rule, "tuning": tuning, "trials": len(trajs),
                    "outside_X": len(crossed), "ran_away": runaway,
                    "edge_crossings": len(crossed) - runaway,
                    "worst_position_m": finite(position),
                    "worst_velocity_m_per_s": finite(velocity)})
    return out


def finite(value: float) -> float | None:
    """JSON has no infinity: None where no shift of that coordinate alone re-enters X
    from any of the states."""
    return None if np.isinf(value) else value
