"""The core tests' realistic plant: the case study's vertex systems, X and Q as plain
arrays from the committed ``figures/data/design.json``, read without the study package,
and the core's own Algorithm 1 on them, computed once per session."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from softland.polyhedra import Polytope
from softland.relaxed_input import algorithm1
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT

DESIGN = Path(__file__).resolve().parents[2] / "figures" / "data" / "design.json"


@pytest.fixture(scope="session")
def plant() -> SimpleNamespace:
    """``cover`` (the polytopic model (6): 44 vertex systems), ``X`` (the state
    constraints (5)) and ``Q`` (the 15 commands) of the case study, as data."""
    d = json.loads(DESIGN.read_text())
    systems = d["vertex_systems"]
    cover = PolytopicSystem(np.array([s["A"] for s in systems], dtype=float),
                            np.array([s["B"] for s in systems], dtype=float))
    return SimpleNamespace(cover=cover, X=Polytope(np.array(d["X"]["A"]), np.array(d["X"]["b"])),
                           Q=np.array(d["Q"], dtype=float))


@pytest.fixture(scope="session")
def alg1(plant):
    """Algorithm 1 on the case study's plant (a few seconds, once per session)."""
    return algorithm1(plant.Q, plant.cover, plant.X, DEFAULT)
