"""The claim atlas: where the paper's claims hold, over every choice the paper leaves open.

The paper prints no parameters, so each verdict of the report holds for one point of a
large space. The atlas samples that space: :data:`DIMENSIONS` lists every choice we vary,
with its range, its scale and why (the atlas's part of the ledger). A configuration is a
point of the unit cube mapped onto the dimensions (:func:`configure`); it gets a full
offline design with its certificate (or a recorded failure and its reason) and a paired
Monte Carlo per (rounding rule, tuning); :func:`evaluate` records every claim's
measurement and verdict by the rules of :mod:`softland.study.claims`, the same the report
uses, under three readings of "the constraints" (X violated at all, X violated beyond the
ledger's ``visible_violation``, C left).

The points are a scrambled Sobol design (``scipy.stats.qmc``, seeded), plus the ledger
baseline and named rows: the one-factor slice of the old sensitivity sweep and the
baseline values the atlas questions on physical grounds. Each configuration is one pure
task of (configuration, code version) on dask.distributed: a ``LocalCluster`` with one
single-threaded worker process per core by default, or any cluster by its scheduler
address. Results are cached per configuration by content hash in ``figures/data/atlas_rows/``
(tracked, so a run interrupted on one machine resumes on another); a failing
configuration is a row, never a crash.

``python -m softland.study atlas`` runs it (``nox -s atlas``); the rows go to
``figures/data/atlas.json``.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import functools
import hashlib
import json
import logging
import math
import os
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import qmc

import softland
from softland.study import claims, paths
from softland.study.case_study import CaseStudy
from softland.tolerances import DEFAULT

log = logging.getLogger(__name__)

RULES, TUNINGS = ("designed", "naive"), ("fast", "slow")
#: Monte Carlo duration cap [s]: ten times the slowest baseline landing (ledger max_steps).
HORIZON_S = 300.0


@dataclass(frozen=True)
class Dimension:
    """One choice the paper leaves open: its range or levels, its scale, and why.

    ``scale`` is 'linear', 'log' or 'integer' (a continuous range ``[low, high]``) or
    'factor' (one of ``levels``). ``baseline`` is the ledger's value.
    """

    name: str
    scale: str
    why: str
    baseline: object
    low: float | None = None
    high: float | None = None
    levels: tuple = ()

    def value(self, t: float):
        """The value at the unit-cube coordinate t in [0, 1)."""
        if self.scale == "factor":
            return self.levels[min(int(t * len(self.levels)), len(self.levels) - 1)]
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + t * math.log(self.high / self.low)))
        v = self.low + t * (self.high - self.low)
        return round(v) if self.scale == "integer" else float(v)

    def unit(self, value) -> float | None:
        """The inverse of :meth:`value` onto [0, 1] (None for a factor)."""
        if self.scale == "factor":
            return None
        if self.scale == "log":
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    def to_json(self) -> dict[str, object]:
        """Name, range or levels, scale, baseline and reason."""
        return {"name": self.name, "low": self.low, "high": self.high, "scale": self.scale,
                "levels": list(self.levels), "baseline": self.baseline, "why": self.why}


_B = CaseStudy()
_SLOW_Q, _R = _B.tuning_slow[0], _B.tuning_slow[1]
#: Every dimension of the atlas: a range from the issue that asked for it, the scale the
#: physics suggests (log for ratios and time scales spanning a decade or more).
DIMENSIONS: tuple[Dimension, ...] = (
    Dimension("gamma_min", "linear", "slowest allowed approach (4): 0.08-0.2 1/s brackets "
              "the ledger's 0.15; below 0.08 a 50 m landing takes over 10 min", 0.15,
              0.08, 0.2),
    Dimension("gamma_ratio", "log", "fastest over slowest allowed approach, "
              "gamma_max / gamma_min (4): sampled as a ratio so that every point has "
              "gamma_max > gamma_min (sampling gamma_max on its own gave 8 of 256 invalid "
              "cones); 1.25-4.5 spans gamma_max = 0.1-0.9 1/s. The ledger's 0.6 / 0.15 = 4 "
              "allows 31 m/s at 50 m, which 1 m/s^2 of braking cannot use, so X's upper edge "
              "binds only near the target; gamma_max 0.12-0.3 is the physical range",
              0.6 / 0.15, 1.25, 4.5),
    Dimension("relaxed_input", "factor", "which U_k Algorithm 1 returns (the ledger's "
              "relaxed_input): the paper's literal reading, U_0, or ours", "last_passing",
              levels=("last_passing", "conv_q", "first_failing")),
    Dimension("position_over_velocity", "log", "the slow tuning's weight on position over "
              "that on velocity (ledger 1e-3; the fast tuning weighs position only): from "
              "creeping to rushing", _SLOW_Q[0] / _SLOW_Q[1], 1e-4, 1e2),
    Dimension("R", "log", "input weight of both tunings (geometric mean of R_e, R_a; "
              "ledger 1e-3): cheap to expensive inputs relative to a unit position error",
              math.sqrt(_R[0] * _R[1]), 1e-4, 1e-1),
    Dimension("R_e_over_R_a", "log", "electric over pneumatic input weight (ledger 1): the "
              "MPC's preference between the actuators, which Fig. 3's sign flips depend on",
              _R[0] / _R[1], 0.1, 100.0),
    Dimension("N", "integer", "horizon [samples] (ledger 10): from shorter than tau_a/dt to "
              "several pneumatic time constants", _B.horizon, 5, 30),
    Dimension("start_distance", "log", "distance to go at the start [m]: positions drawn in "
              "[-d, -0.6 d] (ledger d = 50: -50 to -30 m); X_rci reaches -max(100, 2 d)",
              -_B.start_positions[0], 10.0, 100.0),
    Dimension("start_speed", "factor", "initial speed within C's velocity interval (ledger "
              "start_speed): the middle half, the upper quarter, or C's upper boundary",
              _B.start_speed, levels=("middle_half", "upper_quarter", "upper_boundary")),
    Dimension("tau_a", "log", "pneumatic time constant [s] (ledger 2): flips grow as tau_a/dt "
              "shrinks", _B.tau_a, 0.1, 3.0),
    Dimension("dt", "log", "sample period [s] (ledger 0.5): each rounding error acts for dt",
              _B.dt, 0.1, 1.0),
    Dimension("k_e_over_k_a", "linear", "electric over pneumatic authority (ledger 0.25); the "
              "pneumatic gain stays 40 kN nominal", 0.25, 0.1, 0.5),
    Dimension("m_width", "linear", "relative half-width of the mass interval (ledger 0.1)",
              0.1, 0.05, 0.3),
    Dimension("b_width", "linear", "relative half-width of the friction interval (ledger "
              "0.2)", 0.2, 0.2, 0.5),
    Dimension("gain_width", "linear", "relative half-width of both actuator gains' intervals "
              "(ledger 0.1)", 0.1, 0.05, 0.2),
    Dimension("parameter_sampling", "factor", "how the true plants are drawn (ledger "
              "parameter_sampling)", _B.parameter_sampling, levels=("uniform", "vertices")),
    Dimension("time_varying", "factor", "true parameters fixed per trial or redrawn every "
              "step (xi time-varying, as (6) allows)", False, levels=(False, True)),
    Dimension("after_exit", "factor", "what the controller does where (11) is infeasible "
              "(ledger after_exit)", _B.after_exit, levels=("fallback", "hold")),
)
#: Choices the issue lists that the atlas does not vary yet, and why.
NOT_VARIED = {
    "tau_a_width": "an uncertain tau_a needs a cover (6) in tau_a; vehicle.polytopic_cover "
                   "covers the ratios b/m, k_a/m, k_e/m only",
}
BASELINE = {d.name: d.baseline for d in DIMENSIONS}


def configure(values: dict[str, object], base: CaseStudy | None = None) -> CaseStudy:
    """The case study at an atlas point (every dimension in ``values``, others as ``base``).

    gamma_max is gamma_min times ``gamma_ratio``; the key ``_rci_xq_max`` (a named row's)
    sets X_rci's filter bound.
    """
    base = CaseStudy() if base is None else base
    v = {**BASELINE, **values}
    nom = base.nominal
    k_a = nom["k_a"]
    k_e = v["k_e_over_k_a"] * k_a

    def interval(center: float, rel: float) -> tuple[float, float]:
        return center * (1.0 - rel), center * (1.0 + rel)

    m_lo, m_hi = interval(nom["m"], v["m_width"])
    b_lo, b_hi = interval(nom["b"], v["b_width"])
    ka_lo, ka_hi = interval(k_a, v["gain_width"])
    ke_lo, ke_hi = interval(k_e, v["gain_width"])
    q_v = base.tuning_slow[0][1]
    re = math.sqrt(v["R_e_over_R_a"])
    R = (v["R"] * re, v["R"] / re)
    d = v["start_distance"]
    case = dataclasses.replace(
        # Rounded to 1e-12: the named rows' ratios then give the ledger's values exactly.
        base, gamma_min=v["gamma_min"], gamma_max=round(v["gamma_min"] * v["gamma_ratio"], 12),
        relaxed_input=v["relaxed_input"], m_min=m_lo, m_max=m_hi, b_min=b_lo, b_max=b_hi,
        k_a_min=ka_lo, k_a_max=ka_hi, k_e_min=ke_lo, k_e_max=ke_hi, tau_a=v["tau_a"],
        dt=v["dt"], horizon=v["N"],
        tuning_fast=(base.tuning_fast[0], R),
        tuning_slow=((v["position_over_velocity"] * q_v, q_v, 0.0), R),
        start_positions=(-d, -0.6 * d), rci_y_min=-max(100.0, 2.0 * d),
        start_speed=v["start_speed"], parameter_sampling=v["parameter_sampling"],
        after_exit=v["after_exit"],
        max_steps=math.ceil(HORIZON_S / v["dt"]))
    # A named row's private override of a ledger value that is not a dimension.
    if "_rci_xq_max" in v:
        case = dataclasses.replace(case, rci_xq_max=v["_rci_xq_max"])
    return case


def sobol_points(count: int, seed: int) -> list[dict[str, object]]:
    """``count`` points of a scrambled Sobol design over :data:`DIMENSIONS` (seeded)."""
    sampler = qmc.Sobol(d=len(DIMENSIONS), scramble=True, seed=seed)
    # Sobol's balance holds for powers of two; other counts take the first points.
    m = max(0, math.ceil(math.log2(max(count, 1))))
    U = sampler.random_base2(m)[:count]
    return [{d.name: d.value(float(t)) for d, t in zip(DIMENSIONS, u)} for u in U]


def named_rows(base: CaseStudy | None = None) -> list[tuple[str, dict[str, object], str]]:
    """(id, overrides of the baseline, why): the baseline, the old sweep's one-factor slice
    (intervals scaled around their own widths, as the sweep meant), and the questioned
    baseline values."""
    return [
        ("baseline", {}, "the ledger's values"),
        ("sweep: U = conv(Q)", {"relaxed_input": "conv_q"}, "the old sweep's U_0 row"),
        ("sweep: gamma_max = 0.4", {"gamma_ratio": 0.4 / 0.15},
         "the old sweep's narrower cone"),
        ("sweep: gamma_min = 0.25", {"gamma_min": 0.25, "gamma_ratio": 0.6 / 0.25},
         "the old sweep's narrower cone from below (outside the atlas's gamma_min range; "
         "gamma_max stays 0.6)"),
        ("sweep: intervals x 0.5", {"m_width": 0.05, "b_width": 0.1, "gain_width": 0.05},
         "half of every interval's own half-width (the old sweep quartered b's)"),
        ("sweep: intervals x 1.5", {"m_width": 0.15, "b_width": 0.3, "gain_width": 0.15},
         "1.5 times every interval's own half-width (the old sweep shrank b's)"),
        ("sweep: dt = 0.25 s", {"dt": 0.25}, "the old sweep's shorter sample period"),
        ("sweep: dt = 1 s", {"dt": 1.0}, "the old sweep's longer sample period"),
        ("gamma_max = 0.2", {"gamma_ratio": 0.2 / 0.15},
         "a physical upper edge: 10 m/s at 50 m"),
        ("|x_q| <= 1.0", {"_rci_xq_max": 1.0}, "X_rci's filter bound at 1.0, where implemented "
         "commands in [-1, 1] keep the filter (the ledger's 1.5 inflates C)"),
    ]


#: The modules an atlas row runs: the offline design, the closed loop, the Monte Carlo and
#: the claims' rules. With every softland module they import (:func:`task_files`), they
#: are what :func:`code_version` hashes.
TASK_MODULES = ("softland.study.design", "softland.study.closed_loop",
                "softland.study.montecarlo", "softland.study.claims")
#: Imported by the task for the files' metadata only, never for a computation: not hashed.
DOCUMENTATION = ("softland.study.readings",)


def task_files() -> list[Path]:
    """Source files of ``TASK_MODULES`` and of every softland module they import, directly
    or not (imports anywhere in a file, from its AST). The package ``__init__`` files only
    re-export, so they are not followed: a change to the MIQP baseline or the plotting
    does not reset the atlas's rows; nor does a new reading (``DOCUMENTATION``)."""
    root = Path(softland.__file__).parent

    def source(module: str) -> Path:
        return root.joinpath(*module.split(".")[1:]).with_suffix(".py")

    todo, seen = list(TASK_MODULES), set()
    while todo:
        module = todo.pop()
        if module in seen or module in DOCUMENTATION or not source(module).is_file():
            continue
        seen.add(module)
        for node in ast.walk(ast.parse(source(module).read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                todo += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                todo += [a.name for a in node.names]
    return sorted(source(m) for m in seen)


def code_version() -> str:
    """Hash of the code an atlas row depends on: :func:`task_files`, this module's task
    (its dimensions, mapping and evaluation, not its analysis), the ledger's defaults, and
    the package version."""
    import inspect

    root = Path(softland.__file__).parent
    h = hashlib.sha256(softland.__version__.encode())
    for f in task_files():
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    for obj in (configure, evaluate, _run_summary, _verdicts):
        h.update(inspect.getsource(obj).encode())
    h.update(repr(DIMENSIONS).encode() + repr(CaseStudy()).encode())
    return h.hexdigest()[:16]


def row_key(values: dict[str, object], trials: int, version: str) -> str:
    """Content hash of one task: its configuration, the trial count and the code version."""
    payload = json.dumps({"values": values, "trials": trials, "version": version},
                         sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def _run_summary(trajs, rule: str, tuning: str, visible: float) -> dict[str, object]:
    from softland.study.montecarlo import sign_flips

    u = np.concatenate([t.u for t in trajs])
    q = np.concatenate([t.q for t in trajs])
    return {"rule": rule, "tuning": tuning, "trials": len(trajs),
            "violated_X": sum(t.violated_X for t in trajs),
            "violated_X_visible": sum(bool(t.margin_X.min() < -visible) for t in trajs),
            "left_C": sum(t.left_C for t in trajs),
            "max_violation": float(max(0.0, -min(t.margin_X.min() for t in trajs))),
            "reached_target": sum(t.reached_target for t in trajs),
            "sign_flip_fraction": sign_flips(u, q) if len(u) else 0.0}


def _verdicts(design: dict, runs: list[dict]) -> dict[str, str]:
    """Each claim's verdict by the report's rules, under the three readings of 'violate'."""
    def mc(key: str) -> dict:
        return {"runs": [{**r, "violated_X": r[key],
                          "electric_sign_flips": r["sign_flip_fraction"]} for r in runs]}

    return {
        "weight_exists": claims.weight_exists(design).verdict,
        "invariant_set_certified": claims.invariant_set_certified(design).verdict,
        "designed_keeps_X": claims.designed_rule_keeps_constraints(mc("violated_X")).verdict,
        "naive_violates_X": claims.naive_rule_violates(mc("violated_X")).verdict,
        "naive_violates_X_visibly": claims.naive_rule_violates(
            mc("violated_X_visible")).verdict,
        "naive_leaves_C": claims.naive_rule_violates(mc("left_C")).verdict,
        "sign_flips_often": claims.sign_flips_often(design, mc("violated_X")).verdict,
    }


#: The claims the paper makes, by the primary reading (X violated at all).
PAPER_CLAIMS = ("weight_exists", "invariant_set_certified", "designed_keeps_X",
                "naive_violates_X", "sign_flips_often")


def evaluate(row_id: str, values: dict[str, object], trials: int) -> dict[str, object]:
    """One configuration: the design with its certificate, the paired Monte Carlo, the
    claims. Never raises: a failure is a row with ``design == "failed"`` and its reason."""
    from softland.study.design import compute_design
    from softland.study.montecarlo import run

    t0 = time.perf_counter()
    row: dict[str, object] = {"id": row_id, "values": values, "design": "failed",
                              "reason": None, "certificate_min_slack": None,
                              "algorithm1_k": None, "runs": [], "claims": {}}
    try:
        case = configure(values)
        design = compute_design(case, DEFAULT)
        raw = design.raw
        row.update(design="ok", certificate_min_slack=raw["algorithm2"]["certificate"][
            "min_slack"], algorithm1_k=raw["algorithm1_chosen_k"],
            algorithm1_stop=raw["algorithm1_stop_reason"], max_wWw=raw["max_wWw"],
            C_vertices=raw["algorithm2"]["vertices"], design_s=raw["seconds"]["total_s"])
        mc_case = dataclasses.replace(case, trials=trials)
        trajs = run(design, mc_case, trials, time_varying=bool(values.get(
            "time_varying", False)))
        row["runs"] = [_run_summary(trajs[(r, t)], r, t, case.visible_violation)
                       for t in TUNINGS for r in RULES]
        row["claims"] = _verdicts(raw, row["runs"])
    except Exception as err:  # every failure is recorded, none is fatal
        row["reason"] = f"{type(err).__name__}: {err}"
    row["seconds"] = time.perf_counter() - t0
    return row


@functools.lru_cache(maxsize=1)
def _loaded_version() -> str:
    """The code version of this process, hashed once: the code it has imported (an edit
    on disk during a run does not change what a running worker computes)."""
    return code_version()


def _cached_evaluate(row_id: str, values: dict, trials: int, version: str,
                     cache_dir: str) -> dict[str, object]:
    """:func:`evaluate` behind the per-configuration cache (written by the worker, so an
    interrupted driver loses nothing the workers finished; the driver writes it too, for a
    cluster whose workers do not share its file system). A worker whose code version is
    not the driver's refuses the task (a task error, not cached)."""
    if _loaded_version() != version:  # a worker on other code would cache a wrong row
        raise RuntimeError(f"this worker runs code version {_loaded_version()}, the driver "
                           f"{version}: install the same softland on every worker")
    path = Path(cache_dir) / f"{row_key(values, trials, version)}.json"
    if path.exists():
        return json.loads(path.read_text())
    row = evaluate(row_id, values, trials)
    _store(path, row)
    return row


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o)}")


def expected_cost(values: dict[str, object]) -> int:
    """A task's priority on the cluster: the longest first, so that no long row is left
    for the end with one worker idle (longest-processing-time order). Algorithm 2 takes
    about 1/dt iterations, and the rows with dt < 0.15 s took 65 % of the atlas's task
    time; the order changes no result (the tasks are pure)."""
    dt = values.get("dt", BASELINE["dt"])
    return round(10.0 / float(dt))


@contextlib.contextmanager
def _shielded():
    """Ignore SIGINT and SIGTERM inside (main thread only: elsewhere signals do not arrive)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)


#: The reason of a row whose task failed (a lost worker, other code): not a result, not
#: cached, and no atlas.json is written with one (rerun to retry).
TASK_ERROR = "task error:"


def _progress(done: int, total: int, t0: float, cached: int, cost_done: float = 0.0,
              cost_left: float = 0.0, width: int = 20) -> str:
    """The progress bar: configurations done of the total, and the time left.

    The time left extrapolates the configurations computed in this run (cached ones cost
    nothing); given their :func:`expected_cost` (``cost_done``) and that of the ones not
    finished (``cost_left``), by cost, since the longest run first and a count would
    overestimate; else by count.
    """
    elapsed = time.perf_counter() - t0
    computed = done - cached
    if computed and cost_done > 0:
        left_s = elapsed * cost_left / cost_done
    elif computed:
        left_s = elapsed / computed * (total - done)
    eta = ("none left" if done == total else f"~{left_s / 60:.1f} min left" if computed
           else "time left: after the first computed configuration")
    filled = round(width * done / total) if total else width
    return (f"atlas: [{'#' * filled}{'.' * (width - filled)}] {done}/{total} configurations "
            f"done ({cached} from cache), {elapsed / 60:.1f} min elapsed, {eta}")


def _store(path: Path, row: dict) -> None:
    """Write a row atomically: a unique temporary file beside it, then a rename (a
    half-written row is never read back; a killed writer leaves no temporary file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(row, default=_jsonable))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class SchedulerUnreachableError(ConnectionError):
    """``--scheduler ADDRESS`` names no reachable dask scheduler."""


def run_atlas(tasks: list[tuple[str, dict]], trials: int, scheduler: str | None = None,
              workers: int | None = None, cache_dir: Path | None = None,
              out=sys.stderr) -> tuple[list[dict], dict]:
    """Evaluate every (id, values) task on dask.distributed; return (rows, engine).

    Cached rows are read without submitting them. With ``scheduler`` the tasks go to that
    cluster; otherwise a ``LocalCluster`` of ``workers`` single-threaded processes
    (default: one per core) on 127.0.0.1, without the dashboard (the scheduler's small
    HTTP server of health routes stays, also on 127.0.0.1), closed on return or on an
    exception (a ``KeyboardInterrupt`` included): the rows done stay cached, so a rerun
    resumes.
    """
    from dask.distributed import Client, LocalCluster, as_completed

    version = code_version()
    cache_dir = Path(cache_dir or paths.ATLAS_ROWS)
    rows: dict[int, dict] = {}
    pending = []
    keys = [row_key(values, trials, version) for _, values in tasks]
    for i, ((row_id, _), key) in enumerate(zip(tasks, keys)):
        path = cache_dir / f"{key}.json"
        if path.exists():
            # The key is the configuration, not its name: the row carries the task's id.
            rows[i] = {**json.loads(path.read_text()), "id": row_id}
        else:
            pending.append(i)
    total, cached, t0 = len(tasks), len(rows), time.perf_counter()
    cost = {i: expected_cost(tasks[i][1]) for i in pending}
    cost_done, cost_left = 0.0, float(sum(cost.values()))
    print(_progress(cached, total, t0, cached), file=out, flush=True)
    workers = workers or os.cpu_count() or 1
    engine = {"name": "dask.distributed", "version": __import__("distributed").__version__,
              "scheduler": scheduler or f"LocalCluster({workers} worker processes x 1 thread)",
              "code_version": version, "trials": trials}
    if pending:
        # Single-threaded BLAS in the workers: two busy workers on two cores.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        client = cluster = None
        futures: dict = {}
        try:
            if scheduler:
                try:
                    client = Client(scheduler)
                except OSError as err:  # unreachable or not a scheduler: name the argument
                    raise SchedulerUnreachableError(
                        f"scheduler {scheduler!r}: no dask scheduler answers there ({err})"
                    ) from err
            else:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, host="127.0.0.1",
                                       dashboard_address=None, memory_limit=None)
                client = Client(cluster)
            futures = {client.submit(_cached_evaluate, tasks[i][0], tasks[i][1], trials,
                                     version, str(cache_dir), pure=True,
                                     key=f"atlas-{keys[i]}", priority=cost[i]): i
                       # Submitted in that order too: a task that finds a worker idle
                       # starts before any priority among queued tasks applies.
                       for i in sorted(pending, key=lambda i: -cost[i])}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    rows[i] = {**fut.result(), "id": tasks[i][0]}
                except Exception as err:  # a lost worker is a failed row, not cached
                    rows[i] = {"id": tasks[i][0], "values": tasks[i][1], "design": "failed",
                               "reason": f"{TASK_ERROR} {type(err).__name__}: {err}",
                               "runs": [], "claims": {}}
                else:
                    path = cache_dir / f"{keys[i]}.json"
                    if not path.exists():  # a worker without the driver's file system
                        try:
                            _store(path, rows[i])
                        except OSError as err:  # the row stands; only its copy is lost
                            log.warning("atlas: could not store %s: %s", path, err)
                cost_done, cost_left = cost_done + cost[i], cost_left - cost[i]
                print(_progress(len(rows), total, t0, cached, cost_done, cost_left),
                      file=out, flush=True)
        finally:
            # Also on Ctrl-C or SIGTERM (see main): the rows done are on disk; the rest are
            # cancelled (forced only on our own cluster: on a shared one another client may
            # want the same keys) and the cluster's processes stop. A second Ctrl-C or
            # SIGTERM cannot cut this short.
            with _shielded():
                if client is not None and len(rows) < total:
                    try:
                        client.cancel(list(futures), force=scheduler is None)
                    except Exception as err:  # closing below matters more
                        log.warning("atlas: cancelling the pending tasks failed: %s", err)
                for closing in (client, cluster):
                    if closing is not None:
                        closing.close()
    engine["seconds"] = time.perf_counter() - t0
    return [rows[i] for i in range(len(tasks))], engine


def distance(values: dict[str, object]) -> float:
    """Normalized distance of a configuration to the ledger baseline (the paper-like rule
    of ``readings.READINGS``): Euclidean over the dimensions' unit scales, a factor 1
    when its level differs."""
    s = 0.0
    for d in DIMENSIONS:
        v, b = values.get(d.name, d.baseline), d.baseline
        if d.scale == "factor":
            s += float(v != b)
        else:
            s += (d.unit(v) - d.unit(b)) ** 2
    # A named row's override of a ledger value that is not a dimension (``_rci_xq_max``)
    # counts as a factor.
    s += sum(float(v != getattr(_B, k[1:])) for k, v in values.items() if k.startswith("_"))
    return math.sqrt(s)


def paper_like(rows: list[dict]) -> dict[str, object]:
    """The paper-like configuration by the criterion written in the ledger beforehand.

    Qualifying: every claim of :data:`PAPER_CLAIMS` reproduced; among those the nearest
    to the baseline. If none qualifies: the row with the fewest claims missed, then the
    nearest, with the claims it misses.
    """
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]

    def missed(r):
        return [c for c in PAPER_CLAIMS if r["claims"].get(c) != claims.REPRODUCED]

    qualifying = sorted((r for r in ok if not missed(r)), key=lambda r: distance(r["values"]))
    if qualifying:
        best = qualifying[0]
        return {"qualifies": True, "id": best["id"], "values": best["values"],
                "distance": distance(best["values"]), "missed": [],
                "qualifying": [r["id"] for r in qualifying]}
    if not ok:
        return {"qualifies": False, "id": None, "values": None, "distance": None,
                "missed": list(PAPER_CLAIMS), "qualifying": []}
    best = min(ok, key=lambda r: (len(missed(r)), distance(r["values"])))
    return {"qualifies": False, "id": best["id"], "values": best["values"],
            "distance": distance(best["values"]), "missed": missed(best), "qualifying": []}


def is_baseline(values: dict | None) -> bool:
    """Whether a configuration is the ledger baseline's own case study (as configured, and
    with the baseline's realization: parameters fixed per trial)."""
    return (values is not None and configure(values) == CaseStudy()
            and not values.get("time_varying", False))


def nearest_reproducing(rows: list[dict]) -> dict[str, dict[str, object] | None]:
    """For each claim of :data:`PAPER_CLAIMS`: the designed configuration nearest to the
    baseline (:func:`distance`) in which that claim is reproduced, with the paper's claims it
    misses there (None if no row reproduces it).

    Descriptive, not a selection (the paper-like case is :func:`paper_like`'s): where the
    atlas's nearest evidence for each claim lies, when no configuration reproduces all.
    """
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]
    out: dict[str, dict[str, object] | None] = {}
    for c in PAPER_CLAIMS:
        held = [r for r in ok if r["claims"].get(c) == claims.REPRODUCED]
        if not held:
            out[c] = None
            continue
        r = min(held, key=lambda r: distance(r["values"]))
        out[c] = {"id": r["id"], "distance": distance(r["values"]),
                  "missed": [m for m in PAPER_CLAIMS
                             if r["claims"].get(m) != claims.REPRODUCED]}
    return out


#: A failed design that decides a claim, by its error. InfeasibleDesignError: Algorithm 1
#: found no U_k to return (W_0 not inside E(W_0*) at U_0 = conv(Q), or problem (10)
#: infeasible for every alpha), so "W in E(W*)" is not reproduced. InvarianceError:
#: Algorithm 2 gave no certified C (no convergence in its iteration budget, an empty
#: Pre(Omega), or a set failing its certificate), so "C certified" is not reproduced.
FAILURE_DECIDES = {"InfeasibleDesignError": "weight_exists",
                   "InvarianceError": "invariant_set_certified"}
#: The readings of Algorithm 1's returned U whose U_k passed its test W_k in E(W_k*) by
#: construction: where Algorithm 2 failed after them, "W in E(W*)" is reproduced.
_RETURNS_A_PASSING_U = ("last_passing", "conv_q")


def verdicts(row: dict) -> dict[str, str]:
    """The claims a row decides: a simulated row's recorded verdicts (and "W* stays in C"
    from its runs); a designed row without a Monte Carlo (no start state in C) its two
    design claims; a failed design the claim its failure disproves
    (:data:`FAILURE_DECIDES`) and, where Algorithm 2 failed after an Algorithm 1 that
    returns only a passing U_k, "W in E(W*)" reproduced; a task error nothing."""
    if row.get("design") == "ok":
        if row.get("claims"):
            # "The constraints" read as C for the designed rule too (the row records it for
            # the naive rule): the same rule, on the trials that left C.
            runs = row.get("runs") or []
            counted = bool(runs) and all("left_C" in r for r in runs)
            out = {}
            for c, v in row["claims"].items():
                out[c] = v
                if c == "designed_keeps_X" and counted:
                    out["designed_stays_in_C"] = claims.designed_rule_keeps_constraints(
                        {"runs": [{**r, "violated_X": r["left_C"]} for r in runs]}).verdict
            return out
        # Designed, not simulated (no start state in C): the design claims by their rules,
        # on the design's values the row recorded.
        design = {"max_wWw": row["max_wWw"], "algorithm1_chosen_k": row["algorithm1_k"],
                  "algorithm2": {"certificate": {"min_slack": row["certificate_min_slack"]},
                                 "vertices": row.get("C_vertices")}}
        return {"weight_exists": claims.weight_exists(design).verdict,
                "invariant_set_certified": claims.invariant_set_certified(design).verdict}
    claim = FAILURE_DECIDES.get(str(row.get("reason") or "").split(":")[0])
    out = {claim: claims.NOT_REPRODUCED} if claim else {}
    if claim == "invariant_set_certified" and \
            {**BASELINE, **row.get("values", {})}["relaxed_input"] in _RETURNS_A_PASSING_U:
        out = {"weight_exists": claims.REPRODUCED, **out}
    return out


def decided(row: dict) -> dict[str, str]:
    """:func:`verdicts` of a row, read from the row where :func:`atlas_json` stored them."""
    return row["decided"] if "decided" in row else verdicts(row)


def is_sobol(row: dict) -> bool:
    """A point of the Sobol design (the sample of the space), not a named row."""
    return str(row.get("id", "")).startswith("sobol_")


def holds_fraction(rows: list[dict]) -> dict[str, dict[str, float]]:
    """For each claim: the fraction of the space in which it is reproduced and partly.

    Over the Sobol points only (the named rows sit near the baseline and would weight it),
    each claim out of the points that decide it (:func:`verdicts`: a failed design counts
    against the claim its failure disproves, so Algorithm 1 failing at U_0 lowers "W in
    E(W*)"); ``of`` is that count, ``count`` the points reproducing it, and ``points``
    the Sobol points in all.
    """
    sobol = [r for r in rows if is_sobol(r)]
    # verdicts, not the stored `decided`: the atlas notebook checks atlas.json's fractions
    # by recomputing them from the rows.
    by_row = [verdicts(r) for r in sobol]
    names = next((list(v) for r, v in zip(sobol, by_row) if r.get("claims")), [])
    out = {}
    for c in names:
        vs = [v[c] for v in by_row if c in v]
        count = vs.count(claims.REPRODUCED)
        out[c] = {"reproduced": count / len(vs) if vs else 0.0,
                  "partly": vs.count(claims.PARTLY) / len(vs) if vs else 0.0,
                  "count": count, "of": len(vs), "points": len(sobol)}
    return out


#: The run field each Monte Carlo claim counts, and whose trials (the claims' rules).
_MEASURED = {"designed_keeps_X": ("designed", "violated_X"),
             "designed_stays_in_C": ("designed", "left_C"),
             "naive_violates_X": ("naive", "violated_X"),
             "naive_violates_X_visibly": ("naive", "violated_X_visible"),
             "naive_leaves_C": ("naive", "left_C")}


def measurement(row: dict, claim: str) -> float:
    """A claim's measurement in one configuration, in [0, 1], larger where it holds better.

    The fraction of trials (both tunings) behind a Monte Carlo claim (for "the designed
    rule keeps X": the fraction that keep it); for "q_e flips often" the larger of the two
    tunings' flip fractions over the ledger's ``often_fraction`` (capped at 1); for the
    design claims, 1 if reproduced else 0.
    """
    runs = row.get("runs") or []
    if claim in _MEASURED or claim == "sign_flips_often":
        rule, key = _MEASURED.get(claim, ("designed", "sign_flip_fraction"))
        mine = [r for r in runs if r["rule"] == rule]
        if not mine:  # not a zero: a row without its Monte Carlo measures nothing
            raise ValueError(f"row {row.get('id')!r} has no runs of the {rule} rule to "
                             f"measure {claim!r}")
        if claim == "sign_flips_often":
            flips = max(r[key] for r in mine)
            return min(1.0, flips / configure(row["values"]).often_fraction)
        frac = sum(r[key] for r in mine) / sum(r["trials"] for r in mine)
        return 1.0 - frac if claim.startswith("designed_") else frac
    return float(decided(row)[claim] == claims.REPRODUCED)


def dimension_effects(rows: list[dict], claim: str, bins: int = 4) -> list[dict[str, object]]:
    """How much each dimension moves a claim: the dimensions ranked by effect.

    For each dimension the Sobol configurations that decide the claim (:func:`verdicts`: a
    failed design for the claim its failure disproves) are split into ``bins`` equal
    ranges of its unit scale (a factor: its levels) and the claim's :func:`measurement`
    is averaged per bin; the effect is the largest minus the smallest of those means (bins
    with fewer than 4 configurations left out). The measurement, not the verdict: where a
    claim is rarely reproduced, every bin's fraction reproduced is ~0 and the ranking
    would be ties. A transparent, marginal measure: it ranks what to plot, it is not a
    model of interactions, and on few Sobol points two dimensions can alias (at 64 points
    the quartile bins of the 2nd dimension, gamma_ratio, alternate with the halves of the
    8th, start_distance: a test shows it), so the plot, not the rank, is the evidence.
    """
    ok = [r for r in rows if is_sobol(r) and claim in decided(r)]
    scores = [measurement(r, claim) for r in ok]
    out = []
    for d in DIMENSIONS:
        groups: dict[object, list[float]] = {}
        for r, score in zip(ok, scores):
            v = r["values"][d.name]
            key = v if d.scale == "factor" else min(int(d.unit(v) * bins), bins - 1)
            groups.setdefault(key, []).append(score)
        means = {str(k): float(np.mean(g)) for k, g in sorted(groups.items(), key=str)
                 if len(g) >= 4}
        effect = max(means.values()) - min(means.values()) if means else 0.0
        out.append({"dimension": d.name, "effect": effect, "means": means})
    return sorted(out, key=lambda e: -e["effect"])


def load(path: Path | None = None) -> dict | None:
    """``figures/data/atlas.json`` as written by :func:`main` (None if not run yet)."""
    path = paths.ATLAS if path is None else Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def dimensions_table() -> str:
    """The dimensions, two lines each: range or levels, scale, baseline; then what it is
    (its reason up to the first ': ', the part that says what it is; the rest, with
    why this range, is in ``DIMENSIONS`` and the report)."""
    def what(d):
        return d.why.split(": ")[0]

    return "\n".join(
        f"{d.name:>22}: " + (f"{list(d.levels)}" if d.scale == "factor" else
                             f"[{d.low:g}, {d.high:g}] ({d.scale})")
        + f"; baseline {d.baseline!r}\n{'':>24}{what(d)}" for d in DIMENSIONS)


def claims_table(rows: list[dict]) -> str:
    """Per claim: the fraction reproduced and partly, and the three dimensions that move it
    most (:func:`dimension_effects`)."""
    lines = []
    for c, h in holds_fraction(rows).items():
        top = ", ".join(f"{e['dimension']} ({e['effect']:.2f})"
                        for e in dimension_effects(rows, c)[:3] if e["effect"] > 0) or "none"
        lines.append(f"{c:>26}: reproduced {h['reproduced']:5.0%}, partly {h['partly']:5.0%} "
                     f"of {h['of']}; moved most by {top}")
    return "\n".join(lines)


def figure_choice(rows: list[dict], count: int = 3) -> dict[str, list[str]]:
    """The claims the atlas figure shows (those of Fig. 2-3 that do not hold everywhere, in
    the order naive violates X, naive leaves C, flips, designed keeps X) and, for each, its
    two most effective dimensions."""
    holds = holds_fraction(rows)
    shown = [c for c in ("naive_violates_X", "naive_leaves_C", "sign_flips_often",
                         "designed_keeps_X") if c in holds and holds[c]["reproduced"] < 1.0]
    return {c: [e["dimension"] for e in dimension_effects(rows, c)[:2]]
            for c in shown[:count]}


def atlas_json(rows: list[dict], engine: dict, seed: int) -> dict[str, object]:
    """The atlas as ``figures/data/atlas.json``."""
    # The rows' own task times: the atlas's cost, whichever run (or resumed runs) made them;
    # engine["seconds"] is only the last run's wall time.
    engine = {**engine, "task_seconds": float(sum(r.get("seconds") or 0.0 for r in rows))}
    # Each row as computed, with what the analysis reads from it: the claims it decides
    # (atlas.verdicts) and each one's measurement (atlas.measurement).
    rows = [{**r, "decided": v, "measurements": {c: measurement(r, c) for c in v}}
            for r, v in ((r, verdicts(r)) for r in rows)]
    holds = holds_fraction(rows)
    return {"dimensions": [d.to_json() for d in DIMENSIONS], "not_varied": NOT_VARIED,
            "engine": engine, "seed": seed, "rows": rows,
            "failed": sum(r.get("design") != "ok" for r in rows),
            "holds": holds, "paper_like": paper_like(rows),
            "nearest_reproducing": nearest_reproducing(rows),
            "effects": {c: dimension_effects(rows, c)[:4] for c in holds}}


def tasks_for(configurations: int, seed: int) -> list[tuple[str, dict]]:
    """The named rows, then the Sobol points (``sobol_000``, ...)."""
    named = [(row_id, {**BASELINE, **over}) for row_id, over, _ in named_rows()]
    return named + [(f"sobol_{i:03d}", v) for i, v in enumerate(sobol_points(configurations,
                                                                             seed))]


#: The run of ``nox -s atlas`` (the defaults of :func:`main`).
CONFIGURATIONS, TRIALS, SEED = 256, 50, 20261216


def stored(cache_dir: Path | None = None, configurations: int = CONFIGURATIONS,
           trials: int = TRIALS, seed: int = SEED) -> tuple[int, int]:
    """(rows stored for the current code version, rows of the full run): the run's progress."""
    return _stored_of(tasks_for(configurations, seed), trials, cache_dir)


def _stored_of(tasks: list[tuple[str, dict]], trials: int,
               cache_dir: Path | None = None) -> tuple[int, int]:
    version = code_version()
    cache_dir = Path(cache_dir or paths.ATLAS_ROWS)
    return sum((cache_dir / f"{row_key(v, trials, version)}.json").exists()
               for _, v in tasks), len(tasks)


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


#: Exit codes of an interrupted run: 128 + the signal's number, as a shell reports them.
_EXIT = {"SIGTERM": 128 + signal.SIGTERM}


def _positive(text: str) -> int:
    """An argparse type: a whole number >= 1 (0 trials or configurations is no atlas)."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="The claim atlas (figures/data/atlas.json)")
    parser.add_argument("--configurations", type=_positive, default=CONFIGURATIONS,
                        help="Sobol points (a power of two keeps the design balanced)")
    parser.add_argument("--trials", type=_positive, default=TRIALS,
                        help="trials per rule x tuning")
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--scheduler", default=None, help="address of a running dask scheduler")
    parser.add_argument("--workers", type=_positive, default=None, help="LocalCluster workers")
    parser.add_argument("--no-named", action="store_true", help="only the Sobol points")
    parser.add_argument("--out", type=Path, default=paths.DATA / "atlas.json")
    parser.add_argument("--cache", type=Path, default=None)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    tasks = tasks_for(args.configurations, args.seed)
    if args.no_named:
        tasks = [t for t in tasks if t[0].startswith("sobol_")]
    # SIGTERM (kill, a CI timeout) takes the same way out as Ctrl-C: cancel, close, keep
    # the rows. A job started with `&` from a script ignores SIGINT (POSIX): kill it.
    main_thread = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    try:
        rows, engine = run_atlas(tasks, args.trials, args.scheduler, args.workers,
                                 args.cache)
    except SchedulerUnreachableError as err:
        parser.error(f"--scheduler: {err}")
    except KeyboardInterrupt as err:
        done, total = _stored_of(tasks, args.trials, args.cache)
        print(f"atlas interrupted: {done} of {total} configurations are stored in "
              f"{args.cache or paths.ATLAS_ROWS}; run it again to resume", file=sys.stderr)
        raise SystemExit(_EXIT.get(str(err), 128 + signal.SIGINT)) from None
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if before is None else before)
    errors = [r for r in rows if str(r.get("reason") or "").startswith(TASK_ERROR)]
    if errors:  # not results: atlas.json would count them as failed designs
        for r in errors[:5]:
            print(f"atlas: {r['id']}: {r['reason']}", file=sys.stderr)
        print(f"atlas: {len(errors)} tasks failed; they are not stored, so a rerun retries "
              f"them. {args.out} is not written.", file=sys.stderr)
        raise SystemExit(1)
    data = atlas_json(rows, engine, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1, default=_jsonable) + "\n")
    pl = data["paper_like"]
    print(f"wrote {args.out}: {len(rows)} configurations, {data['failed']} failed; "
          f"paper-like: {pl['id']} (qualifies: {pl['qualifies']}, misses {pl['missed']})")


if __name__ == "__main__":
    main()
