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
# # Your plant: the method on a double integrator, step by step
#
# **What this is.** A tutorial for applying the method of *Robust Soft-Landing Control
# with Quantized Input* to a plant of your own, with the core `softland` library only.
# The plant is the double integrator of the README ("Using the library on your own
# plant"); replace the cells marked **your plant** with your own model, constraints and
# input set, and run the rest unchanged.
#
# **Equations.** The polytopic model (6) $x^+ = A(\xi)x + B(\xi)q$; the rounding rule (7)
# and its error (8)-(9); the SDP (10) for $W^*$; Algorithm 1 for the relaxed input set
# $\mathcal{U}$; the predecessor (12) and Algorithm 2 for the robust control invariant
# set $\mathcal{C}$; the admissible set (13); the MPC (11).
#
# **Claim (Prop. 4 and Sec. 3.3).**
# > Since the invariant set $\mathcal{C}$ is robust to model uncertainty and rounding
# > errors, the model predictive controller and rounding rule will satisfy constraints.
#
# Here: if Algorithm 1 returns (Corollary 2 holds) and Algorithm 2's certificate holds,
# every closed-loop state stays in $\mathcal{C} \subseteq \mathcal{X}$ for every plant in
# the hull of your vertex systems. We check it on sampled plants at the end.

# %% tags=["parameters"]
import matplotlib.pyplot as plt
import numpy as np

from softland import (
    DEFAULT,
    InfeasibleStateError,
    Polytope,
    PolytopicSystem,
    QuantizedController,
    Tuning,
    admissible_set,
    algorithm1,
    algorithm2,
    reduce_cover,
    simulate,
)
from softland.falsify import Falsifier, PlantFamily
from softland.plotting import draw_alpha_curve, draw_histogram, draw_polytope
from softland.rounding import validate_input_set

tol = DEFAULT  # every numerical threshold of the library, each with its reason
SEED = 0  # the sampled plants and initial states of the closed loop
TRIALS, STEPS = 20, 50

# %% [markdown]
# ## 1. Your plant: vertex systems (6), state constraints, finite input set
#
# **Your plant.** Give the discrete-time vertex systems $(A_i, B_i)$ whose convex hull
# contains every realization of your plant (here the input gain is known to ±10 %: two
# vertex systems), the state constraints $\mathcal{X} = \{x : Hx \le k\}$ with $0$ in its
# interior, and the finite set $\mathcal{Q}$ of commands your actuator accepts.

# %%
A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([[0.005], [0.1]])
systems = PolytopicSystem(np.stack([A, A]), np.stack([0.9 * B, 1.1 * B]))
X = Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, 1, 1, 1])  # |x_i| <= 1
Q = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])  # the five admissible commands
print(f"{len(systems)} vertex systems, n = {systems.n}, m = {systems.m}; X has "
      f"{len(X.b)} rows; Q = {Q.ravel().tolist()}")

# %% [markdown]
# The method needs $0 \in \operatorname{int}\operatorname{conv}(\mathcal{Q})$ (Sec. 2.2):
# otherwise some direction of input cannot be rounded both ways. `validate_input_set`
# raises a ValueError saying what is wrong.

# %%
Q = validate_input_set(Q, tol)
print("0 is in the interior of conv(Q)")

# %% [markdown]
# ## 2. Algorithm 1: the relaxed input set U and the weight W*
#
# `algorithm1` solves (10) on $\mathcal{U}_0 = \operatorname{conv}(\mathcal{Q})$, computes
# the error set of the rule with that $W^*$, grows $\mathcal{U}$, and returns the last
# iteration whose error set lies in $\mathcal{E}(W^*)$. If already $\mathcal{U}_0$ fails it
# raises `InfeasibleDesignError`: then the method gives no guarantee for your $\mathcal{Q}$
# (a finer $\mathcal{Q}$, a wider $\mathcal{X}$ or a smaller uncertainty may help).

# %%
result = algorithm1(Q, systems, X, tol)
print(" k | alpha*  | log det W*^-1 | max w'W*w | inside E(W*)")
print("\n".join(f"{it.k:2d} | {it.design.alpha:.4f} | {it.design.logdet_Y:13.4f} | "
                f"{it.max_wWw:9.4f} | {it.contained}" for it in result.history))
print(f"stopped: {result.stop_reason}; returned k = {result.chosen.k}")
print(f"W* = {result.design.W.ravel().round(4).tolist()}, F* = "
      f"{result.design.F.round(4).tolist()}")
print(f"U = [{result.U.vertices.min():.4f}, {result.U.vertices.max():.4f}] "
      f"(conv(Q) = [{Q.min():g}, {Q.max():g}])")
fig, ax = plt.subplots(figsize=(6, 3.2), constrained_layout=True)
draw_alpha_curve(ax, result.design.alpha_curve, result.design.alpha,
                 "line search of (10) at the returned U")
plt.show()

# %% [markdown]
# *Reading the output.* alpha\* is the line-search value of (10) at the optimum; F\* the
# feedback of the invariant ellipsoid (only a certificate, not the controller); a
# `fixed_point` stop means the next U would equal this one. U reaches beyond conv(Q):
# the MPC may request inputs outside the hull, whose rounding errors the design still
# covers.
#
# **The error set (9) and E(W\*).** With one input the error set is an interval and
# $\mathcal{E}(W^*) = [-1/\sqrt{W^*}, 1/\sqrt{W^*}]$; Corollary 2 asks the first inside
# the second. The rule (7) on a few requests:

# %%
E = result.error_set
inside, value = result.design.contains_errors(E.vertices, tol)
radius = 1.0 / np.sqrt(result.design.W[0, 0])
print(f"error set W = [{E.vertices.min():.4f}, {E.vertices.max():.4f}], E(W*) = [{-radius:.4f}, "
      f"{radius:.4f}]; max w'W*w = {value:.4f}, inside: {inside}")
u = np.linspace(result.U.vertices.min(), result.U.vertices.max(), 7)[:, None]
print("u     :", u.ravel().round(3).tolist())
print("q(u)  :", result.rule(u).ravel().tolist())
print("w (8) :", result.rule.error(u).ravel().round(3).tolist())

# %% [markdown]
# ## 3. Algorithm 2: the robust control invariant set C
#
# `reduce_cover` chooses the vertex systems Pre (12) runs on. With few vertex systems,
# keep them all (`D = 0`); with many, keep some and the others are bounded by an
# additive box D (the case study keeps 8 of 44). Algorithm 2 needs a bounded start
# $\Omega_0$: if your $\mathcal{X}$ is unbounded, intersect it with a box first.
# `algorithm2` returns $\mathcal{C}$ with an independent certificate: one LP per vertex of
# $\mathcal{C}$; every slack $\ge 0$ means $\mathcal{C}$ is robust control invariant.
# Here the arguments keep both vertex systems (indices `[0, 1]`) and bound the rest (none)
# over $\mathcal{X} \times \operatorname{conv}(\mathcal{Q})$. The smallest slack is about
# `tol.rci_margin` = 1e-3: Algorithm 2 tightens every row by it, so that is the margin by
# design. $\mathcal{C}$ is a polygon: as many rows (edges) as vertices.

# %%
model = reduce_cover(systems, [0, 1], X, Polytope.from_vertices(Q))
rci = algorithm2(model, X, result.U, E, tol)
cert = rci.certificate
print(f"{len(rci.iterations)} iterations; C: {len(rci.C.b)} rows, "
      f"{len(cert.slack)} vertices (enumerated exactly from its rows; Qhull listed "
      f"{len(rci.C.vertices)}); certificate smallest slack {cert.min_slack:.2e} "
      f"(tol.rci_margin = {tol.rci_margin:g}), holds: {cert.holds}")
fig, ax = plt.subplots(figsize=(6, 3.0), constrained_layout=True)
draw_histogram(ax, cert.slack, "slack of the vertex LP", 0.0, "certificate of C", bins=20)
plt.show()

# %% [markdown]
# ## 4. The admissible set (13) and the MPC (11)
#
# $\mathcal{C}_{x,u}$ holds the pairs $(x, u)$ whose successor stays in $\mathcal{C}$ for
# every vertex system and every rounding error. `QuantizedController` is the controller of
# Sec. 3: the QP (11) on a nominal model (here the vertex systems' mean, the middle gain)
# with $(x_0, u_0) \in \mathcal{C}_{x,u}$, then the rule (7), and a policy where (11) is
# infeasible (the soft QP by default; only possible outside $\mathcal{C}$). The cost
# weights and horizon are yours to tune: they do not affect the guarantee.

# %%
C_xu = admissible_set(rci.C, model, result.U, E, tol)
controller = QuantizedController.build(systems, X, result.U, C_xu,
                                       Tuning(Q=(1.0, 0.1), R=(0.01,), N=10), result.rule)
print(f"C_xu: {len(C_xu.b)} rows in R^{C_xu.dim}; the MPC has {len(controller.mpc.g)} "
      "constraint rows")

# %% [markdown]
# ## 5. The closed loop on sampled plants
#
# `softland.simulation.simulate` runs the controller and a plant you give as
# `plant(k) -> (A, B)`. Each trial draws one gain in $[0.9, 1.1]$ (a plant in the hull of
# the vertex systems) and a start on the boundary region of $\mathcal{C}$ (a vertex of
# $\mathcal{C}$ pulled 5 % towards the origin).

# %%
rng = np.random.default_rng(SEED)
gains = rng.uniform(0.9, 1.1, TRIALS)
starts = 0.95 * rci.C.vertices[rng.integers(len(rci.C.vertices), size=TRIALS)]
trials = [simulate(controller, x0, lambda k, g=g: (A, g * B), STEPS, X=X, C=rci.C,
                   dt=0.1) for x0, g in zip(starts, gains)]
worst = min(t.margin_C.min() for t in trials)
print(f"{TRIALS} trials of {STEPS} steps: smallest margin to C {worst:.4f}, to X "
      f"{min(t.margin_X.min() for t in trials):.4f}; every q in Q: "
      f"{all(np.isin(t.q, Q).all() for t in trials)}")
assert cert.holds and inside, "the design gives no guarantee for this plant"
assert worst >= -1e-9, "a state left C: the guarantee is broken (please report)"

fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
draw_polytope(axes[0], X, facecolor="0.9", edgecolor="0.4", label=r"$\mathcal{X}$")
draw_polytope(axes[0], rci.C, facecolor="tab:green", alpha=0.35, edgecolor="darkgreen",
              label=r"$\mathcal{C}$")
# The trials joined into one line, a NaN row between two trials (so it does not jump).
paths_xy = np.concatenate([np.vstack([t.x, np.full((1, t.x.shape[1]), np.nan)])
                           for t in trials])
axes[0].plot(paths_xy[:, 0], paths_xy[:, 1], color="tab:blue", linewidth=0.6)
axes[0].set_xlabel("$x_1$")
axes[0].set_ylabel("$x_2$")
axes[0].legend(fontsize=8)
axes[0].set_title("closed loop on sampled plants", fontsize=10)
axes[1].step(trials[0].time[:-1], trials[0].u[:, 0], where="post", label="requested $u$")
axes[1].step(trials[0].time[:-1], trials[0].q[:, 0], where="post", linestyle="--",
             label="implemented $q$")
axes[1].set_xlabel("time [s]")
axes[1].legend(fontsize=8)
axes[1].set_title("trial 0: input before and after rounding", fontsize=10)
plt.show()

# %% [markdown]
# ## 6. In your control loop
#
# `simulate` above calls what a deployed controller calls each sample: `step(x)` measures
# nothing itself; it solves (11) at the measured $x$, rounds with (7) and returns the $q$
# to apply, with the relaxed $u$ it came from, how it was obtained and the solve time.
# Outside $\mathcal{C}$ (11) has no solution and the guarantee is gone: the policy
# chosen at construction answers, and says so in the status. `"soft"` (the default) gives
# the input of a soft version of (11) that steers back towards $\mathcal{C}$, `"hold"`
# repeats the last request, and `"raise"` hands `InfeasibleStateError` to you (never a
# silent answer).

# %%
x = 0.5 * rci.C.vertices[0]  # a state inside C
s = controller.step(x)
print(f"x = {x.round(3).tolist()}: u0 = {s.u.round(4).tolist()} ({s.status}, "
      f"{1e6 * s.seconds:.0f} us), apply q = {s.q.tolist()}")
x = np.array([1.5, 1.5])  # outside X, so outside C
s = controller.step(x)
print(f"x = {x.round(3).tolist()}: u0 = {s.u.round(4).tolist()} ({s.status}), apply "
      f"q = {s.q.tolist()}")
strict = QuantizedController(controller.mpc, result.rule, fallback="raise")
try:
    strict.step(x)
except InfeasibleStateError as err:
    print(f"with fallback='raise': {type(err).__name__}: {err}")

# %% [markdown]
# ## 7. Every trajectory, in the worst case
#
# The sampled plants of section 5 show typical behaviour; the certificate covers every
# plant sequence of the cover. A claim about a loop that has no certificate (another rule,
# a plant outside the cover) is checked by searching for a counterexample:
# `softland.falsify.Falsifier` chooses the plant against the loop, once per trial
# (`fixed`: every candidate, then differential evolution in a box) or at every step
# (`varying`: greedy, or a beam of `width` paths), and returns a witness, re-simulated
# through `simulate`, or none. Here the designed loop under its cover has none; the same
# loop under gains down to 0 (outside the cover: the input may do nothing) has one.

# %%
starts = 0.95 * rci.C.vertices[:8]
covered = Falsifier(controller, PlantFamily.cover(systems), X, rci.C, STEPS)
found = [covered.varying(x0, width=3).witness for x0 in starts]
print(f"the cover, a plant per step (beam of width 3) from {len(starts)} states near C's "
      f"boundary: {sum(w is not None for w in found)} witnesses")
assert not any(found), "a witness under the cover: the certificate is broken (please report)"
weak = Falsifier(controller, PlantFamily.box([0.0], [1.1], lambda p: (A, p[0] * B)), X,
                 rci.C, STEPS)
result = weak.fixed(np.array([0.9, 0.9]))
w = result.witness
print(f"gains in [0, 1.1] from x0 = [0.9, 0.9]: witness with gain {w.parameters[0, 0]:g}, "
      f"leaves X at step {w.exit_X_step} (margin {w.worst_margin_X:.3f}), re-simulated: "
      f"{w.repeated}; {result.steps} steps simulated")

# %% [markdown]
# ## What to change for your plant
#
# - **Section 1**: your vertex systems, $\mathcal{X}$ (bounded for Algorithm 2, or cut to
#   a box) and $\mathcal{Q}$. Discretize a continuous model with `softland.systems.zoh`.
#   For a physical parameter box, build a cover that provably contains every realization:
#   the discrete model is not affine in the parameters, so the corners alone are not
#   enough; `softland.study.vehicle.polytopic_cover` is a worked example (it bounds the
#   curvature). Shift coordinates so that your target is the origin, and scale the states
#   to comparable magnitudes: the tolerances are absolute (`rci_margin` tightens every
#   unit-norm row by 1e-3 in your units).
# - **Soft landing** (the paper's problem) is a choice of $\mathcal{X}$: its cone (4)-(5)
#   bounds the velocity by the distance to go; `softland.study.case_study.CaseStudy.X`
#   builds it for the vehicle.
# - **Size**: the polytopes grow with the state dimension (here 2-D: tens of rows; the
#   vehicle's 3-D $\mathcal{C}$ has hundreds of facets and its $\mathcal{C}_{x,u}$ over a
#   thousand rows); beyond n = 4 expect Algorithm 2's projections to dominate.
# - **If it fails**: `InfeasibleDesignError` from Algorithm 1 (no $W^*$ for this
#   $\mathcal{Q}$: refine $\mathcal{Q}$, widen $\mathcal{X}$ or shrink the uncertainty);
#   Algorithm 2 not converging within `max_iterations` (default `rci_max_iterations`), a C
#   whose facets outgrow `rci_max_facets_coarse`, or a certificate that does not hold (a
#   bigger `rci_margin`, fewer kept systems with a box D); `Tuning` refuses
#   weights without a stabilizing DARE. `softland.exact.exact_certificate` rechecks a
#   certificate in rational arithmetic.
# - **Section 3**: with many vertex systems, keep a few in `reduce_cover` and let the box
#   D bound the rest.
# - **Section 4**: the tuning and the nominal model.
# - The thresholds are `softland.tolerances.Tolerances`; `dataclasses.replace(DEFAULT,
#   ...)` changes one.
