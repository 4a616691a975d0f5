"""The vehicle's closed loop: true plants drawn from Sec. 4's intervals, the target set as
stop rule, and the Monte Carlo's initial states in C.

The true plant is the exact ZOH of the continuous dynamics (1)+(14) at parameters drawn
from the intervals of Sec. 4, fixed per trial or redrawn every step. The controller
sees only the state; it uses the nominal model. A trial ends when the vehicle reaches
the target set (|y| <= x_max and |y'| <= the case study's velocity tolerance) or after
the step limit. The loop itself is :func:`softland.simulation.simulate`.
"""

from __future__ import annotations

import numpy as np

from softland.controller import QuantizedController
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule
from softland.simulation import Trajectory, margin, simulate
from softland.study.case_study import CaseStudy
from softland.study.vehicle import discrete_model, sample_parameters

__all__ = ["controller", "in_target", "initial_states", "margin", "simulate_vehicle",
           "velocity_interval"]


def in_target(case: CaseStudy, x: np.ndarray) -> bool:
    """True if x is in the target set T (Problem 1), with y' = 0 read as |y'| <= tol."""
    return bool(case.x_min <= x[0] <= case.x_max and abs(x[1]) <= case.target_velocity_tol)


class VehiclePlant:
    """True plants of one trial: parameters drawn by ``rng``, once or at every step."""

    def __init__(self, case: CaseStudy, rng: np.random.Generator, time_varying: bool,
                 params=None) -> None:
        self.case, self.rng, self.time_varying = case, rng, time_varying
        self.p = sample_parameters(case, rng, 1)[0] if params is None else np.asarray(
            params, float)
        self.AB = discrete_model(case, *self.p)

    def __call__(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        # The order of draws is the one the committed Monte Carlo was made with: the
        # initial draw, then one per step (before the step is applied) when time-varying.
        if self.time_varying:
            self.p = sample_parameters(self.case, self.rng, 1)[0]
            self.AB = discrete_model(self.case, *self.p)
        return self.AB

    def params(self, k: int) -> np.ndarray:
        """(m, b, k_a, k_e) of the plant applied at the last call."""
        return self.p


#: The controller's policy where (11) is infeasible (softland.controller.FALLBACKS) for
#: each value of the ledger's ``after_exit``.
POLICY = {"fallback": "soft", "hold": "hold"}


def controller(case: CaseStudy, mpc, rule: RoundingRule) -> QuantizedController:
    """The MPC and the rule in series, with the policy ``case.after_exit`` names."""
    return QuantizedController(mpc, rule, POLICY[case.after_exit])


def simulate_vehicle(ctrl: QuantizedController, case: CaseStudy, X: Polytope, C: Polytope,
                     x0, rng: np.random.Generator, steps: int, time_varying: bool = False,
                     params=None, warm_start: bool = False) -> Trajectory:
    """One closed-loop trial of the vehicle from x0; true parameters drawn by ``rng``
    (or ``params`` for a fixed plant)."""
    plant = VehiclePlant(case, rng, time_varying, params)
    return simulate(ctrl, x0, plant, steps, stop=lambda x: in_target(case, x), X=X, C=C,
                    dt=case.dt, record=plant.params, warm_start=warm_start)


def velocity_interval(C: Polytope, y0: float) -> tuple[float, float] | None:
    """C's velocities at position y0 with the filter at rest: the interval [v_lo, v_hi] of
    {v : (y0, v, 0) in C}, or None where that slice is empty or a point."""
    # C at (y0, ., 0) is the interval {v : a_v v <= b - a_y y0}.
    a_v, r = C.A[:, 1], C.b - C.A[:, 0] * y0
    if np.any(r[a_v == 0.0] < 0.0):
        return None
    v_hi = np.min(r[a_v > 0] / a_v[a_v > 0])
    v_lo = np.max(r[a_v < 0] / a_v[a_v < 0])
    return None if v_hi <= v_lo else (float(v_lo), float(v_hi))


def initial_states(case: CaseStudy, C: Polytope, rng: np.random.Generator, count: int,
                   max_draws: int = 100_000, inset: float = 1e-3) -> np.ndarray:
    """States of C far from the target, for the Monte Carlo.

    y0 is uniform in ``case.monte_carlo.start_positions``; at that position, with the filter at rest
    (x_q = 0), the velocity is drawn in C's velocity interval [v_lo, v_hi] as
    ``case.monte_carlo.start_speed`` says: uniform in its middle half ('middle_half'), in its upper
    quarter ('upper_quarter'), or on its upper end, moved inside by ``inset`` of the
    interval's length ('upper_boundary'; the uniform is still drawn, to keep the seeds
    paired). Positions where that slice of C is empty are redrawn; if C does not reach the
    start interval at all, a ValueError says so.
    """
    lo_f, hi_f = {"middle_half": (0.25, 0.75), "upper_quarter": (0.75, 1.0),
                  "upper_boundary": (1.0 - inset, 1.0 - inset)}[case.monte_carlo.start_speed]
    out = []
    lo_y, hi_y = case.monte_carlo.start_positions
    for _ in range(max_draws):
        if len(out) == count:
            return np.array(out)
        y0 = rng.uniform(lo_y, hi_y)
        interval = velocity_interval(C, y0)
        if interval is None:
            continue
        v_lo, v_hi = interval
        d = v_hi - v_lo
        if lo_f == hi_f:  # a point: draw anyway, so every trial consumes the same draws
            rng.random()
            v0 = v_hi - (1.0 - hi_f) * d
        else:  # v_hi - (1 - hi_f) d keeps the baseline's draws bit-identical
            v0 = rng.uniform(v_lo + lo_f * d, v_hi - (1.0 - hi_f) * d)
        out.append([y0, v0, 0.0])
    raise ValueError(f"C (with x_q = 0) does not reach the start positions "
                     f"{case.monte_carlo.start_positions}"
                     f" m: {len(out)} of {count} initial states found in {max_draws} draws")
