"""The schema of an atlas row: one configuration's outcome, as stored and as read.

:func:`softland.study.atlas.task.evaluate` builds an :class:`AtlasRow`; the runner stores
its :meth:`~AtlasRow.to_json` in ``figures/data/atlas_rows/`` and the analysis and the
agreement read rows back through :meth:`~AtlasRow.of`. A failure is a row with
``design == "failed"`` and its error's type in ``error`` (what the analysis reads, never
parsed back from ``reason``, which is for a person). Its runs are the same
:class:`~softland.study.summary.RunSummary` that ``montecarlo.json`` and
``baselines.json`` record.

The committed rows are in this schema (a test reads every one back unchanged): the rows
written before it were migrated once, with no recomputation (the runs' ``rule`` became
``controller``; the fields a row of its time did not have are null, which reads as it
did: no error, no exact enumeration, not replaced).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

from softland.study.summary import RunSummary

#: What :func:`softland.study.atlas.analysis.atlas_json` adds to a row in ``atlas.json``
#: (the claims it decides, their measurements): the analysis's, not the row's, and left
#: out when ``atlas.json``'s rows are read as rows.
ANALYSIS_KEYS = ("decided", "measurements")
#: The values of ``design``.
OK, FAILED = "ok", "failed"


@dataclass(frozen=True)
class AtlasRow:
    """One configuration of the atlas and what its task found.

    Attributes
    ----------
    id : str
        The task's name (a named row's, or ``sobol_NNN``).
    values : mapping
        Every dimension's value (:data:`softland.study.atlas.space.BASELINE`'s keys, and a
        named row's private overrides such as ``_rci_xq_max``).
    design : str
        ``"ok"`` or ``"failed"``.
    version, softland_version : str or None
        The code version that computed it (:func:`softland.study.atlas.task.version`) and
        the package's version; None for a task error (a lost worker), which is not stored.
    error, reason : str or None
        The type of the error that ended the task (a failed design's
        ``InfeasibleDesignError`` or ``InvarianceError``, or, after a design, the Monte
        Carlo's ``ValueError`` when C does not reach the start positions), and its
        message for a reader; None when nothing failed.
    certificate_min_slack, certificate_vertices, certificate_enumeration
        Algorithm 2's certificate: its least slack, the vertices it checked and how they
        were enumerated (None: Qhull's list, a row written before the exact enumeration).
    algorithm2_margin : float or None
        The margin C was computed with: ``rci_margin``; twice that after a failed
        certificate; ``rci_coarse`` times it (or twice that) when Omega outgrew
        ``rci_max_facets`` or the fine set failed its certificate
        (:func:`softland.invariance.algorithm2`); None for a row written before it was
        recorded.
    algorithm1_k, algorithm1_stop, max_wWw
        Algorithm 1's chosen k, why it stopped, and Corollary 2's max w'W*w.
    C_vertices : int or None
        Qhull's vertex count of C (not compared across versions: degenerate vertices).
    design_s, seconds : float or None
        The design's time and the whole task's [s] (wall clock: they grow with whatever
        shares the worker's cores).
    design_cpu_s : float or None
        The design's CPU time in the worker's process [s] (``time.process_time``; the
        solvers run single-threaded). It leaves out the time the worker waited for a core,
        but not the slowdown of sharing caches and memory: two workers on two cores
        recorded 1.5x the time the same design takes alone (sobol_033: 202 s against
        130 s). None for a row written before it was recorded.
    runs : tuple of RunSummary
        The paired Monte Carlo, per (rule, tuning); empty if it did not run.
    claims : mapping
        Each claim's verdict by :mod:`softland.study.claims`' rules (empty without runs).
    replaced : mapping or None
        For a row recomputed over one of another version: that version and the verdicts
        that changed (:func:`softland.study.atlas.runner.replaced`).
    worst_case : tuple of mapping or None
        The worst-case search per (rule, tuning, reading) on the atlas's budget
        (:func:`softland.study.worst_case.atlas_rows`: starts with a witness outside X
        and outside C, the earliest exit, the farthest distance outside X in m and m/s,
        the steps and seconds it cost); None for a row written before it was recorded.
    """

    id: str
    values: Mapping[str, object]
    design: str
    version: str | None = None
    softland_version: str | None = None
    error: str | None = None
    reason: str | None = None
    certificate_min_slack: float | None = None
    certificate_vertices: int | None = None
    certificate_enumeration: Mapping[str, object] | None = None
    algorithm2_margin: float | None = None
    algorithm1_k: int | None = None
    algorithm1_stop: str | None = None
    max_wWw: float | None = None
    C_vertices: int | None = None
    design_s: float | None = None
    design_cpu_s: float | None = None
    runs: tuple[RunSummary, ...] = ()
    claims: Mapping[str, str] = field(default_factory=dict)
    seconds: float | None = None
    replaced: Mapping[str, object] | None = None
    worst_case: tuple[Mapping[str, object], ...] | None = None

    def __post_init__(self) -> None:
        if self.design not in (OK, FAILED):
            raise ValueError(f"design: {OK!r} or {FAILED!r}, got {self.design!r}")
        if self.design == FAILED and not self.error:
            raise ValueError(f"row {self.id!r}: a failed row names its error type")
        object.__setattr__(self, "runs", tuple(self.runs))
        if self.worst_case is not None:
            object.__setattr__(self, "worst_case", tuple(self.worst_case))

    @property
    def error_type(self) -> str | None:
        """The error type of a failed design (None for a designed row)."""
        return None if self.design == OK else self.error

    @property
    def simulated(self) -> bool:
        """Designed, with its Monte Carlo and the claims' verdicts."""
        return self.design == OK and bool(self.runs) and bool(self.claims)

    def run(self, controller: str, tuning: str) -> RunSummary:
        """The run of one (rule, tuning)."""
        for r in self.runs:
            if r.key == (controller, tuning):
                return r
        raise KeyError(f"row {self.id!r} has no run {(controller, tuning)}")

    #: Fields a row of an older version lacks: left out of :meth:`to_json` while None, so
    #: such a row reads back unchanged.
    LATER = ("design_cpu_s", "worst_case")

    def to_json(self) -> dict[str, object]:
        """The row as stored: every field (a :data:`LATER` one only if recorded), the runs
        as their JSON objects."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name not in self.LATER or getattr(self, f.name) is not None}
        out["runs"] = [r.to_json() for r in self.runs]
        if self.worst_case is not None:
            out["worst_case"] = [dict(w) for w in self.worst_case]
        out["values"], out["claims"] = dict(self.values), dict(self.claims)
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, object]) -> AtlasRow:
        """A row as :meth:`to_json` stored it; an unknown key is an error naming it (a
        field of ``atlas.json``'s rows, :data:`ANALYSIS_KEYS`, too: use :meth:`of`)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"not an atlas row: unknown keys {sorted(unknown)}")
        kw = dict(data)
        kw["runs"] = tuple(RunSummary.from_json(r) for r in data.get("runs") or ())
        kw["claims"] = dict(data.get("claims") or {})
        return cls(**kw)

    @classmethod
    def of(cls, row: AtlasRow | Mapping[str, object]) -> AtlasRow:
        """A row, from itself, a stored row's JSON or a row of ``atlas.json`` (whose
        :data:`ANALYSIS_KEYS` are the analysis's and are dropped)."""
        if isinstance(row, AtlasRow):
            return row
        if not isinstance(row, Mapping):
            raise TypeError(f"row: an AtlasRow or its JSON object, got {type(row).__name__}")
        return cls.from_json({k: v for k, v in row.items() if k not in ANALYSIS_KEYS})
