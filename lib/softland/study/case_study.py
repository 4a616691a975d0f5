"""The transportation-vehicle case study of Sec. 4: every value, its unit and its reason.

The paper prints no numbers for its case study. Every value below is a choice of
ours; each field carries its unit, the equation it feeds and the reason for the
value in its metadata, so that :func:`ledger` can print (and the report can
quote) the complete assumption ledger. :class:`CaseStudy` holds the plant and the
design's and closed loop's choices; the Monte Carlo's settings (:class:`MonteCarlo`) and
the verdicts' thresholds (:class:`Judging`) are two of its fields, their values in the
ledger by their own names. Every reading of an ambiguous or garbled passage of the paper
is in :data:`softland.study.readings.READINGS`.

Units are tonnes (t), kilonewtons (kN), metres (m) and seconds (s), so that
kN / t = m / s^2 and the matrices are of unit scale.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields

import numpy as np

from softland.polyhedra import Polytope


def _p(value, unit: str, equation: str, reason: str, stage: str = "offline"):
    return field(default=value, metadata={"unit": unit, "equation": equation, "reason": reason,
                                          "stage": stage})


def _online(value, unit: str, equation: str, reason: str):
    """A value used only by the MPC and the closed loop (not part of the offline design)."""
    return _p(value, unit, equation, reason, stage="closed_loop")


def _report(value, unit: str, equation: str, reason: str):
    """A value used only to present or judge the results (figures, verdicts)."""
    return _p(value, unit, equation, reason, stage="report")


def _check_choices(obj, choices: dict[str, tuple[str, ...]]) -> None:
    for name, allowed in choices.items():
        if getattr(obj, name) not in allowed:
            raise ValueError(f"{name} must be one of {allowed}, got {getattr(obj, name)!r}")


_FEASIBLE = (
    "a configuration for which the whole offline design is feasible (Algorithm 1 passes "
    "at U_0); a starting point, not tuned to make a claim hold"
)


@dataclass(frozen=True)
class MonteCarlo:
    """How the Monte Carlo draws and runs its trials: starts, plants, counts, seed, length.

    Each value says which trials are run, none how one trial runs (that is the closed
    loop's, in :class:`CaseStudy`).
    """

    start_positions: tuple[float, float] = _online(
        (-50.0, -30.0), "m", "Monte Carlo", "landings start 30-50 m before the target, far "
        "from it and well inside X_rci (y >= -100 m)")
    trials: int = _online(100, "1", "Monte Carlo", "100 seeded trials per (rounding rule, "
                     "tuning): a violation in 1 % of the trials shows with probability 63 %")
    max_steps: int = _online(600, "samples", "Monte Carlo", "300 s: ten times the slowest "
                        "landing's duration at gamma_min")
    seed: int = _online(20261214, "1", "Monte Carlo", "fixed seed: identical results on rerun")
    start_speed: str = _online(
        "middle_half", "(choice)", "Monte Carlo",
        "initial velocity at the drawn position (filter at rest): uniform in the middle half "
        "of C's velocity interval ('middle_half'), far from both edges of the cone; the atlas "
        "also starts in the upper quarter ('upper_quarter') and on C's upper boundary "
        "('upper_boundary'), where a rounding error pushes straight out")
    parameter_sampling: str = _online(
        "uniform", "(choice)", "Monte Carlo",
        "true (m, b, k_a, k_e) uniform in the intervals (the paper names no distribution); "
        "the atlas also draws only the box's corners ('vertices'), the extreme plants")

    def __post_init__(self) -> None:
        _check_choices(self, {"start_speed": ("middle_half", "upper_quarter", "upper_boundary"),
                              "parameter_sampling": ("uniform", "vertices")})


@dataclass(frozen=True)
class Judging:
    """Thresholds that turn the results into verdicts and figures' readings (none is an
    input of the design or of a trial)."""

    often_fraction: float = _report(
        0.25, "1 (fraction of steps with u_e != 0)", "Sec. 4 on Fig. 3",
        "the paper's 'often' for the sign flips of q_e has no number; a quarter of the steps "
        "is what a reader sees as often in a plot like Fig. 3 (the claim is then reproduced)")
    sometimes_fraction: float = _report(
        0.05, "1 (fraction of steps with u_e != 0)", "Sec. 4 on Fig. 3",
        "below often_fraction but from one step in twenty the flips are still noticeable: "
        "the claim is then partly reproduced")

    visible_violation: float = _report(
        0.05, "m/s (distance to X's unit-norm rows)", "Fig. 2(b)",
        "the paper's 'violated the constraints' is read off a plot; a violation of X by "
        "0.05 m/s is about 3 px in figures/fig2.png (10 m/s over ~700 px), the smallest a "
        "reader sees: the atlas records violations beyond it as well as any at all")

    def __post_init__(self) -> None:
        if not (0.0 <= self.sometimes_fraction <= self.often_fraction <= 1.0
                and self.often_fraction > 0.0):
            raise ValueError(f"need 0 <= sometimes_fraction <= often_fraction <= 1 and "
                             f"often_fraction > 0, got "
                             f"sometimes_fraction={self.sometimes_fraction!r}, "
                             f"often_fraction={self.often_fraction!r}")
        if not (math.isfinite(self.visible_violation) and self.visible_violation >= 0.0):
            raise ValueError(f"visible_violation must be finite and >= 0, got "
                             f"{self.visible_violation!r}")


@dataclass(frozen=True)
class CaseStudy:
    """Parameters of the transportation system of Sec. 4, eqs. (1), (3), (4), (14).

    The plant, the offline design's choices and the closed loop's, with the Monte Carlo's
    settings (:class:`MonteCarlo`, ``monte_carlo``) and the verdicts' thresholds
    (:class:`Judging`, ``judging``) as fields of their own. The horizon N, the tunings,
    ``after_exit`` and ``target_velocity_tol`` stay here: they define what one trial does
    (the MPC (11), its fallback, the target set T that ends a landing), so a single
    simulated landing depends on them, while the Monte Carlo's values only say which
    landings are run and how many.
    """

    m_min: float = _p(36.0, "t", "(1)",
                      "a 40 t automated vehicle, mass known to +-10 %; " + _FEASIBLE)
    m_max: float = _p(44.0, "t", "(1)", "see m_min")
    b_min: float = _p(0.8, "kN s/m", "(1)", "viscous friction 1 kN s/m +-20 %; " + _FEASIBLE)
    b_max: float = _p(1.2, "kN s/m", "(1)", "see b_min")
    k_a_min: float = _p(
        36.0, "kN", "(14b)", "pneumatic actuator: high authority (about 1 m/s^2 at full "
        "command), gain known to +-10 %; " + _FEASIBLE)
    k_a_max: float = _p(44.0, "kN", "(14b)", "see k_a_min")
    k_e_min: float = _p(
        9.0, "kN", "(14b)", "electric actuator: a quarter of the pneumatic authority, "
        "+-10 %; with k_e in [18, 22] kN, W_0 lies outside E(W_0*) (Algorithm 1 fails at U_0)")
    k_e_max: float = _p(11.0, "kN", "(14b)", "see k_e_min")
    tau_a: float = _p(
        2.0, "s", "(14a)", "slow pneumatic actuator (four samples); taken as exactly known "
        "because the paper lists only m, b, k_a, k_e as uncertain")
    dt: float = _p(0.5, "s", "(3)", "sample period: a quarter of tau_a; " + _FEASIBLE)
    rci_horizon: float = _p(
        50.0, "s", "Algorithm 2",
        "look-ahead cap of Algorithm 2 (iterations = rci_horizon / dt): Omega_k is the set "
        "kept in X for k dt seconds, and it stops changing once k dt exceeds the slowest "
        "landing the cone allows (measured: 13.5 s at the baseline, 11.4 s at dt = 0.11 s); "
        "50 s is over three times that (100 iterations at dt = 0.5 s)")
    gamma_min: float = _p(0.15, "1/s", "(4)", "slowest allowed approach: speed 0.15 m/s per "
                          "metre to go; " + _FEASIBLE)
    gamma_max: float = _p(0.6, "1/s", "(4)", "fastest allowed approach: 0.6 m/s per metre "
                          "to go; " + _FEASIBLE)
    x_min: float = _p(-2.0, "m", "Sec. 4, T", "printed in Sec. 4: target |y| <= 2 m")
    x_max: float = _p(2.0, "m", "Sec. 4, T", "printed in Sec. 4")
    q_e_levels: tuple[float, ...] = _p((-1.0, 0.0, 1.0), "1 (normalized command)", "Sec. 4, Q",
                                       "printed in Sec. 4: brake, idle, full throttle")
    q_a_levels: tuple[float, ...] = _p((-1.0, -0.5, 0.0, 0.5, 1.0), "1 (normalized command)",
                                       "Sec. 4, Q", "printed in Sec. 4")

    relaxed_input: str = _p(
        "last_passing", "(choice)", "Algorithm 1",
        "which U_k Algorithm 1 returns: 'last_passing', the last U_k whose error set lies in "
        "E(W_k*), so Corollary 2 holds for the U the MPC uses; the atlas also tries "
        "'conv_q' (U_0 = conv(Q)) and 'first_failing' (the paper's literal 'U = U_k' after "
        "the loop, whose W_k is the first not inside E(W_k*))")
    rci_y_min: float = _p(
        -100.0, "m", "X_rci (Algorithm 2)", "X is unbounded; Algorithm 2 starts from X cut at "
        "y >= -100 m, twice as far as the farthest landing start (50 m): an RCI set of a "
        "subset of X is RCI for X")
    rci_xq_max: float = _p(
        1.5, "1 (filter state)", "X_rci (Algorithm 2)", "bound |x_q| <= 1.5 on the free filter "
        "state: implemented commands are in [-1, 1], so |x_q| <= 1 is invariant for the "
        "plant; the bound leaves room and keeps X_rci bounded")

    horizon: int = _online(10, "samples", "(11)", "N = 10 samples = 5 s, longer than the "
                      "pneumatic time constant (2 s) so the slow actuator is planned for")
    tuning_fast: tuple[tuple[float, ...], tuple[float, ...]] = _online(
        ((1.0, 0.0, 0.0), (1e-3, 1e-3)), "Q: 1/m^2, 1/(m/s)^2, 1; R: 1", "(11a)",
        "maximizes approach velocity: only the position error is penalized, so the MPC "
        "rushes to the target along the upper edge of the cone")
    tuning_slow: tuple[tuple[float, ...], tuple[float, ...]] = _online(
        ((1e-2, 10.0, 0.0), (1e-3, 1e-3)), "Q: 1/m^2, 1/(m/s)^2, 1; R: 1", "(11a)",
        "minimizes approach velocity: the velocity is penalized 1000 times the position, "
        "so the MPC creeps along the lower edge of the cone")
    target_velocity_tol: float = _online(
        0.05, "m/s", "T (Problem 1)", "the target set asks y' = 0, which quantized inputs hit "
        "with probability zero; at 0.05 m/s the vehicle moves 2.5 cm per sample and the "
        "holding brake (Sec. 2.2) takes over")
    monte_carlo: MonteCarlo = field(default_factory=MonteCarlo)
    after_exit: str = _online(
        "fallback", "(choice)", "closed loop",
        "when (11) is infeasible (the state left C, possible only for a rule the guarantee "
        "does not cover): the soft-constrained QP ('fallback'); the atlas also holds the "
        "last requested input ('hold'), what a controller without a fallback does")


    judging: Judging = field(default_factory=Judging)

    def __post_init__(self) -> None:
        choices = {"relaxed_input": ("last_passing", "conv_q", "first_failing"),
                   "after_exit": ("fallback", "hold")}
        _check_choices(self, choices)
        for lo, hi in (("m_min", "m_max"), ("b_min", "b_max"), ("k_a_min", "k_a_max"),
                       ("k_e_min", "k_e_max")):
            if not 0.0 < getattr(self, lo) <= getattr(self, hi):
                raise ValueError(f"need 0 < {lo} <= {hi}, got {getattr(self, lo)}, "
                                 f"{getattr(self, hi)}")
        if not (self.tau_a > 0 and self.dt > 0):
            raise ValueError("tau_a and dt must be positive")
        if not (math.isfinite(self.rci_horizon) and self.rci_horizon >= self.dt):
            raise ValueError(f"rci_horizon must be finite and at least dt, got "
                             f"{self.rci_horizon!r}")
        if not 0.0 < self.gamma_min < self.gamma_max:
            raise ValueError(f"eq. (4) needs 0 < gamma_min < gamma_max, got "
                             f"gamma_min={self.gamma_min}, gamma_max={self.gamma_max}")
        if not self.x_min < 0.0 < self.x_max:
            raise ValueError("the target set needs x_min < 0 < x_max")
        if not (self.rci_y_min < self.x_min and self.rci_xq_max > 0):
            raise ValueError("X_rci needs rci_y_min < x_min and rci_xq_max > 0")

    # -- derived values -------------------------------------------------------------
    @property
    def rci_iterations(self) -> int:
        """Algorithm 2's cap: the look-ahead ``rci_horizon`` in steps of dt."""
        return math.ceil(self.rci_horizon / self.dt - 1e-9)

    @property
    def nominal(self) -> dict[str, float]:
        """Nominal parameters (the estimate xi-hat of (11b)): interval midpoints."""
        return {
            "m": 0.5 * (self.m_min + self.m_max),
            "b": 0.5 * (self.b_min + self.b_max),
            "k_a": 0.5 * (self.k_a_min + self.k_a_max),
            "k_e": 0.5 * (self.k_e_min + self.k_e_max),
        }

    @property
    def intervals(self) -> dict[str, tuple[float, float]]:
        """Parameter intervals [lower, upper] of Sec. 4."""
        return {
            "m": (self.m_min, self.m_max),
            "b": (self.b_min, self.b_max),
            "k_a": (self.k_a_min, self.k_a_max),
            "k_e": (self.k_e_min, self.k_e_max),
        }

    @property
    def Q(self) -> np.ndarray:
        """The finite input set Q = {-1, 0, 1} x {-1, -0.5, 0, 0.5, 1}, rows q = [q_e, q_a]."""
        return np.array(list(itertools.product(self.q_e_levels, self.q_a_levels)), dtype=float)

    @property
    def X(self) -> Polytope:
        """State constraint set (5), X = S x R, as H-representation in x = [y, y', x_q].

        The soft-landing cone (4) reads
        ``gamma_max y + y' <= gamma_max x_max`` and
        ``-gamma_min y - y' <= -gamma_min x_min``. The set is unbounded (a wedge times a
        free filter state), so it is returned without vertices.
        """
        A = np.array([[self.gamma_max, 1.0, 0.0], [-self.gamma_min, -1.0, 0.0]])
        b = np.array([self.gamma_max * self.x_max, -self.gamma_min * self.x_min])
        return Polytope.from_halfspaces(A, b, bounded=False)

    @property
    def X_rci(self) -> Polytope:
        """X cut to a box (``rci_y_min <= y``, ``|x_q| <= rci_xq_max``): Algorithm 2's start."""
        X = self.X
        A = np.vstack([X.A, [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
        b = np.r_[X.b, -self.rci_y_min, self.rci_xq_max, self.rci_xq_max]
        return Polytope.from_halfspaces(A, b)

    @property
    def units(self) -> dict[str, str]:
        """Unit of every value, by name (the nested settings' values by their own names)."""
        return {f.name: f.metadata["unit"] for _, f in _values(self)}

    def parameters(self, stage: str | None = None) -> dict[str, object]:
        """All values, or only those of one ``stage`` ("offline", "closed_loop", "report"),
        by name: the nested settings' values (``monte_carlo``, ``judging``) flat, by their
        own names."""
        return {f.name: getattr(owner, f.name) for owner, f in _values(self)
                if stage is None or f.metadata["stage"] == stage}


def _values(case: CaseStudy):
    """(owner, field) of every value: CaseStudy's own, and its settings' fields in place
    of ``monte_carlo`` and ``judging`` (value names are unique across the three)."""
    for f in fields(case):
        value = getattr(case, f.name)
        if isinstance(value, (MonteCarlo, Judging)):
            yield from ((value, g) for g in fields(value))
        else:
            yield case, f


def ledger(case: CaseStudy | None = None) -> list[dict[str, object]]:
    """The assumption ledger: one row per value, with unit, equation and reason."""
    case = CaseStudy() if case is None else case
    return [
        {"name": f.name, "value": getattr(owner, f.name), **f.metadata}
        for owner, f in _values(case)
    ]
