"""One-off format migration (no recomputation): the committed data in one run vocabulary.

The Monte Carlo's and the atlas's run summaries named the controller ``rule`` and the
flip fraction ``electric_sign_flips`` (``montecarlo.json``) or ``sign_flip_fraction``
(atlas rows); ``softland.study.trials.RunSummary`` names them ``controller`` and
``sign_flip_fraction``. This renames the keys in ``figures/data/montecarlo.json`` (and the
paper-like case's, if present) and rewrites every atlas row through
``softland.study.atlas.row.AtlasRow`` (fields a row of its time lacked become null, which
reads as before: no error, no exact enumeration, not replaced; later, the
``algorithm2_margin`` a row of its time did not record). Every number is kept as
it was. Idempotent: a second run changes nothing. Run from the repository's root with
``PYTHONPATH=lib python .ci/migrate_run_summary.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

from softland.study.atlas.row import AtlasRow

RENAMED = {"rule": "controller", "electric_sign_flips": "sign_flip_fraction"}


def renamed(run: dict) -> dict:
    return {RENAMED.get(k, k): v for k, v in run.items()}


def main() -> None:
    for path in (Path("figures/data/montecarlo.json"),
                 Path("figures/data/paper_like/montecarlo.json")):
        if path.exists():
            data = json.loads(path.read_text())
            for key in ("runs", "runs_time_varying"):
                data[key] = [renamed(r) for r in data[key]]
            path.write_text(json.dumps(data, indent=1) + "\n")
    rows = sorted(Path("figures/data/atlas_rows").glob("*.json"))
    for path in rows:
        old = json.loads(path.read_text())
        row = AtlasRow.from_json({**old, "runs": [renamed(r) for r in old.get("runs") or []]})
        # As the runner stores a row (runner._store): one line, no indentation.
        path.write_text(json.dumps(row.to_json()))
    print(f"migrated {len(rows)} atlas rows")


if __name__ == "__main__":
    main()
