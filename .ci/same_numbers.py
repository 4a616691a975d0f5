"""CI: the figures session reproduced the committed numbers (all but the timings).

Compares figures/data/{design,montecarlo,baselines,worst_case}.json and every atlas case's
design.json and montecarlo.json as regenerated on this machine with
the committed versions (git HEAD); keys that hold wall times are skipped, floats are
compared to REL. Every difference is listed. The run fails if a difference touches a
number the report's claims rest on (CLAIMS: W*, alpha*, Algorithm 1's choice, the
certificate's sign, every Monte Carlo count, the worst case's witness counts); a
difference elsewhere (say, a
facet count of C after Qhull's merging on a CPU that rounds differently) is printed
for a person to judge but does not fail the run.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

#: The baseline's files, then each atlas case's (softland.study.paths.CASES).
FILES = ["figures/data/design.json", "figures/data/montecarlo.json",
         "figures/data/baselines.json", "figures/data/worst_case.json",
         *(f"figures/data/{case}/{name}.json"
           for case in ("paper_like", "fig2_as_printed", "fig3_as_printed", "every_claim")
           for name in ("design", "montecarlo"))]
REL, ABS = 1e-6, 1e-9
CLAIMS = ("W_star", "alpha", "max_wWw", "algorithm1_chosen_k", "contained", "min_slack_sign",
          "violated_X", "left_C", "reached_target", "fallback_steps", "corrected_steps",
          "sign_flip_fraction", "design", "trials", "witness_X", "witness_C", "repeated")


def is_timing(key: str) -> bool:
    return (key in ("seconds", "solve_time", "setup_time", "solve_times")
            or key.endswith("_s") or key.startswith("solve_us"))


def diff(old, new, path: str, key: str, out: list[tuple[str, str]]) -> None:
    """Append (key, message) for every difference; ``key`` is the innermost dict key."""
    if isinstance(old, dict) and isinstance(new, dict):
        if old.keys() != new.keys():
            out.append((key, f"{path}: keys {sorted(old.keys() ^ new.keys())}"))
        for k in old.keys() & new.keys():
            if not is_timing(k):
                diff(old[k], new[k], f"{path}.{k}", k, out)
    elif isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            out.append((key, f"{path}: length {len(old)} -> {len(new)}"))
        for i, (a, b) in enumerate(zip(old, new)):
            diff(a, b, f"{path}[{i}]", key, out)
    elif isinstance(old, float) or isinstance(new, float):
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (old, new))
        if not numbers or not math.isclose(old, new, rel_tol=REL, abs_tol=ABS):
            out.append((key, f"{path}: {old!r} -> {new!r}"))
    elif old != new:
        out.append((key, f"{path}: {old!r} -> {new!r}"))


def with_signs(d):
    """A copy in which every certificate's min_slack also appears as its sign."""
    if isinstance(d, dict):
        out = {k: with_signs(v) for k, v in d.items()}
        if "min_slack" in d:
            out["min_slack_sign"] = d["min_slack"] >= 0
        return out
    return [with_signs(v) for v in d] if isinstance(d, list) else d


def main() -> int:
    problems: list[tuple[str, str]] = []
    for name in FILES:
        shown = subprocess.run(["git", "show", f"HEAD:{name}"], capture_output=True, text=True)
        if shown.returncode != 0:  # not committed (yet): nothing to compare with
            print(f"skipped {name}: not in HEAD")
            continue
        committed = shown.stdout
        diff(with_signs(json.loads(committed)), with_signs(json.loads(Path(name).read_text())),
             name, "", problems)
    claims = [line for key, line in problems if key in CLAIMS]
    for key, line in problems[:50]:
        print(("CLAIM  " if key in CLAIMS else "other  ") + line)
    print(f"{len(problems)} differences from the committed numbers (timings ignored), "
          f"{len(claims)} in numbers the claims rest on")
    return 1 if claims else 0


if __name__ == "__main__":
    sys.exit(main())
