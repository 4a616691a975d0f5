"""The paper's Fig. 1-3 drawn from computed data (no computation of results here)."""

from __future__ import annotations

import textwrap
import zlib

import matplotlib
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from softland.plotting import draw_cells, draw_error_sets, draw_phase_plane_sets
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule
from softland.study.atlas import decided, is_sobol, measurement
from softland.study.summary import sign_flips
from softland.study.trial_picks import trial_field as _field


def figure1(Q: np.ndarray, W_star: np.ndarray, U: Polytope, caption: str | None = None):
    """Fig. 1: (a) designed rule, (b) naive rule W = I, (c) E(W*) and the error set;
    ``caption`` (the case, :meth:`softland.study.cases.Case.caption`) above the panels."""
    designed, naive = RoundingRule(Q, W_star), RoundingRule(Q, np.eye(Q.shape[1]))
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.6), constrained_layout=True)
    draw_cells(axes[0], designed, U, r"(a) rounding rule (7) with $W^*$")
    draw_cells(axes[1], naive, U, r"(b) naive rounding, $W = I$")
    draw_error_sets(axes[2], designed, U, W_star,
                    r"(c) $\mathcal{V}(q,\mathcal{Q}) - q$, $\mathcal{W}$ and $\mathcal{E}(W^*)$")
    if caption:
        fig.suptitle(caption, fontsize=9)
    return fig


RULE_TITLES = {"designed": r"(a) rounding rule (7) with $W^*$", "naive": r"(b) naive rule $W = I$"}
TUNING_STYLE = {"fast": "tab:red", "slow": "tab:blue"}


def tuning_labels(case) -> dict[str, str]:
    """Each tuning's legend from its weights in (11a) (a case of the atlas can weigh the
    slow tuning's position above its velocity, so no fixed description fits): the
    weights Q on position and velocity and R, to three significant digits."""
    return {name: f"{name} tuning (Q: position {q[0]:.3g}, velocity {q[1]:.3g}; "
                  f"R {', '.join(f'{v:.3g}' for v in r)})"
            for name, (q, r) in (("fast", case.tuning_fast), ("slow", case.tuning_slow))}


def fig2_counts(trajectories: dict) -> dict[tuple[str, str], dict[str, int]]:
    """Per (rule, tuning): the trials, and those with a sample outside X
    (``violated_X``) and outside C (``left_C``), the names and meaning of the counts in
    ``montecarlo.json``; what Fig. 2's titles print."""
    return {key: {"trials": len(trials),
                  "violated_X": sum(bool(np.any(_field(t, "margin_X") < 0.0)) for t in trials),
                  "left_C": sum(bool(np.any(_field(t, "margin_C") < 0.0)) for t in trials)}
            for key, trials in trajectories.items()}


def figure2(trajectories: dict, X_proj: Polytope, C_proj: Polytope, xlim=(-55.0, 4.0),
            ylim=(-1.2, 9.0), labels: dict[str, str] | None = None,
            caption: str | None = None):
    """Fig. 2: closed-loop (y, y') trajectories over the projected X and C, (a) W*, (b) W = I.

    ``trajectories`` maps (rule, tuning) to lists of trials (Trajectory objects, or dicts
    with arrays ``x``, ``margin_X`` and ``margin_C``); samples outside X are marked with
    magenta crosses, samples outside C with open black circles, and each panel's title counts, per
    tuning, the trials that left X and C (:func:`fig2_counts`). The legend sits below the
    panels, off the data (inside, it covered the wedge of X outside C, where the
    trajectories that leave C go). The default axes are the baseline's;
    ``softland.study.cases.Case.fig2_limits`` gives a case's; ``labels`` names each
    tuning in the legend (:func:`tuning_labels`; default its name). C is 3-D (x_q too), so
    a state outside C can lie inside its projection: the legend says so. ``caption`` (the
    case, :meth:`softland.study.cases.Case.caption`) goes above the panels.
    """
    labels = {t: f"{t} tuning" for t in TUNING_STYLE} if labels is None else labels
    counts = fig2_counts(trajectories)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True, layout="constrained")
    for ax, rule in zip(axes, ("designed", "naive")):
        draw_phase_plane_sets(ax, X_proj, C_proj)
        for tuning, color in TUNING_STYLE.items():
            for i, tr in enumerate(trajectories.get((rule, tuning), [])):
                x = _field(tr, "x")
                ax.plot(x[:, 0], x[:, 1], color=color, linewidth=0.5, alpha=0.5,
                        label=labels[tuning] if i == 0 else None)
                # Outside X is outside C too (C is in X): the cross is drawn larger, in
                # magenta and on top, or the circle around the same sample hides it.
                for field, style, name in (("margin_C", dict(marker="o", ms=4, color="k"),
                                            "outside C (in 3-D: inside its projection too)"),
                                           ("margin_X", dict(marker="x", ms=8, mew=1.6,
                                                             color="m", zorder=5),
                                            "outside X")):
                    bad = _field(tr, field) < 0.0
                    if np.any(bad):
                        # One legend entry per marker, whichever trial shows it first.
                        seen = name in ax.get_legend_handles_labels()[1]
                        ax.plot(x[bad, 0], x[bad, 1], linestyle="none", mfc="none", **style,
                                label=None if seen else name)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        per_tuning = "; ".join(
            f"{tuning}: left X {c['violated_X']}/{c['trials']}, left C "
            f"{c['left_C']}/{c['trials']}"
            for tuning in TUNING_STYLE if (c := counts.get((rule, tuning))) is not None)
        ax.set_title(f"{RULE_TITLES[rule]}\n{per_tuning}", fontsize=10)
    # One legend for both panels, below them: every label once, in the order drawn.
    legend = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    # Three columns: in one row, a case's weights pushed the legend past the figure's edges.
    fig.legend(legend.values(), legend.keys(), loc="outside lower center",
               ncol=min(len(legend), 3), fontsize=8)
    if caption:
        fig.suptitle(caption, fontsize=9)
    return fig


#: The rules and tunings as a reader names them (titles of Fig. 3).
RULE_NAMES = {"designed": r"rounding rule (7) with $W^*$", "naive": r"naive rule $W = I$"}


def figure3(traj, dt: float, rule: str, tuning: str, trial: int, caption: str | None = None,
            tracking: dict[str, dict[str, float]] | None = None):
    """Fig. 3: requested u and implemented q against time, pneumatic and electric actuators.

    ``traj`` is a Trajectory or a dict with arrays ``u`` and ``q``; ``rule``, ``tuning``
    and ``trial`` name it in the title, with the fraction of its steps in which q_e has
    the sign opposite to a nonzero u_e (:func:`softland.study.summary.sign_flips`, the
    measure of the claim), under ``caption`` (the case,
    :meth:`softland.study.cases.Case.caption`). ``tracking`` (per channel 'e', 'a': the
    trial's ``mean_abs_error`` and the levels' ``half_spacing``, as
    :func:`softland.study.pipeline.tracking` scores the claim's other half) goes into
    each panel's title. Both commands are normalized (the levels of Q are -1 ... 1).
    """
    u, q = _field(traj, "u"), _field(traj, "q")
    t = dt * np.arange(len(u))
    fig, axes = plt.subplots(2, 1, figsize=(9.5, 5.4), sharex=True, layout="constrained")
    for ax, j, name, sub in ((axes[0], 1, "pneumatic", "a"), (axes[1], 0, "electric", "e")):
        ax.step(t, u[:, j], where="post", color="tab:blue", label=f"requested $u_{sub}$")
        ax.step(t, q[:, j], where="post", color="tab:orange", linestyle="--",
                label=f"implemented $q_{sub}$")
        ax.set_ylabel(f"{name}: $u_{sub}$, $q_{sub}$\n(normalized command)")
        if tracking is not None:
            score = tracking[sub]
            ax.set_title(f"{name}: mean $|u_{sub} - q_{sub}|$ = {score['mean_abs_error']:.2f} "
                         f"(half its level spacing: {score['half_spacing']:.2f})", fontsize=9)
        ax.grid(True, linewidth=0.3)
        # Outside the axes: inside, the legend hid the steps of the electric command.
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[1].set_xlabel("time [s]")
    shown = (f"Monte Carlo trial {trial}, {RULE_NAMES[rule]}, {tuning} tuning: $q_e$ of "
             f"opposite sign to $u_e \\neq 0$ in {sign_flips(u, q):.0%} of its {len(u)} steps")
    fig.suptitle(f"{caption}\n{shown}" if caption else shown, fontsize=10 - bool(caption))
    return fig


VERDICT_STYLE = {"reproduced": ("tab:green", "o"), "partly": ("tab:orange", "o"),
                 "not reproduced": ("tab:red", "o")}
CLAIM_TITLES = {"weight_exists": r"$\mathcal{W} \subseteq \mathcal{E}(W^*)$",
                "invariant_set_certified": r"$\mathcal{C}$ certified",
                "designed_keeps_X": r"$W^*$ keeps $\mathcal{X}$",
                "designed_stays_in_C": r"$W^*$ stays in $\mathcal{C}$",
                "naive_violates_X": r"$W = I$ violates $\mathcal{X}$",
                "naive_violates_X_visibly": r"$W = I$ violates $\mathcal{X}$ visibly",
                "naive_leaves_C": r"$W = I$ leaves $\mathcal{C}$",
                "sign_flips_often": r"$q_e$ flips often",
                "designed_keeps_X_worst": r"$W^*$ keeps $\mathcal{X}$ (worst case)",
                "naive_violates_X_worst": r"$W = I$ violates $\mathcal{X}$ (worst case)",
                "naive_violates_X_worst_varying":
                    r"$W = I$ violates $\mathcal{X}$ (worst case, plant per step)",
                "naive_violates_X_worst_cover":
                    r"$W = I$ violates $\mathcal{X}$ (worst case, cover)"}


def figure_atlas(atlas: dict, claims_shown: tuple[str, ...], dims: dict[str, list[str]],
                 dimensions: dict[str, object]):
    """The claim atlas: the fraction of configurations per verdict for every claim, then,
    for each claim in ``claims_shown``, the designed Sobol configurations in the plane of
    its two most effective dimensions (``dims[claim]``), coloured by the claim's
    measurement (:func:`softland.study.atlas.measurement`; ringed where it is reproduced);
    configurations without claims (a failed design, or no start state in C) are grey
    crosses, the baseline is a black star, the paper-like configuration a black diamond
    (hollow: the closest one, when none qualifies)."""
    rows = [r for r in atlas["rows"] if is_sobol(r)]
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]
    failed = [r for r in rows if r.get("design") != "ok" or not r.get("claims")]
    n = 1 + len(claims_shown)
    # Two rows when there are more than two panels: one long row is unreadable at page width.
    rows_of_panels = 1 if n <= 2 else 2
    cols = -(-n // rows_of_panels)
    fig, grid = plt.subplots(rows_of_panels, cols, figsize=(5.6 * cols, 4.6 * rows_of_panels),
                             layout="constrained", squeeze=False)
    axes = grid.ravel()
    for spare in axes[n:]:
        spare.set_visible(False)
    ax = axes[0]
    names = list(atlas["holds"])
    bottom = np.zeros(len(names))
    for verdict, key in (("reproduced", "reproduced"), ("partly", "partly")):
        frac = np.array([atlas["holds"][c][key] for c in names])
        ax.barh(range(len(names)), frac, left=bottom, color=VERDICT_STYLE[verdict][0],
                label=verdict)
        bottom += frac
    ax.barh(range(len(names)), 1 - bottom, left=bottom, color="tab:red",
            label="not reproduced")
    ax.set_yticks(range(len(names)), [CLAIM_TITLES.get(c, c) for c in names], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    points = next(iter(atlas["holds"].values()), {}).get("points", len(rows))
    ax.set_xlabel(f"fraction of the {points} Sobol points deciding each claim", fontsize=8)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)
    ax.set_title("(a) where each claim holds", fontsize=10)
    base = atlas["paper_like"]
    for k, (ax, claim) in enumerate(zip(axes[1:], claims_shown)):
        dx, dy = dims[claim][:2]
        pos = {d: _axis_positions(dimensions[d]) for d in (dx, dy)}

        def xy(rs, dx=dx, dy=dy, pos=pos):
            return [pos[dx](r) for r in rs], [pos[dy](r) for r in rs]

        sc = ax.scatter(*xy(ok), s=18, c=[measurement(r, claim) for r in ok], cmap="RdYlGn",
                        vmin=0.0, vmax=1.0, edgecolors="none", zorder=2)
        held = [r for r in ok if decided(r).get(claim) == "reproduced"]
        ax.scatter(*xy(held), s=60, facecolors="none", edgecolors="k", linewidths=0.8,
                   label="reproduced", zorder=3)
        ax.scatter(*xy(failed), s=14, c="0.6", marker="x", label="not evaluated", zorder=1)
        ax.scatter(*xy([{"values": {dx: dimensions[dx].baseline, dy: dimensions[dy].baseline},
                         "id": "baseline"}]), s=140, c="k", marker="*", label="baseline",
                   zorder=4)
        if base.get("id") is not None:  # the paper-like pick, or the closest if none qualifies
            ax.scatter(*xy([{"values": base["values"], "id": base["id"]}]), s=80, marker="D",
                       facecolors="k" if base.get("qualifies") else "none", edgecolors="k",
                       linewidths=1.2, zorder=4, label="paper-like" if base.get("qualifies")
                       else f"closest to paper-like ({base['id']})")
        for d, set_scale, set_ticks in ((dimensions[dx], ax.set_xscale, ax.set_xticks),
                                        (dimensions[dy], ax.set_yscale, ax.set_yticks)):
            if d.scale == "log":
                set_scale("log")
                # Plain numbers (0.2, 3), not 2x10^-1: minor ticks labelled on a short range.
                axis = ax.xaxis if d is dimensions[dx] else ax.yaxis
                axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
                axis.set_minor_formatter(matplotlib.ticker.FuncFormatter(_minor_log_label))
            elif d.scale == "factor":
                set_ticks(range(len(d.levels)), [_level_name(v) for v in d.levels],
                          fontsize=7)
        ax.set_xlabel(dimensions[dx].label or dx)
        ax.set_ylabel(dimensions[dy].label or dy)
        ax.grid(True, linewidth=0.3)
        ax.set_title(f"({chr(98 + k)}) {CLAIM_TITLES.get(claim, claim)}", fontsize=10)
        fig.colorbar(sc, ax=ax, shrink=0.8).set_label(MEASUREMENT_LABELS.get(claim, claim),
                                                      fontsize=8)
        if k == 0:  # one legend for the scatter panels, below them: inside it covers points
            fig.legend(*ax.get_legend_handles_labels(), fontsize=8, loc="outside lower center",
                       ncol=4)
    return fig


#: What the colour of an atlas panel measures (softland.study.atlas.measurement).
MEASUREMENT_LABELS = {"naive_violates_X": "fraction of W = I trials leaving X",
                      "naive_violates_X_visibly": "fraction of W = I trials leaving X visibly",
                      "naive_leaves_C": "fraction of W = I trials leaving C",
                      "designed_keeps_X": "fraction of W* trials keeping X",
                      "designed_stays_in_C": "fraction of W* trials staying in C",
                      "sign_flips_often": "flip fraction / 'often' (capped at 1)",
                      "designed_keeps_X_worst": "fraction of W* searches without a witness",
                      "naive_violates_X_worst": "fraction of W = I starts with a witness",
                      "naive_violates_X_worst_varying":
                          "fraction of W = I starts with a witness (plant per step)",
                      "naive_violates_X_worst_cover":
                          "fraction of W = I starts with a witness (cover)"}


def _minor_log_label(v: float, _pos=None) -> str:
    """A minor tick of a log axis labelled as a plain number at 2, 3, 4 and 5 x 10^k."""
    lead = v / 10.0 ** np.floor(np.log10(v))
    return f"{v:g}" if any(np.isclose(lead, d) for d in (2, 3, 4, 5)) else ""


def _level_name(level) -> str:
    """A factor level as a reader reads it: 'no' / 'yes' for a flag, words for a name."""
    if isinstance(level, bool):
        return "yes" if level else "no"
    return str(level).replace("_", " ")


def _axis_positions(d) -> object:
    """Where a row sits on an axis of dimension d: its value, or for a factor the index of
    its level plus a small deterministic jitter (so the points of one level do not hide
    each other)."""
    if d.scale != "factor":
        return lambda r: r["values"][d.name]
    levels = list(d.levels)

    def at(r):
        # Hashed per axis: on two factor axes the points do not line up on a diagonal.
        jitter = (zlib.crc32(f"{r['id']}/{d.name}".encode()) % 1000 / 1000 - 0.5) * 0.5
        return levels.index(r["values"][d.name]) + (0.0 if r["id"] == "baseline" else jitter)
    return at


CONTROLLER_STYLE = {"designed": ("tab:green", "o", r"MPC + rule (7), $W^*$"),
                    "naive": ("tab:red", "s", r"MPC + naive, $W = I$"),
                    "hessian": ("tab:purple", "^", "MPC + Hessian rounding"),
                    "miqp": ("tab:blue", "D", r"mixed-integer MPC, $q_0 \in \mathcal{Q}$")}


#: What Fig. baselines' marks mean (its caption, printed under the panels).
BASELINES_CAPTION = (
    "Each marker: one controller over the paired trials. Height: the mean over trials of its "
    "closed-loop cost (11a) over the designed rule's on the same trial, minus 1, in %; "
    "vertical bar: $\\pm$ one standard error of that mean. Horizontal line: the time of one "
    "step (QP solve + rounding) from its median (marker) to its 90th percentile. Filled: true "
    "parameters fixed per trial; open: redrawn every step. Red ring: some trials left "
    "$\\mathcal{C}$ or $\\mathcal{X}$ (count beside it).")


def figure_baselines(data: dict):
    """The baselines: closed-loop cost relative to the designed rule (paired trials: the mean
    of the per-trial ratio, vertical bar +- one standard error) against the median time of
    one step (horizontal whisker to its 90th percentile), per tuning (panels) and
    realization (filled: fixed per trial, open: redrawn every step); a red ring marks a
    controller whose trials left C or X. The legend and :data:`BASELINES_CAPTION` sit
    below the panels; the time axis is labelled at 1, 1.5, 2, 3, 5 and 7 x 10^k us."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.4), sharey=False, layout="constrained")
    for ax, tuning in zip(axes, ("fast", "slow")):
        for r in (r for r in data["rows"] if r["tuning"] == tuning):
            color, marker, label = CONTROLLER_STYLE[r["controller"]]
            y, se = 100.0 * r["cost_vs_designed"], 100.0 * r["cost_vs_designed_se"]
            x = r["solve_us_median"]
            ax.plot([x, r["solve_us_p90"]], [y, y], color=color, linewidth=0.8)
            ax.plot([x, x], [y - se, y + se], color=color, linewidth=0.8)
            ax.scatter([x], [y], s=60, marker=marker, edgecolors=color,
                       facecolors=color if not r["time_varying"] else "none",
                       label=label if not r["time_varying"] else None, zorder=3)
            if r["left_C"] or r["violated_X"]:
                ax.scatter([x], [y], s=260, facecolors="none", edgecolors="red",
                           linewidths=1.2, zorder=2,
                           label=None)
                ax.annotate(f"left C {r['left_C']}/{r['trials']}" + (
                    f", X {r['violated_X']}" if r["violated_X"] else ""), (x, y),
                    textcoords="offset points", xytext=(8, -12), fontsize=7, color="red")
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(
            base=10.0, subs=(1.0, 1.5, 2.0, 3.0, 5.0, 7.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.axhline(0.0, color="0.5", linewidth=0.5)
        ax.set_xlabel("time of one step, solve + rounding [µs] (log scale)")
        ax.set_ylabel("closed-loop cost vs the designed rule [%]")
        ax.set_title(f"({'ab'[tuning == 'slow']}) {tuning} tuning "
                     f"({data['trials']} paired trials)", fontsize=10)
        ax.grid(True, which="both", linewidth=0.3)
    axes[0].scatter([], [], s=60, marker="o", edgecolors="k", facecolors="none",
                    label="open: parameters redrawn every step")
    axes[0].scatter([], [], s=260, facecolors="none", edgecolors="red", label="left C / X")
    # The caption is the legend's title: both below the panels, in the layout's room.
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=6,
               fontsize=8, title=textwrap.fill(BASELINES_CAPTION, 190), title_fontsize=8,
               alignment="left")
    return fig


def figure_exclusion(atlas: dict):
    """Why no configuration holds every claim: per simulated Sobol point, the fraction of
    W = I's trials (both tunings) that violate X against W*'s sign-flip fraction (the
    larger tuning's), coloured (a) by Algorithm 1's k (the size of U) and (b) by k_e/k_a;
    triangles have time-varying parameters, hollow markers hold the last input after
    leaving C. The claims of Fig. 2(b) and Fig. 3 together need a point at the right edge
    (every trial) and above the 'often' line: the shaded corner."""
    from softland.study.atlas import naive_crossings_and_flips

    # The Sobol points, as atlas.exclusion counts them (the named rows sit near the baseline).
    pts = [(r, p) for r in atlas["rows"]
           if is_sobol(r) and (p := naive_crossings_and_flips(r)) is not None]
    often = atlas["exclusion"]["often"]
    x = np.array([p[0] for _, p in pts])
    y = 100 * np.array([p[1] for _, p in pts])
    k = np.array([r.get("algorithm1_k") or 0 for r, _ in pts], dtype=float)
    ratio = np.array([float(r["values"].get("k_e_over_k_a", np.nan)) for r, _ in pts])
    tv = np.array([bool(r["values"].get("time_varying")) for r, _ in pts])
    hold = np.array([r["values"].get("after_exit") == "hold" for r, _ in pts])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True, constrained_layout=True)
    colourings = [(k, "Algorithm 1's k (larger: a larger U)", "viridis", None),
                  (ratio, "k_e / k_a (electric over pneumatic gain)", "plasma",
                   matplotlib.colors.LogNorm())]
    for ax, (c, label, cmap, norm), title in zip(axes, colourings, ("(a)", "(b)")):
        ax.axvspan(0.98, 1.02, ymin=0, ymax=1, color="0.92", zorder=0)
        ax.axhline(100 * often, color="k", lw=0.8, ls="--")
        ax.axhline(10, color="0.5", lw=0.8, ls=":")
        sc = None
        for marker, m_tv in (("o", False), ("^", True)):
            for filled in (True, False):
                sel = (tv == m_tv) & (hold != filled)
                if not sel.any():
                    continue
                kw = {"c": c[sel], "cmap": cmap, "norm": norm} if filled else {
                    "facecolors": "none", "edgecolors": plt.get_cmap(cmap)(
                        (norm or matplotlib.colors.Normalize(np.nanmin(c), np.nanmax(c)))(
                            c[sel]))}
                if not filled:
                    ax.scatter(x[sel], y[sel], marker=marker, s=30, lw=1.0, **kw)
                else:
                    sc = ax.scatter(x[sel], y[sel], marker=marker, s=30, edgecolors="none",
                                    vmin=None if norm else np.nanmin(c),
                                    vmax=None if norm else np.nanmax(c), **kw)
        if sc is not None:
            fig.colorbar(sc, ax=ax, label=label)
        ax.set_xlabel("W = I: fraction of trials that violate X (both tunings)")
        ax.set_title(f"{title} coloured by {label.split(' (')[0]}", fontsize=10)
        ax.set_xlim(-0.03, 1.03)
        ax.text(1.0, 100 * often, f"'often' = {often:.0%} (ledger)", ha="right", va="bottom",
                fontsize=7)
        ax.text(1.0, 10, "10 %", ha="right", va="bottom", fontsize=7, color="0.4")
    axes[0].set_ylabel("W*: steps with q_e of opposite sign to u_e [%]")
    handles = [matplotlib.lines.Line2D([], [], ls="", marker="o", color="0.3",
                                       label="parameters fixed per trial"),
               matplotlib.lines.Line2D([], [], ls="", marker="^", color="0.3",
                                       label="parameters redrawn every step"),
               matplotlib.lines.Line2D([], [], ls="", marker="o", mfc="none", color="0.3",
                                       label="after leaving C: hold the last input")]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8)
    return fig
