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
- ``softland.__version__`` and a digest of the source files the function can depend on
  (the core ``softland/*.py``, plus ``softland/study/*.py`` for a function of the case
  study; the core never imports the study): an edit of the library that is not (yet) a
  version bump must not return a result of the old code.

An argument of any other type raises TypeError rather than being keyed by a guess.
Storage is :class:`joblib.Memory` under ``paths.CACHE`` (``.cache/softland/``,
git-ignored), keyed by the hash above instead of joblib's own argument hashing (which
pickles objects, and pickles are not a stable serialization). Delete the directory to
start afresh.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import logging
import time
from pathlib import Path

import numpy as np
from joblib import Memory

import softland
from softland.study import paths

log = logging.getLogger(__name__)

#: The package whose source digest enters every key.
_PACKAGE = Path(softland.__file__).resolve().parent


def _feed(h, obj) -> None:
    """Write a stable, type-tagged serialization of ``obj`` into the hash ``h``."""
    if obj is None or isinstance(obj, (bool, str)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, (int, np.integer)):
        h.update(f"int:{int(obj)};".encode())
    elif isinstance(obj, (float, np.floating)):
        h.update(f"float:{float(obj).hex()};".encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        if a.dtype == object:
            raise TypeError("object arrays have no stable serialization")
        h.update(f"ndarray:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        h.update(f"dataclass:{cls.__module__}.{cls.__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(obj, f.name))
        h.update(b");")
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}[{len(obj)}](".encode())
        for item in obj:
            _feed(h, item)
        h.update(b");")
    elif isinstance(obj, dict):
        items = sorted(((_digest(k), k, v) for k, v in obj.items()), key=lambda t: t[0])
        h.update(f"dict[{len(obj)}](".encode())
        for _, k, v in items:
            _feed(h, k)
            _feed(h, v)
        h.update(b");")
    elif inspect.isfunction(obj) or inspect.isclass(obj) or inspect.isbuiltin(obj):
        h.update(f"callable:{obj.__module__}.{obj.__qualname__};".encode())
    else:
        raise TypeError(f"cannot key an argument of type {type(obj).__qualname__}: "
                        "pass arrays, numbers, strings, dataclasses or containers of them")


def _digest(obj) -> str:
    h = hashlib.sha256()
    _feed(h, obj)
    return h.hexdigest()


@functools.cache
def source_digest(study: bool = True) -> str:
    """sha256 of the core's ``.py`` files (path and text), and the study's if ``study``."""
    h = hashlib.sha256()
    files = sorted(_PACKAGE.glob("*.py"))
    if study:
        files += sorted((_PACKAGE / "study").glob("*.py"))
    for path in files:
        h.update(str(path.relative_to(_PACKAGE)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def key(fn, *args, **kwargs) -> str:
    """The cache key of ``fn(*args, **kwargs)`` (a sha256 hex digest)."""
    bound = inspect.signature(fn).bind(*args, **kwargs)
    bound.apply_defaults()
    return _digest({"function": f"{fn.__module__}.{fn.__qualname__}",
                    "arguments": dict(bound.arguments),
                    "version": softland.__version__,
                    "source": source_digest(fn.__module__.startswith("softland.study"))})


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
