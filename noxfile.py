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
ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg",
       "SOURCE_DATE_EPOCH": "0"}
NOTEBOOKS = ["notebooks/fig1_rounding.py", "notebooks/fig2_closed_loop.py",
             "notebooks/fig3_inputs.py"]


# Wall times of the sessions: each writes its own into TIMINGS (untracked); the figures
# session merges them into the committed figures/data/sessions.json, which the README's
# timing table is generated from. Only the figures session touches a tracked file.
TIMINGS = Path(".nox/timings")
SESSIONS_JSON = Path("figures/data/sessions.json")


def _install(session: nox.Session) -> float:
    """Install the pinned environment and the package; return the seconds it took."""
    t0 = time.perf_counter()
    session.install("-r", LOCK)
    session.install("--no-deps", "-e", ".")
    return time.perf_counter() - t0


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
    """Unit, property and doctest suite (hypothesis profile 'ci')."""
    t0 = time.perf_counter()
    install_s = _install(session)
    session.run("pytest", "lib/softland", "tests", *session.posargs,
                env={**ENV, "HYPOTHESIS_PROFILE": "ci"})
    if not session.posargs:  # a full run, not a selection of tests
        _record(session, install_s, t0)


@nox.session(python=PYTHON[0])
def figures(session: nox.Session) -> None:
    """Design, Monte Carlo, recording and sweep into figures/data, every notebook, the report."""
    t0 = time.perf_counter()
    install_s = _install(session)
    session.run("python", "-m", "softland.study.pipeline", "--sweep", *session.posargs, env=ENV)
    for nb in NOTEBOOKS:
        session.run("python", nb, env=ENV)
    _record(session, install_s, t0)
    _merge_timings()
    # Last: the report and the README's timing table read everything written above.
    session.run("python", "-m", "softland.study.report", env=ENV)


@nox.session(python=PYTHON[0], default=False)
def notebooks(session: nox.Session) -> None:
    """Execute every notebook as a real notebook and render it to HTML (figures/notebooks/)."""
    t0 = time.perf_counter()
    install_s = _install(session)
    t1 = time.perf_counter()
    session.install("-r", "requirements/notebooks.lock")
    install_s += time.perf_counter() - t1
    session.run("python", "-m", "softland.study.pipeline", env=ENV)
    Path("figures/notebooks").mkdir(parents=True, exist_ok=True)
    executed = []
    for nb in NOTEBOOKS:
        out = f"figures/notebooks/{Path(nb).stem}.ipynb"
        # --run-path .: the notebooks read figures/data relative to the repository root.
        session.run("jupytext", "--to", "ipynb", "--execute", "--run-path", ".",
                    "--output", out, nb, env=ENV)
        executed.append(out)
    session.run("jupyter", "nbconvert", "--to", "html", *executed, env=ENV)
    _record(session, install_s, t0)


@nox.session(python=PYTHON[0], default=False)
def bench(session: nox.Session) -> None:
    """Timings of the offline design into figures/data/bench.json (not a test)."""
    t0 = time.perf_counter()
    install_s = _install(session)
    session.run("python", "-m", "softland.study.benchmark", *session.posargs, env=ENV)
    _record(session, install_s, t0)


@nox.session(python=PYTHON[0], default=False)
def lint(session: nox.Session) -> None:
    """ruff on the library, tests, notebooks and this file."""
    session.install("ruff==0.17.7")
    session.run("ruff", "check", "lib", "tests", "notebooks", "noxfile.py")
