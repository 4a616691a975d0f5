"""Algorithm 1 at case-study values (the core's tests of it are tests/core/test_relaxed_input.py,
on the same plant as data): a foundation that fails, and that plant is the case study's."""

from __future__ import annotations

import numpy as np
import pytest

from softland.relaxed_input import algorithm1
from softland.study.case_study import CaseStudy
from softland.study.vehicle import polytopic_cover
from softland.synthesis import InfeasibleDesignError


def test_infeasible_at_U0_raises():
    """With k_e in [18, 22] kN, W_0 is not inside E(W_0*) (foundation issue): Alg. 1 raises."""
    case = CaseStudy(k_e_min=18.0, k_e_max=22.0)
    with pytest.raises(InfeasibleDesignError, match="U_0"):
        algorithm1(case.Q, polytopic_cover(case), case.X)


def test_the_core_tests_plant_is_the_case_studys(case, cover, offline):
    """tests/core's fixture reads the plant from design.json: the same vertex systems,
    X and Q as the study builds (to 1e-12), and its Algorithm 1 the study's."""
    import json

    from softland.study import paths

    d = json.loads(paths.DESIGN.read_text())
    assert np.allclose([s["A"] for s in d["vertex_systems"]], cover.A, rtol=0, atol=1e-12)
    assert np.allclose([s["B"] for s in d["vertex_systems"]], cover.B, rtol=0, atol=1e-12)
    assert np.allclose(d["X"]["A"], case.X.A, atol=1e-12) and np.allclose(d["X"]["b"], case.X.b)
    assert np.array_equal(np.array(d["Q"], dtype=float), case.Q)
    assert offline.algorithm1.chosen.k == d["algorithm1_chosen_k"]
