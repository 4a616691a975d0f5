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
# **Figure.** Fig. 2 of *Robust Soft-Landing Control with Quantized Input*: position
# against velocity of the closed-loop trials over the projected state constraints
# $\mathcal{X}$ (4)-(5) and the projected invariant set $\mathcal{C}$; (a) with the
# designed rule $W^*$, (b) with the naive rule $W = I$.
#
# **Equations.** The predecessor (12)
# $\mathrm{Pre}(\Omega) = \{x : \exists u \in \mathcal{U},\ A_i x + B_i u - B_i w \in
# \Omega\ \forall i, \forall w \in \mathcal{W}\}$; Algorithm 2,
# $\Omega_{k+1} = \mathrm{Pre}(\Omega_k) \cap \Omega_k$ from $\Omega_0 = \mathcal{X}$;
# Prop. 4; the admissible set (13) $\mathcal{C}_{x,u}$; the MPC (11) with
# $(x_0, u_0) \in \mathcal{C}_{x,u}$ (11d), followed by the rule (7).
#
# **Claims (Sec. 4).**
# > Despite the model mismatch and input rounding, the controller was able to keep the
# > state of the vehicle inside the state constraints as shown in Figure 2(a).
#
# > [With the naive rule $W = I$:] For every trajectory simulated using this rounding
# > rule, the closed-loop trajectory violated the constraints.
#
# Whether each claim reproduces here is printed just before the figure, with the report's
# rules (`softland.study.claims`).
#
# Every number below is computed by the `softland` library: here, or, for Algorithm 2 and
# the exact recheck of its certificate (minutes on a case with a small dt), by the
# pipeline that wrote the case's `design.json`, which this notebook loads; the certificate
# of $\mathcal{C}$ is checked again here. Expensive calls go through
# `softland.study.cache.cached`: the Fig. 1 notebook's calls are loaded, not redone.
#
# **Case.** `SOFTLAND_CASE` names the case study (`softland.study.cases`, one of
# `softland.study.paths.CASES`): `baseline` (default, the ledger's values; data in
# `figures/data/`, figure `figures/fig2.png`), or an atlas case drawn from
# `figures/data/atlas.json`: `paper_like` (the paper-like configuration) or the picks of the
# three figure selection rules, `fig2_as_printed`, `fig3_as_printed` and `every_claim`
# (data in `figures/data/<case>/`, figure `figures/<case>/fig2.png`). Run
# `python -m softland.study pipeline --case <case>` first.

# %% tags=["parameters"]
import matplotlib.pyplot as plt
import numpy as np

from softland import (
    DEFAULT,
    Polytope,
    QuantizedMPC,
    admissible_set,
    certify,
    margin,
    reduce_cover,
)
from softland.plotting import draw_histogram, draw_history
from softland.study import cases, claims
from softland.study.cache import cached, memoized
from softland.study.closed_loop import initial_states
from softland.study.design import design_for, relaxed_input_set
from softland.study.figures import fig2_counts, figure2, tuning_labels
from softland.study.montecarlo import run
from softland.study.report import load
from softland.study.summary import summarize
from softland.study.trials import tunings
from softland.study.vehicle import (
    RATIO_BOX_CORNERS,
    discrete_model,
    nominal_model,
    phase_plane,
    polytopic_cover,
    sample_parameters,
)

chosen = cases.selected()  # $SOFTLAND_CASE (default 'baseline'): one of paths.CASES
# The expensive steps computed once per distinct input, then loaded (softland.study.cache):
# the Fig. 1 notebook's calls are loaded here, not redone.
polytopic_cover, certify, admissible_set, run = map(
    memoized, (polytopic_cover, certify, admissible_set, run))
# The ledger (every value with unit, equation and reason) and the case's files
# (paths.DATA, paths.DESIGN, paths.figure(...)) under the names of softland.study.paths.
case, paths = chosen.study, chosen.paths
tol = DEFAULT  # every numerical threshold, with its reason
print(f"case {chosen.name!r}" + (f" (atlas row {chosen.atlas_id})" if chosen.atlas_id else "")
      + f": data in {paths.DATA}, figures in {paths.FIGURES}")
TRIAL_STEPS = 30  # steps of the one trial simulated below (15 s at the baseline's dt)
SHOWN_STEPS = 8  # of which these are written out, from the first unsaturated request
print(f"{case.monte_carlo.trials} trials per (rule, tuning), seed {case.monte_carlo.seed}, "
      f"horizon N = {case.horizon}, "
      f"starts in y0 in {case.monte_carlo.start_positions} m; tunings (diagonal state weight on "
      "[y, y', x_q], diagonal input weight on [u_e, u_a]):",
      {k: {"state": t.Q, "input": t.R} for k, t in tunings(case).items()})

# %% [markdown]
# ## 1. Inputs from Fig. 1: the cover (6), U, W* and the error set (9)

# %%
cover = polytopic_cover(case, tol)
alg1 = relaxed_input_set(case, cover, tol, cached)  # U_k as the ledger's relaxed_input says
print(f"{len(cover)} vertex systems; U with {len(alg1.U.vertices)} vertices; error set W with "
      f"{len(alg1.error_set.vertices)} vertices")

# %% [markdown]
# ## 2. `reduce_cover`: the systems Pre (12) runs on
#
# Pre over all 44 vertex systems is slow; we keep the 8 at the corners of the ratio box
# and bound what the others add by an additive box $D$ (an LP per dropped system, then
# support functions over $\mathcal{X}_{rci}$ and $\operatorname{conv}(\mathcal{Q})$).
# $\mathcal{X}$ is unbounded, so Algorithm 2 starts from $\mathcal{X}_{rci}$, $\mathcal{X}$
# cut to a box (ledger values `rci_y_min`, `rci_xq_max`).

# %%
reduced = reduce_cover(cover, RATIO_BOX_CORNERS, case.X_rci, Polytope.from_vertices(case.Q))
print(f"kept {len(reduced.systems)} of {len(cover)} systems; D = "
      f"{np.array2string(reduced.D, precision=2)}; largest residual entry "
      f"{reduced.max_residual:.2e}")

# %% [markdown]
# ## 3. Algorithm 2 and its certificate (Prop. 4)
#
# The iteration stops when every vertex of $\Omega_k$ satisfies the rows of
# $\Omega_{k+1}$ to within `tol.rci_stop`. It is capped by a look-ahead in seconds (the
# ledger's `rci_horizon` over dt); an $\Omega_k$ with more than `tol.rci_max_facets`
# facets restarts with coarser settings (`coarse` below, and the margin, say which).
# The pipeline ran it (`python -m softland.study pipeline`, through `design_for`):
# `design.json` is reused while its input hash (the case's values, the tolerances and
# the code that computes the design) matches, and `--force` recomputes it. Its record is
# shown here: `gap` is how far the vertices of $\Omega_k$ lie outside $\Omega_{k+1}$
# (the stopping measure), `step` how the lifted polytope was found (`full`: one
# intersection of all its rows; `cut`: the previous one cut by the new rows; `kept`).
#
# The certificate is independent of the iteration, and is recomputed here on the loaded
# $\mathcal{C}$: one LP per vertex of $\mathcal{C}$ that finds $u \in \mathcal{U}$
# keeping every successor (each kept system, the worst $w \in \mathcal{W}$, the box $D$)
# in $\mathcal{C}$ with the largest slack; $\mathcal{C}$ is robust control invariant iff
# every slack is $\ge 0$.

# %%
design = design_for(case, tol, paths.DESIGN)  # the pipeline's design, by its input hash
record = design.raw["algorithm2"]
print(" k | facets | vertices | gap      | step")
print("\n".join(f"{it['k']:2d} | {it['facets']:6d} | {it['vertices']:8d} | {it['gap']:.2e} | "
                f"{it['method']}" for it in record["per_iteration"]))
C = design.C
cert = certify(C, reduced, alg1.U, alg1.error_set, case.X_rci, tol)  # Prop. 4, here
print(f"C: {len(C.b)} facets, {len(C.vertices)} vertices listed by Qhull (margin "
      f"{record['margin']:g}{', coarse settings' if record['coarse'] else ''}); certificate "
      f"here: smallest slack {cert.min_slack:.2e} over all {len(cert.slack)} vertices "
      f"({cert.enumeration['method']}), C in X slack {cert.X_slack:.1e}, holds: {cert.holds}")
print("Qhull's list against the exact vertex set:", cert.listing)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.4), constrained_layout=True)
draw_history(axes[0], record["per_iteration"], "k", ("facets", "vertices"),
             "Algorithm 2: size of Omega_k", log=True)
draw_histogram(axes[1], cert.slack, "slack of the vertex LP", 0.0,
               "certificate: one LP per vertex of C")
plt.show()

# %% [markdown]
# The certificate's vertices come from an exact enumeration of $\mathcal{C}$'s rows, not
# from Qhull's list, which misses vertices that nearly coincide or sit on a nearly
# straight edge (`cert.listing`: `missed`, and `missed_apart` for those far from any
# listed one). Its LPs are floating point.
# `softland.exact.exact_certificate` redoes the check in exact rational arithmetic (the
# pipeline ran it on the certificate's vertices and inputs; its record is printed): every
# number converted exactly, the vertex set enumerated again (its own adjacency pivots),
# each vertex's input checked in $\mathcal{U}$ and for every successor. `invariant` is
# its verdict: $\mathcal{C}$ is proven robust control invariant (for the kept systems
# and $D$), and `reason` says why not. Apart from it, `listed_complete` says whether the
# certificate's vertex list is the exact vertex set, and `inputs_pulled_into_U` counts
# the float LP inputs that meet $\mathcal{U}$ only to the LP's feasibility tolerance,
# ~1e-9, and are moved towards the centre of $\mathcal{U}$ by the least power of two
# that puts them exactly inside (a relative move of at most 2^-k, k <= 52).

# %%
exact = design.exact_certificate
print({k: v for k, v in exact.items() if k in (
    "invariant", "reason", "min_slack", "vertices", "listed_complete", "missing_vertices",
    "inputs_pulled_into_U", "in_X", "notes")})

# %% [markdown]
# ## 4. The admissible set (13)
#
# $\mathcal{C}_{x,u}$: the pairs $(x, u)$ whose successor is in $\mathcal{C}$ for every
# kept system and every $w \in \mathcal{W}$, intersected with $\mathcal{C} \times
# \mathcal{U}$ (irredundant). The MPC constrains $(x_0, u_0)$ to it (11d).

# %%
C_xu = admissible_set(C, reduced, alg1.U, alg1.error_set, tol)
print(f"C_xu: {len(C_xu.b)} rows in R^{C_xu.dim}, {len(C_xu.vertices)} vertices")

# %% [markdown]
# ## 5. One trial, step by step
#
# Trial 0 of the Monte Carlo with the slow tuning: its initial state in $\mathcal{C}$ and
# its true parameters are drawn as the Monte Carlo draws them. At every step the MPC
# solves (11) on the nominal model and returns $u_0$; the rule (7) rounds it to
# $q \in \mathcal{Q}$; the true plant moves. The margins are the signed distances to
# $\mathcal{X}$ and $\mathcal{C}$ (negative: outside). The first steps of a landing
# request more than any command gives (u outside conv(Q): every rule rounds them to the
# same corner), so the table starts at the first request inside conv(Q), where the rule
# decides; the rows before it are counted, not printed.

# %%
A_nom, B_nom = nominal_model(case)
mpc = QuantizedMPC(A_nom, B_nom, case.X, alg1.U, C_xu, tunings(case)["slow"])
x = initial_states(case, C, np.random.default_rng(case.monte_carlo.seed),
                   case.monte_carlo.trials)[0]
p = sample_parameters(case, np.random.default_rng([case.monte_carlo.seed, 0]), 1)[0]
A_true, B_true = discrete_model(case, *p)
print("true (m, b, k_a, k_e) =", np.round(p, 3).tolist())
print(" k | x = (y, y', x_q)           | u0              | q            | w               "
      "| margin X | margin C")
steps, shown_from = [x], None
conv_q = Polytope.from_vertices(case.Q)
for k in range(TRIAL_STEPS):  # the documented step-by-step loop: the library's calls only
    u0 = mpc.step(x).u0
    q = alg1.rule(u0[None])[0]
    if shown_from is None and conv_q.contains(u0[None])[0]:
        shown_from = k
        if k:
            print(f"   (steps 0-{k - 1}: u outside conv(Q), rounded to a corner of Q)")
    if shown_from is not None and k < shown_from + SHOWN_STEPS:
        print(f"{k:2d} | ({x[0]:+8.3f}, {x[1]:+6.3f}, {x[2]:+6.3f}) | ({u0[0]:+.3f}, "
              f"{u0[1]:+.3f}) | ({q[0]:+.0f}, {q[1]:+.1f}) | ({u0[0] - q[0]:+.3f}, "
              f"{u0[1] - q[1]:+.3f}) | {margin(case.X, x)[0]:8.3f} | {margin(C, x)[0]:8.3f}")
    x = A_true @ x + B_true @ q
    steps.append(x)

# %% [markdown]
# ## 6. The Monte Carlo
#
# Every (rule, tuning) pair sees the same seeded trials (trial $i$ draws from
# `np.random.default_rng([seed, i])`). It runs on the design the pipeline stored in the
# case's `design.json` (`design_for` loads it when its input hash matches), so the
# counts can be compared with the case's `montecarlo.json`; the design must equal the
# live one above. Columns: trials that violated X or left C at some step, of the former
# those that ran away (beyond X by more than the ledger's `visible_violation` at their
# end) and the other crossings' worst distance outside X in metres (position moved) and
# in m/s (velocity moved) apart (`violations.edge_crossings`); `fallback`
# steps, where (11) was infeasible (outside C) and the soft QP of `QuantizedMPC.fallback`
# gave the input; `corrected` steps, where no solver's answer passed the checks at a
# feasible state and an admissible input was used instead; `landed`, trials that
# reached the target set.

# %%
# The realization the atlas scored the case with: parameters fixed per trial, or redrawn
# every step (`chosen.time_varying`; the baseline's Fig. 2 has them fixed).
runs = run(design, case, time_varying=chosen.time_varying)
rows = [r.to_json() for r in summarize(runs, case.judging.visible_violation, case.X)]
print("rule      tuning | violated X (ran away; edge: worst m, m/s) | left C | fallback | "
      "corrected | landed  | mean time [s]")
# A distance "-": no shift of that coordinate alone re-enters X from the crossings' states.
dist = [{k: "-" if r[k] is None else f"{r[k]:.2f}"
         for k in ("worst_position_m", "worst_velocity_m_per_s")} for r in rows]
print("\n".join(f"{r['controller']:9} {r['tuning']:6} | {r['violated_X']:4d}/{r['trials']:<4d}"
                f"({r['ran_away']:3d}; {d['worst_position_m']:>6} m, "
                f"{d['worst_velocity_m_per_s']:>5} m/s) | "
                f"{r['left_C']:3d}/{r['trials']:<3d}| {r['fallback_steps']:8d} | "
                f"{r['corrected_steps']:9d} | {r['reached_target']:3d}/{r['trials']:<3d} | "
                f"{r['mean_time_to_target'] or float('nan'):.1f}" for r, d in zip(rows, dist)))

# %% [markdown]
# ## 7. The claims, from the numbers the report uses
#
# The report reads `design.json` and `montecarlo.json`; the live results above must be
# those numbers, and the verdicts are the report's rules (`softland.study.claims`). A
# claim that does not reproduce is printed as such, not asserted true.

# %%
files = load(paths.DATA)
d, mc = files["design"], files["montecarlo"]
assert np.allclose(design.W_star, alg1.design.W, rtol=0, atol=1e-8)
assert np.allclose(design.reduced.D, reduced.D, rtol=0, atol=1e-8)
# The certificate recomputed here on the loaded C is the pipeline's.
assert abs(cert.min_slack - d["algorithm2"]["certificate"]["min_slack"]) <= 1e-8
assert len(cert.slack) == d["algorithm2"]["certificate"]["vertices"]
assert exact["invariant"] and cert.holds
assert np.allclose(design.C_xu.b, C_xu.b, rtol=0, atol=1e-8)
first = run(design, case)[("designed", "slow")][0]  # fixed parameters, as above
n = min(len(steps), len(first.x))  # the Monte Carlo's trial stops at the target
assert np.allclose(np.array(steps)[:n], first.x[:n], rtol=0, atol=1e-9), \
    "the step-by-step trial is not the Monte Carlo's trial 0"
counted = ("trials", "violated_X", "left_C", "reached_target", "fallback_steps",
           "corrected_steps", "sign_flip_fraction")
assert [{k: r[k] for k in counted} for r in rows] == [
    {k: r[k] for k in counted} for r in mc[chosen.runs_key]], \
    "live Monte Carlo != montecarlo.json"
print("live W*, D, C's certificate, C_xu and Monte Carlo = design.json and montecarlo.json; "
      "the step-by-step trial = the Monte Carlo's trial 0")
shown_runs = claims.runs(mc, chosen.runs_key)
print("\n".join(c.summary() for c in (claims.invariant_set_certified(d),
                                       claims.designed_rule_keeps_constraints(shown_runs),
                                       claims.naive_rule_violates(shown_runs))))

# %% [markdown]
# ## Fig. 2
#
# The trials of the Monte Carlo above over the projected $\mathcal{X}_{rci}$ and
# $\mathcal{C}$; samples outside $\mathcal{X}$ are crossed (magenta), samples outside
# $\mathcal{C}$ circled, and each title counts, per tuning, the trials that left either
# (the counts of `montecarlo.json`, checked below). $\mathcal{C}$
# lives in $(y, \dot y, x_q)$: a sample outside it can project inside the green region
# (its filter state $x_q$ is the coordinate that leaves). The axes are the baseline's
# for the baseline, and fit the trajectories for another case (`Case.fig2_limits`).

# %%
shown = ("trials", "violated_X", "left_C")
assert {(r["controller"], r["tuning"]): {k: r[k] for k in shown}
        for r in mc[chosen.runs_key]} == fig2_counts(runs), \
    "Fig. 2's per-tuning counts are not montecarlo.json's"
xlim, ylim = chosen.fig2_limits(runs)
fig = figure2(runs, *phase_plane(case.X_rci, C), xlim=xlim, ylim=ylim,
              labels=tuning_labels(case), caption=chosen.caption())
fig.savefig(paths.figure("fig2"), dpi=150)
fig.savefig(paths.figure("fig2", "pdf"))
plt.show()

# %% [markdown]
# ## Fig. 2 in the worst case
#
# The Monte Carlo above draws one plant per trial, uniformly in the parameter box. The
# worst-case search (`softland.study.worst_case`, run by the pipeline into
# `worst_case.json`) starts from the same initial states and chooses the plants against
# each rule: per step, among the box's corners (greedy and beam search), and once per
# trial (corners, then differential evolution inside the box). Here each start is
# re-simulated (`worst_case.replay`, through the Monte Carlo's `simulate`) under the plants
# the adversary found against that rule: its witness where it left X, else its closest
# approach to leaving C. W* stays in C under every one of them (the certificate says it
# must); W = I leaves X from the starts the table of the report counts. A trial stops at
# its first state outside X (a state that has left X may run away: its distance would
# only grow with the trial). Drawn for the baseline only: the atlas's cases do not run the
# search.

# %%
wc = load(paths.DATA).get("worst_case") if chosen.name == "baseline" else None
if wc is None:
    print("no worst case for this case (the pipeline runs it at the baseline)")
else:
    from softland.study import worst_case

    worst = worst_case.replay(design, case, wc, "varying")
    counts = fig2_counts(worst)
    # (rule, tuning): (witnesses outside X re-simulated here, in worst_case.json)
    both = {(r["controller"], r["tuning"]): (counts[(r["controller"], r["tuning"])]
                                             ["violated_X"], r["witness_X"])
            for r in wc["rows"] if r["reading"] == "varying"}
    print("witnesses outside X, re-simulated here and in worst_case.json, of "
          f"{wc['starts']} starts:", both)
    assert all(here == there for here, there in both.values()), "a witness did not re-simulate"
    fig = figure2(worst, *phase_plane(case.X_rci, C), xlim=xlim, ylim=ylim,
                  labels=tuning_labels(case),
                  caption=f"{chosen.caption()}\nFig. 2 in the worst case: the plant per step "
                          "chosen against each rule (box corners), from the Monte Carlo's starts")
    fig.savefig(paths.figure("fig2_worst_case"), dpi=150)
    plt.show()
