"""The paper's Fig. 1-3 drawn from computed data (no computation of results here)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from softland.plotting import draw_cells, draw_error_sets, draw_phase_plane_sets
from softland.polyhedra import Polytope
from softland.rounding import RoundingRule


def figure1(Q: np.ndarray, W_star: np.ndarray, U: Polytope):
    """Fig. 1: (a) designed rule, (b) naive rule W = I, (c) E(W*) and the error set."""
    designed, naive = RoundingRule(Q, W_star), RoundingRule(Q, np.eye(Q.shape[1]))
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.6), constrained_layout=True)
    draw_cells(axes[0], designed, U, r"(a) rounding rule (7) with $W^*$")
    draw_cells(axes[1], naive, U, r"(b) naive rounding, $W = I$")
    draw_error_sets(axes[2], designed, U, W_star,
                    r"(c) $\mathcal{V}(q,\mathcal{Q}) - q$, $\mathcal{W}$ and $\mathcal{E}(W^*)$")
    return fig


def _field(trial, name: str) -> np.ndarray:
    """An array of a trial: a :class:`softland.simulation.Trajectory` or a dict of arrays."""
    return trial[name] if isinstance(trial, dict) else getattr(trial, name)


RULE_TITLES = {"designed": r"(a) rounding rule (7) with $W^*$", "naive": r"(b) naive rule $W = I$"}
TUNING_STYLE = {"fast": ("tab:red", "maximizes approach velocity"),
                "slow": ("tab:blue", "minimizes approach velocity")}


def figure2(trajectories: dict, X_proj: Polytope, C_proj: Polytope, xlim=(-55.0, 4.0)):
    """Fig. 2: closed-loop (y, y') trajectories over the projected X and C, (a) W*, (b) W = I.

    ``trajectories`` maps (rule, tuning) to lists of trials (Trajectory objects, or dicts
    with arrays ``x`` and ``margin_X``); samples outside X are marked with crosses.
    """
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True, constrained_layout=True)
    for ax, rule in zip(axes, ("designed", "naive")):
        draw_phase_plane_sets(ax, X_proj, C_proj)
        for tuning, (color, label) in TUNING_STYLE.items():
            for i, tr in enumerate(trajectories.get((rule, tuning), [])):
                x = _field(tr, "x")
                ax.plot(x[:, 0], x[:, 1], color=color, linewidth=0.5, alpha=0.5,
                        label=label if i == 0 else None)
                bad = _field(tr, "margin_X") < 0.0
                if np.any(bad):
                    ax.plot(x[bad, 0], x[bad, 1], "kx", ms=4,
                            label="outside X" if i == 0 else None)
        ax.set_xlim(*xlim)
        ax.set_ylim(-1.2, 9.0)
        ax.set_title(RULE_TITLES[rule], fontsize=10)
        ax.legend(loc="upper right", fontsize=7)
    return fig


def figure3(traj, dt: float):
    """Fig. 3: requested u and implemented q against time, pneumatic and electric actuators.

    ``traj`` is a Trajectory or a dict with arrays ``u`` and ``q``.
    """
    u, q = _field(traj, "u"), _field(traj, "q")
    t = dt * np.arange(len(u))
    fig, axes = plt.subplots(2, 1, figsize=(9.5, 5.0), sharex=True, constrained_layout=True)
    for ax, j, name, sub in ((axes[0], 1, "pneumatic", "a"), (axes[1], 0, "electric", "e")):
        ax.step(t, u[:, j], where="post", color="tab:blue", label=f"requested $u_{sub}$")
        ax.step(t, q[:, j], where="post", color="tab:orange", linestyle="--",
                label=f"implemented $q_{sub}$")
        ax.set_ylabel(f"{name} command")
        ax.grid(True, linewidth=0.3)
        # Outside the axes: inside, the legend hid the steps of the electric command.
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[1].set_xlabel("time [s]")
    return fig
