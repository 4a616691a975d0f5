"""One provenance policy: a result is keyed by the code that runs and the values it reads,
never by prose. Checked on copies of the package edited the way a maintainer would."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import softland
from softland.study import atlas, provenance
from softland.study.atlas import task

PACKAGE = Path(softland.__file__).resolve().parent

# The atlas's version formula computed in a fresh interpreter on another copy of the
# package: only the space is imported (its BASELINE values), so a run takes ~1 s.
# The modules and exclusions are the task's own (read here, not retyped: a list that
# drifted from task.NOT_CODE made every comparison below fail).
_VERSION = ("from softland.study import provenance\n"
            "from softland.study.atlas import space\n"
            f"print(provenance.code_version({task.TASK_MODULES!r}, "
            f"exclude={task.NOT_CODE!r}, "
            "values={'BASELINE': space.BASELINE}))\n")


def _version_of_edited(tmp_path: Path, edits: dict[str, tuple[str, str]]) -> str:
    """The atlas's row version computed on a copy of the package with ``edits`` applied:
    {relative path: (pattern, replacement)}, each pattern required to match once."""
    root = tmp_path / "lib"
    shutil.copytree(PACKAGE, root / "softland",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for rel, (pattern, repl) in edits.items():
        f = root / "softland" / rel
        text, n = re.subn(pattern, repl, f.read_text(), count=1)
        assert n == 1, f"{rel}: {pattern!r} not found"
        f.write_text(text)
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", _VERSION], env=env, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


def test_the_subprocess_formula_is_the_atlas_version(tmp_path):
    assert _version_of_edited(tmp_path, {}) == atlas.version()


@pytest.mark.parametrize("what, edits", [
    ("a dimension's why", {"study/atlas/space.py": (
        r'"sample period \[s\] \(ledger 0.5\): each rounding error acts for dt"',
        '"the sample period, reworded"')}),
    ("a named row's why", {"study/atlas/space.py": (
        r'"U = U_0 = conv\(Q\): Algorithm 1 stopped at k = 0"', '"U_0, as the sweep had it"')}),
    ("a ledger reason", {"study/case_study.py": (
        r'"sample period: a quarter of tau_a; "', '"the sample period, a quarter of tau_a; "')}),
    ("the ledger's shared sentence", {"study/case_study.py": (
        r'"at U_0\); a starting point', '"at U_0); a start')}),
    ("a docstring and a comment", {"invariance.py": (r'"""', '"""Reworded. ')}),
    ("a tolerance's reason", {"tolerances.py": (
        r'"Cap on Algorithm 1; the case study needs about five."', '"A cap."')}),
])
def test_prose_edits_keep_every_row_current(tmp_path, what, edits):
    """Rewording leaves the version, so every stored row stays current."""
    assert _version_of_edited(tmp_path, edits) == atlas.version(), what


@pytest.mark.parametrize("what, edits", [
    ("the Monte Carlo horizon", {"study/atlas/task.py": (r"HORIZON_S = 300.0",
                                                         "HORIZON_S = 301.0")}),
    ("a dimension's baseline", {"study/atlas/space.py": (
        r'each rounding error acts for dt",\n\s+_B.dt,',
        'each rounding error acts for dt", 0.4,')}),
    ("a ledger number", {"study/case_study.py": (r"dt: float = _p\(0.5,",
                                                 "dt: float = _p(0.4,")}),
    ("a tolerance", {"tolerances.py": (r"800,\n(\s+)\"Facets of Omega_k",
                                       r'801,\n\1"Facets of Omega_k')}),
    ("a statement of Algorithm 2", {"invariance.py": (r"\ndef ", "\n_EDITED = 1\n\n\ndef ")}),
    # Imported as `from softland.mpc import QuantizedMPC`: followed through the re-export.
    ("a statement of the MPC's working-set solver", {"mpc/working_set.py": (
        r"\ndef ", "\n_EDITED = 1\n\n\ndef ")}),
    ("an error message a row records", {"relaxed_input.py": (
        r'f"Algorithm 1 fails at U_0', 'f"Algorithm 1 failed at U_0')}),
])
def test_code_and_value_edits_invalidate_the_rows(tmp_path, what, edits):
    """A change of what runs, or of a value the task reads, changes the version."""
    assert _version_of_edited(tmp_path, edits) != atlas.version(), what


def test_the_row_version_covers_what_a_row_runs_and_nothing_else():
    """The design, closed loop, Monte Carlo and claims with every softland module they
    import; not the baselines, plotting, report, the atlas's runner or analysis."""
    files = provenance.code_files(atlas.TASK_MODULES, atlas.NOT_CODE)
    names = {str(f.relative_to(PACKAGE)) for f in files}
    assert {"mpc/condensed.py", "mpc/working_set.py", "mpc/recovery.py", "mpc/status.py",
            "mpc/tuning.py", "mpc/controller.py", "rounding.py", "invariance.py",
            "synthesis.py", "relaxed_input.py", "simulation.py", "exact.py", "polyhedra.py",
            "tolerances.py", "study/design.py", "study/closed_loop.py", "study/trials.py",
            "study/summary.py", "study/montecarlo.py", "study/claims.py", "study/vehicle.py",
            "study/case_study.py", "study/atlas/task.py"} <= names
    assert not names & {"miqp.py", "plotting.py", "__init__.py", "mpc/__init__.py",
                        "study/baselines.py", "study/report.py", "study/figures.py",
                        "study/readings.py", "study/atlas/runner.py",
                        "study/atlas/analysis.py", "study/atlas/verdicts.py",
                        "study/atlas/effects.py", "study/atlas/selection.py",
                        "study/atlas/refreshes.py", "study/atlas/space.py",
                        "study/atlas/agreement.py", "study/provenance.py", "study/cache.py"}
    # What is left out as documentation holds data only: no function or class to run.
    import ast
    import importlib

    tree = ast.parse(Path(importlib.import_module("softland.study.readings").__file__)
                     .read_text())
    assert all(isinstance(node, (ast.Expr, ast.Assign, ast.AnnAssign, ast.ImportFrom))
               for node in tree.body)


def test_normalized_source_drops_prose_only():
    n = provenance.normalized
    base = 'def f(x, why=""):\n    return x\n\nf(1, "a")\ng(2, why="b")\n'
    assert n(base) == n(base.replace('"a"', '"c"').replace('"b"', '"d"'))
    assert n(base) != n(base.replace("f(1,", "f(2,"))
    # A text constant read only in prose is prose; one read by code is code.
    assert n('T = "x"\nf(1, why=T)') == n('T = "y"\nf(1, why=T)')
    assert n('T = "x"\nf(1, why=T)\nprint(T)') != n('T = "y"\nf(1, why=T)\nprint(T)')


def test_values_are_digested_exactly_and_unknown_types_refused():
    d = provenance.digest
    assert d({"a": 0.1, "b": (1, 2)}) == d({"b": (1, 2), "a": 0.1})
    assert d(0.1) != d(0.1 + 1e-17) or 0.1 == 0.1 + 1e-17
    assert d(1.0) != d(1.0000000000000002)
    with pytest.raises(TypeError, match="cannot key"):
        d(object())


def test_an_unknown_module_or_a_bare_string_is_an_error_naming_the_argument():
    with pytest.raises(ValueError, match="modules"):
        provenance.code_files(["softland.no_such_module"])
    with pytest.raises(TypeError, match="modules: a sequence"):
        provenance.code_version("softland.mpc")
    with pytest.raises(TypeError, match="exclude: a sequence"):
        provenance.code_version(["softland.mpc"], exclude="softland.polyhedra")
    # A failing call leaves nothing behind: the next one gives the same version.
    assert provenance.code_version(["softland.mpc.controller"]) == provenance.code_version(
        ("softland.mpc.controller",))
