"""Every file the study reads or writes, in one place, relative to the repository root.

The root is found from this file (an editable install of ``lib/softland``), or taken from
the environment variable ``SOFTLAND_ROOT``, so that the pipeline, the notebooks and the
tests write to the same files whatever the working directory.

Two case studies write figures and data (:mod:`softland.study.cases` selects one): the
ledger's ``baseline`` in ``figures/data/`` and ``figures/``, and the claim atlas's
``paper_like`` configuration in ``figures/data/paper_like/`` and ``figures/paper_like/``.
:func:`for_case` gives a case's files under the same names as this module's
(``DATA``, ``DESIGN``, ``MONTECARLO``, ``TRAJECTORIES``, ``figure()``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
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
ATLAS = DATA / "atlas.json"
#: One JSON file per evaluated atlas configuration, named by its content hash (tracked).
ATLAS_ROWS = DATA / "atlas_rows"
BENCH = DATA / "bench.json"
BASELINES = DATA / "baselines.json"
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


#: The case studies with their own data and figures (see :mod:`softland.study.cases`).
CASES = ("baseline", "paper_like", "fig2_as_printed", "fig3_as_printed", "every_claim")
#: The cases the atlas's selection rules pick (:mod:`softland.study.atlas.figure_cases`).
FIGURE_CASES = CASES[2:]


@dataclass(frozen=True)
class CasePaths:
    """The files of one case study, under the names this module gives the baseline's.

    ``DATA`` holds ``design.json``, ``montecarlo.json`` and ``trajectories.npz`` (and, for
    a case other than the baseline, ``case.json``: which atlas row it is); ``FIGURES``
    holds ``fig1.png`` ... ``fig3.pdf``.
    """

    case: str
    DATA: Path
    FIGURES: Path

    @property
    def DESIGN(self) -> Path:
        return self.DATA / "design.json"

    @property
    def MONTECARLO(self) -> Path:
        return self.DATA / "montecarlo.json"

    @property
    def TRAJECTORIES(self) -> Path:
        return self.DATA / "trajectories.npz"

    @property
    def CASE(self) -> Path:
        """Where the case came from (atlas row id and values; none for the baseline, whose
        values are the ledger's) and Fig. 3's trial."""
        return self.DATA / "case.json"

    def figure(self, name: str, suffix: str = "png") -> Path:
        """Path of a figure of this case, e.g. ``figure("fig1")`` -> figures/paper_like/fig1.png."""
        return self.FIGURES / f"{name}.{suffix}"


def for_case(case: str) -> CasePaths:
    """The files of ``case``: the baseline's are this module's ``DATA`` and ``FIGURES``
    (unchanged), every other case has a subdirectory of its name in both."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; choose one of {CASES}")
    if case == "baseline":
        return CasePaths(case, DATA, FIGURES)
    return CasePaths(case, DATA / case, FIGURES / case)
