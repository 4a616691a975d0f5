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
# # What a practitioner would use instead: four controllers side by side
#
# **Figure.** `figures/baselines.png`: closed-loop cost against the time of one step for
# the paper's rule and three alternatives, with the trials that left $\mathcal{C}$ marked.
#
# **Equations.** The MPC (11) with the rule (7) for three weights ($W^*$, $I$, the Hessian
# metric), and the mixed-integer MPC (M) of `softland.miqp`; the error set (9) of each rule
# against the designed one, for which $\mathcal{C}$ and $\mathcal{C}_{xu}$ (13) hold.
#
# **Claim (Sec. 1, 4).** The paper argues for its rule against naive rounding only:
# > For every trajectory simulated using this rounding rule, the closed-loop trajectory
# > violated the constraints.
#
# A control engineer with a finite input set $\mathcal{Q}$ would also try
#
# - **Hessian rounding**, the finite-control-set MPC choice of power electronics: round
#   the relaxed $u_0$ to the nearest point of $\mathcal{Q}$ in the metric of the QP's
#   Hessian on $u_0$. We use the Schur complement
#   $S = H_{00} - H_{0r} H_{rr}^{-1} H_{r0}$ of the condensed Hessian of (11): the cost of
#   moving $u_0$ while the later inputs re-optimize (`softland.rounding.hessian_weight`);
# - **the mixed-integer MPC** (M): (11) with $u_0 = q_0 \in \mathcal{Q}$ optimized
#   exactly (DAQP's branch and bound) and $(x_0, q_0) \in \mathcal{C}_{xq}$, the admissible
#   set (13) of $\mathcal{C}$ *without* rounding error (`softland.miqp`).
#
# All four run on the same paired Monte Carlo (same initial states and true parameters per
# trial). The question for each: does the invariance guarantee of $\mathcal{C}$ cover it,
# what does it cost in closed loop, and how long does a step take?

# %% tags=["parameters"]
import matplotlib.pyplot as plt
import numpy as np

from softland import DEFAULT
from softland.study import baselines, paths
from softland.study.cache import cached
from softland.study.case_study import CaseStudy
from softland.study.design import design_for
from softland.study.figures import figure_baselines
from softland.study.report import load

case = CaseStudy()  # the ledger
tol = DEFAULT
design = design_for(case, tol)

# %% [markdown]
# ## 1. The controllers and whether $\mathcal{C}$'s guarantee covers them
#
# $\mathcal{C}$ and $\mathcal{C}_{xu}$ were computed for the designed error set
# $\mathcal{W}$ (9). A rounding rule is covered when its own error set on $U$ lies in
# $\mathcal{W}$ (`outside_error_set` $\le 0$). The MIQP applies $q_0$ exactly, so it needs
# $\mathcal{C}_{xq} = \{(x, q) : A_i x + B_i q + D \subset \mathcal{C}\ \forall i\}$.

# %%
C_xq = cached(baselines.exact_input_set, design)
print(f"C_xu has {len(design.C_xu.b)} rows (rounding error covered), C_xq {len(C_xq.b)} "
      "(no rounding error)")
ctrls = baselines.controllers(design, case, C_xq)
print(baselines.coverage_text(ctrls))

# %% [markdown]
# The Hessian weights beside $W^*$ (as the report prints it, then scaled to trace 2 like
# the Hessian weights: the rule (7) does not depend on the scale): the fast tuning's is not
# far from $W^*$; the slow tuning's is far from it.

# %%
print("W* (as designed, the report's):\n", np.round(design.W_star, 4))
W_star = design.W_star * 2 / np.trace(design.W_star)
print("W* (trace 2):\n", np.round(W_star, 3))
print("S, fast:\n", np.round(ctrls[("hessian", "fast")][1].W, 3))
print("S, slow:\n", np.round(ctrls[("hessian", "slow")][1].W, 3))

# %% [markdown]
# ## 2. One MIQP step, checked against enumeration
#
# At a vertex of $\mathcal{C}$ (where the constraints bite), the candidates $q \in
# \mathcal{Q}$ with $(x_0, q) \in \mathcal{C}_{xq}$, the branch and bound's choice, and the
# enumeration of every candidate's QP with $u_0 = q$ fixed (an independent computation).
# The vertex is the one with the most admissible candidates short of all of them, so
# that the two have a choice to agree on. The cost printed is the condensed QP's
# objective $\frac12 z^T H z + (F x_0)^T z$, which leaves out the constant
# $x_0^T(\cdot)x_0$ of (11a): negative values are expected, only differences matter.

# %%
miqp = ctrls[("miqp", "fast")][0]
counts = np.array([len(miqp.candidates(v)) for v in design.C.vertices])
x0 = design.C.vertices[np.argmax(np.where(counts < len(design.Q), counts, -1))]
res = miqp.step(x0)
best, value = miqp.by_enumeration(x0)
print(f"x0 = {np.round(x0, 3).tolist()}: {len(miqp.candidates(x0))} of {len(design.Q)} "
      f"candidates admissible; branch and bound q0 = {res.u0.tolist()} (cost "
      f"{miqp.cost(x0, res.z):.6g}), enumeration q0 = {best.tolist()} (cost {value:.6g})")
mpc, rule, _ = ctrls[("designed", "fast")]
u0 = mpc.step(x0).u0
print(f"the designed MPC requests u0 = {np.round(u0, 3).tolist()}, rounded to "
      f"{rule(u0[None])[0].tolist()}")

# %% [markdown]
# ## 3. The paired Monte Carlo
#
# $\geq 100$ trials per controller and tuning, in two variants: the true parameters fixed
# per trial, and redrawn every step. The cost is (11a)'s stage cost summed on the true
# plant over the trial; the step time is one solve plus rounding (`baselines.json` carries
# the measurement of `nox -s bench` when it ran last, else that of this run).

# %%
data = cached(baselines.baselines_json, design, case)
committed = load()["baselines"]
assert committed is None or baselines.counts(committed) == baselines.counts(data), \
    "baselines.json is not this run"
timed = committed or data
print(baselines.text_table(timed))

# %%
fig = figure_baselines(timed)
fig.savefig(paths.figure("baselines"), dpi=150)
plt.show()

# %% [markdown]
# ## 4. Where the paper's rule wins and where it loses
#
# Read from the numbers above (`baselines.verdicts`):

# %%
print("\n".join(baselines.verdicts(timed)))
