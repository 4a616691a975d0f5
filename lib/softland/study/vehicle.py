"""The vehicle of Sec. 4: the cascade (1)+(14), its exact ZOH (3) and the polytopic cover (6).

State ``x = [y, y', x_q]`` (position, velocity, pneumatic filter state), input
``q = [q_e, q_a]`` (electric, pneumatic). With the input columns of (14) read as
the text describes them (see ``readings.READINGS``), the continuous dynamics
(1)+(14) are

    y''   = -(b/m) y' + (k_a/m) x_q + (k_e/m) q_e
    x_q'  = (q_a - x_q) / tau_a

so they depend on the parameters only through the ratios
``a = b/m``, ``c_a = k_a/m`` and ``c_e = k_e/m``.

The core (:class:`softland.systems.PolytopicSystem`) takes any family of LTI systems
given by vertex matrices; :func:`polytopic_cover` builds such a family for this case
study that provably contains every parameter realization.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.linalg import expm

from softland.polyhedra import Polytope
from softland.study.case_study import CaseStudy
from softland.systems import PolytopicSystem, zoh
from softland.tolerances import DEFAULT, Tolerances


def continuous_matrices(a: float, c_a: float, c_e: float, tau_a: float):
    """(A_c, B_c) of the cascade (1)+(14) in the ratios a = b/m, c_a = k_a/m, c_e = k_e/m."""
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, -a, c_a], [0.0, 0.0, -1.0 / tau_a]])
    Bc = np.array([[0.0, 0.0], [c_e, 0.0], [0.0, 1.0 / tau_a]])
    return Ac, Bc


def physical_matrices(m: float, b: float, k_a: float, k_e: float, tau_a: float):
    """(A_c, B_c) of (1)+(14) from the physical parameters."""
    return continuous_matrices(b / m, k_a / m, k_e / m, tau_a)


def discrete_model(case: CaseStudy, m: float, b: float, k_a: float, k_e: float):
    """Exact ZOH (A, B) of the true plant for one parameter realization."""
    return zoh(*physical_matrices(m, b, k_a, k_e, case.tau_a), case.dt)


def ratio_box(case: CaseStudy) -> dict[str, tuple[float, float]]:
    """Intervals of a = b/m, c_a = k_a/m, c_e = k_e/m containing every realization."""
    return {
        "a": (case.b_min / case.m_max, case.b_max / case.m_min),
        "c_a": (case.k_a_min / case.m_max, case.k_a_max / case.m_min),
        "c_e": (case.k_e_min / case.m_max, case.k_e_max / case.m_min),
    }


def zoh_decomposition(a: float, case: CaseStudy) -> tuple[np.ndarray, np.ndarray]:
    """F(a) = [M0(a), M_a(a), M_e(a)] with ZOH(a, c_a, c_e) = M0 + c_a M_a + c_e M_e.

    Each M is the (n, n+m) block [A | B]. The decomposition is exact: in the cascade
    every path from a state or input to y, y' crosses the edge x_q -> y' (gain c_a)
    or q_e -> y' (gain c_e) at most once, and never both.

    Returns F(a) and its second derivative F''(a) (by the block-triangular
    exponential of Van Loan/Najfeld-Havel: for M(a) = M0 + a M1 the (1,3) block of
    expm([[M, M1, 0], [0, M, M1], [0, 0, M]]) is half of d^2/da^2 expm(M)).
    """
    n, mm = 3, 2
    blocks, second = [], []
    for c_a, c_e in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)):
        Ac, Bc = continuous_matrices(a, c_a, c_e, case.tau_a)
        M = np.zeros((n + mm, n + mm))
        M[:n, :n], M[:n, n:] = Ac, Bc
        M1 = np.zeros_like(M)
        M1[1, 1] = -1.0  # dM/da
        k = n + mm
        big = np.zeros((3 * k, 3 * k))
        for i in range(3):
            big[i * k:(i + 1) * k, i * k:(i + 1) * k] = M * case.dt
        big[:k, k:2 * k] = M1 * case.dt
        big[k:2 * k, 2 * k:] = M1 * case.dt
        E = expm(big)
        blocks.append(E[:n, :k])
        second.append(2.0 * E[:n, 2 * k:2 * k + k])
    M0 = blocks[0]
    F = np.stack([M0, blocks[1] - M0, blocks[2] - M0])
    F2 = np.stack([second[0], second[1] - second[0], second[2] - second[0]])
    return F, F2


def polytopic_cover(case: CaseStudy, tol: Tolerances = DEFAULT) -> PolytopicSystem:
    """Vertex systems whose convex hull contains the ZOH model of every realization (6).

    Construction (all steps are exact inclusions):

    1. Every (m, b, k_a, k_e) in the intervals has (a, c_a, c_e) in the box
       :func:`ratio_box`, and ZOH = M0(a) + c_a M_a(a) + c_e M_e(a) (see
       :func:`zoh_decomposition`). For fixed F(a) = (M0, M_a, M_e) the model is affine in
       (c_a, c_e), and for fixed (c_a, c_e) it is linear in F; so if F(a) lies in
       conv{pi_j}, the model lies in the hull of the |pi| x 4 systems built from
       each pi_j and each corner of the (c_a, c_e) box.
    2. The curve F(a), a in [lo, hi], is enclosed by a "tent": with the chord
       L(a) and phi(a) = (a - lo)(hi - a)/2, the interpolation error is
       F_k(a) - L_k(a) = -phi(a) F_k''(zeta_k), i.e. F(a) = L(a) + phi(a) beta with
       beta in the box Beta of the values of -F''. Since phi lies under its end
       tangents, (a, phi(a)) lies in the triangle (lo, 0), (hi, 0), (mid, h^2/4), so
       F(a) lies in conv{F(lo), F(hi), L(mid) + (h^2/4) Beta}.
    3. Every a-dependent entry of the ZOH is a Laplace transform (in a) of a
       nonnegative weight on [0, dt] (velocity responses to nonnegative inputs
       decay as e^{-a t}), hence completely monotone: F'' is monotone on [lo, hi] and
       Beta is spanned by its values at the ends (checked numerically below).
    4. Beta (a box in the D' directions where F'' varies) lies in the simplex with
       vertex beta_lo and tips beta_lo + D' w_k e_k, so 1 + D' apex points suffice.

    Returns (2 + 1 + D') x 4 vertex systems.
    """
    box = ratio_box(case)
    lo, hi = box["a"]
    h = hi - lo
    F_lo, F2_lo = zoh_decomposition(lo, case)
    F_hi, F2_hi = zoh_decomposition(hi, case)
    _, F2_mid = zoh_decomposition(0.5 * (lo + hi), case)
    between = (np.minimum(F2_lo, F2_hi) - tol.monotone_slack <= F2_mid) & (
        F2_mid <= np.maximum(F2_lo, F2_hi) + tol.monotone_slack)
    if not np.all(between):
        raise ValueError("F'' is not monotone in a on the ratio box: the cover's "
                         "complete-monotonicity argument does not apply to these parameters")
    scale = np.maximum(np.abs(F2_lo), np.abs(F2_hi))
    # Entries that are a-independent by structure come out as differences of equal
    # exponentials (~1e-17): they are exactly zero, not extra cover directions.
    noise = scale <= tol.structural_zero * scale.max()
    F2_lo, F2_hi, scale = (np.where(noise, 0.0, M) for M in (F2_lo, F2_hi, scale))
    beta_lo = np.minimum(-F2_lo, -F2_hi) - tol.cover_safety * scale
    beta_hi = np.maximum(-F2_lo, -F2_hi) + tol.cover_safety * scale
    width = (beta_hi - beta_lo).ravel()
    active = np.flatnonzero(width > 0.0)
    mid_chord = 0.5 * (F_lo + F_hi)
    apex = [mid_chord + 0.25 * h * h * beta_lo]
    for k in active:
        tip = beta_lo.ravel().copy()
        tip[k] += len(active) * width[k]
        apex.append(mid_chord + 0.25 * h * h * tip.reshape(beta_lo.shape))
    curve_points = [F_lo, F_hi, *apex]

    n = 3
    As, Bs = [], []
    for pi, (c_a, c_e) in itertools.product(curve_points,
                                            itertools.product(box["c_a"], box["c_e"])):
        AB = pi[0] + c_a * pi[1] + c_e * pi[2]
        As.append(AB[:, :n])
        Bs.append(AB[:, n:])
    return PolytopicSystem(np.array(As), np.array(Bs))


#: Indices, in :func:`polytopic_cover`, of the systems at the corners of the ratio box
#: (a in {lo, hi} x the four (c_a, c_e) corners); the others are the curvature "tent".
RATIO_BOX_CORNERS = np.arange(8)


def corner_models(case: CaseStudy) -> PolytopicSystem:
    """ZOH models at the 16 vertices of the physical parameter box (NOT a cover; for tests)."""
    As, Bs = [], []
    for m, b, k_a, k_e in itertools.product(*case.intervals.values()):
        A, B = discrete_model(case, m, b, k_a, k_e)
        As.append(A)
        Bs.append(B)
    return PolytopicSystem(np.array(As), np.array(Bs))


def nominal_model(case: CaseStudy) -> tuple[np.ndarray, np.ndarray]:
    """ZOH model at the nominal parameters (the estimate xi-hat of (11b))."""
    return discrete_model(case, **case.nominal)


def sample_parameters(case: CaseStudy, rng: np.random.Generator, size: int) -> np.ndarray:
    """Samples of (m, b, k_a, k_e), shape (size, 4), as
    ``case.monte_carlo.parameter_sampling`` says.

    'uniform': uniform in the intervals; 'vertices': each parameter at its lower or upper
    bound with probability 1/2 (a uniformly drawn corner of the box). Both draw the same
    number of uniforms, so a seed gives paired plants.
    """
    lo = np.array([v[0] for v in case.intervals.values()])
    hi = np.array([v[1] for v in case.intervals.values()])
    r = rng.random((size, 4))
    if case.monte_carlo.parameter_sampling == "vertices":
        r = (r >= 0.5).astype(float)
    return lo + (hi - lo) * r


def phase_plane(X_rci: Polytope, C: Polytope) -> tuple[Polytope, Polytope]:
    """Fig. 2's background: X_rci and C projected onto (position, velocity).

    The state is x = [y, y', x_q]: X = S x R projects onto the cone S (4); X_rci is S cut
    at the position bound, which is what a plot can show of the unbounded wedge.
    """
    return X_rci.project([0, 1]), C.project([0, 1])
