"""The figures pipeline: offline design, Monte Carlo, recording, sweep (``nox -s figures``).

``python -m softland.study.pipeline`` writes ``figures/data/design.json`` (cached by hash),
``figures/data/montecarlo.json``, ``figures/data/trajectories.npz`` (the arrays the
Fig. 2/3 notebooks plot), ``figures/closed_loop.rrd`` and, with ``--sweep``,
``figures/data/sweep.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np

from softland.invariance import phase_plane
from softland.simulation import Trajectory
from softland.study import paths
from softland.study.case_study import CaseStudy
from softland.study.design import DEFAULT_PATH, load_design, write_design
from softland.study.montecarlo import montecarlo_json
from softland.study.recording import write_recording

DATA = paths.DATA


def save_trajectories(path: Path, runs: dict[tuple[str, str], list[Trajectory]]) -> None:
    """Store the trials' arrays in one npz: keys '{rule}/{tuning}/{i}/{x,u,q}'."""
    arrays = {}
    for (rule, tuning), trajs in runs.items():
        for i, t in enumerate(trajs):
            for key in ("x", "u", "q", "margin_X", "margin_C"):
                arrays[f"{rule}/{tuning}/{i}/{key}"] = getattr(t, key)
    np.savez_compressed(path, **arrays)


def load_trajectories(path: Path = paths.TRAJECTORIES) -> dict[tuple[str, str], list]:
    """(rule, tuning) -> list of dicts of arrays, as written by :func:`save_trajectories`."""
    out: dict[tuple[str, str], dict[int, dict]] = {}
    with np.load(path) as z:
        for key in z.files:
            rule, tuning, i, name = key.split("/")
            out.setdefault((rule, tuning), {}).setdefault(int(i), {})[name] = z[key]
    return {k: [v[i] for i in sorted(v)] for k, v in out.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--force", action="store_true", help="recompute the cached design")
    parser.add_argument("--sweep", action="store_true", help="also run the sensitivity sweep")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    case = CaseStudy()
    write_design(DEFAULT_PATH, case, force=args.force)
    design = load_design(DEFAULT_PATH)
    data, fixed = montecarlo_json(design, case)
    paths.MONTECARLO.write_text(json.dumps(data, indent=1) + "\n")
    save_trajectories(paths.TRAJECTORIES, fixed)
    write_recording(paths.RECORDING, fixed, *phase_plane(design.X_rci, design.C),
                    selected=case.fig3_trial)
    for row in data["runs"]:
        print(f"{row['rule']:>9} {row['tuning']:>5}: violated X {row['violated_X']}/"
              f"{row['trials']}, left C {row['left_C']}/{row['trials']}, "
              f"reached {row['reached_target']}/{row['trials']}")
    if args.sweep:
        from softland.study.sweep import write_sweep

        write_sweep(paths.SWEEP, case)


if __name__ == "__main__":
    main()
