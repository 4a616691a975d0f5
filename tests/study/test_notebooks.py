"""The notebooks are documentation that drives the library: no algorithm code of their own.

Executing the figure notebooks is the figures session's job (minutes on a cold cache);
here they are parsed. The tutorial ``00_your_plant.py`` runs in seconds and is executed.
"""

from __future__ import annotations

import ast
import re
import runpy
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.py"))
FIGURES = [nb for nb in NOTEBOOKS if nb.name.startswith("fig")]
TUTORIAL = ROOT / "notebooks/00_your_plant.py"
#: Imports a notebook may use: the library, numpy for arrays, matplotlib to show them.
ALLOWED_IMPORTS = ("softland", "numpy", "matplotlib")
#: Calls that must go through softland.study.cache.cached in the figure notebooks.
EXPENSIVE = {"algorithm1", "algorithm2", "design_weight", "admissible_set", "run",
             "compute_design", "certify", "polytopic_cover"}
#: The one documented loop: Fig. 2's trial written out step by step.
STEP_LOOP = ("fig2_closed_loop.py", "# the documented step-by-step loop")


def cells(path: Path) -> list[tuple[str, str]]:
    """(header line, body) of each jupytext percent cell."""
    parts = re.split(r"^(# %%.*)$", path.read_text(), flags=re.M)
    return [(parts[i], parts[i + 1]) for i in range(1, len(parts), 2)]


def test_there_are_the_expected_notebooks():
    assert [nb.name for nb in NOTEBOOKS] == ["00_your_plant.py", "atlas.py", "baselines.py",
                                             "fig1_rounding.py",
                                             "fig2_closed_loop.py", "fig3_inputs.py"]


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_no_algorithm_code(nb):
    """No function or class definitions, no loops but the documented one, library imports."""
    tree = ast.parse(nb.read_text())
    loops = []
    for node in ast.walk(tree):
        assert not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)), \
            f"{nb.name}:{node.lineno}: a definition; algorithms belong in softland"
        if isinstance(node, (ast.For, ast.While, ast.AsyncFor)):
            loops.append(node)
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module]
        else:
            continue
        assert all(n.split(".")[0] in ALLOWED_IMPORTS for n in names), \
            f"{nb.name}:{node.lineno}: imports {names}; numerical work goes through softland"
    lines = nb.read_text().splitlines()
    for loop in loops:
        assert nb.name == STEP_LOOP[0] and STEP_LOOP[1] in lines[loop.lineno - 1], \
            f"{nb.name}:{loop.lineno}: a loop of its own"
    assert len(loops) == (1 if nb.name == STEP_LOOP[0] else 0)


def _memoized_names(tree) -> dict[str, int]:
    """Names a notebook rebinds through softland.study.cache.memoized, with the line:
    ``f = memoized(f)``, ``f, g = memoized(f), memoized(g)`` or ``f, g = map(memoized, (f, g))``."""
    out = {}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            continue
        target, value = node.targets[0], node.value
        names = [t.id for t in getattr(target, "elts", [target]) if isinstance(t, ast.Name)]
        values = getattr(value, "elts", [value])
        if (isinstance(value, ast.Call) and getattr(value.func, "id", None) == "map"
                and getattr(value.args[0], "id", None) == "memoized"):
            values = [ast.Call(func=ast.Name("memoized"), args=[v], keywords=[])
                      for v in value.args[1].elts]
        for name, v in zip(names, values, strict=False):
            if (isinstance(v, ast.Call) and getattr(v.func, "id", None) == "memoized"
                    and getattr(v.args[0], "id", None) == name):
                out[name] = node.lineno
    return out


@pytest.mark.parametrize("nb", FIGURES, ids=lambda p: p.name)
def test_expensive_calls_go_through_the_cache(nb):
    """An expensive step is called through cached(), or by its own name once the setup
    has rebound it with memoized() (the teaching cells then read as the method)."""
    tree = ast.parse(nb.read_text())
    memo = _memoized_names(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            name = node.func.id
            assert name not in EXPENSIVE or memo.get(name, node.lineno) < node.lineno, \
                f"{nb.name}:{node.lineno}: {name}(...) directly; memoize it or use cached()"


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_header_parameters_and_claim_cells(nb):
    cs = cells(nb)
    head, body = cs[0]
    assert head.startswith("# %% [markdown]") and body.lstrip().startswith("# # ")
    assert "**Equations.**" in body and "**Claim" in body
    assert re.search(r"^# > ", body, re.M), "the header quotes the paper's claim"
    params = [b for h, b in cs if 'tags=["parameters"]' in h]
    assert len(params) == 1, "exactly one parameters cell"
    code = [b for h, b in cs if "[markdown]" not in h]
    asserts = [b for b in code if re.search(r"^assert ", b, re.M)]
    assert asserts, "a cell asserts the claim's numbers"


@pytest.mark.parametrize("nb", FIGURES, ids=lambda p: p.name)
def test_figure_notebooks_check_against_the_reports_data(nb):
    """The assert cell reads the report's data (report.load) and its verdict rules."""
    text = nb.read_text()
    assert "load(paths.DATA)" in text and "claims." in text
    name = nb.name[:4]
    assert f'paths.figure("{name}")' in text and f'paths.figure("{name}", "pdf")' in text


def test_tutorial_uses_only_the_core():
    tree = ast.parse(TUTORIAL.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert not node.module.startswith("softland.study"), node.module


def test_tutorial_runs(monkeypatch, tmp_path):
    """00_your_plant.py runs as a script, asserts its claim, and fast."""
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)  # it writes nothing
    import matplotlib

    matplotlib.use("Agg")
    t0 = time.perf_counter()
    scope = runpy.run_path(str(TUTORIAL))
    assert time.perf_counter() - t0 < 60
    assert scope["cert"].holds and scope["worst"] >= 0
    assert not any(tmp_path.iterdir())
