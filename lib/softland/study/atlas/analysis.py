"""The atlas's analysis assembled: ``atlas.json`` (:func:`atlas_json`), read back
(:func:`load`), and the text tables of the atlas notebook.

The concepts it assembles have modules of their own: which claims a row decides
(:mod:`~softland.study.atlas.verdicts`), a claim's measurement and the dimensions that
move it (:mod:`~softland.study.atlas.effects`), the paper-like pick
(:mod:`~softland.study.atlas.selection`), the versions and refreshes
(:mod:`~softland.study.atlas.refreshes`), the readings map, the figure cases, the
contrast and the schedule. It reads rows and runs nothing, so its code is not part
of a row's version: editing it only rewrites ``atlas.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from softland.study import paths
from softland.study.atlas import readings_map
from softland.study.atlas.contrast import exclusion
from softland.study.atlas.effects import dimension_effects, measurement
from softland.study.atlas.figure_cases import figure_cases
from softland.study.atlas.refreshes import refreshed, versions
from softland.study.atlas.schedule import scale_out
from softland.study.atlas.selection import nearest_reproducing, paper_like
from softland.study.atlas.space import DIMENSIONS, NOT_VARIED
from softland.study.atlas.verdicts import holds_fraction, verdicts


def load(path: Path | None = None) -> dict | None:
    """``figures/data/atlas.json`` as ``python -m softland.study atlas`` writes it (None if not
    run yet)."""
    path = paths.ATLAS if path is None else Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def dimensions_table() -> str:
    """The dimensions, two lines each: range or levels, scale, baseline; then what it is
    (its reason up to the first ': ', the part that says what it is; the rest, with
    why this range, is in ``DIMENSIONS`` and the report)."""
    def what(d):
        return d.why.split(": ")[0]

    return "\n".join(
        f"{d.name:>22}: " + (f"{list(d.levels)}" if d.scale == "factor" else
                             f"[{d.low:g}, {d.high:g}] ({d.scale})")
        + f"; baseline {d.baseline!r}\n{'':>24}{what(d)}" for d in DIMENSIONS)


def claims_table(rows: list[dict]) -> str:
    """Per claim: the fraction reproduced and partly, and the three dimensions that move it
    most (:func:`dimension_effects`)."""
    lines = []
    for c, h in holds_fraction(rows).items():
        top = ", ".join(f"{e['dimension']} ({e['effect']:.2f})"
                        for e in dimension_effects(rows, c)[:3] if e["effect"] > 0) or "none"
        lines.append(f"{c:>26}: reproduced {h['reproduced']:5.0%}, partly {h['partly']:5.0%} "
                     f"of {h['of']}; moved most by {top}")
    return "\n".join(lines)


def atlas_json(rows: list[dict], engine: dict, seed: int) -> dict[str, object]:
    """The atlas as ``figures/data/atlas.json``."""
    # The rows' own task times: the atlas's cost, whichever run (or resumed runs) made them;
    # engine["seconds"] is only the last run's wall time.
    engine = {**engine, "task_seconds": float(sum(r.get("seconds") or 0.0 for r in rows))}
    # Each row as computed, with what the analysis reads from it: the claims it decides
    # (atlas.verdicts) and each one's measurement (atlas.measurement).
    rows = [{**r, "decided": v, "measurements": {c: measurement(r, c) for c in v}}
            for r, v in ((r, verdicts(r)) for r in rows)]
    holds = holds_fraction(rows)

    readings = readings_map.readings_map(rows)
    return {"dimensions": [d.to_json() for d in DIMENSIONS], "not_varied": NOT_VARIED,
            "engine": engine, "seed": seed, "versions": versions(rows),
            "refreshed": refreshed(rows), "readings": readings,
            "cases": figure_cases(rows, readings),
            "exclusion": exclusion(rows), "scale_out": scale_out(rows),
            "rows": rows,
            "failed": sum(r.get("design") != "ok" for r in rows),
            "holds": holds, "paper_like": paper_like(rows),
            "nearest_reproducing": nearest_reproducing(rows),
            "effects": {c: dimension_effects(rows, c)[:4] for c in holds}}
