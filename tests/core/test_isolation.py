"""The core never imports the case study, and importing it pulls in no plotting or viewer;
every third-party package the code imports is declared."""

from __future__ import annotations

import ast
import importlib.metadata
import pkgutil
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import softland

ROOT = Path(__file__).resolve().parents[2]

CORE = sorted(m.name for m in pkgutil.iter_modules(softland.__path__) if m.name != "study")
# The core's one package, by concept (issue 20): its modules.
MPC = sorted(m.name for m in pkgutil.iter_modules(
    [str(Path(softland.__file__).parent / "mpc")]))


def _loaded_after(imports: list[str]) -> set[str]:
    """Modules loaded by a fresh interpreter after importing ``imports``."""
    code = ("import sys\n" + "".join(f"import {m}\n" for m in imports)
            + "print('\\n'.join(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True).stdout
    return set(out.split())


def test_core_modules_are_the_expected_objects():
    # One module per mathematical object (issue 9); a new module must be placed on purpose.
    assert set(CORE) == {"controller", "exact", "falsify", "invariance", "miqp", "mpc",
                         "plotting", "polyhedra", "relaxed_input", "rounding", "simulation",
                         "synthesis", "systems", "tolerances", "vertex_enumeration"}
    assert set(MPC) == {"condensed", "controller", "osqp_backend", "recovery", "status",
                        "tuning", "working_set"}


def test_no_core_module_loads_the_study():
    loaded = _loaded_after([f"softland.{m}" for m in CORE] + [f"softland.mpc.{m}" for m in MPC])
    study = sorted(m for m in loaded if m.startswith("softland.study"))
    assert study == [], f"core modules imported {study}"


def test_public_api_needs_neither_matplotlib_nor_rerun():
    loaded = _loaded_after(["softland"])
    assert "matplotlib" not in loaded and "rerun" not in loaded
    assert not any(m.startswith("softland.study") for m in loaded)


def test_public_api_is_exported():
    for name in softland.__all__:
        assert hasattr(softland, name), name
    assert softland.SoftLandingMPC is softland.QuantizedMPC


def _canonical(name: str) -> str:
    """A distribution name as pip compares them (PEP 503)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_names(requirements: list[str]) -> set[str]:
    return {_canonical(re.match(r"[A-Za-z0-9_.-]+", r).group(0)) for r in requirements}


def test_every_third_party_import_is_declared():
    """Each top-level import in lib/softland outside the standard library maps (through the
    installed distributions' top-level names) to a distribution pyproject.toml declares:
    a core module's in ``dependencies``, plotting's there or in the ``plot`` extra, the
    study's there or in the ``study`` extra (joblib was imported by study/cache.py and
    declared nowhere)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    base = _requirement_names(project["dependencies"])
    extras = {k: _requirement_names(v) for k, v in project["optional-dependencies"].items()}
    allowed = {"plotting.py": base | extras["plot"],
               "study/search_bench.py": base | extras["study"] | extras["bench"],
               "study/viewer.py": base | extras["study"] | extras["viewer"]}
    distributions = importlib.metadata.packages_distributions()
    package = Path(softland.__file__).parent
    missing = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()
        ok = allowed.get(rel, (base | extras["study"]) if rel.startswith("study/") else base)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for top in {n.split(".")[0] for n in names}:
                if top in sys.stdlib_module_names or top in ("__future__", "softland"):
                    continue
                dists = {_canonical(d) for d in distributions.get(top, [])}
                assert dists, f"{rel} imports {top}, which no installed distribution provides"
                if not dists & ok:
                    missing.append(f"{rel}: {top} ({', '.join(sorted(dists))})")
    assert not missing, "imported but not declared in pyproject.toml: " + "; ".join(missing)


def _import_graph() -> dict[str, set[str]]:
    """softland's modules -> the softland modules they import, at any depth of the file (a
    lazy import inside a function is an arrow too). ``from pkg import name`` points at the
    module ``pkg.name`` where one exists; importing a package points at every module its
    ``__init__`` imports from the package itself (its re-exports)."""
    import ast

    files = {}
    for f in Path(softland.__file__).parent.rglob("*.py"):
        parts = f.relative_to(ROOT / "lib").with_suffix("").parts
        is_pkg = parts[-1] == "__init__"
        files[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)

    def targets(name: str) -> set[str]:
        f, is_pkg = files[name]
        package = name if is_pkg else name.rsplit(".", 1)[0]
        out = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = package.split(".")[: len(package.split(".")) - node.level + 1] \
                    if node.level else []
                module = ".".join(base + ([node.module] if node.module else []))
                out |= {f"{module}.{a.name}" if f"{module}.{a.name}" in files else module
                        for a in node.names}
        return {t for t in out if t in files and t != name}

    direct = {n: targets(n) for n in files}

    def modules(t: str, seen: frozenset = frozenset()) -> set[str]:
        if not files[t][1]:
            return {t}
        return set().union(set(), *(modules(u, seen | {t}) for u in direct[t]
                                    if u.startswith(t + ".") and u not in seen))

    return {n: set().union(set(), *(modules(t) for t in ts)) - {n}
            for n, ts in direct.items() if not files[n][1]}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circle_and_no_arrow_up_from_the_core():
    """Over every import of every module (lazy ones too): no two modules import each other
    through any chain, and no core module imports the study. The cycle finder itself is
    checked on a graph with one circle."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    graph = _import_graph()
    assert "softland.study.atlas.analysis" in graph and graph["softland.study.cli"] == set()
    assert _cycles(graph) == []
    up = {(n, t) for n, ts in graph.items() for t in ts
          if not n.startswith("softland.study") and t.startswith("softland.study")}
    assert up == set()
