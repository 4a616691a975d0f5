"""A worst-case search for a closed-loop trajectory that leaves X: a falsifier.

The certificate of Algorithm 2 proves that the designed rule keeps every trajectory in C
under every realization sequence of the cover (6); nothing proves the same of another
rule, and random realizations show typical behaviour only. This module searches the
realizations for a *witness*: a start, a realization at every step and the trajectory they
give, which leaves X (or at least C). A search that finds none proves nothing; a witness
is proof of a violation, re-simulated through :func:`softland.simulation.simulate` before
it is reported.

The plants are a :class:`PlantFamily`: a box of physical parameters with a map to (A, B)
(the candidates per step are the box's corners), or the finite vertex systems of a cover
(6). Three readings of "every trajectory", each its own search:

- **fixed** (:meth:`Falsifier.fixed`): one realization for the whole trial, the box's
  corners first, then SciPy's ``differential_evolution`` inside the box on the trial's
  smallest margin to X;
- **time-varying** (:meth:`Falsifier.varying`): a realization per step among the
  candidates, by a beam search (width 1 and no lookahead: the one-step greedy adversary);
- **the cover**: :meth:`Falsifier.varying` on :meth:`PlantFamily.cover`, the systems the
  certificate is computed for.

The adversary's order of preference for a state: out of X (the more the better), else out
of C (the nearer to leaving X the better), else the nearer to leaving C the better. The
budget is counted in closed-loop steps (one MPC solve each) and reported with every result.
Every trial starts from a cold controller (:meth:`QuantizedController.reset`), so a verdict
does not depend on the order of the starts or on what was searched before.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution

from softland.controller import QuantizedController
from softland.polyhedra import Polytope
from softland.simulation import StopRule, Trajectory, margin, simulate
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT, Tolerances

#: The readings of "every trajectory": one realization per trial, one per step in the
#: parameter box, one per step among the cover's vertex systems.
READINGS = ("fixed", "varying", "cover")


@dataclass(frozen=True)
class PlantFamily:
    """The plants a search may apply: a parameter box with its map, or finite systems.

    Build it with :meth:`box` or :meth:`cover`. ``candidates`` are the parameter rows the
    per-step searches choose from (the box's corners, or the indices 0..N-1 of the
    systems), ``models`` their (A, B).
    """

    kind: str
    lower: np.ndarray
    upper: np.ndarray
    to_model: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    candidates: np.ndarray
    models: tuple

    @classmethod
    def box(cls, lower, upper, to_model: Callable) -> PlantFamily:
        """Parameters p in [lower, upper] (a box of physical parameters) and the plant
        ``to_model(p) -> (A, B)``; the candidates are the box's 2^d corners.

        Raises
        ------
        ValueError
            If lower, upper are not finite vectors of one length with lower <= upper, or
            ``to_model`` does not return a finite (A, B) at a corner.
        """
        lo, hi = (np.asarray(v, dtype=float) for v in (lower, upper))
        if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
            raise ValueError(f"lower and upper must be vectors of one length, got shapes "
                             f"{lo.shape} and {hi.shape}")
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or np.any(lo > hi):
            raise ValueError(f"the box needs finite lower <= upper, got {lo} and {hi}")
        corners = np.array(list(itertools.product(*zip(lo, hi))))
        models = tuple(_checked_model(to_model(p), p) for p in corners)
        return cls("box", lo, hi, to_model, corners, models)

    @classmethod
    def cover(cls, systems: PolytopicSystem) -> PlantFamily:
        """The vertex systems (A_i, B_i) of a polytopic model (6); a candidate is an index."""
        if not isinstance(systems, PolytopicSystem):
            raise ValueError(f"systems must be a PolytopicSystem, got {type(systems).__name__}")
        n = len(systems)
        models = tuple((systems.A[i], systems.B[i]) for i in range(n))
        return cls("systems", np.zeros(1), np.full(1, n - 1.0),
                   lambda p: models[int(p[0])], np.arange(n, dtype=float)[:, None], models)

    def model(self, p) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) at parameter row p."""
        return self.to_model(np.asarray(p, dtype=float))


def _checked_model(AB, p):
    A, B = (np.asarray(M, dtype=float) for M in AB)
    if A.ndim != 2 or B.ndim != 2 or not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError(f"to_model({p.tolist()}) must return a finite pair (A, B)")
    return A, B


@dataclass
class Witness:
    """A trajectory that leaves X (or C): its start, realizations and re-simulation.

    ``parameters`` has one row for the fixed reading, one row per step otherwise (for a
    cover, the row is the vertex system's index). ``trajectory`` is the re-simulation
    through :func:`softland.simulation.simulate` with the recorded plants, to the first
    state outside X (or the step limit); ``repeated`` says whether it left X and C at the
    steps the search saw. ``worst_margin_X`` is the margin of that first state outside X:
    the witness stops there, as a runaway's distance would only grow with the trial.
    """

    start: np.ndarray
    reading: str
    method: str
    parameters: np.ndarray
    trajectory: Trajectory
    exit_X_step: int | None
    exit_C_step: int | None
    worst_margin_X: float
    repeated: bool
    path: list[int] | None = None

    def to_json(self) -> dict:
        """The witness as ``worst_case.json`` stores it: per-step readings as the indices
        of the candidates chosen (``systems`` for a cover, ``candidates`` for a box), and
        for a box the parameter rows too where the witness left X (its path ends there)."""
        out = {"start": self.start.tolist(), "method": self.method,
               "exit_X_step": self.exit_X_step, "exit_C_step": self.exit_C_step,
               "worst_margin_X": self.worst_margin_X, "repeated": self.repeated}
        if self.reading == "cover":
            out["systems"] = [int(i) for i in self.parameters[:, 0]]
        elif self.path is None or self.exit_X_step is not None:
            out["parameters"] = self.parameters.tolist()
        if self.path is not None and self.reading != "cover":
            out["candidates"] = list(self.path)
        return out


@dataclass
class SearchResult:
    """One search from one start: the witness (or None) and what the search cost.

    ``steps`` counts the closed-loop steps simulated (one MPC solve each), ``trials`` the
    rollouts started, ``found_at_step`` the steps simulated until the witness was seen.
    ``parameters`` are the realizations of the adversary's best trajectory, witness or not
    (the rows as in :class:`Witness`), and ``min_margin_X``, ``min_margin_C`` the smallest
    margins the search reached.
    """

    start: np.ndarray
    reading: str
    witness: Witness | None
    steps: int
    trials: int
    min_margin_X: float
    min_margin_C: float
    found_at_step: int | None = None
    methods: dict = field(default_factory=dict)
    parameters: np.ndarray | None = None
    path: list[int] | None = None


def adversary_key(margin_X: float, margin_C: float, tol: float) -> tuple[int, float]:
    """The adversary's order of preference for a state (smaller is better for it): out of
    X by more than ``tol``, by how far; out of C, by the margin left to X; else by the
    margin left to C."""
    if margin_X < -tol:
        return (0, margin_X)
    if margin_C < -tol:
        return (1, margin_X)
    return (2, margin_C)


class _Node:
    """A partial trajectory of the beam search: its controller, state, choices, and the
    best key and first exits (of X, of C) along it."""

    __slots__ = (
        "best",
        "ctrl",
        "done",
        "exit_C",
        "exit_X",
        "key",
        "min_C",
        "min_X",
        "path",
        "x",
    )

    def __init__(self, ctrl, x, path, key, parent, mX, mC, done):
        self.ctrl, self.x, self.path, self.key, self.done = ctrl, x, path, key, done
        t = len(path)
        if parent is None:
            self.best, self.min_X, self.min_C, self.exit_X, self.exit_C = key, mX, mC, None, None
        else:
            self.best = min(parent.best, key)
            self.min_X, self.min_C = min(parent.min_X, mX), min(parent.min_C, mC)
            self.exit_X, self.exit_C = parent.exit_X, parent.exit_C
        if self.exit_X is None and key[0] == 0:
            self.exit_X = t
        if self.exit_C is None and key[0] <= 1:
            self.exit_C = t


class Falsifier:
    """Searches the plants of a family for a closed-loop trajectory that leaves X.

    Parameters
    ----------
    controller : QuantizedController
        The closed loop's controller (MPC, rule, policy where (11) is infeasible); every
        trial resets it cold, and the per-step search steps on copies of it.
    family : PlantFamily
        The plants the adversary chooses from.
    X : Polytope
        The state constraints to stay in (unit rows: margins are distances).
    C : Polytope, optional
        The invariant set; its exits are reported and steer the adversary.
    steps : int
        The trial's step limit.
    stop : callable, optional
        ``stop(x) -> bool``: the trial ends there (the target reached).
    tol : Tolerances
        ``falsify_exit``: how far outside a set a state must be to count.
    """

    def __init__(self, controller: QuantizedController, family: PlantFamily, X: Polytope,
                 C: Polytope | None = None, steps: int = 100, *, stop: StopRule | None = None,
                 tol: Tolerances = DEFAULT) -> None:
        if not isinstance(controller, QuantizedController):
            raise ValueError("controller must be a QuantizedController, got "
                             f"{type(controller).__name__}")
        if not isinstance(family, PlantFamily):
            raise ValueError(f"family must be a PlantFamily, got {type(family).__name__}")
        if not isinstance(X, Polytope) or (C is not None and not isinstance(C, Polytope)):
            raise ValueError("X (and C, if given) must be Polytopes")
        if not isinstance(steps, int) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        n = family.models[0][0].shape[0]
        if X.dim != n or (C is not None and C.dim != n):
            raise ValueError(f"X and C must live in R^{n}, the plants' state space")
        self.controller, self.family, self.X, self.C = controller, family, X, C
        self.steps, self.stop, self.eps = steps, stop, tol.falsify_exit

    # -- one state --------------------------------------------------------------------
    def _margins(self, x) -> tuple[float, float]:
        mX = float(margin(self.X, x)[0])
        mC = float(margin(self.C, x)[0]) if self.C is not None else np.inf
        return mX, mC

    def _check_start(self, start) -> np.ndarray:
        x = np.asarray(start, dtype=float)
        if x.shape != (self.X.dim,) or not np.isfinite(x).all():
            raise ValueError(f"start must be a finite vector of length {self.X.dim}, got "
                             f"{start!r}")
        if self._margins(x)[0] < -self.eps:
            raise ValueError(f"start {x.tolist()} is outside X: nothing to search")
        return x

    # -- the fixed reading ------------------------------------------------------------
    def _ends(self, x) -> bool:
        """A trial ends at the caller's stop rule or at its first exit of X: a witness
        needs no more, and a state that has left X may run away, its distance growing
        with the trial's length (the soft fallback's steps are the slowest, too)."""
        return (self.stop is not None and bool(self.stop(x))) or \
            float(margin(self.X, x)[0]) < -self.eps

    def _rollout(self, x0, plant: Callable[[int], tuple], budget: list) -> Trajectory:
        tr = simulate(self.controller, x0, plant, self.steps, stop=self._ends, X=self.X,
                      C=self.C)
        budget[0] += tr.steps
        budget[1] += 1
        return tr

    def fixed(self, start, *, maxiter: int = 10, popsize: int = 8, seed: int = 0,
              optimize: bool = True) -> SearchResult:
        """One realization for the whole trial: every candidate (the box's corners, or
        each vertex system), then (box only, if none left X and ``optimize``) SciPy's
        differential evolution inside the box on the trial's smallest margin to X.

        ``maxiter`` and ``popsize`` are differential evolution's (its population is
        ``popsize`` times the number of parameters), ``seed`` its seed.
        """
        x0 = self._check_start(start)
        budget, best = [0, 0], [None]
        reading = "fixed" if self.family.kind == "box" else "cover"

        def judge(p, method) -> float:
            A, B = self.family.model(p)
            tr = self._rollout(x0, lambda k: (A, B), budget)
            mX, mC = float(tr.margin_X.min()), float(tr.margin_C.min())
            if best[0] is None or adversary_key(mX, mC, self.eps) < best[0][0]:
                best[0] = (adversary_key(mX, mC, self.eps), p, tr, method, mX, mC)
            return mX

        methods = {}
        for p in self.family.candidates:
            judge(p, "candidates")
        methods["candidates"] = budget[0]
        if self.family.kind == "box" and optimize and best[0][0][0] > 0:
            def objective(p):
                mX = judge(p, "optimizer")
                if mX < -self.eps:  # a witness is all the search needs
                    raise _Found
                return mX

            try:
                differential_evolution(objective, list(zip(self.family.lower, self.family.upper)),
                                       maxiter=maxiter, popsize=popsize, seed=seed, polish=False,
                                       tol=0.0, init="sobol")
            except _Found:
                pass
            methods["optimizer"] = budget[0] - methods["candidates"]
        key, p, tr, method, mX, mC = best[0]
        witness = None
        if key[0] <= 1:
            A, B = self.family.model(p)
            seen = (_first(tr.margin_X < -self.eps), _first(tr.margin_C < -self.eps))
            witness = self._witness(x0, reading, method, np.atleast_2d(p), lambda k: (A, B),
                                    self.steps, seen)
        return SearchResult(x0, reading, witness, budget[0], budget[1], mX, mC,
                            budget[0] if witness is not None else None, methods,
                            np.atleast_2d(np.asarray(p, dtype=float)))

    # -- the time-varying readings ----------------------------------------------------
    def varying(self, start, *, width: int = 1, depth: int = 0) -> SearchResult:
        """A realization per step among the family's candidates: a beam search.

        At each step every kept partial trajectory solves (11) once (its q does not depend
        on the plant chosen next), each candidate plant gives a child, and the ``width``
        children the adversary prefers are kept, ranked by their state's
        :func:`adversary_key`, or with ``depth`` > 0 by the best state a greedy rollout of
        ``depth`` more steps reaches from them. ``width=1, depth=0`` is the one-step
        greedy adversary. The search stops at the first path that leaves X.
        """
        if not isinstance(width, int) or width < 1 or not isinstance(depth, int) or depth < 0:
            raise ValueError(f"width must be an integer >= 1 and depth >= 0, got {width!r}, "
                             f"{depth!r}")
        x0 = self._check_start(start)
        reading = "varying" if self.family.kind == "box" else "cover"
        budget = [0, 1]
        ctrl = copy.copy(self.controller)
        ctrl.reset()
        mX, mC = self._margins(x0)
        done = self.stop is not None and bool(self.stop(x0))
        beam = [_Node(ctrl, x0, [], adversary_key(mX, mC, self.eps), None, mX, mC, done)]
        best = beam[0]
        models = self.family.models
        for _ in range(self.steps):
            scored = []
            for node in beam:
                if node.done or node.exit_X is not None:
                    continue
                q = node.ctrl.step(node.x).q  # one solve: q does not depend on the next plant
                budget[0] += 1
                # Every candidate's successor (as simulate() computes it), margins at once.
                xs = np.array([A @ node.x + B @ q for A, B in models])
                mXs = np.min(self.X.b - xs @ self.X.A.T, axis=1)
                mCs = np.min(self.C.b - xs @ self.C.A.T, axis=1) if self.C is not None \
                    else np.full(len(xs), np.inf)
                for i, (x, cX, cC) in enumerate(zip(xs, mXs.tolist(), mCs.tolist())):
                    done = self.stop is not None and bool(self.stop(x))
                    key = adversary_key(cX, cC, self.eps)
                    rank = key if depth == 0 or done or key[0] == 0 else \
                        min(key, self._lookahead(node.ctrl, x, depth, budget))
                    scored.append((rank, node, i, x, key, cX, cC, done))
            if not scored:
                break
            # A stable sort on the rank alone: ties keep the candidates' order.
            scored.sort(key=lambda s: s[0])
            beam = [_Node(node.ctrl if width == 1 else copy.copy(node.ctrl), x,
                          [*node.path, i], key, node, cX, cC, done)
                    for _, node, i, x, key, cX, cC, done in scored[:width]]
            best = min([best, *beam], key=lambda nd: nd.best)
            if best.exit_X is not None:
                break
        witness = None
        if best.exit_C is not None:
            idx = list(best.path)
            witness = self._witness(x0, reading, f"beam(width={width}, depth={depth})",
                                    self.family.candidates[idx], lambda k: models[idx[k]],
                                    len(idx), (best.exit_X, best.exit_C))
            witness.path = idx
        return SearchResult(x0, reading, witness, budget[0], budget[1], best.min_X,
                            best.min_C, budget[0] if witness is not None else None,
                            parameters=self.family.candidates[list(best.path)],
                            path=list(best.path))

    def share(self, start, points: int = 256, seed: int = 0) -> tuple[float, int]:
        """The share of the box whose fixed realization leaves X from ``start``: the
        fraction of ``points`` scrambled Sobol points of the box (a power of 2) whose trial
        leaves X, and the steps simulated. An estimate of how likely uniform sampling of
        the box is to find a witness from this start."""
        if self.family.kind != "box":
            raise ValueError("the share is of a parameter box; this family is finite systems")
        x0 = self._check_start(start)
        from scipy.stats import qmc

        P = qmc.scale(qmc.Sobol(len(self.family.lower), seed=seed).random(points),
                      self.family.lower, self.family.upper)
        budget, hits = [0, 0], 0
        for p in P:
            AB = self.family.model(p)
            tr = self._rollout(x0, lambda k, AB=AB: AB, budget)
            hits += bool(tr.margin_X.min() < -self.eps)
        return hits / points, budget[0]

    def _lookahead(self, ctrl, x, depth, budget) -> tuple[int, float]:
        """The best key a greedy rollout of ``depth`` steps reaches from x."""
        c = copy.copy(ctrl)
        mX, mC = self._margins(x)
        best = adversary_key(mX, mC, self.eps)
        for _ in range(depth):
            if best[0] == 0 or (self.stop is not None and self.stop(x)):
                break
            q = c.step(x).q
            budget[0] += 1
            nxt = min(((adversary_key(*self._margins(A @ x + B @ q), self.eps), j)
                       for j, (A, B) in enumerate(self.family.models)))
            A, B = self.family.models[nxt[1]]
            x = A @ x + B @ q
            best = min(best, nxt[0])
        return best

    # -- the witness ------------------------------------------------------------------
    def replay(self, start, parameters) -> Trajectory:
        """The trial from ``start`` under recorded realizations, through :func:`simulate`
        on a cold controller: one row of ``parameters`` for the whole trial, or one per
        step (the last row repeats past its end; a search's path ends where the trial
        does, at the stop rule, the first exit of X or the step limit)."""
        x0 = self._check_start(start)
        P = np.atleast_2d(np.asarray(parameters, dtype=float))
        if len(P) == 0:
            raise ValueError("parameters needs at least one row")
        models = [self.family.model(p) for p in P]
        last = len(models) - 1
        return simulate(self.controller, x0, lambda k: models[min(k, last)], self.steps,
                        stop=self._ends, X=self.X, C=self.C)

    def _witness(self, x0, reading, method, params, plant, steps: int,
                 seen: tuple[int | None, int | None]) -> Witness:
        """Re-simulate the realizations through :func:`simulate` on a cold controller; it
        repeats if it leaves X and C at the steps the search saw (``seen``)."""
        tr = simulate(self.controller, x0, plant, steps, stop=self._ends, X=self.X, C=self.C)
        exit_X, exit_C = _first(tr.margin_X < -self.eps), _first(tr.margin_C < -self.eps)
        return Witness(x0, reading, method, np.asarray(params, dtype=float), tr, exit_X,
                       exit_C, float(tr.margin_X.min()), (exit_X, exit_C) == tuple(seen))


class _Found(Exception):  # noqa: N818 (control flow, not an error)
    """Raised inside the optimizer's objective at the first witness: the search is done."""


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def search(falsifier: Falsifier, starts: Sequence, reading: str, **options) -> list[SearchResult]:
    """One search per start: ``"fixed"`` by :meth:`Falsifier.fixed`, ``"varying"`` and
    ``"cover"`` by :meth:`Falsifier.varying` (the family decides box or cover)."""
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {READINGS}, got {reading!r}")
    run = falsifier.fixed if reading == "fixed" else falsifier.varying
    return [run(x0, **options) for x0 in starts]
