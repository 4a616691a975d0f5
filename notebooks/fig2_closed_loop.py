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
# # Fig. 2: closed-loop landings over the projected X and C
#
# This notebook reproduces Fig. 2 of *Robust Soft-Landing Control with Quantized Input*.
# It uses the MPC (11), the rounding rule (7), the robust control invariant set C of
# Algorithm 2 and the admissible set $\mathcal{C}_{x,u}$ (13). The figures session
# (`python -m softland.study.pipeline`) has run the Monte Carlo; this notebook reads its arrays.
#
# **The set C.** Algorithm 2 iterates $\Omega_{k+1} = \mathrm{Pre}(\Omega_k) \cap \Omega_k$
# from $\Omega_0 = \mathcal{X}$ (cut to a box, `X_rci`), with the predecessor (12) taken
# over the 8 corner systems of the polytopic cover (6), the other cover systems bounded
# by an additive box $D$, and every rounding error $w \in \mathcal{W}$ (9). The result is
# checked by one LP per vertex of C (`invariance.certify`).

# %%
import json

import matplotlib.pyplot as plt

from softland.study.design import load_design
from softland.invariance import phase_plane
from softland.study.pipeline import load_trajectories
from softland.study.figures import figure2

design = load_design("figures/data/design.json")
a2 = design.raw["algorithm2"]
print(f"C: {a2['iterations']} iterations of Algorithm 2, {a2['facets']} facets, "
      f"{a2['vertices']} vertices, certificate min slack {a2['certificate']['min_slack']:.2e}")

# %% [markdown]
# **The closed loop.** Each trial draws the true mass, friction and actuator gains from
# the intervals of Sec. 4 and simulates the exact zero-order hold of the true dynamics;
# the MPC uses the nominal model. Two tunings of (11a): one that maximizes the approach
# velocity (position error only) and one that minimizes it (velocity penalized).
# (a) uses the designed rule with $W^*$, (b) the naive rule $W = I$ on the same trials.

# %%
mc = json.load(open("figures/data/montecarlo.json"))
for row in mc["runs"]:
    print(f"{row['rule']:>9} / {row['tuning']:<4}: left X in {row['violated_X']}/{row['trials']}"
          f" trials, left C in {row['left_C']}/{row['trials']}, landed in "
          f"{row['reached_target']}/{row['trials']}")

# %%
trajectories = load_trajectories()
fig = figure2(trajectories, *phase_plane(design.X_rci, design.C))
fig.savefig("figures/fig2.png", dpi=150)
fig.savefig("figures/fig2.pdf")
plt.show()
