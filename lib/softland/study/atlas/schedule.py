"""The atlas's wall time on N dask workers, on paper (``atlas.json``'s ``scale_out``)."""

from __future__ import annotations

import numpy as np


def makespan(seconds: list[float], workers: int) -> float:
    """Wall time of tasks of the given durations on ``workers`` equal workers, longest first
    (the runner's order: each task goes to the worker that frees up first).

    >>> makespan([4, 3, 3, 2], 2), makespan([4, 3, 3, 2], 1), makespan([10, 1, 1], 4)
    (6.0, 12.0, 10.0)
    """
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    seconds = np.asarray(seconds, dtype=float)
    if not np.all(np.isfinite(seconds)) or np.any(seconds < 0):
        raise ValueError("seconds must be finite durations >= 0 (a NaN would make every "
                         "wall time NaN)")
    free = [0.0] * workers
    for s in sorted(seconds, reverse=True):
        i = free.index(min(free))
        free[i] += float(s)
    return max(free)


def scale_out(rows: list[dict], workers=(1, 2, 4, 8, 16, 32, 64)) -> list[dict[str, float]]:
    """The atlas's wall time on N workers, on paper, from the rows' recorded task times
    (longest first, as the runner submits them; no scheduling or transfer overhead): the
    floor is the longest row."""
    seconds = [float(r.get("seconds") or 0.0) for r in rows]
    return [{"workers": n, "hours": makespan(seconds, n) / 3600.0} for n in workers]
