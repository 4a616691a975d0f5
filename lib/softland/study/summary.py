"""The run summary: what one (controller, tuning)'s trials are reported as, in every file.

:class:`RunSummary` counts a (controller, tuning)'s trials of
:func:`softland.study.trials.run_paired` (the trials that left X, visibly or at all, left
C, reached the target, ran away; the largest violation; the steps, fallbacks and
corrections; the sign flips), and its JSON object is each entry of the ``runs`` of
``figures/data/montecarlo.json`` (:mod:`softland.study.montecarlo`) and
``figures/data/baselines.json`` (:mod:`softland.study.baselines`) and of every atlas row in
``figures/data/atlas_rows/`` (:mod:`softland.study.atlas.row`). One schema, so the
claims' rules (:mod:`softland.study.claims`) read every file in one vocabulary, and a
stored summary reads back as it was written (:meth:`RunSummary.from_json`).

The vocabulary: ``controller`` names what runs (the designed rule (7) with W*, the naive
rule, the Hessian metric, the MIQP: not all of them are rounding rules), and
``sign_flip_fraction`` is a fraction of steps (Fig. 3's observation, on the electric
channel). :func:`sign_flips`, that fraction, lives here rather than beside the distances
outside X of :mod:`softland.study.violations`: it reads the commands u and q, not the
states, and it is the summary's field that Fig. 3, its trial pick and the readings map
read too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from softland.polyhedra import Polytope
from softland.simulation import Trajectory
from softland.study.violations import edge_crossings, finite, ran_away
from softland.tolerances import DEFAULT, Tolerances


def sign_flips(u: np.ndarray, q: np.ndarray, channel: int = 0,
               tol: Tolerances = DEFAULT, *, zero_differs: bool = False) -> float:
    """Fraction of steps with ``u[:, channel] != 0`` whose ``q[:, channel]`` has another sign.

    Fig. 3's observation, for the electric command (channel 0 of q = [q_e, q_a]). A
    request within the QP's accuracy (``tolerances.qp_primal``) of zero has no sign and is
    left out; no such step gives 0. "Another sign" is the opposite sign, or with
    ``zero_differs`` the other reading of "a different sign" (``readings``): a request
    u_e != 0 rounded to q_e = 0 counts too.

    Examples
    --------
    >>> u, q = np.array([[1.0], [-1.0], [0.0], [2.0]]), np.array([[-1.0], [0.0], [1.0], [1.0]])
    >>> sign_flips(u, q)  # the first of the three steps with u_e != 0 flips
    0.3333333333333333
    >>> sign_flips(u, q, zero_differs=True)  # and the second is rounded to q_e = 0
    0.6666666666666666
    """
    u, q = np.asarray(u), np.asarray(q)
    if u.size == 0:
        return 0.0
    u, q = u[:, channel], q[:, channel]
    moving = np.abs(u) > tol.qp_primal
    if not moving.any():
        return 0.0
    differs = np.sign(q[moving]) != np.sign(u[moving]) if zero_differs \
        else np.sign(q[moving]) == -np.sign(u[moving])
    return float(np.mean(differs))


@dataclass(frozen=True)
class RunSummary:
    """The trials of one (controller, tuning) as the counts every reader uses.

    Counts are of trials unless they say steps. ``violated_X_visible`` counts the trials
    leaving X by more than the case study's ``visible_violation`` (a violation one can
    see in Fig. 2); ``max_violation`` is the largest distance outside X (in the units of
    X's rows, 0 if none); ``mean_time_to_target`` is over the landed trials only (None if
    none landed); ``sign_flip_fraction`` is :func:`sign_flips` over all the steps and
    ``sign_differs_fraction`` :func:`sign_flips` with ``zero_differs`` (q_e = 0 counted
    as a different sign);
    ``ran_away`` counts the trials that end beyond X by more than ``visible_violation``
    (:func:`ran_away`), apart from those that only crossed X's edge;
    ``worst_position_m`` and ``worst_velocity_m_per_s`` are those edge crossings' worst
    distance outside X in metres and in metres per second apart
    (:func:`softland.study.violations.edge_crossings`; None where that coordinate alone
    re-enters X from none of their states).

    ``unrecorded`` names the fields a stored summary did not record (an atlas row written
    before the atlas counted fallback steps, corrected steps, steps, the time to target,
    the q_e = 0 sign reading, the runaways and the distances in m and m/s): they are
    None, and :meth:`to_json` leaves them out, so a stored row reads back unchanged.
    """

    controller: str
    tuning: str
    trials: int
    violated_X: int
    violated_X_visible: int
    left_C: int
    reached_target: int
    max_violation: float
    sign_flip_fraction: float
    fallback_steps: int | None
    corrected_steps: int | None
    steps: int | None
    mean_time_to_target: float | None
    sign_differs_fraction: float | None = None
    ran_away: int | None = None
    worst_position_m: float | None = None
    worst_velocity_m_per_s: float | None = None
    unrecorded: tuple[str, ...] = ()

    #: The fields an older stored summary may lack (see ``unrecorded``).
    LATER = ("fallback_steps", "corrected_steps", "steps", "mean_time_to_target",
             "sign_differs_fraction", "ran_away", "worst_position_m", "worst_velocity_m_per_s")

    @classmethod
    def of(cls, controller: str, tuning: str, trajs: Sequence[Trajectory],
           visible: float, X: Polytope) -> RunSummary:
        """Count a (controller, tuning)'s trajectories; ``visible`` is the case study's
        ``visible_violation`` and X its state constraints (4)."""
        position, velocity = edge_crossings(trajs, X, visible)
        reached = [t for t in trajs if t.reached_target]
        steps = [t.u for t in trajs]
        return cls(
            controller=controller, tuning=tuning, trials=len(trajs),
            violated_X=sum(t.violated_X for t in trajs),
            violated_X_visible=sum(bool(t.margin_X.min() < -visible) for t in trajs),
            left_C=sum(t.left_C for t in trajs), reached_target=len(reached),
            max_violation=float(max(0.0, -min(t.margin_X.min() for t in trajs))),
            sign_flip_fraction=sign_flips(np.concatenate(steps),
                                          np.concatenate([t.q for t in trajs])),
            fallback_steps=sum(t.fallback_steps for t in trajs),
            corrected_steps=sum(s == "corrected" for t in trajs for s in t.status),
            steps=sum(t.steps for t in trajs),
            mean_time_to_target=(float(np.mean([t.steps * t.dt for t in reached]))
                                 if reached else None),
            sign_differs_fraction=sign_flips(np.concatenate(steps),
                                             np.concatenate([t.q for t in trajs]),
                                             zero_differs=True),
            ran_away=sum(ran_away(t.margin_X, visible) for t in trajs),
            worst_position_m=finite(position), worst_velocity_m_per_s=finite(velocity))

    @property
    def key(self) -> tuple[str, str]:
        """(controller, tuning)."""
        return self.controller, self.tuning

    def count(self, name: str) -> int:
        """The count ``name`` (a field such as ``violated_X`` or ``left_C``), checked to be
        one (a claim's rule reads a count by its name: a typo must not read as 0)."""
        if name not in _COUNTS:
            raise ValueError(f"{name!r} is not a trial count of a run; use one of {_COUNTS}")
        return getattr(self, name)

    def to_json(self) -> dict[str, object]:
        """The summary as a JSON object (the recorded fields, in declaration order)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name != "unrecorded" and f.name not in self.unrecorded}

    @classmethod
    def from_json(cls, data: Mapping[str, object]) -> RunSummary:
        """A summary as :meth:`to_json` wrote it (a missing :data:`LATER` field is
        unrecorded; any other missing or unknown key is an error naming it)."""
        names = {f.name for f in dataclasses.fields(cls)} - {"unrecorded"}
        unknown = set(data) - names
        missing = names - set(data) - set(cls.LATER)
        if unknown or missing:
            raise ValueError(f"not a run summary: unknown keys {sorted(unknown)}, missing "
                             f"{sorted(missing)}")
        unrecorded = tuple(k for k in cls.LATER if k not in data)
        return cls(**{k: data.get(k) for k in names}, unrecorded=unrecorded)


#: The trial counts a claim's rule may read (:meth:`RunSummary.count`).
_COUNTS = ("trials", "violated_X", "violated_X_visible", "left_C", "reached_target",
           "ran_away")


def summarize(runs: Mapping[tuple[str, str], Sequence[Trajectory]], visible: float,
              X: Polytope) -> list[RunSummary]:
    """:meth:`RunSummary.of` of every (controller, tuning) of :func:`run_paired`'s result."""
    return [RunSummary.of(name, tuning, trajs, visible, X)
            for (name, tuning), trajs in runs.items()]


def by_key(summaries: Iterable[RunSummary | Mapping]) -> dict[tuple[str, str], RunSummary]:
    """(controller, tuning) -> summary, from summaries or their JSON objects (a file's
    ``runs``)."""
    out = {}
    for s in summaries:
        s = s if isinstance(s, RunSummary) else RunSummary.from_json(s)
        if s.key in out:
            raise ValueError(f"two summaries of {s.key}")
        out[s.key] = s
    return out
