"""The readings of the paper's text: every typo fixed, gap filled and ambiguity resolved,
with its reason (the ledger's one place for them, beside the values in
:class:`softland.study.case_study.CaseStudy`).

Documentation only: no computation reads it, so the atlas's code version
(:func:`softland.study.atlas.version`) does not hash this file, and a new reading
does not reset the atlas's stored rows.
"""

from __future__ import annotations

#: Readings of the paper's text, with the reason. ``kind`` is 'typo' (the text as printed
#: is wrong and we say what it should read), 'gap' (the paper leaves a choice open and we
#: make it) or 'ambiguity' (the text admits several readings and we pick one).
READING_KINDS = ("typo", "gap", "ambiguity")

#: The readings themselves (see :data:`READING_KINDS`).
READINGS: tuple[dict[str, str], ...] = (
    {
        "kind": "typo",
        "passage": "eq. (14a)/(14b): input columns [1/tau_a, 0] and [0, k_e]",
        "reading": "B_q = [0, 1/tau_a], D_q = [k_e, 0]: the pneumatic command q_a is filtered, "
                   "the electric command q_e acts directly",
        "reason": "the text calls the pneumatic actuator slow and the electric one fast, and "
                  "Fig. 3 shows q_a tracking u_a; as printed the fast actuator would be filtered",
    },
    {
        "kind": "typo",
        "passage": "Sec. 4: 'full-braking q_e = -1' in the list of pneumatic settings",
        "reading": "q_a = -1",
        "reason": "the sentence lists the five pneumatic settings; Q is {-1,0,1} x {-1,...,1}",
    },
    {
        "kind": "gap",
        "passage": "eq. (3): A = [[A_m, B_m C_q], [0, A_q]], B = [B_m D_q; B_q] from separately "
                   "discretized subsystems",
        "reading": "exact zero-order hold of the continuous cascade (1)+(2)",
        "reason": "composing separately discretized blocks ignores that the filter state moves "
                  "within a sample; the exact ZOH is what a held command produces and what the "
                  "simulated plant does",
    },
    {
        "kind": "gap",
        "passage": "eq. (6): vertex systems (A_i, B_i) whose hull covers every realization",
        "reading": "a constructed cover (vehicle.polytopic_cover) that provably contains the "
                   "ZOH of every parameter in the box, not the ZOH models of the box vertices",
        "reason": "the ZOH is nonlinear in b/m; the hull of the ZOH models of the 16 "
                  "parameter-box vertices misses most realizations (92 % of samples, by up "
                  "to 1.2e-6 in an entry of size 0.01-1)",
    },
    {
        "kind": "typo",
        "passage": "problem (10b)-(10d) as printed (garbled blocks, K* in (10c)/(10d))",
        "reading": "S-procedure LMI [[(1-a)X, 0, (AX+BZ)'], [0, aY, (BY)'], [AX+BZ, BY, X]] >= 0 "
                   "per vertex; h'Xh <= k^2 per state half-space; [[k^2, h'Z], [Z'h, X]] >= 0 per "
                   "input half-space; K* = K^2",
        "reason": "this is the standard ellipsoidal invariance condition for x+ = (A+BF)x + Bw, "
                  "x'Px <= 1, w'Ww <= 1, written in X = P^-1, Y = W^-1, Z = F X (Theorem 1)",
    },
    {
        "kind": "typo",
        "passage": "Minkowski function Phi(w) = ||w||_{W*}^2",
        "reading": "the gauge is ||w||_{W*} (no square); the rounding rule is unchanged because "
                   "argmin of a norm and of its square coincide",
        "reason": "a gauge is positively homogeneous of degree one",
    },
    {
        "kind": "typo",
        "passage": "Algorithm 1: 'until W_k not in E(W_k*); U = U_k'",
        "reading": "return the last U_k that passes W_k in E(W_k*); also stop at a fixed point "
                   "or an iteration cap; raise if U_0 already fails",
        "reason": "as printed it returns the U of the failing iteration, for which Corollary 2 "
                  "gives no guarantee",
    },
    {
        "kind": "ambiguity",
        "passage": "Theorem 1: input constraint F* E(P*) in conv(U)",
        "reading": "U is a polytope (convex), so conv(U) = U",
        "reason": "Algorithm 1 only produces convex U_k",
    },
    {
        "kind": "gap",
        "passage": "rounding rule (7) on a tie between two points of Q",
        "reading": "the point listed first in Q wins",
        "reason": "deterministic; ties have measure zero and both choices lie in the error set",
    },
    {
        "kind": "gap",
        "passage": "Algorithm 2: Omega_0 = X, with X unbounded (a wedge times a free filter state)",
        "reading": "Omega_0 = X_rci, X cut at y >= rci_y_min and |x_q| <= rci_xq_max",
        "reason": "the predecessor iteration needs bounded polytopes; an RCI set of a subset of "
                  "X is RCI for X",
    },
    {
        "kind": "gap",
        "passage": "Pre (12) over all vertex systems i in I",
        "reading": "Pre over the 8 systems at the corners of the ratio box, with the other cover "
                   "systems bounded by an additive box D (invariance.reduce_cover); the "
                   "certificate is also checked against all 44 systems in the tests",
        "reason": "the 36 curvature systems differ by ~1e-6 and made Qhull's facets explode; "
                  "the residual box (~7e-5 m, m/s) keeps the guarantee exact",
    },
    {
        "kind": "gap",
        "passage": "Algorithm 2: 'until Omega_{k+1} = Omega_k'",
        "reading": "every Pre row tightened by tolerances.rci_margin, facets merged at "
                   "rci_merge, stop when Omega_k lies within rci_stop of Omega_{k+1}; the "
                   "result is returned only if the vertex-LP certificate holds; the "
                   "iteration is capped by a look-ahead in seconds (CaseStudy.rci_horizon), "
                   "and an Omega_k past rci_max_facets facets restarts with margin, merge "
                   "and stop rci_coarse times larger",
        "reason": "exact equality is never met in floating point; the margin makes the "
                  "approximate fixed point exactly invariant (a vertex within the stop of "
                  "Omega_{k+1} has successors inside it when the margin exceeds the stop), "
                  "and the certificate proves it; the paper gives no cap, and at small dt "
                  "the facets, hence Qhull's cost, grow with every iteration",
    },
    {
        "kind": "typo",
        "passage": "C_xu, last display of Sec. 3.3 (H_C A_i x + H_C B_i u <= K_C)",
        "reading": "definition (13): the rounding-error margin max_w(-H_C B_i w) (and h_D) is "
                   "subtracted; the set is intersected with C x U",
        "reason": "the display drops the error term that (13) has; x0 in C and u0 in U are "
                  "required by (11c) anyway and make the set bounded",
    },
    {
        "kind": "typo",
        "passage": "Fig. 2: 'the projected maximal robust control invariant set C'",
        "reading": "the (non-maximal) RCI set of Algorithm 2, projected onto (y, y')",
        "reason": "Remark 1 says C is not maximal; it is also computed with a margin",
    },
    {
        "kind": "ambiguity",
        "passage": "(11a): terminal weight P",
        "reading": "P is the DARE solution of the nominal model for the tuning's Q and R, not "
                   "the P* of problem (10)",
        "reason": "P* shapes an invariant ellipsoid (x'P*x <= 1), it is not a cost-to-go",
    },
    {
        "kind": "ambiguity",
        "passage": "(11c): x_k in X",
        "reading": "for k = 1..N (x_0 is the measured state)",
        "reason": "x_0 is data, its membership is decided by (11d)",
    },
    {
        "kind": "gap",
        "passage": "Sec. 4: true parameters 'randomly generated from the set of possible "
                   "parameters'",
        "reading": "uniform in the intervals, fixed per trial; a second Monte Carlo redraws "
                   "them every step (time-varying xi)",
        "reason": "the paper names no distribution; uniform is the least informative, and "
                  "the time-varying mode exercises the LPV model (6)",
    },
    {
        "kind": "gap",
        "passage": "model uncertainty in (m, b, k_a, k_e), Sec. 4",
        "reading": "the cover is built on the box of the ratios b/m, k_a/m, k_e/m, which "
                   "contains every (m, b, k_a, k_e) of the intervals",
        "reason": "the continuous dynamics depend only on these ratios; the box forgets that "
                  "all three share m (conservative, and simple to cover exactly)",
    },
    {
        "kind": "gap",
        "passage": "Fig. 3: 'the input trajectories versus time for one simulation trial'",
        "reading": "the designed-rule trial of the fast tuning whose sign-flip rate is the "
                   "median over its trials (lower median on ties, then the lowest index), "
                   "for the baseline as for every case (the selection rules of the paper's "
                   "figures)",
        "reason": "the paper names no trial or tuning; one rule for every case, written "
                  "before the cases were drawn. Not the slow tuning: it requests u_a "
                  "outside conv(Q) too (|u_a| > 1), but none of its designed-rule trials in "
                  "the baseline Monte Carlo flips q_e, so its median trial would show no flip"
    },
    {
        "kind": "ambiguity",
        "passage": "Sec. 4 on Fig. 3: q_e 'often has a different sign' than u_e",
        "reading": "'often' means in at least the ledger's often_fraction of the steps with "
                   "u_e != 0 (reproduced), 'partly' from sometimes_fraction; counted over all "
                   "trials of the designed rule, per tuning",
        "reason": "the paper gives no number (the ledger gives the reason for ours)",
    },
    {
        "kind": "typo",
        "passage": "prose: 'ensuring the the velocity' (Sec. 1), 'will chose', 'two difference "
                   "tunings', 'the implement input' (Sec. 4)",
        "reading": "'the velocity', 'will choose', 'two different tunings', 'the implemented "
                   "input'",
        "reason": "spelling only; no effect on the method",
    },
    {
        "kind": "gap",
        "passage": "Sec. 4 prints no parameter of its case study; Fig. 2(b) and Fig. 3 hold "
                   "for the paper's (unknown) ones",
        "reading": "a 'paper-like' configuration of the claim atlas (softland.study.atlas) is "
                   "one in which every claim of the paper is reproduced by the rules of "
                   "softland.study.claims: W in E(W*), C certified, no trajectory of the "
                   "designed rule leaves X, every trajectory of the naive rule leaves X (at "
                   "all: the primary metric), and q_e has the opposite sign of u_e in at "
                   "least often_fraction of the steps; among those, the one nearest to the "
                   "ledger baseline in normalized distance (each continuous dimension mapped "
                   "to [0, 1] on its atlas scale, log or linear; a factor counts 1 when its "
                   "level differs). If none qualifies, the report shows the configuration "
                   "with the fewest claims missed (then nearest) and names what it misses. "
                   "Added on 2026-12-16 with 94-109 of 266 rows seen: if the configuration so "
                   "chosen is the baseline's own (the same CaseStudy), no second case study "
                   "is drawn (softland.study.cases raises CaseNotAvailableError, nox -s "
                   "figures skips it) and the report says so",
        "reason": "written before the atlas ran, so the selection cannot follow the results; "
                  "nearest to the baseline keeps every other choice of the ledger; the "
                  "addition selects nothing, it only avoids redrawing the baseline's figures "
                  "under another name",
    },
    {
        "kind": "gap",
        "passage": "Sec. 4: where, if not at the paper's unknown parameters, Fig. 2(b) and "
                   "Fig. 3 would look as printed",
        "reading": "besides the paper-like configuration, the report lists for each claim of "
                   "the paper the designed atlas configuration nearest to the baseline (the "
                   "same normalized distance) in which that claim is reproduced, and which of "
                   "the paper's claims it misses there (atlas.nearest_reproducing); it selects "
                   "nothing (no figure or case follows from it)",
        "reason": "written after a look at 94-109 of the 266 rows (2026-12-16), in "
                  "which no configuration reproduced every claim and the closest by the rule "
                  "above was the baseline itself: then the rule names the baseline, which says "
                  "nothing about where the missing claims do hold; a description of the "
                  "nearest evidence per claim answers that without choosing a case",
    },
    {
        "kind": "gap",
        "passage": "Fig. 2(b) and Fig. 3: the paper's figures, where the atlas finds their "
                   "claims",
        "reading": "three selection rules, each over the designed and simulated atlas rows "
                   "(Sobol points and named rows), ties broken by the normalized distance "
                   "to the baseline (as for the paper-like configuration), then by id: "
                   "(a) 'Fig. 2 as printed': among the rows where W* keeps X in every trial "
                   "of both tunings, the one where W = I crosses X's edge visibly (by more "
                   "than visible_violation) in the most trials, runaways (trials that end "
                   "beyond X by more than visible_violation) not counted as crossings; "
                   "(b) 'Fig. 3 as printed': among the rows where W* keeps X in every "
                   "trial, the one where W*'s sign-flip fraction (the larger tuning's) is "
                   "largest, its Fig. 3 trial chosen by the Fig. 3 reading; (c) 'every "
                   "claim': the rows that reproduce every claim under the most permissive "
                   "reading of the readings map (atlas.readings_map: the reading with the "
                   "most such rows; among equally many, the ledger's reading of 'the "
                   "constraints' first, then the higher 'often', then the opposite sign), "
                   "the nearest to the baseline drawn. The baseline's own Fig. 3 trial "
                   "follows the Fig. 3 reading too. Each is drawn beside the baseline with "
                   "one line: which claim it shows, which it misses",
        "reason": "written on 2026-12-19, after the atlas's rows and their counts were "
                  "seen, but before any of these "
                  "cases was drawn or its trials looked at; the rules name what each "
                  "figure must show (a visible edge crossing, not a runaway; the most "
                  "flips; every claim), so the choice follows the claim and not the look "
                  "of a plot. The baseline's first seeded slow trial shows 0 % flips and "
                  "cannot illustrate Fig. 3's claim. Rule (c) ranges over the Monte "
                  "Carlo's readings only: the worst-case readings of 'every trajectory', "
                  "added on 2026-12-22, came after it and do not enter the selection",
    },
    {
        "kind": "gap",
        "passage": "Sec. 4: the baseline's X_rci bound |x_q| <= 1.5 and gamma_max = 0.6 1/s, "
                   "which look unphysical (|x_q| <= 1 is invariant under "
                   "commands in [-1, 1]; 0.6 1/s allows 31 m/s at 50 m)",
        "reading": "the baseline keeps 1.5 and 0.6; the physical values are atlas rows "
                   "('|x_q| <= 1.0', 'gamma_max = 0.2'), and the Sobol design spans gamma_max "
                   "0.1-0.9 1/s (gamma_min times gamma_ratio), a superset of "
                   "0.12-0.6. Decided on 2026-12-17, with 208 of 266 rows stored, in which "
                   "both rows reproduce the same claims of the paper as the baseline ("
                   "'|x_q| <= 1.0' also loses the baseline's partial 'W = I leaves C')",
        "reason": "a revised baseline would reset every committed figure and the atlas (its "
                  "task hashes the ledger) for a change that moves no verdict of the paper's "
                  "claims in those rows; the report lists the rows beside the baseline so "
                  "that the reader sees it. Sampling the ratio keeps every point a valid cone "
                  "(gamma_max > gamma_min)",
    },
    {
        "kind": "gap",
        "passage": "the atlas's question: 'the fractions of the space in which each claim holds'",
        "reading": "the fraction over the Sobol points only (the 10 named rows sit at or near "
                   "the baseline and would weight it); each claim out of the points that "
                   "decide it: a failed design counts as 'not reproduced' for the claim its "
                   "failure disproves (Algorithm 1 returning no U_k: W in E(W*); Algorithm 2 "
                   "without a certified C: C certified; atlas.FAILURE_DECIDES, "
                   "atlas.verdicts); where Algorithm 2 failed after an Algorithm 1 that "
                   "returns only a U_k that passed its test (U_0, or the last passing), W in "
                   "E(W*) holds by construction; the literal reading (first failing) decides "
                   "nothing there; a designed point without a Monte Carlo (no start state in "
                   "C) decides the two design claims by their rules. "
                   "Changed on 2026-12-17 (208 of 266 rows stored) from 'of the designed "
                   "configurations, named rows included'",
        "reason": "a design that fails because W_0 is not inside E(W_0*) is exactly a point "
                  "where the claim W in E(W*) fails: leaving such points out of the "
                  "denominator overstated both design claims; the change was found by a "
                  "review of the code, and it selects no configuration",
    },
    {
        "kind": "gap",
        "passage": "the atlas's paper-like configuration as a second case study",
        "reading": "a paper-like (or closest) configuration that the atlas scored with the "
                   "true parameters redrawn every step (time_varying) is not drawn as a "
                   "second case study (cases.not_drawn); the report lists its atlas row "
                   "instead. Added on 2026-12-17 (208 of 266 rows stored)",
        "reason": "the figure notebooks and the pipeline's figures draw the true parameters "
                  "once per trial (montecarlo.json 'runs'), so its Fig. 2-3 would show another "
                  "experiment than the one the atlas scored; a review found that "
                  "cases.selected dropped the setting silently",
    },
    {
        "kind": "gap",
        "passage": "Sec. 1, 4: the rule (7) is compared with naive rounding only",
        "reading": "softland.study.baselines adds Hessian rounding (nearest neighbour in the "
                   "Schur complement of the condensed QP Hessian on u_0, per tuning) and a "
                   "mixed-integer MPC with only u_0 in Q (DAQP branch and bound, (x_0, q_0) "
                   "in C_xq); cost is (11a)'s stage cost summed until the target is reached; "
                   "a comparison is a tie within two paired standard errors or 0.1 % of cost, "
                   "5 % of time to target, a factor 1.25 of step time (baselines.COST_TIE, "
                   "TIME_TIE, SPEED_TIE)",
        "reason": "the Schur complement is the cost of moving u_0 while the later inputs "
                  "re-optimize (FCS-MPC's sphere-decoding metric); later inputs are re-planned "
                  "every step, so making them integer multiplies the MIQP by 15^(N-1) for no "
                  "applied input; the tie bands are differences no user of the vehicle would "
                  "notice, and timing noise on a shared 2-core host",
    },
    {
        "kind": "ambiguity",
        "passage": "Sec. 4 on Fig. 3: 'The implemented input q_a ... roughly tracks the "
                   "requested input u_a ... However the implemented input q_e ... is often "
                   "very different from the requested value u_e'",
        "reading": "scored, per tuning, by the mean |u - q| of each channel over the "
                   "designed rule's steps (pipeline.tracking), read against half the spacing "
                   "of the channel's levels (the most nearest-level rounding errs inside "
                   "conv(Q)); the comparative sense of 'however' decides: reproduced where "
                   "q_a is nearer to u_a than q_e is to u_e in both tunings, not where it is "
                   "farther in both",
        "reason": "'roughly' and 'very different' name no threshold, but the sentence "
                  "contrasts the two channels, and a mean error per channel compares them "
                  "on one scale (both channels' levels span [-1, 1]). Written on 2026-12-22, "
                  "after an issue had quoted the baseline trial's two means (0.74 and 0.56), "
                  "so it is stated, not hidden: the reading is the sentence's own contrast, "
                  "with no threshold to tune",
    },
    {
        "kind": "ambiguity",
        "passage": "Sec. 4: 'For every trajectory simulated using this rounding rule, the "
                   "closed-loop trajectory violated the constraints' (and Fig. 2(a)'s 'was "
                   "able to keep the state ... inside the state constraints')",
        "reading": "besides the Monte Carlo's random plants, a worst-case reading "
                   "(softland.study.worst_case): from the first 40 of the Monte Carlo's starts, "
                   "the falsifier searches the plants (one per trial in the box: its 16 corners "
                   "then differential evolution, 32 trials; one per step among the corners: "
                   "greedy and a beam of width 4; one per step among the cover's 44 vertex "
                   "systems: the same) for a trajectory that leaves X; 'W = I violates' is "
                   "reproduced when a plant of the fixed reading drives it out of X from every "
                   "start of both tunings, partly from some; 'W* keeps X' when the certificate "
                   "holds and no search leaves C; a state is outside when its margin is below "
                   "-1e-7 (tolerances.falsify_exit); the recording shows the plant of W = I's "
                   "(fast) per-step witness with the earliest exit. In the claim atlas, per "
                   "configuration, the cheap searches only (softland.study.worst_case.ATLAS): "
                   "the first 6 starts, one plant per trial among the box's corners (no "
                   "optimizer), per step the greedy adversary over the corners and over the "
                   "cover; the same rules decide",
        "reason": "'every trajectory' is a claim about all plants the model allows, and random "
                  "draws of a box find a region of a fraction of a percent of it rarely; the "
                  "designed rule's guarantee is worst-case, so the naive rule's evidence must "
                  "be too. The fixed reading is the Monte Carlo's own (one plant per trial); "
                  "the starts and budgets are what CI can recompute in about five minutes, "
                  "fixed before any result was read; the atlas's budget (seconds a row at the "
                  "baseline, against minutes for the full search) was fixed before any atlas "
                  "row was searched: 266 rows must refresh in the background of one session, "
                  "and a cheap search that finds a witness settles the naive claim as surely "
                  "as an expensive one (a missed witness can only understate it)",
    },
)
