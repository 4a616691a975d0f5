"""The input-hash cache: hits load without calling, any changed input misses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import softland
from softland.polyhedra import Polytope
from softland.study import cache, provenance
from softland.tolerances import DEFAULT

CALLS: list[tuple] = []


def expensive(x: np.ndarray, P: Polytope, tol=DEFAULT, scale: float = 2.0):
    """A stand-in for an expensive call that records every time it really runs."""
    CALLS.append((x, P, tol, scale))
    return {"value": scale * x.sum() + P.b.sum(), "tol": tol.geometry}


@pytest.fixture
def store(tmp_path):
    CALLS.clear()
    return tmp_path / "cache"


def _args():
    return np.arange(6.0).reshape(2, 3), Polytope.from_vertices([[0, 0], [1, 0], [0, 1]])


def test_hit_returns_equal_value_without_calling(store):
    x, P = _args()
    first = cache.cached(expensive, x, P, location=store)
    assert len(CALLS) == 1 and cache.is_cached(expensive, x, P, location=store)
    again = cache.cached(expensive, x.copy(), Polytope(P.A.copy(), P.b.copy(), P.vertices.copy()),
                         location=store)
    assert len(CALLS) == 1 and again == first
    # Defaults are part of the key: naming the default is the same call.
    assert cache.cached(expensive, x, P, tol=DEFAULT, scale=2.0, location=store) == first
    assert len(CALLS) == 1


def test_any_changed_argument_misses(store):
    x, P = _args()
    cache.cached(expensive, x, P, location=store)
    x2 = x.copy()
    x2[1, 2] = np.nextafter(x2[1, 2], np.inf)  # one entry, one ulp
    cache.cached(expensive, x2, P, location=store)
    cache.cached(expensive, x.astype(np.float32), P, location=store)  # same values, dtype
    cache.cached(expensive, x.reshape(3, 2), P, location=store)  # same bytes, shape
    tol = dataclasses.replace(DEFAULT, geometry=DEFAULT.geometry * 2)  # one tolerance
    cache.cached(expensive, x, P, tol, location=store)
    V = P.vertices.copy()
    V[0, 0] = 1e-12
    cache.cached(expensive, x, Polytope(P.A, P.b, V), location=store)  # vertices only
    cache.cached(expensive, x, P, scale=2.0000000001, location=store)
    assert len(CALLS) == 7


def test_a_release_bump_alone_keeps_the_entry(store, monkeypatch):
    """The key is the code that runs, not the release number (provenance's one policy)."""
    x, P = _args()
    cache.cached(expensive, x, P, location=store)
    monkeypatch.setattr(softland, "__version__", softland.__version__ + ".post1")
    assert cache.is_cached(expensive, x, P, location=store)


def test_source_change_misses(store, monkeypatch):
    x, P = _args()
    k = cache.key(expensive, x, P)
    monkeypatch.setattr(provenance, "function_version", lambda fn: "edited")
    assert cache.key(expensive, x, P) != k


def test_a_library_function_is_keyed_by_its_modules_code():
    """A softland function's key carries the code version of its module and imports."""
    from softland.relaxed_input import algorithm1

    assert provenance.function_version(algorithm1) == provenance.code_version(
        ["softland.relaxed_input"])
    assert provenance.function_version(expensive) != provenance.function_version(algorithm1)


def test_function_identity_is_in_the_key():
    x, P = _args()

    assert cache.key(expensive, x, P) != cache.key(_other, x, P)


def _other(x, P, tol=DEFAULT, scale=2.0):
    return None


def test_unkeyable_argument_is_refused(store):
    with pytest.raises(TypeError, match="cannot key"):
        cache.key(expensive, object(), _args()[1])
