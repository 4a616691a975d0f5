"""One paired-trial runner, for every experiment of the study.

The Monte Carlo of Fig. 2-3 (:mod:`softland.study.montecarlo`), the baselines
(:mod:`softland.study.baselines`) and every row of the claim atlas
(:mod:`softland.study.atlas.task`) differ in which controllers they run, not in how a
trial runs: :func:`run_paired` runs a mapping (controller name, tuning) -> :class:`Loop`
on the same trials, under the paper's rule names (:data:`RULES`) and tunings
(:data:`TUNINGS`, :func:`tunings`). So their numbers are comparable by construction; each
(controller, tuning)'s trials are then reported as one
:class:`~softland.study.summary.RunSummary`.

Pairing: trial i of every (controller, tuning) starts at the i-th state of
:func:`softland.study.closed_loop.initial_states` drawn with
``np.random.default_rng(seed)``, and its true parameters are drawn by
``np.random.default_rng([seed, i])``: the seeding the committed data were made with.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from softland.controller import QuantizedController
from softland.mpc import Tuning
from softland.polyhedra import Polytope
from softland.simulation import Trajectory
from softland.study.case_study import CaseStudy
from softland.study.closed_loop import initial_states, simulate_vehicle

#: The paper's two rounding rules: (7) with the designed W*, and W = I (Fig. 2(a), (b)).
RULES = ("designed", "naive")
#: The two tunings of (11a) (Fig. 2's discussion), in the order every run lists them.
TUNINGS = ("fast", "slow")


def tunings(case: CaseStudy) -> dict[str, Tuning]:
    """The tunings of :data:`TUNINGS` as (11a)'s weights, named as in the paper's Fig. 2
    discussion."""
    return {
        "fast": Tuning(*case.tuning_fast, case.horizon, name="fast"),
        "slow": Tuning(*case.tuning_slow, case.horizon, name="slow"),
    }


def run_paired(loops: Mapping[tuple[str, str], QuantizedController], case: CaseStudy,
               C: Polytope,
               trials: int | None = None, time_varying: bool = False,
               seed: int | None = None) -> dict[tuple[str, str], list[Trajectory]]:
    """Every (controller name, tuning) of ``loops`` on the same paired trials.

    Parameters
    ----------
    loops : mapping
        (controller name, tuning) -> :class:`~softland.controller.QuantizedController`
        (the MPC, its rule (7), the policy of ``case.after_exit``). Instances, not
        factories: the controllers of one tuning share its MPC (one QP, rounded by each
        rule), and they run in the mapping's order, each trial after the other, warm
        started from the last solve, as the committed data were made: the order is part
        of the result at solver precision (a worst-case search, whose verdict must not
        depend on it, starts every trial cold: :mod:`softland.falsify`).
    case : CaseStudy
        The case study: X, the start positions and speeds, the parameter intervals,
        ``max_steps``; ``case.monte_carlo.trials`` and ``case.monte_carlo.seed`` unless given.
    C : Polytope
        The invariant set the initial states are drawn in and whose exits are recorded.
    trials, seed : int, optional
        How many trials, and the seed of their draws (defaults: ``case.monte_carlo.trials``,
        ``case.monte_carlo.seed``).
    time_varying : bool
        True parameters redrawn every step (xi time-varying, as (6) allows) instead of
        fixed per trial.

    Returns
    -------
    dict
        (controller name, tuning) -> the trials' trajectories, in ``loops``' order.
    """
    trials = case.monte_carlo.trials if trials is None else trials
    seed = case.monte_carlo.seed if seed is None else seed
    x0s = initial_states(case, C, np.random.default_rng(seed), trials)
    return {key: [simulate_vehicle(ctrl, case, case.X, C, x0, np.random.default_rng([seed, i]),
                                   case.monte_carlo.max_steps, time_varying, warm_start=True)
                  for i, x0 in enumerate(x0s)]
            for key, ctrl in loops.items()}
