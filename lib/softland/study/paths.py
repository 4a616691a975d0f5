"""Every file the study reads or writes, in one place, relative to the repository root.

The root is found from this file (an editable install of ``lib/softland``), or taken from
the environment variable ``SOFTLAND_ROOT``, so that the pipeline, the notebooks and the
tests write to the same files whatever the working directory.
"""

from __future__ import annotations

import os
from pathlib import Path


def _root() -> Path:
    env = os.environ.get("SOFTLAND_ROOT")
    if env:
        return Path(env).resolve()
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").exists() and (parent / "figures").is_dir():
            return parent
    return Path.cwd()


ROOT = _root()
FIGURES = ROOT / "figures"
DATA = FIGURES / "data"
DESIGN = DATA / "design.json"
MONTECARLO = DATA / "montecarlo.json"
SWEEP = DATA / "sweep.json"
ATLAS = DATA / "atlas.json"
#: One JSON file per evaluated atlas configuration, named by its content hash (tracked).
ATLAS_ROWS = DATA / "atlas_rows"
BENCH = DATA / "bench.json"
SESSIONS = DATA / "sessions.json"
TRAJECTORIES = DATA / "trajectories.npz"
RECORDING = FIGURES / "closed_loop.rrd"
NOTEBOOK_HTML = FIGURES / "notebooks"
PAPER = ROOT / "paper"
REPORT = PAPER / "report.md"
REPORT_TEMPLATE = PAPER / "report.template.md"
README = ROOT / "README.md"
#: Pickled results of expensive calls keyed by a hash of their inputs (untracked).
CACHE = ROOT / ".cache" / "softland"


def figure(name: str, suffix: str = "png") -> Path:
    """Path of a figure, e.g. ``figure("fig1")`` -> figures/fig1.png."""
    return FIGURES / f"{name}.{suffix}"
