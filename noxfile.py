"""Sessions of softland: ``nox -s tests`` (default), ``figures``, ``bench``, ``lint``.

Each session installs the pinned environment of ``requirements/figures.lock`` and the
package itself, so a fresh machine needs only Python >= 3.11, a C compiler (for
pycddlib-standalone) and nox.
"""

from __future__ import annotations

from pathlib import Path

import nox

nox.needs_version = ">=2024.4"
nox.options.default_venv_backend = "uv|virtualenv"
nox.options.sessions = ["tests"]

PYTHON = ["3.11", "3.12", "3.13"]
LOCK = "requirements/figures.lock"
# Multi-threaded OpenBLAS on this 2-core machine gave tail latencies 10-300x the median.
ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
NOTEBOOKS = ["notebooks/fig1_rounding.py", "notebooks/fig2_closed_loop.py",
             "notebooks/fig3_inputs.py"]


def _install(session: nox.Session) -> None:
    session.install("-r", LOCK)
    session.install("--no-deps", "-e", ".")


@nox.session(python=PYTHON[0])
def tests(session: nox.Session) -> None:
    """Unit, property and doctest suite (hypothesis profile 'ci')."""
    _install(session)
    session.run("pytest", "lib/softland", "tests", *session.posargs,
                env={**ENV, "HYPOTHESIS_PROFILE": "ci"})


@nox.session(python=PYTHON[0])
def figures(session: nox.Session) -> None:
    """Design, Monte Carlo, recording and sweep into figures/data, then every notebook."""
    _install(session)
    session.run("python", "-m", "softland.pipeline", "--sweep", *session.posargs, env=ENV)
    for nb in NOTEBOOKS:
        session.run("python", nb, env=ENV)
    session.run("python", "-m", "softland.report", env=ENV)


@nox.session(python=PYTHON[0], default=False)
def notebooks(session: nox.Session) -> None:
    """Execute every notebook as a real notebook and render it to HTML (figures/notebooks/)."""
    _install(session)
    session.install("-r", "requirements/notebooks.lock")
    session.run("python", "-m", "softland.pipeline", env=ENV)
    Path("figures/notebooks").mkdir(parents=True, exist_ok=True)
    executed = []
    for nb in NOTEBOOKS:
        out = f"figures/notebooks/{Path(nb).stem}.ipynb"
        # --run-path .: the notebooks read figures/data relative to the repository root.
        session.run("jupytext", "--to", "ipynb", "--execute", "--run-path", ".",
                    "--output", out, nb, env=ENV)
        executed.append(out)
    session.run("jupyter", "nbconvert", "--to", "html", *executed, env=ENV)


@nox.session(python=PYTHON[0], default=False)
def bench(session: nox.Session) -> None:
    """Timings of the offline design into figures/data/bench.json (not a test)."""
    _install(session)
    session.run("python", "-m", "softland.benchmark", *session.posargs, env=ENV)


@nox.session(python=PYTHON[0], default=False)
def lint(session: nox.Session) -> None:
    """ruff on the library, tests, notebooks and this file."""
    session.install("ruff==0.17.7")
    session.run("ruff", "check", "lib", "tests", "notebooks", "noxfile.py")
