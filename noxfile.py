"""Sessions of softland: ``tests`` (default), ``figures``, ``notebooks``, ``bench``, ``lint``.

Each session installs the pinned environment of ``requirements/figures.lock`` and the
package itself, so a fresh machine needs only Python >= 3.11, a C compiler (for
pycddlib-standalone) and nox.
"""

from __future__ import annotations

import json
import os
import platform
import time
from datetime import date
from pathlib import Path

import nox

nox.needs_version = ">=2024.4"
nox.options.default_venv_backend = "uv|virtualenv"
nox.options.sessions = ["tests"]

PYTHON = ["3.11", "3.12", "3.13"]
LOCK = "requirements/figures.lock"
# Multi-threaded OpenBLAS on this 2-core machine gave tail latencies 10-300x the median.
# SOURCE_DATE_EPOCH: matplotlib then writes a fixed creation date into the PDFs, so a rerun
# reproduces them byte for byte.
# SOFTLAND_CASE: the baseline, whatever the caller's shell exports (each atlas case's chain
# sets its own: softland.study.case_figures).
ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg",
       "SOURCE_DATE_EPOCH": "0", "SOFTLAND_CASE": "baseline"}
# The baseline's notebooks in the order nox -s notebooks executes them: the tutorial, Fig. 1
# (Algorithm 1 through the cache), Fig. 2 (loads it and the pipeline's design, rechecks the
# certificate, adds the Monte Carlo), Fig. 3. nox -s figures runs the same in the baseline's
# chain (softland.study.case_figures.BASELINE_NOTEBOOKS), the atlas's last.
NOTEBOOKS = ["notebooks/00_your_plant.py", "notebooks/fig1_rounding.py",
             "notebooks/fig2_closed_loop.py", "notebooks/fig3_inputs.py", "notebooks/atlas.py",
             "notebooks/baselines.py"]
ATLAS_JSON = Path("figures/data/atlas.json")
ATLAS_NOTEBOOK = "notebooks/atlas.py"
NOTEBOOK_LOCK = "requirements/notebooks.lock"
BENCH_LOCK = "requirements/bench.lock"
VIEWER_LOCK = "requirements/viewer.lock"
NOTEBOOK_HTML = Path("figures/notebooks")
# In the kernel, figures are shown inline (into the HTML); savefig writes the same files as
# with Agg (matplotlib-inline overrides no rc values).
NOTEBOOK_ENV = {**ENV, "MPLBACKEND": "module://matplotlib_inline.backend_inline"}


# Wall times of the sessions: each writes its own into TIMINGS (untracked); the bench
# session merges them into the committed figures/data/sessions.json, which the README's
# timing table is generated from, so that `nox -s figures` on an unchanged checkout leaves
# `git status` clean (its results' own wall times go to the untracked
# figures/data/timings.json: softland.study.timings).
TIMINGS = Path(".nox/timings")
SESSIONS_JSON = Path("figures/data/sessions.json")


def _install(session: nox.Session, *extra_locks: str) -> float:
    """Install the pinned environment (and extra locks) and the package; return the seconds."""
    t0 = time.perf_counter()
    session.install("-r", LOCK, *(arg for lock in extra_locks for arg in ("-r", lock)))
    session.install("--no-deps", "-e", ".")
    return time.perf_counter() - t0


def _run_notebooks(session: nox.Session, notebooks=NOTEBOOKS, html: Path = NOTEBOOK_HTML,
                   env: dict | None = None) -> None:
    """Execute every notebook with a kernel into figures/notebooks/*.ipynb, then HTML.

    The notebooks call the library on live objects; their expensive calls go through
    softland.study.cache (.cache/softland/), so a rerun loads them. Each one writes its
    figure (figures/fig*.png/.pdf) and fails on an assert if its live numbers disagree
    with figures/data/*.json, which the pipeline wrote just before.
    """
    env = NOTEBOOK_ENV if env is None else env
    html.mkdir(parents=True, exist_ok=True)
    executed = []
    for nb in notebooks:
        out = str(html / f"{Path(nb).stem}.ipynb")
        # --run-path .: the kernel runs in the repository root, as the scripts did.
        session.run("jupytext", "--to", "ipynb", "--execute", "--run-path", ".",
                    "--output", out, nb, env=env)
        executed.append(out)
    session.run("jupyter", "nbconvert", "--to", "html", *executed, env=env)


def _chains(session: nox.Session) -> None:
    """The baseline (pipeline, baselines, its notebooks but the atlas's) and the atlas's
    cases (the paper-like configuration and the picks of the figure selection rules, each
    with its pipeline and Fig. 1-3 notebooks, once atlas.json exists: the atlas itself is
    ``nox -s atlas``, hours, not part of this session), side by side on the machine's
    cores (softland.study.case_figures). ``nox -s figures -- --force`` recomputes the
    baseline's design and worst case."""
    if not ATLAS_JSON.exists():
        session.log("figures/data/atlas.json not written yet: no atlas cases")
    session.run("python", "-m", "softland.study", "cases", "--baseline", *session.posargs,
                env=ENV)


def _record(session: nox.Session, install_s: float, t0: float) -> None:
    """Write this session's wall time (install and run) to TIMINGS."""
    TIMINGS.mkdir(parents=True, exist_ok=True)
    entry = {"install_s": round(install_s, 1),
             "run_s": round(time.perf_counter() - t0 - install_s, 1),
             "date": date.today().isoformat(), "machine": platform.machine(),
             "cpus": os.cpu_count()}
    (TIMINGS / f"{session.name}.json").write_text(json.dumps(entry) + "\n")


def _merge_timings() -> None:
    """Fold the recorded session times into figures/data/sessions.json."""
    merged = json.loads(SESSIONS_JSON.read_text()) if SESSIONS_JSON.exists() else {}
    sessions = merged.setdefault("sessions", {})
    for path in sorted(TIMINGS.glob("*.json")):
        sessions[path.stem] = json.loads(path.read_text())
    SESSIONS_JSON.write_text(json.dumps(merged, indent=1, sort_keys=True) + "\n")


@nox.session(python=PYTHON[0])
def tests(session: nox.Session) -> None:
    """Unit, property and doctest suite (hypothesis profile 'ci'), with its 20 slowest
    tests listed, on one pytest-xdist worker per core (``-- -n 0`` runs it in one
    process); the bench's and the viewer's locks too, so the declared imports of
    search_bench and viewer resolve."""
    t0 = time.perf_counter()
    install_s = _install(session, BENCH_LOCK, VIEWER_LOCK)
    # Each test is single-threaded (one BLAS thread), so a worker per core.
    session.run("pytest", "-n", "auto", "lib/softland", "tests", "--durations=20",
                *session.posargs, env={**ENV, "HYPOTHESIS_PROFILE": "ci"})
    if not session.posargs:  # a full run, not a selection of tests
        _record(session, install_s, t0)


@nox.session(python=PYTHON[0])
def figures(session: nox.Session) -> None:
    """Design, Monte Carlo and recording into figures/data; every notebook executed
    (figures/fig*.png/.pdf, figures/notebooks/*.ipynb and .html); the report."""
    t0 = time.perf_counter()
    install_s = _install(session, NOTEBOOK_LOCK)
    _chains(session)
    # After the chains: it says which atlas cases were drawn.
    _run_notebooks(session, [ATLAS_NOTEBOOK])
    _record(session, install_s, t0)
    # Last: the report reads everything written above.
    session.run("python", "-m", "softland.study", "report", env=ENV)


@nox.session(python=PYTHON[0], default=False)
def notebooks(session: nox.Session) -> None:
    """The figures session without the report: pipeline, then every notebook."""
    t0 = time.perf_counter()
    install_s = _install(session, NOTEBOOK_LOCK)
    session.run("python", "-m", "softland.study", "pipeline", *session.posargs, env=ENV)
    session.run("python", "-m", "softland.study", "baselines", env=ENV)
    _run_notebooks(session)
    _record(session, install_s, t0)


@nox.session(python=PYTHON[0], default=False)
def bench(session: nox.Session) -> None:
    """Timings of the offline design into figures/data/bench.json, then the worst-case
    search against uniform sampling and psy-taliro into figures/data/search_bench.json
    (not a test), and the sessions' last wall times into figures/data/sessions.json.
    ``nox -s bench -- search`` runs only the search comparison."""
    t0 = time.perf_counter()
    install_s = _install(session, BENCH_LOCK)
    args = list(session.posargs)
    if args[:1] != ["search"]:
        session.run("python", "-m", "softland.study", "bench", *args, env=ENV)
    else:
        session.run("python", "-m", "softland.study", "search-bench", *args[1:], env=ENV)
    if not args:
        session.run("python", "-m", "softland.study", "search-bench", env=ENV)
    _record(session, install_s, t0)
    _merge_timings()


@nox.session(python=PYTHON[0], default=False)
def atlas(session: nox.Session) -> None:
    """The claim atlas on dask.distributed into figures/data/atlas.json (hours; not in CI).

    Extra arguments go to ``python -m softland.study atlas``, e.g.
    ``nox -s atlas -- --scheduler tcp://host:8786`` for a running cluster. Rows are stored
    per configuration (figures/data/atlas_rows/), so an interrupted run resumes; each
    records its code version, and ``nox -s atlas -- --refresh`` recomputes the rows of
    other versions (longest first).
    """
    t0 = time.perf_counter()
    install_s = _install(session)
    # On Ctrl-C nox waits interrupt_timeout before it terminates the command: time for the
    # atlas to cancel its tasks and stop its cluster (a few seconds).
    session.run("python", "-m", "softland.study", "atlas", *session.posargs, env=ENV,
                interrupt_timeout=60.0)
    _record(session, install_s, t0)


@nox.session(python=PYTHON[0], default=False)
def lint(session: nox.Session) -> None:
    """ruff on the library, tests, notebooks and this file."""
    session.install("ruff==0.17.7")
    session.run("ruff", "check", "lib", "tests", "notebooks", "noxfile.py")


@nox.session(python=PYTHON[0], default=False)
def viewer(session: nox.Session) -> None:
    """Serve figures/closed_loop.rrd in rerun's web viewer; screenshot it to figures/viewer.png.

    Not in CI: it needs Debian's ``chromium`` and ``chromium-driver`` (software rendering;
    Selenium from requirements/viewer.lock drives them) and a few minutes. A
    missing recording is written first from the committed design (the Monte Carlo of
    ``nox -s figures``, only the .rrd); ``-- --make`` rewrites it.
    """
    _install(session, VIEWER_LOCK)
    session.run("python", "-m", "softland.study", "viewer", *session.posargs, env=ENV)
