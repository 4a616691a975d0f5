"""Benchmark of the offline design: ``python -m softland.benchmark`` (``nox -s bench``).

Times each stage of the offline design from scratch (no cache) and writes
``figures/data/bench.json``. Timings are measurements, not tests.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from softland import __version__
from softland.design import compute_design

TARGET_OFFLINE_S = 30.0  # the invariance issue's target on a 2-core machine


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("figures/data/bench.json"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    design = compute_design()
    wall = time.perf_counter() - t0
    s = design.seconds
    offline = {"algorithm1_s": s["algorithm1_s"], "algorithm2_s": s["algorithm2_s"],
               "certificate_s": s["certificate_s"], "admissible_set_s": s["admissible_set_s"],
               "total_s": s["total_s"], "wall_s": wall, "target_s": TARGET_OFFLINE_S}
    out = {"softland_version": __version__, "machine": platform.platform(),
           "python": platform.python_version(), "offline": offline}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{'stage':<20}{'seconds':>10}")
    for k, v in offline.items():
        print(f"{k:<20}{v:>10.2f}")


if __name__ == "__main__":
    main()
