"""An input-hash cache for the expensive calls of the notebooks (and anyone else).

``cached(algorithm1, case.Q, cover, case.X, tol)`` returns what
``algorithm1(case.Q, cover, case.X, tol)`` returns; the first call computes and stores
the value, later calls with equal inputs load it. The key is the sha256 of

- the function's module and qualified name,
- its arguments bound to its signature, defaults included (so ``f(x)`` and
  ``f(x, tol=DEFAULT)`` share an entry, and a changed default misses), each serialized
  exactly: numpy arrays by dtype, shape and bytes; floats by their hex form; dataclasses
  (Polytope, Tolerances, CaseStudy, Design, ...) by their class and fields; functions by
  module and qualified name; lists, tuples and dicts item by item,
- the version of the code it runs, :func:`softland.study.provenance.function_version`:
  the function's module and every softland module it imports, without their prose, so an
  edit that changes what runs misses and a reworded docstring still loads.

An argument of any other type raises TypeError rather than being keyed by a guess (the
serialization is :func:`softland.study.provenance.digest`, shared by every store).
Storage is :class:`joblib.Memory` under ``paths.CACHE`` (``.cache/softland/``,
git-ignored), keyed by the hash above instead of joblib's own argument hashing (which
pickles objects, and pickles are not a stable serialization). Delete the directory to
start afresh.
"""

from __future__ import annotations

import functools
import inspect
import logging
import time
from pathlib import Path

from joblib import Memory

from softland.study import paths, provenance

log = logging.getLogger(__name__)


def key(fn, *args, **kwargs) -> str:
    """The cache key of ``fn(*args, **kwargs)`` (a sha256 hex digest)."""
    bound = inspect.signature(fn).bind(*args, **kwargs)
    bound.apply_defaults()
    return provenance.digest({"function": f"{fn.__module__}.{fn.__qualname__}",
                              "arguments": dict(bound.arguments),
                              "code": provenance.function_version(fn)})


@functools.cache
def _memory(location: str) -> Memory:
    return Memory(location, verbose=0)


def _evaluate(key: str, fn, args: tuple, kwargs: dict):
    """What joblib stores: the value of fn(*args, **kwargs), looked up by ``key`` alone."""
    return fn(*args, **kwargs)


def _store(location: Path | None):
    return _memory(str(paths.CACHE if location is None else location)).cache(
        _evaluate, ignore=["fn", "args", "kwargs"])


def is_cached(fn, *args, location: Path | None = None, **kwargs) -> bool:
    """True if ``cached(fn, *args, **kwargs)`` would load instead of compute."""
    return _store(location).check_call_in_cache(key(fn, *args, **kwargs), fn, args, kwargs)


def memoized(fn):
    """``fn`` through :func:`cached`: the same function and signature, computed once per
    distinct input and then loaded. For notebooks: the setup wraps the expensive steps
    once, and the cells that teach the method call them by their own names.

    Examples
    --------
    >>> import math
    >>> memoized(math.hypot).__name__
    'hypot'
    """
    @functools.wraps(fn)
    def call(*args, **kwargs):
        return cached(fn, *args, **kwargs)

    return call


def cached(fn, *args, location: Path | None = None, **kwargs):
    """``fn(*args, **kwargs)``, computed once per distinct input and then loaded.

    Parameters
    ----------
    fn : callable
        A module-level function (its module and qualified name enter the key).
    *args, **kwargs
        Its arguments; see the module docstring for what is accepted and how it is keyed.
    location : Path, optional
        Cache directory (default ``paths.CACHE``); the tests use a temporary one.

    Returns
    -------
    object
        The value of ``fn(*args, **kwargs)`` (loaded from the cache on a hit).
    """
    k = key(fn, *args, **kwargs)
    store = _store(location)
    hit = store.check_call_in_cache(k, fn, args, kwargs)
    t0 = time.perf_counter()
    value = store(k, fn, args, kwargs)
    log.info("%s %s.%s in %.2f s (key %s)", "loaded" if hit else "computed",
             fn.__module__, fn.__qualname__, time.perf_counter() - t0, k[:12])
    return value
