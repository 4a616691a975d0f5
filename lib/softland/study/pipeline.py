"""The figures pipeline: offline design, Monte Carlo, recording (``nox -s figures``).

``python -m softland.study pipeline`` writes, for the baseline case,
``figures/data/design.json`` (cached by hash), ``figures/data/montecarlo.json``,
``figures/data/trajectories.npz`` (the arrays the Fig. 2/3 notebooks plot),
``figures/data/worst_case.json`` (the falsifier on both rules, cached by hash;
:mod:`softland.study.worst_case`) and ``figures/closed_loop.rrd``. (The one-factor
sensitivity sweep is the claim atlas's named rows, :func:`softland.study.atlas.named_rows`.)

``--case paper_like`` (or ``SOFTLAND_CASE=paper_like``; see :mod:`softland.study.cases`)
runs the claim atlas's paper-like configuration, read from ``figures/data/atlas.json``,
with the case's own trial count, into ``figures/data/paper_like/``: ``design.json`` (same
schema), ``montecarlo.json``, ``trajectories.npz`` and ``case.json`` (the atlas row's id and
values, and the Fig. 3 trial the Fig. 3 reading picks). The recording is the baseline's
only: the viewer shows one recording. Then the same notebooks draw the case's figures
into ``figures/paper_like/``::

    python -m softland.study pipeline --case paper_like
    SOFTLAND_CASE=paper_like jupytext --to ipynb --execute --run-path . \\
        --output figures/notebooks/paper_like/fig1_rounding.ipynb notebooks/fig1_rounding.py
    # ... the same for notebooks/fig2_closed_loop.py, then notebooks/fig3_inputs.py
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np

from softland.simulation import Trajectory
from softland.study import paths, timings, violations, worst_case
from softland.study.cases import CaseNotAvailableError, selected
from softland.study.cli import UsageError
from softland.study.design import load_design, write_design
from softland.study.montecarlo import montecarlo_json
from softland.study.recording import write_recording
from softland.study.trial_picks import flip_fractions, trial_field
from softland.study.trials import TUNINGS
from softland.study.vehicle import phase_plane

DATA = paths.DATA


def save_trajectories(path: Path, runs: dict[tuple[str, str], list[Trajectory]]) -> None:
    """Store the trials' arrays in one npz: keys '{rule}/{tuning}/{i}/{x,u,q}'."""
    arrays = {}
    for (rule, tuning), trajs in runs.items():
        for i, t in enumerate(trajs):
            for key in ("x", "u", "q", "margin_X", "margin_C"):
                arrays[f"{rule}/{tuning}/{i}/{key}"] = getattr(t, key)
    np.savez_compressed(path, **arrays)


#: The samples at the end of a trial that :func:`unlanded` describes (20 s at dt = 0.5 s).
TAIL_STEPS = 40


def unlanded(runs: dict[tuple[str, str], list[Trajectory]], case) -> list[dict[str, object]]:
    """Every trial that did not reach the target set, and where it ended: over its last
    :data:`TAIL_STEPS` samples the range of y (m) and of y' (m/s), the distance to the
    target set (0: inside) and how often q_e changed sign, with the landing tolerance.

    A trial that ends inside T's position range with |y'| swinging around the tolerance is
    a limit cycle of the rounding, not a departure (the report says which).
    """
    out = []
    for (rule, tuning), trajs in runs.items():
        for i, t in enumerate(trajs):
            if t.reached_target:
                continue
            tail, q = t.x[-TAIL_STEPS:], t.q[-TAIL_STEPS:, 0]
            y, v = tail[:, 0], tail[:, 1]
            out.append({
                "controller": rule, "tuning": tuning, "trial": i, "steps": len(t.u),
                "duration": float(len(t.u) * case.dt), "tail_steps": len(tail),
                "y": [float(y.min()), float(y.max())], "y_dot": [float(v.min()), float(v.max())],
                "outside_T_positions": float(max(0.0, case.x_min - y.min(), y.max() - case.x_max)),
                # Between nonzero commands: 1 -> 0 -> -1 is one change of sign, not two.
                "q_e_sign_changes": int(np.sum(np.diff(np.sign(q[q != 0])) != 0)),
                "target_velocity_tol": case.target_velocity_tol,
                "target": [case.x_min, case.x_max]})
    return out


#: The input channels in the order of Q's columns (14): electric, then pneumatic.
CHANNELS = ("e", "a")


def tracking(trajectories: list, Q: np.ndarray) -> dict[str, dict[str, float]]:
    """Fig. 3's other claim, scored: per input channel, the mean |u - q| over every step of
    ``trajectories`` (dicts or Trajectory objects with ``u`` and ``q``), and half the
    spacing of that channel's levels in Q, the most that rounding to the nearest level
    errs inside conv(Q) (a scale to read the mean against, not a threshold)."""
    out = {}
    for j, name in enumerate(CHANNELS):
        err = np.concatenate([np.abs(np.asarray(trial_field(t, "u"))[:, j]
                                     - np.asarray(trial_field(t, "q"))[:, j])
                              for t in trajectories])
        levels = np.unique(Q[:, j])
        out[name] = {"mean_abs_error": float(err.mean()),
                     "half_spacing": float(np.min(np.diff(levels)) / 2.0),
                     "steps": int(err.size)}
    return out



def load_trajectories(path: Path = paths.TRAJECTORIES) -> dict[tuple[str, str], list]:
    """(rule, tuning) -> list of dicts of arrays, as written by :func:`save_trajectories`."""
    out: dict[tuple[str, str], dict[int, dict]] = {}
    with np.load(path) as z:
        for key in z.files:
            rule, tuning, i, name = key.split("/")
            out.setdefault((rule, tuning), {}).setdefault(int(i), {})[name] = z[key]
    return {k: [v[i] for i in sorted(v)] for k, v in out.items()}


def record(path: Path, design, case, runs: dict[tuple[str, str], list[Trajectory]],
           wc: dict | None, selected: tuple[str, str, int]) -> None:
    """The rerun recording of ``runs`` over the projected X_rci and C, with the Fig. 3
    trial ``selected`` and, given ``worst_case.json``'s data ``wc``, its searches replayed
    with a plant per step in the box and the witness the figures show."""
    worst = worst_case.replay(design, case, wc, "varying") if wc else None
    write_recording(path, runs, *phase_plane(design.X_rci, design.C), selected=selected,
                    worst=worst, witness=worst_case.shown_witness(wc, worst) if wc else None)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study pipeline``."""
    parser.add_argument("--force", action="store_true", help="recompute the cached design")
    parser.add_argument("--case", choices=paths.CASES, default=None,
                        help="the case study (default: $SOFTLAND_CASE, else baseline)")


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study pipeline``: what the module docstring describes."""
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    try:
        chosen = selected(args.case)
    except (CaseNotAvailableError, ValueError) as err:  # no atlas yet, or a bad SOFTLAND_CASE
        raise UsageError(str(err)) from err
    case, files = chosen.study, chosen.paths
    for folder in (files.DATA, files.FIGURES):  # the notebooks save the case's figures there
        folder.mkdir(parents=True, exist_ok=True)
    write_design(files.DESIGN, case, force=args.force)
    timings.strip(files.DESIGN)  # the design's wall times go to the untracked timings.json
    design = load_design(files.DESIGN)
    # case.monte_carlo.trials per (rule, tuning)
    data, fixed, varying = montecarlo_json(design, case)
    timings.write(files.MONTECARLO, data)
    # The figures show the realization the atlas scored the case with.
    shown = varying if chosen.time_varying else fixed
    save_trajectories(files.TRAJECTORIES, shown)
    (files.DATA / "unlanded.json").write_text(json.dumps(unlanded(shown, case), indent=1) + "\n")
    (files.DATA / "violations.json").write_text(json.dumps(
        violations.summary(shown, case.X, case.judging.visible_violation), indent=1) + "\n")
    fig3 = chosen.fig3_trial(shown)
    if chosen.name == "baseline":
        # The worst case at the baseline only (minutes; the atlas's cases do not draw it).
        wc = worst_case.write(files.DATA / "worst_case.json", design, case, force=args.force)
        timings.strip(files.DATA / "worst_case.json")
        record(paths.RECORDING, design, case, fixed, wc, fig3)
    rule, tuning, trial = fig3
    flips = flip_fractions(shown[(rule, tuning)])
    files.CASE.write_text(json.dumps({
        **chosen.to_json(), "fig3_trial": list(fig3), "fig3_flip_fraction": flips[trial],
        "fig3_trials_with_flips": sum(f > 0 for f in flips),
        "fig3_tracking": {"trial": tracking([shown[(rule, tuning)][trial]], case.Q),
                          **{t: tracking(shown[(rule, t)], case.Q) for t in TUNINGS}}},
        indent=1) + "\n")
    print(f"case {chosen.name}" + (f" (atlas row {chosen.atlas_id})" if chosen.atlas_id
                                   else "") + f": data in {files.DATA}; Fig. 3 shows {fig3}")
    for row in data["runs_time_varying" if chosen.time_varying else "runs"]:
        print(f"{row['controller']:>9} {row['tuning']:>5}: violated X {row['violated_X']}/"
              f"{row['trials']}, left C {row['left_C']}/{row['trials']}, "
              f"reached {row['reached_target']}/{row['trials']}")
