"""Which case study the pipeline and the figure notebooks run: the baseline or the paper-like one.

Every case has its own data and figures:

- ``baseline``: the ledger's values (``CaseStudy()``), data in ``figures/data/``, figures
  ``figures/fig1.png`` ... ``fig3.png``; Fig. 3 shows the trial the Fig. 3 reading
  picks, as for every case;
- ``paper_like``: the claim atlas's paper-like configuration (the criterion is written in
  ``readings.READINGS``; :func:`softland.study.atlas.paper_like` applies it), read from
  ``figures/data/atlas.json`` key ``paper_like`` and mapped to a :class:`CaseStudy` by
  :func:`softland.study.atlas.configure`, as the atlas evaluated it; data in
  ``figures/data/paper_like/``, figures in ``figures/paper_like/``; Fig. 3 shows the trial
  that the Fig. 3 reading picks (:func:`softland.study.trial_picks.fig3_pick`). Not available
  (:func:`unavailable` says why) before the atlas has run, or when its configuration is
  the baseline's own;
- ``fig2_as_printed``, ``fig3_as_printed``, ``every_claim``: the picks of the selection
  rules written in ``readings.READINGS`` (:mod:`softland.study.atlas.figure_cases`), read
  from ``atlas.json`` key ``cases``, in the same way as the paper-like case; their trials
  are simulated with the realization the atlas scored them with (``time_varying``).

The case is named by ``--case`` (pipeline) or the environment variable ``SOFTLAND_CASE``
(default ``baseline``), so the same notebooks draw either case. To regenerate the
paper-like figures once the atlas has written ``figures/data/atlas.json``::

    python -m softland.study cases --case paper_like

(its pipeline, then its Fig. 1-3 notebooks: :mod:`softland.study.case_figures`). ``nox -s
notebooks`` draws the baseline only: the noxfile sets ``SOFTLAND_CASE=baseline`` whatever
the shell exports; ``nox -s figures`` draws the baseline and each of the atlas's cases as
chains of their own, side by side.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softland.study import paths
from softland.study.case_study import CaseStudy
from softland.study.trial_picks import fig3_pick, trial_field

log = logging.getLogger(__name__)

#: The environment variable naming the case of the notebooks (and the pipeline's default).
ENV_VAR = "SOFTLAND_CASE"
DEFAULT_CASE = "baseline"
#: Fig. 2's axes for the baseline (kept, so that the committed fig2.png does not change).
BASELINE_FIG2_LIMITS = ((-55.0, 4.0), (-1.2, 9.0))
#: How many continuous values of a case its figures' captions name (:meth:`Case.caption`).
CAPTION_DIMENSIONS = 3


def _value_words(label: str, value) -> str:
    """'sample period $\\Delta t$ [s]' and 0.553 -> 'sample period $\\Delta t$ = 0.553 s'."""
    name, _, unit = label.rpartition(" [") if label.endswith("]") else (label, "", "")
    unit = unit[:-1] if unit else ""
    shown = f"{value:.3g}" if isinstance(value, float) else str(value)
    return f"{name} = {shown}" + (f" {unit}" if unit and unit != "-" else "")


class CaseNotAvailableError(RuntimeError):
    """The case asked for cannot be built (the atlas has not written what it needs)."""


@dataclass(frozen=True)
class Case:
    """One case study: its ledger values, its files, and where it came from.

    ``study`` is the :class:`CaseStudy` (every value, with the ledger's reasons);
    ``paths`` its files (:class:`softland.study.paths.CasePaths`: ``DATA``, ``DESIGN``,
    ``MONTECARLO``, ``TRAJECTORIES``, ``figure()``). For the paper-like case ``atlas_id``
    is the atlas row's id, ``values`` its configuration, ``distance`` its normalized
    distance to the baseline and ``qualifies`` whether it meets the paper-like criterion
    (False: the atlas's closest configuration, which misses ``missed``). A case a selection
    rule picked (``fig2_as_printed``, ...) has its rule's ``criterion`` and the claims it
    misses under the ledger's readings in ``missed``. ``time_varying``: the atlas scored
    the configuration with the true parameters redrawn every step, so its figures are
    drawn from such trials.
    """

    name: str
    study: CaseStudy
    paths: paths.CasePaths
    atlas_id: str | None = None
    values: dict | None = field(default=None, compare=False)
    distance: float | None = None
    qualifies: bool | None = None
    missed: tuple[str, ...] = ()
    time_varying: bool = False
    criterion: str | None = None

    @property
    def runs_key(self) -> str:
        """The key of ``montecarlo.json`` whose runs the case's figures show: ``runs``
        (parameters drawn once per trial) or ``runs_time_varying`` (redrawn every step)."""
        return "runs_time_varying" if self.time_varying else "runs"

    def fig3_trial(self, trajectories: dict) -> tuple[str, str, int]:
        """(rule, tuning, trial index) of Fig. 3: :func:`~softland.study.trial_picks.fig3_pick` on
        ``trajectories`` ((rule, tuning) -> list of trials, as
        :func:`softland.study.montecarlo.run` returns or
        :func:`softland.study.pipeline.load_trajectories` reads them back), for every case,
        the baseline's too (the readings' selection rule, written before it was drawn)."""
        return fig3_pick(trajectories)

    def fig2_limits(self, trajectories: dict) -> tuple[tuple[float, float], tuple[float, float]]:
        """(xlim, ylim) of Fig. 2: the baseline's fixed axes; for another case from 10 %
        beyond the farthest start to the target, up to 10 % above the fastest sample of
        the designed rule's trials (at least the baseline's 9 m/s), and past the target as
        far as the designed rule's trials overshoot it and every trial's first sample
        outside X lies (plus 5 % of the start distance), at most half the start distance.
        What a trial does after it has left X (a runaway, thousands of metres) leaves the
        view: its exit is drawn and counted in the panel's title, and the landings stay
        readable."""
        if self.name == "baseline":
            return BASELINE_FIG2_LIMITS
        x = [np.asarray(trial_field(t, "x")) for trials in trajectories.values() for t in trials]
        if not all(np.isfinite(a).all() for a in x):  # min/max would skip a NaN silently
            raise ValueError("trajectories: a trial has non-finite states")
        far = min([self.study.monte_carlo.start_positions[0], *(float(a[0, 0]) for a in x)])
        designed = [np.asarray(trial_field(t, "x")) for (rule, _), trials in trajectories.items()
                    if rule == "designed" for t in trials]
        fast = max([0.0, *(float(a[:, 1].max()) for a in designed)])
        exits = [float(np.asarray(trial_field(t, "x"))[np.argmax(out), 0])
                 for trials in trajectories.values() for t in trials
                 if np.any(out := np.asarray(trial_field(t, "margin_X")) < 0.0)]
        over = max([0.0, *(1.1 * float(a[:, 0].max()) for a in designed),
                    *(e - 0.05 * far for e in exits)])
        right = max(BASELINE_FIG2_LIMITS[0][1], min(over, -0.5 * far))
        return (1.1 * far, right), (-1.2, max(BASELINE_FIG2_LIMITS[1][1], 1.1 * fast))

    def caption(self) -> str:
        """The case as a figure names it, so that a figure read alone says what it shows:
        the case and its atlas row; then every choice (a factor of the atlas, or a named
        row's override of a ledger value) where it differs from the baseline; then the
        ``CAPTION_DIMENSIONS`` continuous values
        farthest from the baseline (on the unit scales of
        :func:`softland.study.atlas.space.distance`; ties in the order of the dimensions)."""
        if self.atlas_id is None:
            return f"case {self.name}: the ledger's values"
        from softland.study.atlas import space

        found = space.differences(self.values or {})
        factors = [_value_words(d.label, d.value) for d in found
                   if d.label is not None and d.unit is None]
        # A named row's override of a ledger value that is no dimension ('_rci_xq_max').
        factors += [f"{d.name} = {d.value:g}" if isinstance(d.value, float)
                    else f"{d.name} = {d.value}" for d in found if d.label is None]
        ranged = [(d.unit, _value_words(d.label, d.value)) for d in found if d.unit is not None]
        top = [w for _, w in sorted(ranged, key=lambda e: -e[0])[:CAPTION_DIMENSIONS]]
        lines = ["; ".join(part) for part in (factors, top) if part]
        return "\n".join([f"case {self.name} (atlas row {self.atlas_id})"
                           + ("" if lines else ": the ledger's values"), *lines])

    def to_json(self) -> dict[str, object]:
        """Where the case came from (written to ``paths.CASE`` by the pipeline)."""
        return {"case": self.name, "atlas_id": self.atlas_id, "values": self.values,
                "distance": self.distance, "qualifies": self.qualifies,
                "missed": list(self.missed), "criterion": self.criterion,
                "time_varying": self.time_varying, "trials": self.study.monte_carlo.trials}


def case_name(name: str | None = None) -> str:
    """``name``, else ``$SOFTLAND_CASE``, else 'baseline'; checked against ``paths.CASES``."""
    name = name or os.environ.get(ENV_VAR) or DEFAULT_CASE
    if name not in paths.CASES:
        raise ValueError(f"unknown case {name!r} (from {ENV_VAR} or --case); choose one of "
                         f"{paths.CASES}")
    return name


def _read_atlas(name: str, path: Path) -> dict:
    """``atlas.json`` (2 MB: read once per case), or :class:`CaseNotAvailableError`."""
    if not path.exists():
        raise CaseNotAvailableError(
            f"the case {name!r} needs the claim atlas's {path}, which does not exist; run "
            f"the atlas first (`nox -s atlas` or `python -m softland.study atlas`), or use "
            f"{ENV_VAR}=baseline")
    return json.loads(path.read_text())


def _entry(name: str, atlas: dict, path: Path) -> dict[str, object]:
    """The atlas's pick for the case ``name`` in the parsed ``atlas`` (read from ``path``):
    its ``paper_like`` entry, or its ``cases[name]`` (a selection rule of
    :mod:`softland.study.atlas.figure_cases`); :class:`CaseNotAvailableError` if the entry
    has no configuration."""
    entry = (atlas.get("paper_like") if name == "paper_like"
             else (atlas.get("cases") or {}).get(name)) or {}
    if not entry.get("values"):
        why = entry.get("why") or "no atlas row had a design and a Monte Carlo"
        raise CaseNotAvailableError(f"{path} has no configuration for the case {name!r} "
                                    f"({why}); there is no such case to draw")
    return entry


def selected(name: str | None = None, atlas_path: Path | None = None) -> Case:
    """The case named ``name`` (default: ``$SOFTLAND_CASE``, else 'baseline').

    'paper_like' reads ``atlas_path`` (default ``paths.ATLAS``); a configuration that
    does not qualify (the atlas's closest one) is returned with ``qualifies=False`` and a
    warning naming the claims it misses. :class:`CaseNotAvailableError` if the atlas or
    its entry is missing, if the configuration is the baseline's own (a second case would
    redraw the baseline's figures), or if it was scored with parameters redrawn every step
    (the notebooks draw them once per trial, so the figures would show another experiment).
    """
    name = case_name(name)
    if name == "baseline":
        return Case(name, CaseStudy(), paths.for_case(name))
    path = paths.ATLAS if atlas_path is None else Path(atlas_path)
    parsed = _read_atlas(name, path)
    entry = _entry(name, parsed, path)
    from softland.study import atlas

    # Exactly as atlas.evaluate builds it (configure applies the named rows' _rci_xq_max).
    missed = entry.get("missed") if name == "paper_like" else entry.get("misses")
    # The atlas's trial count: the same seeded trials as its row, so that at the same code
    # version the case's Monte Carlo repeats the row's counts.
    study = atlas.configure(entry["values"])
    study = dataclasses.replace(
        study, monte_carlo=dataclasses.replace(study.monte_carlo, trials=atlas.TRIALS))
    case = Case(name, study, paths.for_case(name),
                atlas_id=None if entry.get("id") is None else str(entry["id"]),
                values=dict(entry["values"]), distance=entry.get("distance"),
                qualifies=entry.get("qualifies", True), missed=tuple(missed or ()),
                time_varying=bool(entry["values"].get("time_varying", False)),
                criterion=entry.get("criterion"))
    why = not_drawn(entry) or drawn_as(name, entry, parsed, path)
    if why:
        raise CaseNotAvailableError(f"no case {name!r}: {why}")
    if name == "paper_like" and not case.qualifies:
        log.warning("no atlas configuration qualifies as paper-like; %s is the closest and "
                    "misses %s", case.atlas_id, ", ".join(case.missed) or "(not recorded)")
    return case


def drawn_as(name: str, entry: dict, atlas: dict, path: Path) -> str | None:
    """Why a case is not drawn again (None if it is drawn): an earlier case of
    ``paths.CASES`` that is drawn picks the same configuration (its id and values), so
    its figures and Monte Carlo are this case's too (``atlas``: the parsed ``path``)."""
    from softland.study.atlas.space import same_configuration

    for earlier in paths.CASES[1:paths.CASES.index(name)]:
        try:
            other = _entry(earlier, atlas, path)
        except CaseNotAvailableError:
            continue
        if same_configuration(other, entry) and not not_drawn(other):
            return f"the same configuration as {earlier!r} ({entry.get('id')}), drawn once"
    return None


def not_drawn(entry: dict) -> str | None:
    """Why an atlas entry is not drawn as a case of its own (None if it is): the
    baseline's own configuration (its Fig. 1-3 are the baseline's). A configuration
    scored with the true parameters redrawn every step is drawn so (``time_varying``)."""
    from softland.study import atlas

    if "rule" in entry:
        label = f"the atlas's pick {entry.get('id')!r} of the rule {entry['rule']!r}"
    else:
        label = (f"the atlas's paper-like configuration {entry.get('id')!r} ("
                 + ("qualifies" if entry.get("qualifies")
                    else "the closest; it does not qualify") + ")")
    if atlas.is_baseline(entry.get("values")):
        return (f"{label} is the baseline itself (the same ledger values): its Fig. 1-3 are "
                "the baseline's")
    return None


def unavailable(name: str | None = None, atlas_path: Path | None = None) -> str | None:
    """Why the case ``name`` cannot be drawn (None if it can): no atlas yet, no paper-like
    entry, or a paper-like configuration that :func:`not_drawn` rules out."""
    try:
        selected(name, atlas_path)
    except CaseNotAvailableError as err:
        return str(err)
    return None
