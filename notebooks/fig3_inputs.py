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
# # Fig. 3: requested and implemented inputs of one trial
#
# This notebook reproduces Fig. 3 of *Robust Soft-Landing Control with Quantized Input*:
# the relaxed input $u$ requested by the MPC (11) and the input $q = \mathbf{q}(u)$ of the
# rounding rule (7) with $W^*$, for the pneumatic and the electric actuator, in one trial
# (the trial ``CaseStudy.fig3_trial`` of the ledger: rule, tuning, trial index).

# %%
import matplotlib.pyplot as plt

from softland.study.case_study import CaseStudy
from softland.study.montecarlo import sign_flips
from softland.study.pipeline import load_trajectories
from softland.study.figures import figure3

rule, tuning, trial = CaseStudy().fig3_trial
traj = load_trajectories()[(rule, tuning)][trial]
u, q = traj["u"], traj["q"]

# %% [markdown]
# The paper observes that $q_a$ roughly tracks $u_a$ while $q_e$ often has the opposite
# sign of $u_e$: the weighted metric $W^*$ trades electric for pneumatic error.

# %%
print(f"steps: {len(u)}; electric command of opposite sign to the request in "
      f"{sign_flips(u, q):.1%} of the steps with u_e != 0")

# %%
fig = figure3(traj, CaseStudy().dt)
fig.savefig("figures/fig3.png", dpi=150)
fig.savefig("figures/fig3.pdf")
plt.show()
