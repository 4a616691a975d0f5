"""The cases drawn side by side: ``python -m softland.study cases``.

Each case the atlas picks (``paths.CASES`` after the baseline) that can be drawn
(:func:`softland.study.cases.unavailable` says why one cannot: no ``atlas.json`` yet, the
baseline's own configuration, a row an earlier case draws) gets its pipeline
(``python -m softland.study pipeline --case NAME``), then its Fig. 1-3 notebooks
(:data:`CASE_NOTEBOOKS`) executed with a kernel into ``figures/notebooks/NAME/`` and
converted to HTML, each step a subprocess with ``SOFTLAND_CASE=NAME``, in that order.
With ``--baseline`` the baseline is one more such chain, run first: its pipeline, the
baselines' comparison and :data:`BASELINE_NOTEBOOKS` into ``figures/notebooks/``.

The chains share no file, so they run side by side, one per worker (default: one per
core): each is single-threaded Python (one BLAS thread), so on two cores the four chains
of ``nox -s figures`` take about half their sum. The atlas notebook is not in a chain: it
reports which cases were drawn, so ``nox -s figures`` runs it after this command.
"""

from __future__ import annotations

import argparse
import functools
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from softland.study import paths
from softland.study.cli import UsageError

#: The notebooks that draw a case's Fig. 1-3, in the order they run (Fig. 1's notebook
#: computes what Fig. 2's loads through the cache).
CASE_NOTEBOOKS = ("notebooks/fig1_rounding.py", "notebooks/fig2_closed_loop.py",
                  "notebooks/fig3_inputs.py")
#: The baseline's notebooks, in the order they run: the tutorial, Fig. 1-3 (as for a
#: case), the baselines' comparison (it reads what the ``baselines`` command wrote).
BASELINE_NOTEBOOKS = ("notebooks/00_your_plant.py", *CASE_NOTEBOOKS, "notebooks/baselines.py")
#: Executed notebooks (and their HTML) go under this folder, one subfolder per atlas
#: case (the baseline's directly in it).
HTML = Path("figures/notebooks")
#: The kernel shows figures inline (into the HTML); savefig writes the same files as Agg.
NOTEBOOK_BACKEND = "module://matplotlib_inline.backend_inline"


class CaseFailedError(RuntimeError):
    """A step of a case failed: the case, the command and the end of its output."""


@dataclass(frozen=True)
class Step:
    """One command of a case, with the matplotlib backend it runs under."""

    argv: tuple[str, ...]
    backend: str = "Agg"


def folder(name: str, html: Path = HTML) -> Path:
    """Where case ``name``'s executed notebooks go: ``html/NAME``, the baseline's ``html``."""
    return html if name == "baseline" else html / name


def steps(name: str, html: Path = HTML, force: bool = False) -> list[Step]:
    """The commands that draw case ``name``: its pipeline, each notebook, the HTML.

    For ``"baseline"``: the pipeline (with ``--force`` if ``force``: the design and the
    worst case recomputed), the ``baselines`` command, then :data:`BASELINE_NOTEBOOKS`
    into ``html`` itself.
    """
    py = sys.executable
    if name == "baseline":
        notebooks = BASELINE_NOTEBOOKS
        first = [Step((py, "-m", "softland.study", "pipeline", *(("--force",) if force else ()))),
                 Step((py, "-m", "softland.study", "baselines"))]
    else:
        notebooks = CASE_NOTEBOOKS
        first = [Step((py, "-m", "softland.study", "pipeline", "--case", name))]
    executed = [str(folder(name, html) / f"{Path(nb).stem}.ipynb") for nb in notebooks]
    return [*first,
            # --run-path .: the kernel runs in the repository root, as nox -s notebooks does.
            *(Step((py, "-m", "jupytext", "--to", "ipynb", "--execute", "--run-path", ".",
                    "--output", ipynb, nb), NOTEBOOK_BACKEND)
              for nb, ipynb in zip(notebooks, executed)),
            Step((py, "-m", "nbconvert", "--to", "html", *executed), NOTEBOOK_BACKEND)]


def draw(name: str, html: Path = HTML, force: bool = False) -> dict[str, object]:
    """Run :func:`steps` of case ``name`` in order; return its name and seconds.

    Raises :class:`CaseFailedError` (the case, the command, the output's last 40 lines)
    at the first step that fails; the steps after it do not run.
    """
    folder(name, html).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for step in steps(name, html, force):
        env = {**os.environ, "SOFTLAND_CASE": name, "MPLBACKEND": step.backend}
        done = subprocess.run(step.argv, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            tail = "\n".join((done.stdout + done.stderr).splitlines()[-40:])
            raise CaseFailedError(f"case {name}: {' '.join(step.argv[1:])} exited with "
                                  f"{done.returncode}:\n{tail}")
    return {"case": name, "seconds": time.perf_counter() - t0}


def drawable(names: tuple[str, ...] = paths.CASES[1:]) -> tuple[list[str], dict[str, str]]:
    """(the cases to draw, {case: why not} for the others), in the order of ``names``."""
    from softland.study.cases import unavailable

    why = {name: unavailable(name) for name in names}
    return [n for n in names if why[n] is None], {n: w for n, w in why.items() if w}


def draw_all(names: list[str], workers: int, html: Path = HTML, out=sys.stderr,
             run=draw) -> list[dict[str, object]]:
    """Draw every case of ``names`` (``run``, default :func:`draw`), ``workers`` at a time;
    print each as it finishes (done, total, elapsed); every case runs to its end, then the
    first failure is raised, with every failed case's message."""
    t0, results, failed = time.perf_counter(), [], []
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run, name, html): name for name in names}
        for future in as_completed(futures):
            try:
                results.append(future.result())
            except CaseFailedError as err:
                failed.append(str(err))
            print(f"cases: {len(results) + len(failed)}/{len(names)} done "
                  f"({futures[future]}), {time.perf_counter() - t0:.0f} s elapsed",
                  file=out, flush=True)
    if failed:
        raise CaseFailedError("\n\n".join(failed))
    return sorted(results, key=lambda r: names.index(r["case"]))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study cases``."""
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="cases drawn at the same time (default: one per core)")
    parser.add_argument("--case", action="append", choices=paths.CASES[1:], dest="names",
                        help="only this case (repeatable; default: every atlas case)")
    parser.add_argument("--baseline", action="store_true",
                        help="also the baseline's chain (pipeline, baselines, its notebooks), "
                             "first")
    parser.add_argument("--force", action="store_true",
                        help="with --baseline: recompute the baseline's design and worst case")


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study cases``: what the module docstring describes."""
    if args.workers < 1:
        raise UsageError(f"--workers: at least 1, not {args.workers}")
    if args.force and not args.baseline:
        raise UsageError("--force recomputes the baseline's design: give --baseline too")
    names, why = drawable(tuple(args.names or paths.CASES[1:]))
    for name, reason in why.items():
        print(f"no case {name}: {reason}", file=sys.stderr)
    names = ["baseline", *names] if args.baseline else names
    try:
        for r in draw_all(names, args.workers,
                          run=functools.partial(draw, force=args.force)):
            print(f"case {r['case']}: drawn in {r['seconds']:.0f} s")
    except CaseFailedError as err:
        print(err, file=sys.stderr)
        raise SystemExit(1) from None
