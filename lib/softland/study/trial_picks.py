"""Which trial a figure shows, and whether a re-simulated trial is the stored one.

Fig. 3 shows the trial :func:`fig3_pick` picks (the designed rule's fast-tuning trial with
the median sign-flip fraction; the Fig. 3 reading of
:data:`softland.study.readings.READINGS` gives the reason); the notebooks
re-simulate it and :func:`compare_trials` checks that it is the Monte Carlo's. Trials are
:class:`softland.simulation.Trajectory` objects or the dicts of arrays the pipeline
stores; :func:`trial_field` reads either.
"""

from __future__ import annotations

import numpy as np

from softland.tolerances import DEFAULT, Tolerances


def trial_field(trial, name: str) -> np.ndarray:
    """An array of a trial: a :class:`softland.simulation.Trajectory` or a dict of arrays
    (``load_trajectories``); the figures and the trial rules read trials through it."""
    return trial[name] if isinstance(trial, dict) else getattr(trial, name)


#: How far a re-simulated trial may sit from the Monte Carlo's: states and requests to
#: the QP's optimality at solver precision (the Monte Carlo's MPC warm-starts from the
#: trial before, a fresh one does not; both are exact to ~1e-9).
RESIMULATION_TOL = 1e-6


def compare_trials(stored, resimulated, tol: float = RESIMULATION_TOL) -> dict[str, object]:
    """Where a re-simulated trial agrees with the stored one (arrays ``x``, ``u``, ``q``).

    ``agree`` is True when every implemented q is the same and every state and request is
    within ``tol``, or when they part at one step (``parted_at``) whose requests are
    within ``tol`` of each other with the same states before it: a request within solver
    precision of a boundary of the rounding rule's cells, rounded the other way, after
    which two valid trials go their own ways. Otherwise False (a real difference).
    """
    x, u, q = (np.asarray(trial_field(stored, k)) for k in ("x", "u", "q"))
    x2, u2, q2 = (np.asarray(trial_field(resimulated, k)) for k in ("x", "u", "q"))
    if not (len(q) and len(q2)):  # a trial that starts in the target has no step
        same = len(q) == len(q2) and np.allclose(x, x2, rtol=0, atol=tol)
        return {"agree": bool(same), "parted_at": None, "x_gap": 0.0, "u_gap": 0.0,
                "steps": (len(q), len(q2))}
    n = min(len(q), len(q2))
    differs = np.flatnonzero(np.any(q[:n] != q2[:n], axis=1))
    if len(differs):
        k = int(differs[0])  # x[k] is the state u[k] was computed at
        x_gap = float(np.max(np.abs(x[: k + 1] - x2[: k + 1])))
        u_gap = float(np.max(np.abs(u[: k + 1] - u2[: k + 1])))
        agree = x_gap <= tol and u_gap <= tol
    else:
        k = None
        same_length = len(q) == len(q2) and len(x) == len(x2)
        x_gap = float(np.max(np.abs(x - x2))) if same_length else np.inf
        u_gap = float(np.max(np.abs(u - u2))) if same_length else np.inf
        agree = same_length and x_gap <= tol and u_gap <= tol
    return {"agree": bool(agree), "parted_at": k, "x_gap": x_gap, "u_gap": u_gap,
            "steps": (len(q), len(q2))}


def flip_fractions(trials, tol: Tolerances = DEFAULT) -> list[float]:
    """Each trial's sign-flip fraction (:func:`softland.study.summary.sign_flips`:
    steps with u_e != 0 whose q_e has the opposite sign), the measure the report uses."""
    from softland.study.summary import sign_flips

    return [sign_flips(trial_field(t, "u"), trial_field(t, "q"), tol=tol) for t in trials]


def median_flip_trial(trials, tol: Tolerances = DEFAULT) -> int:
    """Index of the trial whose sign-flip fraction is the median over ``trials``.

    Fig. 3's rule (:func:`fig3_pick`): for an even count the lower median (the
    ``(n - 1) // 2``-th of the sorted fractions, 0-based), and of the trials with that
    fraction the lowest index. E.g. fractions [0.1, 0.5, 0.3] -> 2; [0.1, 0.5, 0.3, 0.2]
    -> 3 (lower median 0.2); [0.3, 0.1, 0.3] -> 0.
    """
    fractions = flip_fractions(trials, tol)
    if not fractions:
        raise ValueError("no trials to choose Fig. 3's trial from")
    median = sorted(fractions)[(len(fractions) - 1) // 2]
    return fractions.index(median)


#: The (rule, tuning) whose trials Fig. 3 chooses from, for every case: the designed rule,
#: the fast tuning (why not the slow one: the Fig. 3 reading of
#: :data:`softland.study.readings.READINGS`).
FIG3_TRIALS = ("designed", "fast")


def fig3_pick(trajectories: dict) -> tuple[str, str, int]:
    """(rule, tuning, trial) that Fig. 3 shows: of the :data:`FIG3_TRIALS` trials in
    ``trajectories``, the :func:`median_flip_trial`."""
    rule, tuning = FIG3_TRIALS
    if (rule, tuning) not in trajectories:
        raise KeyError(f"Fig. 3's trial is picked from the ({rule}, {tuning}) trials, "
                       f"which are missing")
    return rule, tuning, median_flip_trial(trajectories[(rule, tuning)])
