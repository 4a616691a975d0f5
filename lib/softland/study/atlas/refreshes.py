"""The code versions the stored rows were computed by, and what refreshes changed.
"""

from __future__ import annotations

from softland.study.atlas.task import version


def versions(rows: list[dict]) -> dict[str, object]:
    """The code versions the rows were computed by: the current one, and each version's
    row count (a row stored before rows recorded theirs counts as 'unrecorded')."""
    counts: dict[str, int] = {}
    for r in rows:
        v = str(r.get("version") or "unrecorded")
        counts[v] = counts.get(v, 0) + 1
    return {"current": version(), "rows": dict(sorted(counts.items(), key=lambda kv: -kv[1])),
            "current_rows": counts.get(version(), 0)}


def refreshed(rows: list[dict]) -> dict[str, object]:
    """What refreshes changed: the rows recomputed over a row of another version, and those
    whose verdicts changed (id, claim: [old, new]); a claim the older row did not decide
    (a claim added since, such as the worst case's) is counted as added, not changed."""
    done = [r for r in rows if r.get("replaced")]
    moved = {r["id"]: r["replaced"].get("verdicts_changed") or {} for r in done}
    changed = {i: {c: v for c, v in ch.items() if v[0] is not None} for i, ch in moved.items()}
    changed = {i: ch for i, ch in changed.items() if ch}
    added = {c for ch in moved.values() for c, v in ch.items() if v[0] is None}
    return {"rows": len(done), "rows_with_changed_verdicts": len(changed),
            "verdicts_changed": sum(len(v) for v in changed.values()), "changes": changed,
            "claims_added": sorted(added),
            "rows_with_added_claims": sum(any(v[0] is None for v in ch.values())
                                          for ch in moved.values())}
