"""The pipeline's wall times apart from its committed results (softland.study.timings)."""

from __future__ import annotations

import json

from hypothesis import given
from hypothesis import strategies as st

from softland.study import paths, timings

#: JSON-like values with some "seconds" keys among others.
KEYS = st.sampled_from(["seconds", "a", "b", "total_s", "rows"])
VALUES = st.recursive(st.none() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=3),
                      lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(KEYS, inner, max_size=4), max_leaves=20)


def _merge(results, times):
    """Put ``times`` (split's second part) back into ``results``."""
    if times is None:
        return results
    if isinstance(results, dict):
        out = {k: _merge(v, times.get(k)) for k, v in results.items()}
        if "seconds" in times:
            out["seconds"] = times["seconds"]
        return out
    return [_merge(v, times.get(str(i))) for i, v in enumerate(results)]


@given(VALUES)
def test_split_removes_every_wall_time_and_loses_nothing(data):
    """No "seconds" key survives at any depth, and results plus timings rebuild the data
    (up to the order of a dict's keys)."""
    results, times = timings.split(data)
    assert '"seconds"' not in json.dumps(results)
    assert _merge(results, times) == data


def test_write_keeps_results_and_moves_the_times_to_the_store(tmp_path):
    """The result file has no wall time; the store has it under the file's path; a
    rewrite without times (a cache hit) keeps the recorded ones."""
    store = tmp_path / "timings.json"
    path = paths.DATA / "a_result_that_is_never_committed.json"
    try:
        timings.write(path, {"alpha": 0.5, "seconds": {"total_s": 3.0},
                             "rows": [{"k": 1, "seconds": 1.5}]}, store)
        assert json.loads(path.read_text()) == {"alpha": 0.5, "rows": [{"k": 1}]}
        key = "figures/data/a_result_that_is_never_committed.json"
        expected = {"seconds": {"total_s": 3.0}, "rows": {"0": {"seconds": 1.5}}}
        assert json.loads(store.read_text()) == {key: expected}
        timings.strip(path, store)  # already without times: the record stands
        assert json.loads(store.read_text()) == {key: expected}
    finally:
        path.unlink(missing_ok=True)


def test_no_committed_result_holds_a_wall_time():
    """What nox -s figures writes and git tracks holds no "seconds" field (they would
    change on every run and dirty the checkout); the bench's and the atlas's files are
    written only by their own sessions."""
    for name in ("design", "montecarlo", "baselines", "worst_case"):
        for path in [paths.DATA / f"{name}.json", *paths.DATA.glob(f"*/{name}.json")]:
            if path.exists():
                assert '"seconds"' not in path.read_text(), path
