"""The benchmark's accounting of time inside the solvers (not a timing test)."""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
import pytest
import scipy.spatial

from softland import polyhedra
from softland.polyhedra import Polytope
from softland.study.benchmark import inside_solvers
from softland.synthesis import design_weight
from softland.systems import PolytopicSystem


def test_inside_solvers_counts_each_solver_and_restores_it():
    """A 1-state SDP line search, a hull and a Chebyshev LP inside the block: each solver
    is counted (Clarabel and HiGHS from the profile, at least the solves the design
    reports), its time lies within the block's wall time, and on exit the polyhedra module
    has the libraries' own classes again."""
    sys1 = PolytopicSystem(np.full((1, 1, 1), 0.5), np.full((1, 1, 1), 1.0))
    box = Polytope.from_halfspaces([[1.0], [-1.0]], [1.0, 1.0])
    t0 = time.perf_counter()
    with inside_solvers() as acc:
        d = design_weight(sys1, box, box)
        Polytope.from_vertices(np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]))
        polyhedra.chebyshev_center(np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]))
    wall = time.perf_counter() - t0
    assert acc["clarabel_solves"] >= d.solves > 0
    assert acc["qhull_calls"] >= 1 and acc["highs_calls"] >= 1
    assert 0.0 < acc["clarabel_s"] and 0.0 < acc["qhull_s"] and 0.0 < acc["highs_s"]
    assert acc["solvers_s"] == pytest.approx(acc["clarabel_s"] + acc["qhull_s"]
                                             + acc["highs_s"], rel=1e-12)
    assert acc["solvers_s"] <= wall
    assert polyhedra.ConvexHull is scipy.spatial.ConvexHull
    assert polyhedra.HalfspaceIntersection is scipy.spatial.HalfspaceIntersection
    assert cp.Problem.solve.__name__ == "solve"


def test_inside_solvers_restores_the_solvers_after_an_error():
    with pytest.raises(RuntimeError, match="inside"):
        with inside_solvers():
            raise RuntimeError("inside")
    assert polyhedra.ConvexHull is scipy.spatial.ConvexHull
    assert cp.Problem.solve.__qualname__ == "Problem.solve"


def test_the_slowest_atlas_rows_are_designed_rows_of_the_current_version_first():
    from softland.study.atlas import version
    from softland.study.benchmark import slowest_atlas_rows

    def row(i, s, v=None, design="ok"):
        return {"id": f"r{i}", "design": design, "design_s": s, "version": v or version()}

    rows = [row(1, 50.0), row(2, 300.0, "old"), row(3, 120.0), row(4, 900.0, design="failed"),
            row(5, 120.0), row(6, None)]
    assert [r["id"] for r in slowest_atlas_rows(rows, 2)] == ["r3", "r5"]
    assert [r["id"] for r in slowest_atlas_rows(rows, 5)] == ["r3", "r5", "r1"]
    old = [row(1, 5.0, "a"), row(2, 9.0, "b")]
    assert [r["id"] for r in slowest_atlas_rows(old, 5)] == ["r2", "r1"]  # none current


def test_the_reference_timing_interleaves_fresh_runs_and_cleans_up(monkeypatch):
    """time_against: A (this checkout's lib) and B (a worktree of the reference) in turn,
    A B A B; the speed-up is the median of the per-pair ratios B/A; the worktree is gone
    after; a revision that does not exist or no pair is refused by name. The design
    itself is stubbed: this checks the bookkeeping, not a time."""
    import subprocess

    from softland.study import benchmark, paths

    order = []

    def fake(lib):
        here = lib == paths.ROOT / "lib"
        assert here or (lib.parent / "lib" / "softland").is_dir()  # a real checkout
        order.append("A" if here else "B")
        total = 2.0 if here else 6.0 + len(order)  # B slower, and drifting
        return {"algorithm1_s": 1.0, "total_s": total, "wall_s": total, "alpha": 0.5, "k": 3}

    monkeypatch.setattr(benchmark, "_design_once", fake)
    res = benchmark.time_against("HEAD", pairs=3)
    assert order == ["A", "B"] * 3
    assert res["speedup_per_pair"] == [4.0, 5.0, 6.0] and res["speedup"] == 5.0
    assert res["new"]["total_s"] == 2.0 and res["at_reference"]["total_s"] == 10.0
    assert res["alpha_and_k_agree"]
    trees = subprocess.run(["git", "-C", str(paths.ROOT), "worktree", "list"],
                           capture_output=True, text=True, check=True).stdout
    assert "reference" not in trees
    with pytest.raises(ValueError, match="reference 'no-such-rev'"):
        benchmark.time_against("no-such-rev")
    with pytest.raises(ValueError, match="pairs"):
        benchmark.time_against("HEAD", pairs=0)


def test_the_profiled_clarabel_time_is_clarabels_own():
    """Two independent clocks of one solve: the profile's time inside Clarabel's solve and
    the solve time Clarabel reports itself (through cvxpy's solver_stats) agree within half
    of it plus 2 ms (the profile also holds the call's own entry and exit)."""
    X = cp.Variable((6, 6), PSD=True)
    A = np.random.default_rng(0).standard_normal((6, 6))
    problem = cp.Problem(cp.Minimize(cp.trace(A @ A.T @ X)), [cp.trace(X) == 1])
    with inside_solvers() as acc:
        problem.solve(solver=cp.CLARABEL)
    own = problem.solver_stats.solve_time
    assert acc["clarabel_solves"] == 1
    assert abs(acc["clarabel_s"] - own) <= 0.5 * own + 2e-3
