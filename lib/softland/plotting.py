"""Matplotlib helpers for the method's objects: polytopes, Voronoi cells, error sets, ellipses.

No results are computed here; a figure reads what the library computed. Needs the
``plot`` extra (matplotlib).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from softland.polyhedra import Polytope, polygon
from softland.rounding import RoundingRule


def ellipse(W: np.ndarray, num: int = 400) -> np.ndarray:
    """Boundary points of E(W) = {w : w' W w <= 1} (W = L L', w = L^-T z, |z| = 1)."""
    L = np.linalg.cholesky(W)
    t = np.linspace(0.0, 2.0 * np.pi, num)
    return np.linalg.solve(L.T, np.vstack([np.cos(t), np.sin(t)])).T


def draw_polytope(ax, P: Polytope, **kwargs):
    """Fill the 2-D polytope P on ax (kwargs go to ``ax.fill``)."""
    v = polygon(P.vertices)
    return ax.fill(v[:, 0], v[:, 1], **kwargs)


def draw_cells(ax, rule: RoundingRule, U: Polytope, title: str) -> None:
    """Voronoi cells V(q, Q) of the rule, clipped to U, with the points of Q (Fig. 1a/b)."""
    colors = plt.cm.tab20(np.linspace(0.0, 1.0, len(rule.Q)))
    for cell, color in zip(rule.cells(U), colors):
        draw_polytope(ax, cell, facecolor=color, edgecolor="k", linewidth=0.6, alpha=0.55)
    u = polygon(U.vertices)
    ax.plot(u[:, 0], u[:, 1], "k-", linewidth=1.4, label=r"$\mathcal{U}$")
    ax.plot(rule.Q[:, 0], rule.Q[:, 1], "o", mfc="white", mec="k", ms=6,
            label=r"$\mathcal{Q}$")
    _axes(ax, title, r"$u_e$", r"$u_a$")


def draw_error_sets(ax, rule: RoundingRule, U: Polytope, W_star: np.ndarray, title: str) -> None:
    """Shifted cells V(q, Q) - q, their hull W (9) and the ellipse E(W*) (Fig. 1c)."""
    for cell, q in zip(rule.cells(U), rule.Q):
        draw_polytope(ax, Polytope(cell.A, cell.b, cell.vertices - q), facecolor="tab:blue",
                      edgecolor="tab:blue", linewidth=0.5, alpha=0.12)
    hull = polygon(rule.error_set(U).vertices)
    ax.plot(hull[:, 0], hull[:, 1], "k-", linewidth=1.4, label=r"$\mathcal{W}$")
    e = ellipse(W_star)
    ax.plot(e[:, 0], e[:, 1], "r--", linewidth=1.4, label=r"$\mathcal{E}(W^*)$")
    _axes(ax, title, r"$w_e$", r"$w_a$")


def _axes(ax, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_aspect("equal")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)


def draw_phase_plane_sets(ax, X_proj: Polytope, C_proj: Polytope) -> None:
    """Projected state constraints X and invariant set C on the (y, y') plane (Fig. 2)."""
    draw_polytope(ax, X_proj, facecolor="0.88", edgecolor="0.4", linewidth=0.8,
                  label=r"$\mathcal{X}$ (projected)")
    draw_polytope(ax, C_proj, facecolor="tab:green", edgecolor="darkgreen", alpha=0.35,
                  linewidth=0.8, label=r"$\mathcal{C}$ (projected)")
    ax.set_xlabel(r"position $y$ [m]")
    ax.set_ylabel(r"velocity $\dot y$ [m/s]")
    ax.grid(True, linewidth=0.3)


def draw_alpha_curve(ax, curve: list[dict], alpha_star: float, title: str = "") -> None:
    """The line search of problem (10): log det Y against alpha, infeasible alphas marked.

    ``curve`` is :attr:`softland.synthesis.EllipsoidalDesign.alpha_curve` (one dict per
    evaluated alpha, ``logdet_Y`` None where no certified solution was found).
    """
    ok = [(c["alpha"], c["logdet_Y"]) for c in curve if c["logdet_Y"] is not None]
    bad = [c["alpha"] for c in curve if c["logdet_Y"] is None]
    a, v = np.array(ok).T
    ax.plot(a, v, "o-", ms=3, linewidth=0.8, label="certified solve")
    if bad:
        ax.plot(bad, np.full(len(bad), v.min()), "rx", label="infeasible (plotted at min)")
    ax.axvline(alpha_star, color="k", linestyle=":", linewidth=1.0,
               label=rf"$\alpha^* = {alpha_star:.4f}$")
    ax.set_xlabel(r"$\alpha$")
    ax.set_ylabel(r"$\log\det Y = \log\det W^{-1}$")
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=7)


def draw_histogram(ax, values, xlabel: str, threshold: float | None = 0.0,
                   title: str = "", bins: int = 40) -> None:
    """Histogram of ``values`` (e.g. the certificate's per-vertex slacks) with a threshold line."""
    values = np.asarray(values, dtype=float)
    ax.hist(values, bins=bins, color="tab:blue", alpha=0.8)
    if threshold is not None:
        ax.axvline(threshold, color="r", linewidth=1.0, label=f"{threshold:g}")
        ax.legend(fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.3)


def draw_history(ax, rows: list[dict], x: str, ys: tuple[str, ...], title: str = "",
                 log: bool = False) -> None:
    """Per-iteration values of an algorithm (``rows`` of dicts) against the key ``x``."""
    for key in ys:
        ax.plot([r[x] for r in rows], [r[key] for r in rows], "o-", ms=3, label=key)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=7)


__all__ = ["draw_alpha_curve", "draw_cells", "draw_error_sets", "draw_histogram",
           "draw_history", "draw_phase_plane_sets", "draw_polytope", "ellipse", "polygon"]
