"""The atlas's runner: every task on dask.distributed, its rows stored by configuration.

Each configuration is one pure task (:func:`softland.study.atlas.task.evaluate`) on a
``LocalCluster`` with one single-threaded worker process per core by default, or on any
cluster by its scheduler address. A row is stored in ``figures/data/atlas_rows/`` under
:func:`row_key` (its configuration and trial count) and records the code version that
computed it (``version``, :func:`softland.study.atlas.task.version`). A stored row of
another version is kept and read: the rows' agreement across versions is a test
(:mod:`softland.study.atlas.agreement`), not an assumption, and ``--refresh`` recomputes
the rows of other versions (longest first, resuming), recording in each replaced row
which verdicts changed. A failing configuration is a row, never a crash.

``python -m softland.study atlas`` runs it (``nox -s atlas``); the rows go to
``figures/data/atlas.json`` (:func:`softland.study.atlas.analysis.atlas_json`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from softland.study import paths
from softland.study.atlas import analysis
from softland.study.atlas.row import FAILED, AtlasRow
from softland.study.atlas.space import BASELINE, CONFIGURATIONS, SEED, TRIALS, tasks_for
from softland.study.atlas.task import evaluate, version
from softland.study.atlas.verdicts import verdicts
from softland.study.cli import UsageError

log = logging.getLogger(__name__)


def row_key(values: dict[str, object], trials: int) -> str:
    """The name of a task's stored row: a hash of its configuration and trial count (the
    code version is recorded in the row, so that a new version finds the old row)."""
    payload = json.dumps({"values": values, "trials": trials}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def read_row(path: Path) -> dict | None:
    """A stored row's JSON (:meth:`AtlasRow.to_json`; None if there is none)."""
    return json.loads(path.read_text()) if path.exists() else None


def is_current(row: dict | None, current: str) -> bool:
    """Whether a stored row was computed by the code version ``current``."""
    return row is not None and row.get("version") == current


def replaced(old: dict, new: dict) -> dict[str, object]:
    """What a recomputation changed in a row: the version it replaced and, per claim the
    row decides, the verdicts that differ (old, new)."""
    before, after = verdicts(old), verdicts(new)
    changed = {c: [before.get(c), after.get(c)] for c in sorted(set(before) | set(after))
               if before.get(c) != after.get(c)}
    return {"version": old.get("version"), "verdicts_changed": changed}


def evaluate_cached(row_id: str, values: dict, trials: int, current: str,
                    cache_dir: str) -> dict[str, object]:
    """:func:`evaluate` behind the per-configuration store (written by the worker, so an
    interrupted driver loses nothing the workers finished; the driver writes it too, for a
    cluster whose workers do not share its file system). A worker whose code version is
    not the driver's refuses the task (a task error, not stored). A stored row of another
    version is replaced, and the new row says what changed (:func:`replaced`)."""
    if version() != current:  # a worker on other code would store a wrong row
        raise RuntimeError(f"this worker runs code version {version()}, the driver "
                           f"{current}: install the same softland on every worker")
    path = Path(cache_dir) / f"{row_key(values, trials)}.json"
    old = read_row(path)
    if is_current(old, current):
        return old
    row = evaluate(row_id, values, trials)
    if old is not None:
        row = dataclasses.replace(row, replaced=replaced(old, row))
    stored_row = row.to_json()
    _store(path, stored_row)
    return stored_row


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


def progress_line(done: int, total: int, t0: float, cached: int, cost_done: float = 0.0,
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


def _stored_and_pending(tasks: list[tuple[str, dict]], keys: list[str], cache_dir: Path,
                        current: str, refresh: bool, refresh_within: float | None
                        ) -> tuple[dict[int, dict], list[int]]:
    """The stored rows to read (by task index) and the tasks to compute: a row is read
    unless it is missing, or ``refresh`` asks for a row of another version than
    ``current`` (and, with ``refresh_within``, one whose stored run took at most so long)."""
    rows: dict[int, dict] = {}
    pending = []
    for i, ((row_id, _), key) in enumerate(zip(tasks, keys)):
        old = read_row(cache_dir / f"{key}.json")
        took = None if old is None else old.get("seconds")
        stale = refresh and old is not None and not is_current(old, current) and (
            refresh_within is None or (took is not None and float(took) <= refresh_within))
        if old is not None and not stale:
            # The key is the configuration, not its name: the row carries the task's id.
            rows[i] = {**old, "id": row_id}
        else:
            pending.append(i)
    return rows, pending


def _connect(scheduler: str):
    """A dask Client of the running scheduler at ``scheduler``; an address where none
    answers is a :class:`SchedulerUnreachableError` naming it."""
    from dask.distributed import Client

    try:
        return Client(scheduler)
    except OSError as err:  # unreachable or not a scheduler: name the argument
        raise SchedulerUnreachableError(
            f"scheduler {scheduler!r}: no dask scheduler answers there ({err})") from err


def run_atlas(tasks: list[tuple[str, dict]], trials: int, scheduler: str | None = None,
              workers: int | None = None, cache_dir: Path | None = None,
              out=sys.stderr, refresh: bool = False,
              refresh_within: float | None = None) -> tuple[list[dict], dict]:
    """Evaluate every (id, values) task on dask.distributed; return (rows, engine).

    Stored rows are read without submitting them: those of this code version, and, unless
    ``refresh``, those of another version (their agreement within tolerance is tested,
    :mod:`softland.study.atlas.agreement`); with ``refresh`` a row of another version is
    recomputed and replaced; ``refresh_within`` (seconds) limits that to the rows whose
    stored run took at most so long (a partial refresh: the rest, and rows that recorded
    no time, stay rows of their version and are read with it). With ``scheduler`` the
    tasks go to that cluster; otherwise a ``LocalCluster`` of ``workers`` single-threaded processes
    (default: one per core) on 127.0.0.1, without the dashboard (the scheduler's small
    HTTP server of health routes stays, also on 127.0.0.1), closed on return or on an
    exception (a ``KeyboardInterrupt`` included): the rows done stay cached, so a rerun
    resumes.
    """
    from dask.distributed import Client, LocalCluster, as_completed

    current = version()
    cache_dir = Path(cache_dir or paths.ATLAS_ROWS)
    keys = [row_key(values, trials) for _, values in tasks]
    rows, pending = _stored_and_pending(tasks, keys, cache_dir, current, refresh,
                                        refresh_within)
    total, cached, t0 = len(tasks), len(rows), time.perf_counter()
    cost = {i: expected_cost(tasks[i][1]) for i in pending}
    cost_done, cost_left = 0.0, float(sum(cost.values()))
    print(progress_line(cached, total, t0, cached), file=out, flush=True)
    workers = workers or os.cpu_count() or 1
    engine = {"name": "dask.distributed", "version": __import__("distributed").__version__,
              "scheduler": scheduler or f"LocalCluster({workers} worker processes x 1 thread)",
              "code_version": current, "trials": trials, "refresh": refresh,
              "refresh_within_s": refresh_within}
    if pending:
        # Single-threaded BLAS in the workers: two busy workers on two cores.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        client = cluster = None
        futures: dict = {}
        try:
            if scheduler:
                client = _connect(scheduler)
            else:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, host="127.0.0.1",
                                       dashboard_address=None, memory_limit=None)
                client = Client(cluster)
            futures = {client.submit(evaluate_cached, tasks[i][0], tasks[i][1], trials,
                                     current, str(cache_dir), pure=True,
                                     key=f"atlas-{keys[i]}", priority=cost[i]): i
                       # Submitted in that order too: a task that finds a worker idle
                       # starts before any priority among queued tasks applies.
                       for i in sorted(pending, key=lambda i: -cost[i])}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    rows[i] = {**fut.result(), "id": tasks[i][0]}
                except Exception as err:  # a lost worker is a failed row, not cached
                    rows[i] = AtlasRow(
                        id=tasks[i][0], values=tasks[i][1], version=None,
                        softland_version=None, design=FAILED, error=type(err).__name__,
                        reason=f"{TASK_ERROR} {type(err).__name__}: {err}").to_json()
                else:
                    path = cache_dir / f"{keys[i]}.json"
                    if not is_current(read_row(path), current):  # a worker elsewhere
                        try:
                            _store(path, rows[i])
                        except OSError as err:  # the row stands; only its copy is lost
                            log.warning("atlas: could not store %s: %s", path, err)
                cost_done, cost_left = cost_done + cost[i], cost_left - cost[i]
                print(progress_line(len(rows), total, t0, cached, cost_done, cost_left),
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
    engine["computed"] = total - cached  # rows computed by this run (0: all were stored)
    return [rows[i] for i in range(len(tasks))], engine



def stored(cache_dir: Path | None = None, configurations: int = CONFIGURATIONS,
           trials: int = TRIALS, seed: int = SEED) -> tuple[int, int]:
    """(rows stored, rows of the full run): the run's progress (a row of any version)."""
    return stored_of(tasks_for(configurations, seed), trials, cache_dir)


def stored_of(tasks: list[tuple[str, dict]], trials: int, cache_dir: Path | None = None,
              current: str | None = None) -> tuple[int, int]:
    """(rows stored, of any version or of ``current``, tasks)."""
    cache_dir = Path(cache_dir or paths.ATLAS_ROWS)
    rows = [read_row(cache_dir / f"{row_key(v, trials)}.json") for _, v in tasks]
    return sum(r is not None and (current is None or is_current(r, current))
               for r in rows), len(tasks)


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


def last_computing_run(path: Path) -> dict | None:
    """The engine of the last run that computed rows, from the atlas.json at ``path``."""
    try:
        old = json.loads(Path(path).read_text())["engine"]
    except (OSError, ValueError, KeyError):
        return None
    if old.get("computed", 1):  # an engine before 'computed' was recorded computed rows
        return {k: v for k, v in old.items() if k != "last_computing_run"}
    return old.get("last_computing_run")


def _seconds(text: str) -> float:
    """An argparse type: a finite number of seconds > 0."""
    value = float(text)
    if not np.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study atlas``."""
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
    parser.add_argument("--refresh", action="store_true",
                        help="recompute the stored rows of other code versions (longest "
                             "first; an interrupted refresh resumes)")
    parser.add_argument("--refresh-within", type=_seconds, default=None, metavar="SECONDS",
                        help="with --refresh: only the rows whose stored run took at most "
                             "SECONDS (the others stay rows of their version)")


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study atlas``: what the module docstring describes."""
    if args.refresh_within is not None and not args.refresh:
        raise UsageError("--refresh-within: only with --refresh")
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
                                 args.cache, refresh=args.refresh,
                                 refresh_within=args.refresh_within)
    except SchedulerUnreachableError as err:
        raise UsageError(f"--scheduler: {err}") from err
    except KeyboardInterrupt as err:
        done, total = stored_of(tasks, args.trials, args.cache,
                                 version() if args.refresh else None)
        at = f" at code version {version()}" if args.refresh else ""
        print(f"atlas interrupted: {done} of {total} configurations are stored{at} in "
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
    if not engine["computed"]:
        # A rewrite from stored rows keeps the last run that computed rows (its wall time).
        engine["last_computing_run"] = last_computing_run(args.out)
    data = analysis.atlas_json(rows, engine, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1, default=_jsonable) + "\n")
    pl = data["paper_like"]
    print(f"wrote {args.out}: {len(rows)} configurations, {data['failed']} failed; "
          f"paper-like: {pl['id']} (qualifies: {pl['qualifies']}, misses {pl['missed']})")
