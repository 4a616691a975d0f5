# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Fig. 1: the rounding rule, its Voronoi cells and the rounding-error set
#
# **Figure.** Fig. 1 of *Robust Soft-Landing Control with Quantized Input*: (a) the
# rounding rule (7) with the designed weight $W^*$, (b) the naive rule $W = I$, (c) the
# shifted Voronoi cells, their hull $\mathcal{W}$ (9) and the ellipse $\mathcal{E}(W^*)$.
#
# **Equations.** The polytopic model (6); the rule (7)
# $\mathbf{q}(u) = \arg\min_{q \in \mathcal{Q}} \|u - q\|_W^2$; the rounding error (8)
# $w = u - \mathbf{q}(u)$; the error set (9)
# $\mathcal{W} = \operatorname{conv}\{\mathcal{V}(q, \mathcal{Q}) - q\}$; the SDP (10)
# for $W^*$ with its line search on $\alpha$; Algorithm 1, which grows the relaxed input
# set $\mathcal{U}_{k+1} = \operatorname{conv}(\mathcal{Q} \oplus \mathcal{W}_k)$ from
# $\mathcal{U}_0 = \operatorname{conv}(\mathcal{Q})$ while $\mathcal{W}_k \subseteq
# \mathcal{E}(W_k^*)$.
#
# **Claim (Sec. 4).**
# > By Corollary 2, it is possible to solve the soft-landing problem with this rounding
# > rule since the set of rounding errors $\mathcal{W}$ is contained
# > $\mathcal{W} \subseteq \mathcal{E}(W^*)$ in the ellipsoidal set $\mathcal{E}(W^*)$.
#
# Every number below is computed in this notebook by the `softland` library; the
# expensive calls go through `softland.study.cache.cached`, so a rerun loads them. Two
# words recur in these notebooks: the *ledger* (`softland.study.case_study`) holds every
# value the paper leaves open, with its unit and the reason for our choice; the
# *readings* (`softland.study.readings`) hold our interpretation of every ambiguous
# passage of the paper, with its reason. Both are printed in `paper/report.md`.
#
# **Case.** `SOFTLAND_CASE` names the case study (`softland.study.cases`, one of
# `softland.study.paths.CASES`): `baseline` (default, the ledger's values; data in
# `figures/data/`, figure `figures/fig1.png`), or an atlas case drawn from
# `figures/data/atlas.json`: `paper_like` (the paper-like configuration) or the picks of the
# three figure selection rules, `fig2_as_printed`, `fig3_as_printed` and `every_claim`
# (data in `figures/data/<case>/`, figure `figures/<case>/fig1.png`). Run
# `python -m softland.study pipeline --case <case>` first.

# %% tags=["parameters"]
import matplotlib.pyplot as plt
import numpy as np

from softland import DEFAULT, Polytope, RoundingRule, design_weight
from softland.plotting import draw_alpha_curve
from softland.rounding import validate_input_set
from softland.study import cases, claims
from softland.study.cache import cached, memoized
from softland.study.design import relaxed_input_set
from softland.study.figures import figure1
from softland.study.report import load
from softland.study.vehicle import corner_models, discrete_model, polytopic_cover, sample_parameters

chosen = cases.selected()  # $SOFTLAND_CASE (default 'baseline'): one of paths.CASES
# The expensive steps computed once per distinct input, then loaded (softland.study.cache):
polytopic_cover, design_weight = memoized(polytopic_cover), memoized(design_weight)
# Every value of the case study, with unit and reason (the ledger), and the case's files
# (paths.DATA, paths.figure(...)) under the names of softland.study.paths.
case, paths = chosen.study, chosen.paths
tol = DEFAULT  # every numerical threshold, with its reason (softland.tolerances)
print(f"case {chosen.name!r}" + (f" (atlas row {chosen.atlas_id})" if chosen.atlas_id else "")
      + f": data in {paths.DATA}, figures in {paths.FIGURES}")
units = case.units
print("parameter intervals:", {k: f"[{lo:g}, {hi:g}] {units.get(k + '_min', '')}"
                               for k, (lo, hi) in case.intervals.items()},
      f"tau_a = {case.tau_a:g} {units['tau_a']}, dt = {case.dt:g} {units['dt']}")
print("Q, the 15 commands [q_e, q_a] (q_e in rows, q_a in columns):")
print(case.Q.reshape(len(case.q_e_levels), len(case.q_a_levels), 2).tolist())

# %% [markdown]
# **The plant (Sec. 4).** A vehicle on a track, state $x = (y, \dot y, x_q)$: the
# position $y$ [m] relative to the target (negative before it), the velocity $\dot y$
# [m/s], and $x_q$, the state of the pneumatic actuator's first-order lag. Two actuators:
# the electric one (command $q_e \in \{-1, 0, 1\}$, gain $k_e$, immediate) and the
# pneumatic one (command $q_a$ in five levels, gain $k_a$, lag $\tau_a$):
# $m \ddot y = -b \dot y + k_a x_q + k_e q_e$, $\tau_a \dot x_q = q_a - x_q$
# (`softland.study.vehicle`). The mass $m$, friction $b$ and gains are known only to
# the intervals above. The soft-landing cone (4)-(5) $\mathcal{X}$ bounds the velocity
# between $\gamma_{\min}$ and $\gamma_{\max}$ times the distance still to go; the
# target set $\mathcal{T}$ asks $x_{\min} \le y \le x_{\max}$ and $\dot y = 0$ (to
# `target_velocity_tol`). Every value, with its unit and reason, is in the ledger
# (`softland.study.case_study`).

# %%
print(f"cone (4): gamma_min (x_min - y) <= y' <= gamma_max (x_max - y) with gamma_min = "
      f"{case.gamma_min:g} {units['gamma_min']}, gamma_max = {case.gamma_max:g} "
      f"{units['gamma_max']}, x_min = {case.x_min:g}, x_max = {case.x_max:g} {units['x_min']}")
print(f"target set: {case.x_min:g} <= y <= {case.x_max:g} {units['x_min']} and |y'| <= "
      f"{case.target_velocity_tol:g} {units['target_velocity_tol']}")
print("X as rows of H x <= k in x = [y, y', x_q]:")
print(np.c_[case.X.A, case.X.b].round(4))

# %% [markdown]
# ## 1. The finite input set and the polytopic cover (6)
#
# The paper assumes $0 \in \operatorname{int} \operatorname{conv}(\mathcal{Q})$;
# `validate_input_set` raises if not. The cover is a finite set of vertex systems
# $(A_i, B_i)$ whose hull contains the exact ZOH model of every $(m, b, k_a, k_e)$ in
# the intervals. We check that on the 16 corners of the parameter box and on sampled
# parameters: each model must be a convex combination of the vertex systems
# (`PolytopicSystem.contains_model`, an LP).

# %%
validate_input_set(case.Q, tol)
cover = polytopic_cover(case, tol)
samples = sample_parameters(case, np.random.default_rng(case.monte_carlo.seed), 200)
corners = corner_models(case)
inside_corners = [cover.contains_model(A, B, tol) for A, B in zip(corners.A, corners.B)]
inside_samples = [cover.contains_model(*discrete_model(case, *p), tol) for p in samples]
print(f"cover: {len(cover)} vertex systems in R^{cover.n} x R^{cover.m}")
print(f"corner models inside the cover: {sum(inside_corners)}/{len(inside_corners)}; "
      f"sampled models: {sum(inside_samples)}/{len(inside_samples)}")

# %% [markdown]
# ## 2. Problem (10) at $\mathcal{U}_0 = \operatorname{conv}(\mathcal{Q})$
#
# For a fixed $\alpha$, (10) is an SDP in $X = P^{-1}$, $Y = W^{-1}$, $Z = FX$: the
# largest error ellipsoid $\mathcal{E}(W)$ that a linear law $u = Fx$ rejects for every
# vertex system while $\mathcal{E}(P) \subseteq \mathcal{X}$ and
# $F\mathcal{E}(P) \subseteq \mathcal{U}$. `design_weight` searches $\alpha$ (a grid,
# then golden section) and returns the curve it evaluated:

# %%
U0 = Polytope.from_vertices(case.Q, tol)
d0 = design_weight(cover, case.X, U0, tol)
print(f"alpha* = {d0.alpha:.4f}, log det W0*^-1 = {d0.logdet_Y:.4f}, {d0.solves} SDP solves, "
      f"smallest relative LMI eigenvalue at the solution {d0.certificate.margin:.2e} "
      f"(accepted down to -tol.lmi_margin = {-tol.lmi_margin:g}: solver round-off)")
print("W0* =", np.round(d0.W, 4).tolist())
fig, ax = plt.subplots(figsize=(6, 3.2), constrained_layout=True)
draw_alpha_curve(ax, d0.alpha_curve, d0.alpha, "line search of (10) at U_0 = conv(Q)")
plt.show()

# %% [markdown]
# ## 3. Algorithm 1
#
# Each iteration solves (10) on $\mathcal{U}_k$, computes the error set $\mathcal{W}_k$ of
# the rule with $W_k^*$ on $\mathcal{U}_k$, tests $\mathcal{W}_k \subseteq
# \mathcal{E}(W_k^*)$ (largest $w^T W_k^* w$ over the vertices of $\mathcal{W}_k$ at most
# 1) and grows $\mathcal{U}$. As printed in the paper, the algorithm returns the failing
# iteration's $\mathcal{U}$; which $\mathcal{U}_k$ we return is the ledger's `relaxed_input`
# (`last_passing` for the baseline: the last one that passes, see the report's readings).
# `relaxed_input_set` runs Algorithm 1 (through the cache) and applies that choice.

# %%
alg1 = relaxed_input_set(case, cover, tol, cached)
print(f"relaxed_input = {case.relaxed_input!r}")
print(" k | alpha*  | log det W_k*^-1 | max w'W_k*w | W_k in E(W_k*) | vertices of U_k | s")
print("\n".join(f"{it.k:2d} | {it.design.alpha:.4f} | {it.design.logdet_Y:15.4f} | "
                f"{it.max_wWw:11.4f} | {'yes' if it.contained else 'no':>14} | "
                f"{len(it.U.vertices):15d} | {it.seconds:.1f}" for it in alg1.history))
print(f"stopped: {alg1.stop_reason}; returned k = {alg1.chosen.k}")
print("W* =", np.round(alg1.design.W, 4).tolist())
print("U: vertices", np.round(alg1.U.vertices, 3).tolist())
fig, ax = plt.subplots(figsize=(6, 3.2), constrained_layout=True)
draw_alpha_curve(ax, alg1.design.alpha_curve, alg1.design.alpha,
                 f"line search of (10) at the returned U_{alg1.chosen.k}")
plt.show()

# %% [markdown]
# ## 4. The rule (7) on sample inputs
#
# A few requests $u \in \mathcal{U}$ (seeded draws), rounded by the designed rule and by
# the naive rule $W = I$; the error $w = u - \mathbf{q}(u)$ (8) and its size in the
# $W^*$-metric. The designed rule may pick a point that is farther in Euclidean distance
# but whose error is smaller in $W^*$.

# %%
designed, naive = alg1.rule, RoundingRule(case.Q, np.eye(case.Q.shape[1]))
box = np.random.default_rng(case.monte_carlo.seed).uniform(alg1.U.vertices.min(0),
                                                           alg1.U.vertices.max(0), (40, 2))
u = box[alg1.U.contains(box)][:8]
q_d, q_n = designed(u), naive(u)
w_d = designed.error(u)
size = np.einsum("ij,jk,ik->i", w_d, alg1.design.W, w_d)
print("        u        |  q (W*)   |   q (I)   |    w (W*)      | w'W*w")
print("\n".join(f"({a[0]:+.3f}, {a[1]:+.3f}) | ({b[0]:+.0f}, {b[1]:+.1f}) | ({c[0]:+.0f}, "
                f"{c[1]:+.1f}) | ({d[0]:+.3f}, {d[1]:+.3f}) | {s:.3f}"
                for a, b, c, d, s in zip(u, q_d, q_n, w_d, size)))

# %% [markdown]
# ## 5. The error set (9) and $\mathcal{E}(W^*)$
#
# Corollary 2's condition on the returned $\mathcal{U}$; and, for comparison, where the
# naive rule's errors on the same $\mathcal{U}$ reach in the $W^*$-metric (the guarantee
# is computed for the designed rule's set only).

# %%
E = alg1.error_set
inside, value = alg1.design.contains_errors(E.vertices, tol)
E_naive = naive.error_set(alg1.U)
_, value_naive = alg1.design.contains_errors(E_naive.vertices, tol)
print(f"error set W (9): {len(E.vertices)} vertices; max w'W*w over them = {value:.4f} -> "
      f"W inside E(W*): {inside}")
print(f"naive rule's error set on the same U: max w'W*w = {value_naive:.4f}")

# %% [markdown]
# ## 6. The claim, from the numbers the report uses
#
# The report reads the case's `design.json` (`figures/data/design.json` for the baseline,
# `figures/data/paper_like/design.json` for the paper-like case; written by `python -m
# softland.study pipeline --case <case>`). The live design above must be that design, and
# the verdict is the report's rule (`softland.study.claims.weight_exists`) applied to it.

# %%
data = load(paths.DATA)["design"]
assert np.allclose(alg1.design.W, data["W_star"], rtol=0, atol=1e-8), "W* differs from design.json"
assert alg1.chosen.k == data["algorithm1_chosen_k"] and alg1.stop_reason == data[
    "algorithm1_stop_reason"]
assert abs(value - data["max_wWw"]) <= 1e-8
assert np.allclose(alg1.U.vertices, data["U"]["vertices"], rtol=0, atol=1e-8)
assert all(inside_corners) and all(inside_samples), "a model lies outside the cover (6)"
claim = claims.weight_exists(data)
print("live design = design.json (W*, k, max w'W*w, U to 1e-8)")
print(claim.summary())

# %% [markdown]
# ## Fig. 1
#
# (a) the designed rule on the relaxed set $\mathcal{U}$ of Algorithm 1; (b) the naive
# rule $W = I$ on the same $\mathcal{U}$; (c) the shifted cells, their hull
# $\mathcal{W}$ and the ellipse $\mathcal{E}(W^*)$.

# %%
fig = figure1(case.Q, alg1.design.W, alg1.U, caption=chosen.caption())
fig.savefig(paths.figure("fig1"), dpi=150)
fig.savefig(paths.figure("fig1", "pdf"))
plt.show()
