"""The one trial path: paired trials over a mapping of controllers, and the atlas row's
schema over every committed row."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from softland.study import baselines, montecarlo
from softland.study.atlas.row import AtlasRow
from softland.study.trials import run_paired

ROOT = Path(__file__).resolve().parents[2]
ROWS = sorted((ROOT / "figures/data/atlas_rows").glob("*.json"))


def _loops(design, case, keys):
    """The Monte Carlo's loops, only ``keys``, in that order."""
    loops = montecarlo.loops(design, case)
    return {k: loops[k] for k in keys}


@pytest.mark.parametrize("time_varying", [False, True])
def test_paired_controllers_see_the_same_states_and_plants(design, case, time_varying):
    """Trial i of every (controller, tuning) starts at the same state and, over the steps
    both ran, applies the same true parameters (bit for bit): the rules differ in their
    rounding only."""
    keys = [("designed", "fast"), ("naive", "fast"), ("naive", "slow")]
    runs = run_paired(_loops(design, case, keys), case, design.C, trials=3,
                      time_varying=time_varying)
    assert list(runs) == keys and all(len(v) == 3 for v in runs.values())
    ref = runs[keys[0]]
    for key in keys[1:]:
        for a, b in zip(ref, runs[key], strict=True):
            assert np.array_equal(a.x[0], b.x[0])
            n = min(len(a.params), len(b.params))
            assert n >= 1 and np.array_equal(a.params[:n], b.params[:n])
    if time_varying:  # redrawn per step: a trial's plants are not all one
        assert any(len(np.unique(t.params, axis=0)) > 1 for t in ref)
    else:
        assert all(len(np.unique(t.params, axis=0)) == 1 for t in ref)
    # Different trials are different draws.
    assert not np.array_equal(ref[0].x[0], ref[1].x[0])


def test_the_seed_is_the_case_studys_unless_given(design, case):
    """seed=None is case.monte_carlo.seed (the committed data's); another seed draws other
    states."""
    loops = _loops(design, case, [("designed", "slow")])
    own = run_paired(loops, case, design.C, trials=2)
    same = run_paired(loops, case, design.C, trials=2, seed=case.monte_carlo.seed)
    other = run_paired(loops, case, design.C, trials=2, seed=case.monte_carlo.seed + 1)
    key = ("designed", "slow")
    assert all(np.array_equal(a.x, b.x) for a, b in zip(own[key], same[key], strict=True))
    assert not np.array_equal(own[key][0].x[0], other[key][0].x[0])


def test_baselines_and_monte_carlo_run_the_same_trials(design, case):
    """The baselines' designed and naive rules are the Monte Carlo's: the same trajectories
    bit for bit (one trial path, so their numbers are comparable by construction)."""
    mc = montecarlo.run(design, case, trials=2)
    bl = baselines.run(design, case, trials=2, names=("designed", "naive"))
    assert list(bl) == list(mc)
    for key in mc:
        for a, b in zip(mc[key], bl[key], strict=True):
            assert np.array_equal(a.x, b.x) and np.array_equal(a.q, b.q)


@pytest.mark.parametrize("path", ROWS, ids=[p.stem for p in ROWS])
def test_every_committed_atlas_row_reads_back_unchanged(path):
    """The schema round-trips each committed row file: the same JSON object, and the same
    bytes as the runner stores them (one line)."""
    text = path.read_text()
    data = json.loads(text)
    row = AtlasRow.from_json(data)
    assert row.to_json() == data
    assert json.dumps(row.to_json()) == text
    assert (row.error_type is None) == (row.design == "ok")
    assert all(r.key[0] in ("designed", "naive") for r in row.runs)


def test_a_row_names_a_bad_field():
    data = json.loads(ROWS[0].read_text())
    with pytest.raises(ValueError, match=r"unknown keys \['decided'\]"):
        AtlasRow.from_json({**data, "decided": {}})
    assert AtlasRow.of({**data, "decided": {}, "measurements": {}}) == AtlasRow.from_json(data)
    with pytest.raises(ValueError, match="design"):
        AtlasRow.from_json({**data, "design": "maybe"})
    failed = dataclasses.replace(AtlasRow.from_json(data), design="ok")
    with pytest.raises(ValueError, match="names its error type"):
        dataclasses.replace(failed, design="failed", error=None)
    with pytest.raises(TypeError, match="AtlasRow or its JSON"):
        AtlasRow.of([data])
