"""Tests of the case-study model: exact ZOH, the decomposition behind the cover (6),
the cover itself, PolytopicSystem, and the CaseStudy checks and state set (4)-(5)."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.optimize import linprog
from scipy.signal import cont2discrete

from softland.study import vehicle as model
from softland.study.case_study import CaseStudy
from softland.tolerances import DEFAULT

# Threshold of the brief for "in the hull": HiGHS returns t = 0 for interior points.
HULL_TOL = 1e-10
# Our own LPs run with HiGHS feasibility tolerances of 1e-10 (default 1e-7), so their
# answers are good to ~1e-10 on these unit-scale matrices.
_LP_OPTS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
N_SAMPLES = 2000  # uniformly sampled physical parameters (brief: >= 2000)


def _vertex_matrix(sys: model.PolytopicSystem) -> np.ndarray:
    N = len(sys)
    return np.hstack([sys.A.reshape(N, -1), sys.B.reshape(N, -1)]).T  # (n(n+m), N)


def _tight_weights(sys: model.PolytopicSystem, A, B) -> np.ndarray:
    """Convex weights xi minimizing max|sum xi_i [A_i B_i] - [A B]| (tight HiGHS)."""
    V = _vertex_matrix(sys)
    g = np.r_[np.ravel(A), np.ravel(B)]
    N, one = V.shape[1], np.ones((V.shape[0], 1))
    res = linprog(np.r_[np.zeros(N), 1.0], A_ub=np.block([[V, -one], [-V, -one]]),
                  b_ub=np.r_[g, -g], A_eq=np.r_[np.ones(N), 0.0][None], b_eq=[1.0],
                  bounds=[(0, None)] * (N + 1), method="highs", options=_LP_OPTS)
    assert res.status == 0
    xi = np.clip(res.x[:N], 0.0, None)
    return xi / xi.sum()  # exactly in the simplex (up to one rounding)


def _reconstruction_error(sys, xi, A, B) -> float:
    return float(max(np.max(np.abs(np.tensordot(xi, sys.A, 1) - A)),
                     np.max(np.abs(np.tensordot(xi, sys.B, 1) - B))))


def _separation_gap(sys: model.PolytopicSystem, A, B) -> float:
    """Certified lower bound on the max-norm distance from [A B] to the vertex hull.

    Finds y with ||y||_1 <= 1 maximizing y'g - max_i y'v_i (an LP) and evaluates that
    gap in plain numpy: for any xi in the simplex, ||g - V xi||_inf >= y'(g - V xi) >=
    gap, so gap > 0 proves (A, B) is outside the hull, whatever the LP's accuracy.
    """
    V = _vertex_matrix(sys)
    g = np.r_[np.ravel(A), np.ravel(B)]
    K, N = V.shape
    c = np.r_[-g, g, 1.0]  # variables y+ (K), y- (K), s; maximize y'g - s
    A_ub = np.vstack([np.c_[V.T, -V.T, -np.ones(N)], np.r_[np.ones(2 * K), 0.0][None]])
    res = linprog(c, A_ub=A_ub, b_ub=np.r_[np.zeros(N), 1.0],
                  bounds=[(0, None)] * (2 * K) + [(None, None)], method="highs",
                  options=_LP_OPTS)
    assert res.status == 0
    y = res.x[:K] - res.x[K:2 * K]
    y = y / max(np.abs(y).sum(), 1e-300)
    return float(y @ g - np.max(y @ V))


@functools.cache
def _samples() -> np.ndarray:
    return model.sample_parameters(CaseStudy(), np.random.default_rng(20240601), N_SAMPLES)


@functools.cache
def _sample_models() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    case = CaseStudy()
    return tuple(model.discrete_model(case, *p) for p in _samples())


# --------------------------------------------------------------------------- ZOH





def test_discrete_model_matches_cont2discrete(case):
    for p in itertools.product(*case.intervals.values()):
        Ac, Bc = model.physical_matrices(*p, case.tau_a)
        Ad, Bd, *_ = cont2discrete((Ac, Bc, np.eye(3), np.zeros((3, 2))), case.dt,
                                   method="zoh")
        A, B = model.discrete_model(case, *p)
        np.testing.assert_allclose(A, Ad, rtol=0, atol=1e-12)  # unit-scale entries
        np.testing.assert_allclose(B, Bd, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ zoh_decomposition

def test_ratio_box_contains_every_realization(case):
    # Hand-derived: b/m ranges over [b_min/m_max, b_max/m_min], likewise k_a/m, k_e/m;
    # every sample's ratios lie in the box (exact float comparisons, up to 1 ulp).
    box = model.ratio_box(case)
    P = _samples()
    m, b, k_a, k_e = P.T
    for key, r in (("a", b / m), ("c_a", k_a / m), ("c_e", k_e / m)):
        lo, hi = box[key]
        assert np.all(r >= lo * (1 - 1e-15)) and np.all(r <= hi * (1 + 1e-15))
    assert box["a"] == (case.b_min / case.m_max, case.b_max / case.m_min)
    assert box["c_e"] == (case.k_e_min / case.m_max, case.k_e_max / case.m_min)


@given(a=st.floats(0.001, 0.5), c_a=st.floats(-2.0, 2.0), c_e=st.floats(-2.0, 2.0))
def test_zoh_decomposition_is_exact(case, a, c_a, c_e):
    # ZOH(a, c_a, c_e) = M0(a) + c_a M_a(a) + c_e M_e(a), for any (c_a, c_e) (the
    # identity is structural, not restricted to the ratio box), a well beyond the box.
    F, _ = model.zoh_decomposition(a, case)
    A, B = model.zoh(*model.continuous_matrices(a, c_a, c_e, case.tau_a), case.dt)
    M = F[0] + c_a * F[1] + c_e * F[2]
    # Entries are O(1) and each expm is accurate to ~1e-15; the combination adds three
    # terms scaled by |c| <= 2: 1e-12 absolute is safe.
    np.testing.assert_allclose(M[:, :3], A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(M[:, 3:], B, rtol=0, atol=1e-12)


def _F_from_zoh(a: float, case) -> np.ndarray:
    """[M0, M_a, M_e](a) from three plain ZOH evaluations (not zoh_decomposition)."""
    def block(c_a, c_e):
        return np.hstack(model.zoh(*model.continuous_matrices(a, c_a, c_e, case.tau_a),
                                   case.dt))
    M0 = block(0.0, 0.0)
    return np.stack([M0, block(1.0, 0.0) - M0, block(0.0, 1.0) - M0])


@given(a=st.floats(0.005, 0.2))
def test_zoh_decomposition_second_derivative_matches_finite_difference(case, a):
    F, F2 = model.zoh_decomposition(a, case)
    np.testing.assert_allclose(F, _F_from_zoh(a, case), rtol=0, atol=1e-12)
    h = 1e-4
    fd = (_F_from_zoh(a + h, case) - 2 * _F_from_zoh(a, case) + _F_from_zoh(a - h, case)) / h**2
    # Central difference: truncation h^2/12 |F''''| ~ 1e-10, rounding ~4 eps |F| / h^2
    # ~ 5e-8 absolute, against max|F''| ~ 0.25 (dt^2 e^{-a dt}): <= 2e-7 relative, so
    # 1e-6 relative to max|F''| is the stated tolerance.
    scale = np.max(np.abs(F2))
    assert scale > 0.1  # F'' is not trivially zero (the test would be vacuous)
    assert np.max(np.abs(fd - F2)) <= 1e-6 * scale


# --------------------------------------------------------------------------- the cover

def test_cover_contains_sampled_realizations(cover):
    # >= 2000 uniform samples of (m, b, k_a, k_e): the exact ZOH lies in the hull.
    residuals = np.array([cover.hull_residual(A, B)[0] for A, B in _sample_models()])
    # To the library's containment tolerance (contains_model's tol.hull_lp): the LP's
    # residual is only as small as HiGHS's feasibility tolerance (tol.hull_lp_solver =
    # HULL_TOL), and this machine returned 2.1e-10 at one sample (the code of 7ad7200 too).
    assert residuals.max() <= DEFAULT.hull_lp
    # Independent check on every 20th sample: weights from a separate tight LP
    # reproduce the model to 1e-9 (10x that LP's own 1e-10 tolerance).
    for A, B in _sample_models()[::20]:
        xi = _tight_weights(cover, A, B)
        assert _reconstruction_error(cover, xi, A, B) <= 1e-9


def test_corner_models_miss_most_realizations(case):
    # Control: the ZOH models of the 16 parameter-box vertices do NOT cover the
    # realizations (the ZOH is nonlinear in b/m); this is why the cover exists, and it
    # shows the containment test above can fail.
    corners = model.corner_models(case)
    residuals = np.array([corners.hull_residual(A, B)[0] for A, B in _sample_models()[:1000]])
    assert np.mean(residuals > HULL_TOL) > 0.5
    # Independent proof on 200 samples: a separating functional with a certified gap
    # (> 1e-9, far above the ~1e-15 rounding of evaluating it) for a majority of them.
    gaps = np.array([_separation_gap(corners, A, B) for A, B in _sample_models()[:200]])
    assert np.mean(gaps > 1e-9) > 0.5


def test_cover_separation_gap_is_zero_on_samples(cover):
    # The same certificate cannot separate any sampled model from the cover (gap <= 0
    # up to the LP's 1e-10 accuracy).
    gaps = np.array([_separation_gap(cover, A, B) for A, B in _sample_models()[:200]])
    assert gaps.max() <= 1e-10


param_box = CaseStudy().intervals


@st.composite
def physical_parameters(draw):
    """(m, b, k_a, k_e) in the box; each coordinate sometimes exactly at an end."""
    out = []
    for lo, hi in param_box.values():
        out.append(draw(st.one_of(st.sampled_from([lo, hi]), st.floats(lo, hi))))
    return out


@given(p=physical_parameters())
def test_cover_contains_drawn_realizations(cover, case, p):
    A, B = model.discrete_model(case, *p)
    res, xi = cover.hull_residual(A, B)
    assert res <= HULL_TOL
    # The weights are in the simplex: hull_residual clips and renormalizes them, so they
    # are >= 0 exactly and sum to 1 up to rounding of a 44-term sum (1e-12). (Before
    # that fix the raw HiGHS weights summed to 1 + 8.7e-9 under the dev profile.)
    assert xi.min() >= 0.0 and abs(xi.sum() - 1.0) <= 1e-12


def test_cover_contains_box_corners_and_nominal(cover, case):
    for p in [*itertools.product(*case.intervals.values()), tuple(case.nominal.values())]:
        A, B = model.discrete_model(case, *p)
        assert cover.hull_residual(A, B)[0] <= HULL_TOL
        assert cover.contains_model(A, B)
        xi = _tight_weights(cover, A, B)
        assert _reconstruction_error(cover, xi, A, B) <= 1e-9


def test_cover_size_and_structure(cover):
    # (2 + 1 + D') x 4 vertex systems, each with the cascade's structural zeros:
    # y is not driven directly by anything but y and y' in continuous time, and the
    # filter row never depends on (y, y', q_e): A[2, :2] = 0, B[2, 0] = 0 (exact).
    assert len(cover) % 4 == 0 and len(cover) >= 12
    assert cover.n == 3 and cover.m == 2
    assert np.all(cover.A[:, 2, :2] == 0.0) and np.all(cover.B[:, 2, 0] == 0.0)


# --------------------------------------------------------------------------- realizations

weights44 = hnp.arrays(np.float64, 44, elements=st.floats(0.0, 1.0), fill=st.nothing())


def _simplex(w: np.ndarray) -> np.ndarray:
    w = w.copy()
    w[0] += 1e-3  # never all zero
    return w / w.sum()


@given(w=weights44)
def test_time_varying_realization_is_in_hull(cover, w):
    assert len(cover) == 44  # the strategy draws one weight per vertex
    xi = _simplex(w)
    A, B = cover.realization(xi)
    # realization is the convex combination, computed independently here (1e-14 on
    # entries <= 1).
    np.testing.assert_allclose(A, np.einsum("i,ijk->jk", xi, cover.A), rtol=0, atol=1e-14)
    np.testing.assert_allclose(B, np.einsum("i,ijk->jk", xi, cover.B), rtol=0, atol=1e-14)
    # In the hull: a tight LP finds weights reproducing it to 1e-9 ...
    assert _reconstruction_error(cover, _tight_weights(cover, A, B), A, B) <= 1e-9
    # ... and hull_residual, which recomputes the residual of its own weights, agrees.
    assert cover.hull_residual(A, B)[0] <= 1e-9


_BAD_W = np.zeros(44)
_BAD_W[1] = 0.5
_BAD_W[[3, 5, 35, 40, 42]] = 1.0


@example(w=_BAD_W)
@given(w=weights44)
def test_contains_model_accepts_every_realization(cover, w):
    assert cover.contains_model(*cover.realization(_simplex(w)))


def test_realization_rejects_non_simplex_weights(cover):
    N = len(cover)
    for xi in (np.full(N, 1.0), np.r_[-0.5, 1.5, np.zeros(N - 2)], np.full(N - 1, 1 / (N - 1)),
               np.full((2, N), 0.5 / N)):
        with pytest.raises(ValueError, match="simplex"):
            cover.realization(xi)


def test_hull_residual_bounds_the_error_of_its_weights(cover):
    for A, B in _sample_models()[:200]:
        t, xi = cover.hull_residual(A, B)
        # The reported distance must bound the error of the reported weights (1e-9).
        assert _reconstruction_error(cover, xi, A, B) <= t + 1e-9


def test_contains_model_has_no_false_positives(case):
    corners = model.corner_models(case)
    for A, B in _sample_models()[:200]:
        if _separation_gap(corners, A, B) > 1e-8:  # certified outside by > 1e-8
            assert not corners.contains_model(A, B)


# --------------------------------------------------------------------------- shapes







# --------------------------------------------------------------------------- CaseStudy

@pytest.mark.parametrize("g_min, g_max", [(0.6, 0.6), (0.7, 0.6), (0.0, 0.6), (-0.1, 0.6)])
def test_case_study_rejects_bad_gammas(g_min, g_max):
    with pytest.raises(ValueError, match="gamma_min"):
        CaseStudy(gamma_min=g_min, gamma_max=g_max)


@pytest.mark.parametrize("x_min, x_max", [(0.0, 2.0), (0.5, 2.0), (-2.0, 0.0), (-2.0, -1.0)])
def test_case_study_rejects_bad_target(x_min, x_max):
    with pytest.raises(ValueError, match="x_min < 0 < x_max"):
        CaseStudy(x_min=x_min, x_max=x_max)


@pytest.mark.parametrize("field, lo, hi", [("m", 44.0, 36.0), ("b", 0.0, 1.0),
                                           ("k_a", -1.0, 1.0)])
def test_case_study_rejects_bad_intervals(field, lo, hi):
    with pytest.raises(ValueError, match=f"{field}_min"):
        CaseStudy(**{f"{field}_min": lo, f"{field}_max": hi})


def _cone(case, x):
    """Hand-derived (4): y' + g_max (y - x_max) <= 0 and y' + g_min (y - x_min) >= 0."""
    y, v = x[:, 0], x[:, 1]
    upper = v + case.gamma_max * (y - case.x_max)
    lower = v + case.gamma_min * (y - case.x_min)
    return upper, lower


def test_state_set_contains_origin_in_interior(case):
    X = case.X
    assert X.vertices is None  # a wedge times the free filter state: unbounded
    # Its two rows are (4), normalized (hand-derived):
    #   ( g_max, 1, 0) x <=  g_max x_max      ( y' + g_max (y - x_max) <= 0 )
    #   (-g_min,-1, 0) x <= -g_min x_min      ( y' + g_min (y - x_min) >= 0 )
    rows = np.array([[case.gamma_max, 1.0, 0.0, case.gamma_max * case.x_max],
                     [-case.gamma_min, -1.0, 0.0, -case.gamma_min * case.x_min]])
    rows /= np.linalg.norm(rows[:, :3], axis=1, keepdims=True)
    got = np.hstack([X.A, X.b[:, None]])
    assert got.shape == (2, 4)
    # Same set of rows (order free); normalization is exact to ~1e-16: 1e-12.
    assert (np.allclose(got, rows, atol=1e-12) or np.allclose(got, rows[::-1], atol=1e-12))
    # Rows are unit vectors, so b_i is the distance from 0 to facet i: 0 is interior
    # iff min b > 0, and the ball of radius min b around 0 lies in X.
    r = np.min(X.b)
    assert r > 0
    ball = 0.999 * r * np.vstack([np.eye(3), -np.eye(3), np.ones((1, 3)) / np.sqrt(3)])
    assert np.all(X.contains(ball, tol=0.0))
    assert not np.any(X.contains(1.01 * r * -X.A[np.argmin(X.b)] * -1.0, tol=0.0))
    assert X.chebyshev_radius() == float("inf")


@given(x=hnp.arrays(np.float64, (50, 3), elements=st.floats(-5.0, 5.0), fill=st.nothing()))
def test_state_set_is_the_soft_landing_cone(case, x):
    upper, lower = _cone(case, x)
    # Skip points within 1e-6 of either boundary (X.contains has slack 1e-9).
    clear = (np.abs(upper) > 1e-6) & (np.abs(lower) > 1e-6)
    expected = (upper < 0) & (lower > 0)
    assert np.array_equal(case.X.contains(x[clear]), expected[clear])


def test_state_set_points_by_hand(case):
    g_min, g_max, x_min, x_max = case.gamma_min, case.gamma_max, case.x_min, case.x_max
    d = 1e-3

    def v_fast(y):  # upper line of (4): y' = -g_max (y - x_max)
        return -g_max * (y - x_max)

    def v_slow(y):  # lower line of (4): y' = -g_min (y - x_min)
        return -g_min * (y - x_min)

    y_apex = (g_max * x_max - g_min * x_min) / (g_max - g_min)  # the lines cross here
    inside = [
        [0.0, 0.0, 0.0],                                   # the origin
        [-5.0, 0.5 * (v_fast(-5.0) + v_slow(-5.0)), 7.0],  # mid-cone, approaching
        [-5.0, v_fast(-5.0) - d, 0.0],                     # just slower than the max
        [-5.0, v_slow(-5.0) + d, 0.0],                     # just faster than the min
        [x_max, -d, -3.0],                                 # at x_max, backing slowly
        [x_min, d, 1e6],                                   # x_q is free
    ]
    outside = [
        [x_max + d, 0.0, 0.0],                             # past x_max at rest
        [-5.0, v_fast(-5.0) + d, 0.0],                     # too fast
        [-5.0, v_slow(-5.0) - d, 0.0],                     # too slow
        [y_apex + 0.5, 0.5 * (v_fast(y_apex) + v_slow(y_apex)), 0.0],  # past the apex
    ]
    assert x_min < 0 < x_max and y_apex > x_max  # the geometry assumed above
    assert np.all(case.X.contains(inside))
    assert not np.any(case.X.contains(outside))
