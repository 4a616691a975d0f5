"""The core never imports the case study, and importing it pulls in no plotting or viewer."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import softland

CORE = sorted(m.name for m in pkgutil.iter_modules(softland.__path__)
              if m.name != "study" and not m.ispkg)


def _loaded_after(imports: list[str]) -> set[str]:
    """Modules loaded by a fresh interpreter after importing ``imports``."""
    code = ("import sys\n" + "".join(f"import {m}\n" for m in imports)
            + "print('\\n'.join(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True).stdout
    return set(out.split())


def test_core_modules_are_the_expected_objects():
    # One module per mathematical object (issue 9); a new module must be placed on purpose.
    assert set(CORE) == {"exact", "invariance", "miqp", "mpc", "plotting", "polyhedra",
                         "relaxed_input", "rounding", "simulation", "synthesis", "systems",
                         "tolerances", "vertex_enumeration"}


def test_no_core_module_loads_the_study():
    loaded = _loaded_after([f"softland.{m}" for m in CORE])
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
