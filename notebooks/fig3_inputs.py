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
# **Figure.** Fig. 3 of *Robust Soft-Landing Control with Quantized Input*: the relaxed
# input $u$ requested by the MPC (11) and the implemented input
# $q = \mathbf{q}(u) \in \mathcal{Q}$ of the rule (7), for the pneumatic and the electric
# actuator, against time, in one closed-loop trial.
#
# **Equations.** The MPC (11), the rule (7) with $W^*$, the rounding error (8)
# $w = u - \mathbf{q}(u)$.
#
# **Claim (Sec. 4).**
# > The implemented input $q_a$ for the pneumatic actuator roughly tracks the requested
# > input $u_a$ [...]. However the implemented input $q_e$ for the electric actuator is
# > often very different from the requested value $u_e$. In fact, the implement input
# > $q_e$ for the electric actuator often has a different sign [from] the requested input
# > $u_e$ depending on the requested input $u_a$ to the pneumatic actuator.
#
# The paper does not say which trial it shows. For every case, the baseline's too, the
# Fig. 3 reading (`softland.study.readings.READINGS`) chooses it from the stored trials
# (`softland.study.trial_picks.fig3_pick`: the designed rule's fast-tuning trial with the
# median sign-flip fraction, the lower median for an even count, then the lowest index;
# `softland.study.trial_picks.median_flip_trial`): a typical trial,
# not the one that looks most like the paper's. This notebook re-simulates that
# trial from its seed, exactly as the Monte Carlo does, and checks it against the trial
# the pipeline stored.
#
# **Case.** `SOFTLAND_CASE` names the case study (`softland.study.cases`, one of
# `softland.study.paths.CASES`): `baseline` (default, the ledger's values; data in
# `figures/data/`, figure `figures/fig3.png`), or an atlas case drawn from
# `figures/data/atlas.json`: `paper_like` (the paper-like configuration) or the picks of the
# three figure selection rules, `fig2_as_printed`, `fig3_as_printed` and `every_claim`
# (data in `figures/data/<case>/`, figure `figures/<case>/fig3.png`). Run
# `python -m softland.study pipeline --case <case>` first.

# %% tags=["parameters"]
import matplotlib.pyplot as plt
import numpy as np

from softland import DEFAULT, QuantizedMPC, RoundingRule
from softland.study import cases, claims, trial_picks
from softland.study.closed_loop import controller, initial_states, simulate_vehicle
from softland.study.design import design_for
from softland.study.figures import figure3
from softland.study.montecarlo import rule_weight
from softland.study.pipeline import load_trajectories, tracking
from softland.study.report import load
from softland.study.summary import sign_flips
from softland.study.trials import tunings
from softland.study.vehicle import nominal_model

chosen = cases.selected()  # $SOFTLAND_CASE (default 'baseline'): one of paths.CASES
case, paths = chosen.study, chosen.paths  # the ledger; the case's files
tol = DEFAULT
stored_runs = load_trajectories(paths.TRAJECTORIES)  # every trial the pipeline stored
rule, tuning, trial = chosen.fig3_trial(stored_runs)  # the Fig. 3 reading, on these trials
print(f"case {chosen.name!r}" + (f" (atlas row {chosen.atlas_id})" if chosen.atlas_id else "")
      + f": data in {paths.DATA}, figures in {paths.FIGURES}")
print(f"Fig. 3 shows trial {trial} of the {rule} rule with the {tuning} tuning "
      f"({tunings(case)[tuning]})")

# %% [markdown]
# ## 1. The trial, re-simulated from its seed
#
# The design is the one in the case's `design.json` (Fig. 1 and 2 notebooks check it
# against the live Algorithms 1 and 2). As in `montecarlo.run`: the initial states of all
# trials come from `np.random.default_rng(seed)`, trial $i$'s true parameters from
# `np.random.default_rng([seed, i])`.

# %%
design = design_for(case, tol, paths.DESIGN)
mpc = QuantizedMPC(*nominal_model(case), case.X, design.U, design.C_xu, tunings(case)[tuning])
rr = RoundingRule(design.Q, rule_weight(design, rule))
x0 = initial_states(case, design.C, np.random.default_rng(case.monte_carlo.seed),
                    case.monte_carlo.trials)[trial]
traj = simulate_vehicle(controller(case, mpc, rr), case, case.X, design.C, x0,
                        np.random.default_rng([case.monte_carlo.seed, trial]),
                        case.monte_carlo.max_steps,
                        time_varying=chosen.time_varying)
print(f"x0 = {np.round(x0, 3).tolist()}, true (m, b, k_a, k_e) at the first step = "
      f"{np.round(traj.params[0], 3).tolist()}")
print(f"{traj.steps} steps ({traj.steps * case.dt:.1f} s), reached the target: "
      f"{traj.reached_target}; smallest margin to X {traj.margin_X.min():.3f}, to C "
      f"{traj.margin_C.min():.3f}")

# %% [markdown]
# ## 2. What the rounding did
#
# The first steps, then the averages over the trial: how far $q$ is from $u$ per
# actuator, and how often $q_e$ has the sign opposite to a nonzero $u_e$
# (`summary.sign_flips`, the measure the report uses).

# %%
print(" k |  u_e    u_a   | q_e  q_a  |  w_e    w_a")
print("\n".join(f"{k:2d} | {u[0]:+.3f} {u[1]:+.3f} | {q[0]:+.0f} {q[1]:+.1f} | {w[0]:+.3f} "
                f"{w[1]:+.3f}" for k, (u, q, w) in enumerate(zip(traj.u[:10], traj.q[:10],
                                                                   traj.w[:10]))))
print(f"mean |u_a - q_a| = {np.mean(np.abs(traj.w[:, 1])):.3f}, "
      f"mean |u_e - q_e| = {np.mean(np.abs(traj.w[:, 0])):.3f}")
print(f"q_e of opposite sign to u_e != 0 in {sign_flips(traj.u, traj.q):.1%} of this "
      "trial's steps")

# %% [markdown]
# ## 3. The claim, from the numbers the report uses
#
# The re-simulated trial must be the one the pipeline stored in the case's
# `trajectories.npz` (same seed, same design, same code): the same q at every step and
# states and requests within `trial_picks.RESIMULATION_TOL`, or the same up to one step whose
# request, within that of the stored one, sat on a boundary of the rule's cells and was
# rounded the other way (the Monte Carlo's MPC warm-starts from the trial before it; a
# fresh one does not). Fig. 3 draws the stored trial, the one the counts are of. The
# verdict is the report's rule (`softland.study.claims.sign_flips_often`) on the rates
# over all trials in `montecarlo.json`, with the ledger's thresholds for 'often' and
# 'partly'. The other half of the claim, '$q_a$ roughly tracks $u_a$' while $q_e$ differs
# from $u_e$, is scored by the mean $|u - q|$ of each channel (`pipeline.tracking`, the
# reading in the ledger: the comparative sense of 'however' decides); the report judges
# it over all of the designed rule's steps, and Fig. 3's panel titles give the shown
# trial's scores. Here the pneumatic error need not be the smaller one: the MPC requests
# $u_a$ beyond conv(Q) (the table above shows such steps), where every rounding error is
# large.
# The slow tuning's trials show no sign flips at the baseline; flips, where they occur,
# come with the fast tuning, which is why the Fig. 3 reading draws from it.

# %%
stored = stored_runs[(rule, tuning)][trial]
match = trial_picks.compare_trials(stored, traj)
assert match["agree"], f"the re-simulated trial differs from the stored one: {match}"
files = load(paths.DATA)
claim = claims.sign_flips_often(files["design"], claims.runs(files["montecarlo"],
                                                            chosen.runs_key))
print("re-simulated trial = stored trial (q equal, x and u within "
      f"{trial_picks.RESIMULATION_TOL:g})" if match["parted_at"] is None else
      f"re-simulated trial = stored trial up to step {match['parted_at']}, where a request "
      f"within {match['u_gap']:.1e} of the stored one was rounded the other way (the Monte "
      "Carlo's MPC warm-starts from the trial before); Fig. 3 shows the stored trial")
print(claim.summary())

# %% [markdown]
# ## Fig. 3

# %%
fig = figure3(stored, case.dt, rule, tuning, trial,  # the Monte Carlo's trial, as counted
              caption=chosen.caption(), tracking=tracking([stored], case.Q))
fig.savefig(paths.figure("fig3"), dpi=150)
fig.savefig(paths.figure("fig3", "pdf"))
plt.show()
