"""The reproduction report ``paper/report.md`` and the README's timings, from the data.

Every number in the report is read from a file the pipeline writes
(``figures/data/*.json``); the prose is ``paper/report.template.md``, a Jinja2 template
that reads the facts of :mod:`softland.study.report_context`; the verdicts come from
:mod:`softland.study.claims`. ``python -m softland.study.report`` (the last
step of ``nox -s figures``) rewrites the report and the generated block of the README;
the tests regenerate both from the committed data and compare.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import jinja2

from softland.study import claims, paths, report_context
from softland.study.atlas import readings_map
from softland.study.paths import CASES as CASE_NAMES

DATA = paths.DATA
TEMPLATE = paths.REPORT_TEMPLATE
OUT = paths.REPORT
README = paths.README
#: Blocks of the README that this module writes: name -> what fills it.
README_BLOCKS = ("claims", "session timings")

FILES = ("design", "montecarlo", "bench", "sessions", "atlas", "baselines", "unlanded", "case",
         "worst_case", "search_bench")


def load(data: Path = DATA) -> dict[str, dict | None]:
    """Every data file the report reads, by stem (None for a file not written yet)."""
    paths = {name: Path(data) / f"{name}.json" for name in FILES}
    out = {name: json.loads(p.read_text()) if p.exists() else None for name, p in paths.items()}
    # The atlas's progress before atlas.json is written: rows stored (of any code version).
    from softland.study import atlas

    out["atlas_progress"] = list(atlas.stored(Path(data) / "atlas_rows"))
    # The atlas's cases, if the pipeline drew them (which atlas row, and its Monte Carlo).
    out["cases"] = {}
    for name in CASE_NAMES[1:]:
        case = Path(data) / name
        out["cases"][name] = {key: json.loads((case / f"{key}.json").read_text())
                              for key in ("case", "montecarlo", "violations")
                              if (case / f"{key}.json").exists()} or None
    out["paper_like_case"] = out["cases"]["paper_like"]
    return out


def _frac(row: dict, key: str) -> str:
    return f"{row[key]}/{row['trials']}"


def _table(header: list[str], rows: list[list[object]]) -> str:
    for r in rows:  # a string passed as a row would become one cell per character
        if isinstance(r, str) or len(r) != len(header):
            raise ValueError(f"table row {r!r} does not have the header's {len(header)} cells")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _run(runs: list[dict], rule: str, tuning: str) -> dict:
    return next(r for r in runs if r["controller"] == rule and r["tuning"] == tuning)


def environment(directory: Path) -> jinja2.Environment:
    """The report's Jinja2 environment: a value the template names but the context lacks
    is an error (``StrictUndefined``), block tags take their own line's newline, and the
    context's number formats are filters (:data:`report_context.FILTERS`)."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(directory),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)
    env.filters.update(report_context.FILTERS)
    return env


# -- sections ----------------------------------------------------------------------------
#: A claim reproduced in at most this many atlas configurations is listed row by row.
RARE = 10


def _naive_outside_X(row: dict) -> str:
    """W = I's trials outside X in a row's runs (both tunings), from
    :func:`softland.study.atlas.analysis.naive_outside_X`: runaways apart from edge
    crossings, and the crossings' worst distance in m and in m/s apart; a row of a version
    that did not record them gives its largest row violation, in mixed units, saying so."""
    from softland.study.atlas.analysis import naive_outside_X

    if not any(x["controller"] == "naive" for x in row["runs"]):
        return "-"
    d = naive_outside_X(row)
    if not d["distances_recorded"]:
        worst = max(x["max_violation"] for x in row["runs"] if x["controller"] == "naive")
        return f"{worst:.3g} (row of an older version: m and m/s mixed)"
    edge = d["violated_X"] - d["ran_away"]
    parts = [f"{d['ran_away']} ran away"] if d["ran_away"] else []
    if edge:
        pos, vel = _distances(d)
        parts.append(f"{edge} crossed the edge by at most {pos} m / {vel} m/s")
    return "; ".join(parts) or "none"


def _distances(d: dict) -> tuple[str, str]:
    """The worst position (m) and velocity (m/s) of :func:`naive_outside_X`'s result, "-"
    where that coordinate alone re-enters X from none of the crossings' states."""
    return tuple("-" if d[k] is None else f"{d[k]:.2g}"
                 for k in ("worst_position_m", "worst_velocity_m_per_s"))


def _atlas_versions(atlas: dict) -> str:
    """Which code computed the rows, and what refreshes changed (``atlas.json``'s
    ``versions`` and ``refreshed``)."""
    from softland.study.atlas import version

    v = atlas.get("versions")
    if not v:
        return (f"All rows were computed at code version "
                f"`{atlas['engine'].get('code_version', '?')}`.")
    by = ", ".join(f"`{k}` ({n} row{'s' * (n != 1)})" for k, n in v["rows"].items())
    # The code's version now, not the one atlas.json was written at.
    current = version()
    older = len(atlas["rows"]) - v["rows"].get(current, 0)
    out = (f"The rows were computed by code version {by}; the current code is version "
           f"`{current}`" + (f", so {older} rows are of an older version. They stand "
                                  "on a sampled check: a test recomputes a fixed sample of "
                                  "rows at the current code at every run and requires "
                                  "agreement within the tolerances of "
                                  "`softland.study.atlas.agreement` (the same verdicts but "
                                  "borderline ones, a count within its tolerance across a "
                                  "claim's threshold; counts within 2 of 50 trials, flip "
                                  "fractions within 0.02, certificate slacks of the same "
                                  "sign); `nox -s atlas -- --refresh` recomputes them."
                                  if older else "."))
    r = atlas.get("refreshed") or {}
    if r.get("rows"):
        out += (f" Refreshes recomputed {r['rows']} row(s) over rows of another version; "
                f"{r['verdicts_changed']} verdict(s) changed, in "
                f"{r['rows_with_changed_verdicts']} row(s)"
                + (": " + "; ".join(f"`{i}` " + ", ".join(f"{c} {a} -> {b}"
                                                         for c, (a, b) in ch.items())
                                    for i, ch in list(r["changes"].items())[:10])
                   if r["changes"] else "") + "."
                + (f" {r['rows_with_added_claims']} row(s) decide claims their older version "
                   f"did not: {', '.join(r['claims_added'])}." if r.get("claims_added")
                   else ""))
    run = atlas["engine"] if atlas["engine"].get("computed", 1) else \
        atlas["engine"].get("last_computing_run")
    if run and run.get("seconds"):
        what = ("refresh" if run.get("refresh") else "run") + (
            f" of the rows that took at most {run['refresh_within_s']:g} s"
            if run.get("refresh_within_s") else "")
        out += (f" The last {what} took {run['seconds'] / 3600:.1f} h of wall time on "
                f"{run.get('scheduler', '?')} at code version `{run.get('code_version', '?')}`.")
    return out


def _atlas(atlas: dict | None, progress: list[int] | None = None,
           paper_like_case: dict | None = None) -> str:
    """The claim atlas: the fraction of the space in which each claim holds, the dimensions
    that move each claim most, and the paper-like configuration; before the run has
    completed, its progress (rows stored, of the full run)."""
    if not atlas:
        done, total = progress or (0, 0)
        return ("The atlas (`python -m softland.study atlas`, `nox -s atlas`) has not been run "
                "to completion yet; `figures/data/atlas.json` is missing, and no claim "
                f"fraction is reported. {done} of its {total} configurations are stored in "
                "`figures/data/atlas_rows/` (the run resumes from them).")
    from softland.study import cases
    from softland.study.atlas import is_baseline, is_sobol, named_rows

    rows = atlas["rows"]
    ok = [r for r in rows if r.get("design") == "ok" and r.get("claims")]
    points = sum(map(is_sobol, rows))
    out = [f"{len(rows)} configurations ({points} Sobol points, seed {atlas['seed']}, and "
           f"{len(rows) - points} named rows), each a full design and "
           f"{atlas['engine']['trials']} paired trials per rule and tuning, on "
           f"{atlas['engine']['name']} {atlas['engine']['version']} "
           f"({atlas['engine']['scheduler']}"
           + (f", {atlas['engine']['task_seconds'] / 3600:.1f} h of task time"
              if "task_seconds" in atlas["engine"] else "")
           + f"); {atlas['failed']} failed to design, "
           f"{len(rows) - atlas['failed'] - len(ok)} were designed but not simulated (no "
           f"initial state in C at the start positions; reasons in `atlas.json`), "
           f"{len(ok)} evaluated.", "", _atlas_versions(atlas), "",
           *((_scale_out(atlas), "") if atlas.get("scale_out") else ()),
           "The fractions are of the space, the Sobol points only (the named rows, below, sit "
           "near the baseline). Each claim is out of the points that decide it "
           "(`atlas.verdicts`): a failed design counts against the claim its failure "
           "disproves (`atlas.FAILURE_DECIDES`: Algorithm 1 returning no U_k against W in "
           "E(W*), Algorithm 2 without a certified C against C certified); where Algorithm 2 "
           "failed after an Algorithm 1 that returns only a passing U_k (U_0 or the last "
           "passing), W in E(W*) holds by construction; a point designed without a start "
           "state in C decides the two design claims.", ""]
    names = CLAIM_NAMES
    out.append(_table(["claim", "reproduced", "partly", "of (points deciding it)",
                       "moved most by"],
                      [[names.get(c, c), f"{h['reproduced']:.0%}", f"{h['partly']:.0%}",
                        f"{h['of']} of {h.get('points', h['of'])}",
                        ", ".join(f"{e['dimension']} ({e['effect']:.2f})"
                                  for e in atlas["effects"].get(c, [])[:3]
                                  if e["effect"] > 0) or "none (alike everywhere)"]
                       for c, h in atlas["holds"].items()]))
    out += ["", "![The claim atlas](../figures/atlas.png)", "",
            "*Figure*: `notebooks/atlas.py`. (a) the verdicts' fractions over the Sobol points; "
            "then each claim of Fig. 2-3 over its two most effective dimensions, every point "
            "coloured by the claim's measurement.", ""]
    why = {row_id: text for row_id, _, text in named_rows()}
    short = {c: names.get(c, c) for c in atlas["holds"]}
    named = [r for r in rows if not is_sobol(r)]
    if named:
        out += ["The named rows (the ledger baseline, the one-factor sensitivity sweep "
                "and physical revisions of the baseline's values):", "",
                _table(["row", "what differs", *short.values()],
                       [[f"`{r['id']}`", why.get(r["id"], ""),
                         *(r["decided"].get(c, _not_decided(r)) for c in short)]
                        for r in named]),
                ""]
    pl = atlas["paper_like"]
    out += ["", "*Moved most by*: the dimensions whose bins (quartiles of the unit scale, or "
            "levels) differ most in the mean of the claim's measurement "
            "(`atlas.measurement`: the fraction of trials behind a Monte Carlo claim, the flip "
            "fraction over the ledger's 'often', 1 or 0 for a design claim), with that "
            "difference (`atlas.dimension_effects`): a marginal ranking, not a model (two "
            "dimensions of a Sobol design can alias; the atlas figure shows the points).", ""]
    why_not = None if pl.get("values") is None else cases.not_drawn(pl)
    # The drawn case is this pick only if its row and its values are (an id of another
    # run's Sobol design names other values).
    drawn = (why_not is None and pl.get("id") is not None and paper_like_case is not None
             and paper_like_case.get("case", {}).get("atlas_id") == pl["id"]
             and paper_like_case["case"].get("values") == pl.get("values"))
    if pl["qualifies"]:
        out.append(f"**Paper-like configuration** (the criterion of the readings, fixed before "
                   f"the atlas ran): `{pl['id']}`, at normalized distance {pl['distance']:.2f} "
                   f"from the baseline; {len(pl['qualifying'])} configurations qualify.")
    elif pl["id"] is not None:
        out.append(f"**No configuration is paper-like**: none reproduces every claim. The "
                   f"closest, `{pl['id']}` (distance {pl['distance']:.2f}), misses "
                   + ", ".join(names.get(c, c) for c in pl["missed"]) + ".")
    if why_not:
        out[-1] += (f" Not drawn as a second case study: {why_not}."
                    + (" The figures above are the closest the atlas comes." if
                       is_baseline(pl.get("values")) else " Its atlas row is listed below."))
        row = next((r for r in rows if r["id"] == pl["id"]), None)
        if row is not None and row.get("runs"):
            out += ["", _table(["rule", "tuning", "trials", "violated X", "left C",
                                "flip fraction"],
                               [[r["controller"], r["tuning"], r["trials"], r["violated_X"],
                                 r["left_C"], f"{r['sign_flip_fraction']:.1%}"]
                                for r in row["runs"]])]
    elif drawn:
        mc = paper_like_case.get("montecarlo")
        tv = paper_like_case["case"].get("time_varying")
        rule, tuning, trial = paper_like_case["case"].get("fig3_trial")
        out += ["", "Its Fig. 1-3 beside the baseline's (the same notebooks with "
                "`SOFTLAND_CASE=paper_like`; data in `figures/data/paper_like/`; parameters "
                f"{'redrawn every step' if tv else 'fixed per trial'}, as the atlas scored "
                f"it; Fig. 3 shows trial {trial} of the {rule} rule, {tuning} tuning, by the "
                "ledger's fig3_rule):",
                "", _table(["", "baseline", f"paper-like (`{pl['id']}`)"],
                           [[f"Fig. {k}", f"![](../figures/fig{k}.png)",
                             f"![](../figures/paper_like/fig{k}.png)"] for k in (1, 2, 3)])]
        if mc:
            out += ["", _table(["rule", "tuning", "violated X", "left C", "W*: flips"],
                               [[r["controller"], r["tuning"], _frac(r, "violated_X"),
                                 _frac(r, "left_C"), f"{r['sign_flip_fraction']:.1%}"]
                                for r in mc["runs_time_varying" if tv else "runs"]])]
    elif pl.get("id") is not None:
        out.append(" Its figures are not drawn yet (`nox -s figures` draws them).")
    # A claim that holds in few configurations: where exactly, with the factor levels and
    # the naive rule's worst violation (what makes it hold there).
    factors = [d["name"] for d in atlas.get("dimensions", []) if d.get("scale") == "factor"]
    for c in ("naive_violates_X", "sign_flips_often"):
        held = [r for r in ok if is_sobol(r) and r["claims"].get(c) == claims.REPRODUCED]
        if 0 < len(held) <= RARE:
            out += ["", f"{names.get(c, c)} holds at {len(held)} Sobol points:", "",
                    _table(["configuration", *factors,
                            "W = I outside X (both tunings; worst position / velocity)",
                            "W*: flip fraction (fast / slow)"],
                           [[f"`{r['id']}`", *(r["values"].get(f) for f in factors),
                             _naive_outside_X(r),
                             " / ".join(f"{x['sign_flip_fraction']:.1%}" for x in r["runs"]
                                        if x["controller"] == "designed")] for r in held])]
            shared = [f"{f} = {held[0]['values'].get(f)}" for f in factors
                      if len({str(r["values"].get(f)) for r in held}) == 1]
            # From 3 points on: two points of a 2-3 level factor agree by chance.
            if len(held) >= 3 and shared:
                out += ["", f"All {len(held)} share " + ", ".join(shared) + "."]
    near = atlas.get("nearest_reproducing")
    if near:
        out += ["", "Where each claim of the paper is reproduced nearest to the baseline "
                "(`atlas.nearest_reproducing`; a description, not a selection):", "",
                _table(["claim", "nearest configuration reproducing it", "distance",
                        "the paper's claims it misses there"],
                       [[names.get(c, c), f"`{e['id']}`" if e else "none",
                         f"{e['distance']:.2f}" if e else "-",
                         (", ".join(names.get(m, m) for m in e["missed"]) or "none")
                         if e else "-"] for c, e in near.items()])]
    return "\n".join(out)


#: The atlas's claims as the report names them.
CLAIM_NAMES = {"weight_exists": "W in E(W*)", "invariant_set_certified": "C certified",
               "designed_keeps_X": "W* keeps X", "designed_stays_in_C": "W* stays in C",
               "naive_violates_X": "W = I violates X (at all)",
               "naive_violates_X_visibly": "W = I violates X (visibly)",
               "naive_leaves_C": "W = I leaves C", "sign_flips_often": "q_e flips often",
               "designed_keeps_X_worst": "W* keeps X (worst case)",
               "naive_violates_X_worst": "W = I violates X (worst case, fixed plant)",
               "naive_violates_X_worst_varying": "W = I violates X (worst case, plant per step)",
               "naive_violates_X_worst_cover": "W = I violates X (worst case, cover)"}


def _atlas_summary(atlas: dict | None, link: str = "#the-claim-atlas") -> str:
    """The atlas in two sentences for the summary: how often each claim of the paper
    holds over the space, and whether any configuration reproduces them all (``link``:
    where its section is, from the file the summary goes into)."""
    if not atlas:
        return (f"The [claim atlas]({link}), which asks where in the space of the "
                "paper's unspecified choices these verdicts change, has not completed yet.")
    h, pl = atlas["holds"], atlas["paper_like"]
    # The paper's claims (and W* in C), the naive rule's by the paper's words.
    names = {c: CLAIM_NAMES[c] for c in ("weight_exists", "invariant_set_certified",
                                         "designed_keeps_X", "designed_stays_in_C",
                                         "naive_violates_X", "sign_flips_often")}
    names["naive_violates_X"] = "W = I violates X in every trial"
    held = "; ".join(f"{text} at {h[c]['count']} of {h[c]['of']}"
                     for c, text in names.items() if c in h)
    points = next(iter(h.values()), {}).get("points", 0)
    verdict = (f"`{pl['id']}` reproduces every claim of the paper (the paper-like "
               "configuration)" if pl.get("qualifies") else
               "no configuration reproduces every claim of the paper" +
               (f"; the closest, `{pl['id']}`, misses "
                + ", ".join(CLAIM_NAMES.get(c, c) for c in pl["missed"])
                if pl.get("id") else ""))
    return (f"Over the [claim atlas]({link})'s {points} points of the choices the "
            f"paper leaves open, the claims are reproduced at (of the points deciding each): "
            f"{held}; {verdict}.")


#: How the report names each figure case (:mod:`softland.study.atlas.figure_cases`).
FIGURE_CASE_TITLES = {"fig2_as_printed": "(a) Fig. 2 as printed",
                      "fig3_as_printed": "(b) Fig. 3 as printed",
                      "every_claim": "(c) Every claim, under the most permissive reading"}


def _drawn(entry: dict, drawn: dict | None) -> bool:
    """Whether the pipeline's case files are of this pick (its row and its values: an id
    of another run's Sobol design names other values)."""
    case = (drawn or {}).get("case") or {}
    return (entry.get("id") is not None and case.get("atlas_id") == entry["id"]
            and case.get("values") == entry.get("values"))


def _score(entry: dict) -> str:
    score = entry.get("score") or {}
    if "edge_crossings" in score:
        return (f"W = I crosses X's edge visibly in {score['edge_crossings']} of its trials "
                "(both tunings, runaways not counted)")
    if "sign_flip_fraction" in score:
        return f"W*'s q_e has the opposite sign in {score['sign_flip_fraction']:.1%} of the steps"
    if "rows" in score:
        r = entry["reading"]
        return (f"{score['rows']} configurations reproduce every claim under 'the "
                f"constraints' = {r['constraints']}, 'often' >= {r['often']:.0%}, 'a "
                f"different sign' = {r['sign']}")
    return ""


def _figure_cases(atlas: dict | None, drawn: dict | None) -> str:
    """Each selection rule's pick, with its Fig. 2 and Fig. 3 beside the baseline's and one
    line: what it shows and what it misses (under the ledger's readings). A pick whose row
    is of another code version than the atlas's current one is flagged: its counts and the
    case's own Monte Carlo (this code) may differ."""
    if not atlas or "cases" not in atlas:
        return "The atlas has not picked the cases yet (`python -m softland.study atlas`)."
    out = ["Three selection rules, written in the readings before any of these cases was "
           "drawn, pick one atlas row each (`atlas.figure_cases`; ties go to the row nearest "
           "the baseline). Each is drawn by the same notebooks as the baseline "
           "(`SOFTLAND_CASE=<case>`), with the realization the atlas scored it with, and its "
           "verdicts are the atlas row's under the ledger's readings.", ""]
    drawn = drawn or {}
    for name, title in FIGURE_CASE_TITLES.items():
        e = atlas["cases"].get(name) or {}
        out.append(f"**{title}.** Rule: {e.get('criterion', '')}.")
        if e.get("id") is None:
            out[-1] += f" No case: {e.get('why')}."
            out.append("")
            continue
        shows = ", ".join(CLAIM_NAMES.get(c, c) for c in e["shows"]) or "none"
        misses = ", ".join(CLAIM_NAMES.get(c, c) for c in e["misses"]) or "none"
        tv = e["values"].get("time_varying")
        out[-1] += (f" Pick: `{e['id']}` (normalized distance {e['distance']:.2f} from the "
                    f"baseline; parameters {'redrawn every step' if tv else 'fixed per trial'}"
                    f"): {_score(e)}. Under the ledger's readings it shows {shows}; it misses "
                    f"{misses}.")
        current = (atlas.get("versions") or {}).get("current")
        if e.get("version") != current:
            out[-1] += (f" (Its atlas row is of code version {e.get('version')}, not the "
                        f"current {current}: the case's own Monte Carlo below, run by this "
                        "code, may count otherwise.)")
        case = drawn.get(name)
        if not _drawn(e, case):
            out += ["", "Its figures are not drawn yet (`nox -s figures` draws them).", ""]
            continue
        mc = case.get("montecarlo") or {}
        key = "runs_time_varying" if case["case"].get("time_varying") else "runs"
        trial = case["case"].get("fig3_trial")
        out += ["", _table(["", "baseline", f"{title[:3]} `{e['id']}`"],
                           [[f"Fig. {k}", f"![](../figures/fig{k}.png)",
                             f"![](../figures/{name}/fig{k}.png)"] for k in (2, 3)]), ""]
        if mc.get(key):
            shown = (f"trial {trial[2]} of the {trial[0]} rule, {trial[1]} tuning" if trial
                     else "no trial")
            far = {(v["controller"], v["tuning"]): v for v in case.get("violations") or []}

            def outside(r, far=far):
                v = far.get((r["controller"], r["tuning"]))
                if v is None or not v["edge_crossings"]:
                    return "-"
                return " / ".join("no shift" if d is None else f"{d:.3g} {unit}" for d, unit in
                                  ((v["worst_position_m"], "m"),
                                   (v["worst_velocity_m_per_s"], "m/s")))

            out += [f"Its Monte Carlo ({mc['settings']['trials']} trials per rule and tuning, "
                    f"the atlas's seeds; Fig. 3 shows {shown}, by the ledger's `fig3_rule`). "
                    "*Farthest outside X*: over the edge crossings (runaways counted apart), "
                    "the largest shift of the position (at its velocity) and of the "
                    "velocity (at its position) that brings a state outside X back in "
                    "(`softland.study.violations`; X's rows mix m and m/s):",
                    "",
                    _table(["rule", "tuning", "violated X", "visibly", "ran away", "left C",
                            "farthest outside X", "q_e flips"],
                           [[r["controller"], r["tuning"], _frac(r, "violated_X"),
                             _frac(r, "violated_X_visible"),
                             "n/a" if r.get("ran_away") is None else _frac(r, "ran_away"),
                             _frac(r, "left_C"), outside(r), f"{r['sign_flip_fraction']:.1%}"]
                            for r in mc[key]]), ""]
    return "\n".join(out).rstrip() + "\n"


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1%}"


def _outside_X(d: dict) -> str:
    """One row of ``exclusion``'s ``naive_violates_X_every_rows`` in words."""
    head = f"`{d['id']}` (after leaving C: {d['after_exit']}), {d['violated_X']} trials outside X"
    if not d["runaways_recorded"]:
        return head + " (its version did not record runaways)"
    edge = d["violated_X"] - d["ran_away"]
    text = head + f", {d['ran_away']} of them ran away"
    if not edge:
        return text
    if not d["distances_recorded"]:
        return text + f", {edge} crossed the edge (distances not recorded at its version)"
    pos, vel = _distances(d)
    return text + f", {edge} crossed the edge by at most {pos} m or {vel} m/s"


def _exclusion(atlas: dict | None) -> str:
    """Why the claims exclude each other: the paragraph over ``atlas.json``'s
    ``exclusion`` (:func:`softland.study.atlas.exclusion`) and its figure; every
    comparison it states is read from the numbers."""
    if atlas is None or not (e := atlas.get("exclusion")) or not e.get("rows"):
        return "*No atlas with the exclusion counts yet: run `nox -s atlas`.*"
    r = e["correlation"]
    relation = ("cannot be correlated (too few points)" if not math.isfinite(r) else
                f"are hardly related (correlation {r:+.2f})" if abs(r) < 0.3 else
                f"are related (correlation {r:+.2f})")
    together = ("none of the configurations where W = I violates X in every trial is among "
                "those where W* flips 10 %" if e["both_every_and_10"] == 0 else
                f"{e['both_every_and_10']} configurations have both")
    out = ["![W = I's X violations against W*'s sign flips over the atlas]"
           "(../figures/atlas_exclusion.png)", "",
           f"Of the {e['rows']} simulated Sobol points, W = I violates X in some trial in "
           f"{e['naive_violates_X_some']} and in every trial (Fig. 2(b) as printed) in "
           f"{e['naive_violates_X_every']}; W* flips q_e in at least {e['often']:.0%} of the "
           f"steps (the ledger's 'often') in {e['flips_often']} and in at least 10 % in "
           f"{e['flips_10']}. {e['both_some_and_10']} have both some violation by W = I and "
           f"flips of at least 10 %; {together}. Over the points the two fractions "
           f"{relation}."]
    every = e.get("naive_violates_X_every_rows") or []
    if every:
        out += ["", f"Where W = I violates X in every trial ({len(every)} point"
                f"{'s' * (len(every) != 1)}), how it leaves X (a runaway ends beyond X by "
                f"more than the ledger's visibility threshold; the others crossed X's edge, "
                f"measured in m and m/s apart): " + "; ".join(map(_outside_X, every)) + "."]

    def compare(a: dict, b: dict, key: str) -> str:
        if a[key] is None or b[key] is None:
            return "cannot be compared (an empty group)"
        word = "more" if a[key] > b[key] else "fewer" if a[key] < b[key] else "as many"
        return f"{word} ({_pct(a[key])} against {_pct(b[key])})"

    small, large = e["by_U"]["k <= 1"], e["by_U"]["k >= 2"]
    q1, q4 = e["by_k_e_over_k_a"]["quartile 1"], e["by_k_e_over_k_a"]["quartile 4"]
    edges = e["k_e_over_k_a_quartile_edges"]
    out += ["", "By the size of U: at the points where Algorithm 1 stopped at k <= 1 "
            f"({small['rows']}), W = I violates X in {compare(small, large, 'naive_violates_X')} "
            f"of its trials than at k >= 2 ({large['rows']}), and W* flips "
            f"{compare(small, large, 'flips')} of the steps. By k_e/k_a: in its lowest "
            f"quartile (below {edges[0]:.3g}) W* flips {compare(q1, q4, 'flips')} of the "
            f"steps than in its highest (above {edges[2]:.3g}), and W = I violates X in "
            f"{compare(q1, q4, 'naive_violates_X')} of its trials. (Means of the per-point "
            "fractions.) "
            "These are associations over the atlas's space, not a tested mechanism. Our "
            "reading, not checked here: a larger U lets the MPC request inputs farther "
            "outside conv(Q), where rounding is more likely to change q_e's sign, and a weak "
            "electric actuator makes W* weigh the electric channel's error lightly, so that "
            "trading its sign costs little."]
    return "\n".join(out)


def _scale_out(atlas: dict) -> str:
    """The atlas's wall time on N dask workers, on paper (``atlas.json``'s ``scale_out``)."""
    plan = atlas.get("scale_out")
    if not plan:
        return ""
    longest = max(atlas["rows"], key=lambda r: r.get("seconds") or 0.0)
    floor = (longest.get("seconds") or 0.0) / 3600.0
    times = ", ".join(f"{p['hours']:.1f} h on {p['workers']}" for p in plan)
    at_floor = next((p["workers"] for p in plan if p["hours"] <= floor * (1 + 1e-9)), None)
    return ("**On a cluster, on paper.** From the rows' recorded task times (each row's, "
            "at the code version that computed it), scheduled longest first and without "
            f"scheduling overhead, the whole atlas takes {times} workers "
            "(`nox -s atlas -- --scheduler ADDRESS`). The floor is the longest row, "
            f"`{longest['id']}` ({floor:.1f} h, dt = "
            f"{float(longest['values'].get('dt', float('nan'))):.2f} s)"
            + (f", reached from {at_floor} workers on." if at_floor else ".")
            + " The runner submits by expected cost (10/dt), not by recorded time, so a "
            "real run's order differs a little.")


def _readings_map(atlas: dict | None, mc: dict | None = None) -> str:
    """The readings map of ``atlas.json`` (:mod:`softland.study.atlas.readings_map`), and
    what the q_e = 0 sign reading measures at the baseline (``montecarlo.json``)."""
    if atlas is None or "readings" not in atlas:
        return "*No atlas with a readings map yet: run `nox -s atlas`.*"
    out = readings_map.markdown(atlas["readings"])
    runs = {(r["controller"], r["tuning"]): r for r in (mc or {}).get("runs", [])}
    if all(runs.get((c, t), {}).get("sign_differs_fraction") is not None
           for c in ("designed", "naive") for t in ("fast", "slow")):
        f = {k: v["sign_differs_fraction"] for k, v in runs.items()}
        often = atlas["readings"]["ledger"]["often"]
        naive_meets = max(f[("naive", t)] for t in ("fast", "slow")) >= often
        out += ("\n\nWith q_e = 0 counted as a different sign, the baseline's W* differs in "
                f"sign from u_e in {f[('designed', 'fast')]:.0%} (fast) and "
                f"{f[('designed', 'slow')]:.0%} (slow) of the steps, and W = I in "
                f"{f[('naive', 'fast')]:.0%} and {f[('naive', 'slow')]:.0%}"
                + (f": under that reading the naive rule meets the ledger's 'often' "
                   f"({often:.0%}) too, so the claim does not tell the two rules apart."
                   if naive_meets else "."))
    return out


def _not_decided(row: dict) -> str:
    """A named row's cell for a claim it does not decide: why (no design, or no start)."""
    if row.get("design") != "ok":
        return "no design"
    return "no start in C" if "does not reach the start" in str(row.get("reason")) \
        else "not simulated"


#: The README's two commands; the report's timings list every session.
README_SESSIONS = ("figures", "tests")


def sessions_table(sessions: dict, only=None) -> str:
    """Wall time of each nox session (of ``only``, if given) as last measured
    (``figures/data/sessions.json``)."""
    rows = [[f"`nox -s {name}`", f"{s['install_s'] / 60:.1f}", f"{s['run_s'] / 60:.1f}",
             s["date"], f"{s['machine']} ({s['cpus']} cores)"]
            for name, s in sorted(sessions["sessions"].items()) if only is None or name in only]
    return _table(["session", "install [min]", "run [min]", "measured", "machine"], rows)


def render(data: Path | dict = DATA, template: Path = TEMPLATE) -> str:
    """The report: the template with every placeholder filled from the data files.

    ``data`` is the data directory or what :func:`load` read from it.
    """
    files = data if isinstance(data, dict) else load(data)
    d, mc, bench, sessions, atlas = (files.get(name) for name in (
        "design", "montecarlo", "bench", "sessions", "atlas"))
    if d is None or mc is None:
        raise FileNotFoundError(f"{data} lacks design.json or montecarlo.json: run "
                                "`nox -s figures` (python -m softland.study.pipeline) first")
    values = {
        **report_context.context(files),
        # Sections still written in Python (#29: to move into the template next).
        "bench": bench, "sessions": sessions,
        "atlas": _atlas(atlas, files.get("atlas_progress"), files.get("paper_like_case")),
        "atlas_summary": _atlas_summary(atlas),
        "readings_map": _readings_map(atlas, mc),
        "exclusion": _exclusion(atlas),
        "figure_cases": _figure_cases(atlas, files.get("cases")),
    }
    return environment(Path(template).parent).get_template(Path(template).name).render(values)


def _marker(name: str) -> tuple[str, str]:
    return (f"<!-- begin generated: {name} (python -m softland.study.report) -->",
            f"<!-- end generated: {name} -->")


def render_readme(readme: str, data: Path | dict = DATA) -> str:
    """The README with its generated blocks (the claims, the session timings) rewritten."""
    files = data if isinstance(data, dict) else load(data)
    d, mc, sessions = files["design"], files["montecarlo"], files["sessions"]
    blocks = {
        "claims": claims.summary(claims.all_claims(d, mc) + claims.worst_case_claims(
            d, files.get("worst_case"))) + "\n\n" + _atlas_summary(
            files.get("atlas"), "paper/report.md#the-claim-atlas") if d and mc
        else "(no results yet)",
        "session timings": sessions_table(sessions, README_SESSIONS) if sessions
        else "(no session timings recorded yet)",
    }
    for name in README_BLOCKS:
        begin, end = _marker(name)
        head, sep, rest = readme.partition(begin)
        _, sep2, tail = rest.partition(end)
        if not (sep and sep2):
            raise ValueError(f"README lacks the markers {begin!r} ... {end!r}")
        readme = f"{head}{begin}\n{blocks[name]}\n{end}{tail}"
    return readme


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    files = load()
    args.out.write_text(render(files))
    args.readme.write_text(render_readme(args.readme.read_text(), files))


if __name__ == "__main__":
    main()
