"""The pipeline's wall times, kept apart from its committed results.

A result file (``design.json``, ``montecarlo.json``, ...) holds what the computation
found; how long it took differs on every run. :func:`write` stores a result without its
``seconds`` fields (at any depth) and merges those into ``figures/data/timings.json``
(untracked, :data:`TIMINGS`) under the result's path, so that
``nox -s figures`` on an unchanged checkout leaves ``git status`` clean. The committed
timings are the bench's (``nox -s bench``: ``bench.json``, ``sessions.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

from softland.study import paths

#: The key of a wall time in a result file.
KEY = "seconds"
#: The wall times of the last figures run (untracked).
TIMINGS = paths.DATA / "timings.json"


def split(data):
    """``(results, timings)``: ``data`` without its :data:`KEY` fields, and those fields in
    the same nesting (lists by index, as dicts; None where a branch holds none)."""
    if isinstance(data, dict):
        results, timings = {}, {}
        for k, v in data.items():
            if k == KEY:
                timings[k] = v
                continue
            results[k], t = split(v)
            if t is not None:
                timings[k] = t
        return results, timings or None
    if isinstance(data, list):
        parts = [split(v) for v in data]
        timings = {str(i): t for i, (_, t) in enumerate(parts) if t is not None}
        return [r for r, _ in parts], timings or None
    return data, None


def write(path: Path, data: dict, store: Path | None = None) -> None:
    """Write ``data`` to ``path`` without its wall times; merge those into ``store``
    (default :data:`TIMINGS`) under ``path`` relative to the root."""
    store = TIMINGS if store is None else Path(store)
    path = Path(path)
    results, timings = split(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1) + "\n")
    if timings is None:  # a result rewritten without a new computation keeps its times
        return
    try:
        key = str(path.resolve().relative_to(paths.ROOT))
    except ValueError:  # a file outside the repository: its absolute path
        key = str(path.resolve())
    merged = json.loads(store.read_text()) if store.exists() else {}
    merged[key] = timings
    store.parent.mkdir(parents=True, exist_ok=True)
    store.write_text(json.dumps(merged, indent=1, sort_keys=True) + "\n")


def strip(path: Path, store: Path | None = None) -> None:
    """:func:`write` a result file that its writer wrote with its wall times."""
    write(path, json.loads(Path(path).read_text()), store)
