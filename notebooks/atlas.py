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
# # The claim atlas: where the paper's claims hold
#
# **Figure.** `figures/atlas.png`: for every claim of the paper, the fraction of the
# configurations in which it is reproduced, and where in the space of unspecified choices
# the claims of Fig. 2(b) and Fig. 3 hold.
#
# **Equations.** The whole method: the SDP (10) and Algorithm 1, Algorithm 2 with its
# certificate, the MPC (11) with the rounding rule (7), for every configuration.
#
# **Claims (Sec. 4).** $\mathcal{W} \subseteq \mathcal{E}(W^*)$ (Corollary 2), $\mathcal{C}$
# robust control invariant (Prop. 4), with $W^*$ no trajectory leaves $\mathcal{X}$
# (Fig. 2(a)), with $W = I$
# > For every trajectory simulated using this rounding rule, the closed-loop trajectory
# > violated the constraints.
#
# and $q_e$ "often has a different sign" from $u_e$ (Fig. 3). The paper prints no
# parameters, so each verdict of the report holds for one point of a large space.
#
# **How.** `python -m softland.study atlas` (`nox -s atlas`) evaluates a scrambled Sobol
# design over `softland.study.atlas.DIMENSIONS` plus named rows, each configuration a full
# offline design and a paired Monte Carlo, on dask.distributed, and writes
# `figures/data/atlas.json`. This notebook reads it (nothing expensive is computed here).

# %% tags=["parameters"]
import matplotlib.pyplot as plt

from softland.study import atlas, cases, paths
from softland.study.figures import figure_atlas, figure_exclusion

data = atlas.load()
print("atlas.json:", "missing: run `nox -s atlas`" if data is None else
      f"{len(data['rows'])} configurations, {data['failed']} failed, engine "
      f"{data['engine']['name']} {data['engine']['version']} ({data['engine']['scheduler']})")

# %% [markdown]
# ## Which code computed the rows
#
# Each row records the code version that computed it (`softland.study.provenance`: the
# code a row runs without its prose, and the values it reads). Rows of an older version
# stand while a recomputation at the current code agrees with them within
# `atlas.AGREEMENT` (a test checks a fixed sample); `nox -s atlas -- --refresh`
# recomputes them.

# %%
if data is not None:
    print("current code version:", atlas.version())
    print("rows per version:", atlas.versions(data["rows"])["rows"])
    print("agreement tolerances:", atlas.AGREEMENT)

# %% [markdown]
# ## The dimensions
#
# Every choice the paper leaves open that the atlas varies, with its range and scale; the
# reason for each is in `atlas.DIMENSIONS` and in the report. Not varied yet:

# %%
print(atlas.dimensions_table())
print("not varied:", atlas.NOT_VARIED)

# %% [markdown]
# ## Where each claim holds, and what moves it
#
# The fraction of the space, the Sobol points, in which each claim is reproduced, each
# claim out of the points that decide it (`atlas.verdicts`: a failed design counts
# against the claim its failure disproves; the named rows near the baseline are not
# counted), recomputed from the rows with the report's rules (`softland.study.claims`),
# and the dimensions ranked by the spread of the claim's measurement
# (`atlas.measurement`: the fraction of trials behind it, or the flip fraction over the
# ledger's 'often') over the quartiles of their scale (levels for a factor): a marginal
# measure that says what to plot, not a model.

# %%
assert data is None or atlas.holds_fraction(data["rows"]) == data["holds"], \
    "atlas.json's fractions are not what its rows give"
print(atlas.claims_table(data["rows"]) if data else "(no atlas yet)")

# %% [markdown]
# ## The paper-like configuration
#
# The criterion was written in the readings (`readings.READINGS`) before the atlas ran:
# every claim reproduced, then the nearest to the baseline in normalized distance; if
# none qualifies, the one with the fewest claims missed, and what it misses.

# %%
paper_like = atlas.paper_like(data["rows"]) if data else None
assert data is None or paper_like == data["paper_like"], "the criterion picks another row"
if paper_like:
    print({k: paper_like[k] for k in ("qualifies", "id", "distance", "missed")})
    print("its values:", paper_like["values"])
    print("as a second case study:", cases.not_drawn(paper_like) or "drawn by `nox -s figures` "
          "into figures/paper_like/")

# %% [markdown]
# ## The figure
#
# (a) the fraction per verdict for every claim; then, for each claim of Fig. 2-3 that
# does not hold everywhere, the Sobol configurations over the two dimensions that move it
# most, coloured by the claim's measurement (green: it holds in every trial; ringed:
# reproduced), grey crosses not evaluated (a failed design, or no start state in C); the
# star is the ledger baseline, a diamond the paper-like configuration (hollow: the
# closest one, when none qualifies).

# %%
if data is not None:
    choice = atlas.figure_choice(data["rows"])
    fig = figure_atlas(data, tuple(choice), choice, {d.name: d for d in atlas.DIMENSIONS})
    fig.savefig(paths.figure("atlas"), dpi=150)
    plt.show()

# %% [markdown]
# ## Why the claims exclude each other
#
# Fig. 2(b) needs W = I to violate X in every trial (the right edge), Fig. 3 needs W* to
# flip q_e 'often' (above the dashed line): no row sits in that corner. The counts behind
# the figure (`atlas.exclusion`, also in `atlas.json`): how many rows reach each claim,
# and both fractions by the size of U (Algorithm 1's k) and by k_e/k_a.

# %%
if data is not None:
    exclusion = data.get("exclusion") or atlas.exclusion(data["rows"])
    print({k: v for k, v in exclusion.items() if not isinstance(v, dict)})
    print("by the size of U:", exclusion["by_U"])
    print("by k_e/k_a quartile:", exclusion["by_k_e_over_k_a"])
    fig = figure_exclusion({**data, "exclusion": exclusion})
    fig.savefig(paths.figure("atlas_exclusion"), dpi=150)
    plt.show()
