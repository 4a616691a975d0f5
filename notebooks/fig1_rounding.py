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
# This notebook reproduces Fig. 1 of *Robust Soft-Landing Control with Quantized Input*.
# It uses equations (6)-(10) and Algorithm 1. Everything is computed by the `softland`
# library; this notebook only calls it and draws.
#
# **The finite input set.** The vehicle has an electric actuator with commands
# $q_e \in \{-1, 0, 1\}$ and a pneumatic one with $q_a \in \{-1, -0.5, 0, 0.5, 1\}$, so
# $\mathcal{Q}$ has 15 points (Sec. 4).

# %%
import matplotlib.pyplot as plt
import numpy as np

from softland.study.case_study import CaseStudy
from softland.study.design import DEFAULT_PATH, load_design, write_design
from softland.study.figures import figure1

case = CaseStudy()
print(case.Q)

# %% [markdown]
# **The offline design.** The MPC requests a relaxed input $u \in \mathcal{U}$, and the
# rounding rule (7) $\mathbf{q}(u) = \arg\min_{q \in \mathcal{Q}} \|u - q\|_W^2$ implements a
# point of $\mathcal{Q}$. The weight $W^*$ comes from the SDP (10): the largest ellipsoid
# $\mathcal{E}(W^*)$ of errors $w = u - \mathbf{q}(u)$ (8) that a linear law $u = F x$
# rejects for every vertex system (6) of the uncertain plant while its invariant
# ellipsoid $\mathcal{E}(P^*)$ stays in the soft-landing cone $\mathcal{X}$ (4)-(5) and
# $F\mathcal{E}(P^*)$ in $\mathcal{U}$. Algorithm 1 grows $\mathcal{U}$ from
# $\operatorname{conv}(\mathcal{Q})$ by $\mathcal{U}_{k+1} = \operatorname{conv}(\mathcal{Q}
# \oplus \mathcal{W}_k)$ as long as the error set (9) stays inside $\mathcal{E}(W_k^*)$.
#
# `write_design` runs this (or reuses `figures/data/design.json` when its inputs are
# unchanged).

# %%
write_design(DEFAULT_PATH)
design = load_design(DEFAULT_PATH)
for it in design.raw["algorithm1"]:
    print(f"k={it['k']}: alpha*={it['alpha']:.4f}  log det Y={it['logdet_Y']:+.4f}  "
          f"max w'W*w={it['max_wWw']:.4f}  contained={it['contained']}")
print("chosen k:", design.raw["algorithm1_chosen_k"], "-", design.raw["algorithm1_stop_reason"])
print("W* =", np.round(design.W_star, 4).tolist())

# %% [markdown]
# **Voronoi cells and the error set.** The cell $\mathcal{V}(q, \mathcal{Q})$ of a point is
# where the rule (7) picks it; in the $W$-metric its boundaries are the hyperplanes
# $2(p - q)^T W u = p^T W p - q^T W q$. A rounding error lies in the shifted cell
# $\mathcal{V}(q, \mathcal{Q}) - q$, and all of them in the hull $\mathcal{W}$ (9).
# Corollary 2 needs $\mathcal{W} \subseteq \mathcal{E}(W^*)$, i.e.
# $\max_{w \in \operatorname{vert}\mathcal{W}} w^T W^* w \le 1$:

# %%
E = design.rule.error_set(design.U)
value = max(float(w @ design.W_star @ w) for w in E.vertices)
print(f"max over the vertices of W of w'W*w = {value:.4f}  (<= 1: W inside E(W*))")

# %% [markdown]
# **Fig. 1.** (a) the designed rule on the relaxed set $\mathcal{U}$ of Algorithm 1;
# (b) the naive rule $W = I$ on the same $\mathcal{U}$; (c) the shifted cells, their hull
# $\mathcal{W}$ and the ellipse $\mathcal{E}(W^*)$.

# %%
fig = figure1(design.Q, design.W_star, design.U)
fig.savefig("figures/fig1.png", dpi=150)
fig.savefig("figures/fig1.pdf")
plt.show()
