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
