"""One command line for the case study: ``python -m softland.study <command> [options]``.

Commands (each is the ``main`` of one module; ``--help`` after a command lists its options):

- ``design``: the offline design into ``figures/data/design.json`` (cached by input hash);
- ``pipeline``: design, Monte Carlo, trajectories, the rerun recording (``--sweep``: and the
  sweep), what ``nox -s figures`` runs before the notebooks;
- ``report``: ``paper/report.md`` and the README's generated blocks from ``figures/data``;
- ``bench``: the timings into ``figures/data/bench.json`` (``nox -s bench``);
- ``atlas``: the claim atlas into ``figures/data/atlas.json`` (``nox -s atlas``).
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {"design": "softland.study.design", "pipeline": "softland.study.pipeline",
            "report": "softland.study.report", "bench": "softland.study.benchmark",
            "atlas": "softland.study.atlas"}


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print(__doc__.strip())
        if argv and argv[0] not in ("-h", "--help"):
            raise SystemExit(f"unknown command {argv[0]!r}; choose one of {sorted(COMMANDS)}")
        return
    importlib.import_module(COMMANDS[argv[0]]).main(argv[1:])


if __name__ == "__main__":
    main()
