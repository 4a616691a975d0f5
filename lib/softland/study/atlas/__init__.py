"""The claim atlas: where the paper's claims hold, over every choice the paper leaves open.

The paper prints no parameters, so each verdict of the report holds for one point of a
large space. The atlas samples that space, one module per concept:

- :mod:`~softland.study.atlas.space`: the dimensions (every choice we vary, with its
  range, scale and why), the seeded Sobol points, the named rows and a configuration's
  distance to the baseline;
- :mod:`~softland.study.atlas.task`: one configuration's design with its certificate,
  paired Monte Carlo and claims (:func:`evaluate`, a pure function), and the code
  :func:`version` a row records (the hashed unit, :mod:`softland.study.provenance`);
- :mod:`~softland.study.atlas.runner`: the tasks on dask.distributed, the rows stored by
  configuration in ``figures/data/atlas_rows/``, progress, ``--refresh``;
- :mod:`~softland.study.atlas.verdicts`: the claims a row decides, fractions of the space;
- :mod:`~softland.study.atlas.effects`: a claim's measurement, the dimensions that move it;
- :mod:`~softland.study.atlas.selection`: the paper-like configuration, the nearest
  evidence per claim;
- :mod:`~softland.study.atlas.refreshes`: the rows' code versions, what refreshes changed;
- :mod:`~softland.study.atlas.analysis`: ``atlas.json`` assembled from all of them;
- :mod:`~softland.study.atlas.figure_cases`: the rules that pick the configurations the
  report draws as cases;
- :mod:`~softland.study.atlas.readings_map`: the verdict of every configuration under every
  reading of the paper's words;
- :mod:`~softland.study.atlas.contrast`: W = I's violations of X against W*'s sign flips;
- :mod:`~softland.study.atlas.schedule`: the atlas's wall time on N workers, on paper;

:mod:`~softland.study.atlas.row` is a row's schema (:class:`AtlasRow`: the outcome, the
error type, the runs as :class:`softland.study.summary.RunSummary`), and
:mod:`~softland.study.atlas.agreement` says when two computations of a row agree
(the tolerances a new code version's rows are held to).

``python -m softland.study atlas`` runs it (``nox -s atlas``). This package re-exports
the names its users read: ``from softland.study import atlas; atlas.verdicts(row)``.
"""

from softland.study.atlas.agreement import AGREEMENT, RowAgreement, borderline, differences
from softland.study.atlas.analysis import atlas_json, claims_table, dimensions_table, load
from softland.study.atlas.contrast import exclusion, naive_crossings_and_flips
from softland.study.atlas.effects import dimension_effects, figure_choice, measurement
from softland.study.atlas.refreshes import refreshed, versions
from softland.study.atlas.row import AtlasRow
from softland.study.atlas.runner import (
    TASK_ERROR,
    SchedulerUnreachableError,
    expected_cost,
    read_row,
    row_key,
    run_atlas,
    stored,
)
from softland.study.atlas.selection import is_baseline, nearest_reproducing, paper_like
from softland.study.atlas.space import (
    BASELINE,
    CONFIGURATIONS,
    DIMENSIONS,
    NOT_VARIED,
    SEED,
    TRIALS,
    Dimension,
    NamedRow,
    distance,
    is_sobol,
    named_rows,
    sobol_points,
    tasks_for,
)
from softland.study.atlas.task import (
    HORIZON_S,
    NOT_CODE,
    PAPER_CLAIMS,
    TASK_MODULES,
    configure,
    evaluate,
    version,
)
from softland.study.atlas.verdicts import (
    FAILURE_DECIDES,
    decided,
    error_type,
    holds_fraction,
    verdicts,
)

__all__ = [
    "AGREEMENT", "BASELINE", "CONFIGURATIONS", "DIMENSIONS", "FAILURE_DECIDES", "HORIZON_S",
    "NOT_CODE", "NOT_VARIED", "PAPER_CLAIMS", "SEED", "TASK_ERROR", "TASK_MODULES", "TRIALS",
    "AtlasRow", "Dimension", "NamedRow", "RowAgreement", "SchedulerUnreachableError", "atlas_json",
    "borderline",
    "claims_table", "configure", "decided", "differences", "dimension_effects",
    "dimensions_table", "distance", "error_type", "evaluate", "exclusion", "expected_cost",
    "figure_choice", "holds_fraction", "is_baseline", "is_sobol", "load",
    "measurement", "naive_crossings_and_flips", "named_rows", "nearest_reproducing",
    "paper_like", "read_row",
    "refreshed", "row_key", "run_atlas", "sobol_points", "stored",
    "tasks_for", "verdicts", "version", "versions",
]
