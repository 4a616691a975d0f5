"""The atlas's space: every choice of the paper we vary, the Sobol points and the named rows.

:data:`DIMENSIONS` lists every choice, with its range, its scale and why (the atlas's part
of the ledger). A configuration is a point of the unit cube mapped onto the dimensions;
the points are a scrambled Sobol design (``scipy.stats.qmc``, seeded) plus the ledger
baseline and named rows (the one-factor slice of the old sensitivity sweep and the
baseline values the atlas questions on physical grounds).

The task (:mod:`softland.study.atlas.task`) reads :data:`BASELINE` from here, so this
module's code is part of a row's version; the ``why`` of a dimension or a named row is
prose and is not (:mod:`softland.study.provenance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from scipy.stats import qmc

from softland.study.case_study import CaseStudy


@dataclass(frozen=True)
class Dimension:
    """One choice the paper leaves open: its range or levels, its scale, and why.

    ``scale`` is 'linear', 'log' or 'integer' (a continuous range ``[low, high]``) or
    'factor' (one of ``levels``). ``baseline`` is the ledger's value. ``label`` is its
    name for a reader, with the unit in brackets (a figure's axis label).
    """

    name: str
    scale: str
    why: str
    baseline: object
    low: float | None = None
    high: float | None = None
    levels: tuple = ()
    label: str = ""

    def value(self, t: float):
        """The value at the unit-cube coordinate t in [0, 1)."""
        if self.scale == "factor":
            return self.levels[min(int(t * len(self.levels)), len(self.levels) - 1)]
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + t * math.log(self.high / self.low)))
        v = self.low + t * (self.high - self.low)
        return round(v) if self.scale == "integer" else float(v)

    def unit(self, value) -> float | None:
        """The inverse of :meth:`value` onto [0, 1] (None for a factor)."""
        if self.scale == "factor":
            return None
        if self.scale == "log":
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    def to_json(self) -> dict[str, object]:
        """Name, range or levels, scale, baseline and reason."""
        return {"name": self.name, "low": self.low, "high": self.high, "scale": self.scale,
                "levels": list(self.levels), "baseline": self.baseline, "why": self.why}


_B = CaseStudy()
_SLOW_Q, _R = _B.tuning_slow[0], _B.tuning_slow[1]
#: Every dimension of the atlas: a range from the issue that asked for it, the scale the
#: physics suggests (log for ratios and time scales spanning a decade or more).
DIMENSIONS: tuple[Dimension, ...] = (
    Dimension("gamma_min", "linear", "slowest allowed approach (4): 0.08-0.2 1/s brackets "
              "the ledger's 0.15; below 0.08 a 50 m landing takes over 10 min", 0.15,
              0.08, 0.2,
              label=r"slowest approach $\gamma_{min}$ [1/s]"),
    Dimension("gamma_ratio", "log", "fastest over slowest allowed approach, "
              "gamma_max / gamma_min (4): sampled as a ratio so that every point has "
              "gamma_max > gamma_min (sampling gamma_max on its own gave 8 of 256 invalid "
              "cones); 1.25-4.5 spans gamma_max = 0.1-0.9 1/s. The ledger's 0.6 / 0.15 = 4 "
              "allows 31 m/s at 50 m, which 1 m/s^2 of braking cannot use, so X's upper edge "
              "binds only near the target; gamma_max 0.12-0.3 is the physical range",
              0.6 / 0.15, 1.25, 4.5,
              label=r"approach ratio $\gamma_{max}/\gamma_{min}$ [-]"),
    Dimension("relaxed_input", "factor", "which U_k Algorithm 1 returns (the ledger's "
              "relaxed_input): the paper's literal reading, U_0, or ours", "last_passing",
              levels=("last_passing", "conv_q", "first_failing"),
              label=r"relaxed input set $\mathcal{U}_k$ (Algorithm 1)"),
    Dimension("position_over_velocity", "log", "the slow tuning's weight on position over "
              "that on velocity (ledger 1e-3; the fast tuning weighs position only): from "
              "creeping to rushing", _SLOW_Q[0] / _SLOW_Q[1], 1e-4, 1e2,
              label="slow tuning: position / velocity weight [-]"),
    Dimension("R", "log", "input weight of both tunings (geometric mean of R_e, R_a; "
              "ledger 1e-3): cheap to expensive inputs relative to a unit position error",
              math.sqrt(_R[0] * _R[1]), 1e-4, 1e-1,
              label="input weight $R$ (both tunings) [-]"),
    Dimension("R_e_over_R_a", "log", "electric over pneumatic input weight (ledger 1): the "
              "MPC's preference between the actuators, which Fig. 3's sign flips depend on",
              _R[0] / _R[1], 0.1, 100.0,
              label="input weight ratio $R_e/R_a$ [-]"),
    Dimension("N", "integer", "horizon [samples] (ledger 10): from shorter than tau_a/dt to "
              "several pneumatic time constants", _B.horizon, 5, 30,
              label="MPC horizon $N$ [samples]"),
    Dimension("start_distance", "log", "distance to go at the start [m]: positions drawn in "
              "[-d, -0.6 d] (ledger d = 50: -50 to -30 m); X_rci reaches -max(100, 2 d)",
              -_B.monte_carlo.start_positions[0], 10.0, 100.0,
              label="distance to go at the start [m]"),
    Dimension("start_speed", "factor", "initial speed within C's velocity interval (ledger "
              "start_speed): the middle half, the upper quarter, or C's upper boundary",
              _B.monte_carlo.start_speed, levels=("middle_half", "upper_quarter", "upper_boundary"),
              label=r"initial speed within $\mathcal{C}$"),
    Dimension("tau_a", "log", "pneumatic time constant [s] (ledger 2): flips grow as tau_a/dt "
              "shrinks", _B.tau_a, 0.1, 3.0,
              label=r"pneumatic time constant $\tau_a$ [s]"),
    Dimension("dt", "log", "sample period [s] (ledger 0.5): each rounding error acts for dt",
              _B.dt, 0.1, 1.0,
              label=r"sample period $\Delta t$ [s]"),
    Dimension("k_e_over_k_a", "linear", "electric over pneumatic authority (ledger 0.25); the "
              "pneumatic gain stays 40 kN nominal", 0.25, 0.1, 0.5,
              label="electric / pneumatic gain $k_e/k_a$ [-]"),
    Dimension("m_width", "linear", "relative half-width of the mass interval (ledger 0.1)",
              0.1, 0.05, 0.3,
              label="mass uncertainty, relative half-width [-]"),
    Dimension("b_width", "linear", "relative half-width of the friction interval (ledger "
              "0.2)", 0.2, 0.2, 0.5,
              label="friction uncertainty, relative half-width [-]"),
    Dimension("gain_width", "linear", "relative half-width of both actuator gains' intervals "
              "(ledger 0.1)", 0.1, 0.05, 0.2,
              label="actuator gain uncertainty, relative half-width [-]"),
    Dimension("parameter_sampling", "factor", "how the true plants are drawn (ledger "
              "parameter_sampling)", _B.monte_carlo.parameter_sampling,
              levels=("uniform", "vertices"),
              label="how the true plants are drawn"),
    Dimension("time_varying", "factor", "true parameters fixed per trial or redrawn every "
              "step (xi time-varying, as (6) allows)", False, levels=(False, True),
              label="true parameters redrawn every step"),
    Dimension("after_exit", "factor", "what the controller does where (11) is infeasible "
              "(ledger after_exit)", _B.after_exit, levels=("fallback", "hold"),
              label=r"what the controller does outside $\mathcal{C}$"),
)
#: Choices the issue lists that the atlas does not vary yet, and why.
NOT_VARIED = {
    "tau_a_width": "an uncertain tau_a needs a cover (6) in tau_a; vehicle.polytopic_cover "
                   "covers the ratios b/m, k_a/m, k_e/m only",
}
BASELINE = {d.name: d.baseline for d in DIMENSIONS}


def sobol_points(count: int, seed: int) -> list[dict[str, object]]:
    """``count`` points of a scrambled Sobol design over :data:`DIMENSIONS` (seeded)."""
    sampler = qmc.Sobol(d=len(DIMENSIONS), scramble=True, seed=seed)
    # Sobol's balance holds for powers of two; other counts take the first points.
    m = max(0, math.ceil(math.log2(max(count, 1))))
    U = sampler.random_base2(m)[:count]
    return [{d.name: d.value(float(t)) for d, t in zip(DIMENSIONS, u)} for u in U]


class NamedRow(NamedTuple):
    """A configuration named for what it changes: its id, its overrides of the baseline,
    and why it is in the atlas."""

    id: str
    overrides: dict
    why: str


def named_rows() -> list[NamedRow]:
    """The baseline, the one-factor sensitivity sweep (intervals scaled around their own
    widths, as the sweep meant), and the questioned baseline values."""
    return [
        NamedRow("baseline", {}, "the ledger's values"),
        NamedRow("sweep: U = conv(Q)", {"relaxed_input": "conv_q"},
                 "U = U_0 = conv(Q): Algorithm 1 stopped at k = 0"),
        NamedRow("sweep: gamma_max = 0.4", {"gamma_ratio": 0.4 / 0.15},
                 "a narrower cone from above"),
        NamedRow("sweep: gamma_min = 0.25", {"gamma_min": 0.25, "gamma_ratio": 0.6 / 0.25},
                 "a narrower cone from below (outside the atlas's gamma_min "
                 "range; gamma_max stays 0.6)"),
        NamedRow("sweep: intervals x 0.5",
                 {"m_width": 0.05, "b_width": 0.1, "gain_width": 0.05},
                 "half of every interval's own half-width"),
        NamedRow("sweep: intervals x 1.5",
                 {"m_width": 0.15, "b_width": 0.3, "gain_width": 0.15},
                 "1.5 times every interval's own half-width"),
        NamedRow("sweep: dt = 0.25 s", {"dt": 0.25}, "a shorter sample period"),
        NamedRow("sweep: dt = 1 s", {"dt": 1.0}, "a longer sample period"),
        NamedRow("gamma_max = 0.2", {"gamma_ratio": 0.2 / 0.15},
                 "a physical upper edge: 10 m/s at 50 m"),
        NamedRow("|x_q| <= 1.0", {"_rci_xq_max": 1.0},
                 "X_rci's filter bound at 1.0, where implemented commands in [-1, 1] keep "
                 "the filter (the ledger's 1.5 inflates C)"),
    ]


def tasks_for(configurations: int, seed: int) -> list[tuple[str, dict]]:
    """The named rows, then the Sobol points (``sobol_000``, ...)."""
    named = [(row_id, {**BASELINE, **over}) for row_id, over, _ in named_rows()]
    return named + [(f"sobol_{i:03d}", v) for i, v in enumerate(sobol_points(configurations,
                                                                             seed))]


#: The run of ``nox -s atlas`` (the defaults of ``python -m softland.study atlas``).
CONFIGURATIONS, TRIALS, SEED = 256, 50, 20261216


def same_configuration(a: dict, b: dict) -> bool:
    """Whether two atlas entries (rows, picks or drawn cases: ``id`` and ``values``) name
    one configuration: the same id and the same values (an id of another run's Sobol
    design names other values)."""
    return a.get("id") is not None and a.get("id") == b.get("id") \
        and a.get("values") == b.get("values")


def is_sobol(row: dict) -> bool:
    """A point of the Sobol design (the sample of the space), not a named row."""
    return str(row.get("id", "")).startswith("sobol_")


class Difference(NamedTuple):
    """Where a configuration differs from the ledger baseline: a dimension (``label``, its
    unit-scale distance ``unit`` from the baseline, or None for a factor's level) or a
    named row's override of a ledger value that is no dimension (``label`` None)."""

    name: str
    value: object
    baseline: object
    label: str | None
    unit: float | None


def differences(values: dict[str, object]) -> list[Difference]:
    """The dimensions whose value in ``values`` differs from the baseline (a dimension
    left out takes the baseline's), in the order of :data:`DIMENSIONS`, then the
    overrides of ledger values that are no dimension (``_rci_xq_max``) that differ."""
    out = []
    for d in DIMENSIONS:
        v = values.get(d.name, d.baseline)
        if v != d.baseline:
            out.append(Difference(d.name, v, d.baseline, d.label, None if d.scale == "factor"
                                  else abs(d.unit(v) - d.unit(d.baseline))))
    return out + [Difference(k[1:], v, getattr(_B, k[1:]), None, None)
                  for k, v in values.items() if k.startswith("_") and v != getattr(_B, k[1:])]


def distance(values: dict[str, object]) -> float:
    """Normalized distance of a configuration to the ledger baseline (the paper-like rule
    of ``readings.READINGS``): Euclidean over the dimensions' unit scales, 1 for a factor
    whose level differs and for an override of a ledger value (:func:`differences`)."""
    found = differences(values)
    s = sum(1.0 if d.unit is None else d.unit ** 2 for d in found if d.label is not None)
    return math.sqrt(s + sum(1.0 for d in found if d.label is None))
