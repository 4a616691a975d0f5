"""softland: robust soft-landing control with quantized input.

The method of *Robust Soft-Landing Control with Quantized Input* for any polytopic
linear plant with a finite input set, one module per mathematical object:

- :mod:`softland.polyhedra`: polytopes (Qhull, pycddlib, HiGHS);
- :mod:`softland.systems`: the polytopic system (6) and the exact ZOH;
- :mod:`softland.rounding`: the rounding rule (7), Voronoi cells, the error set (9);
- :mod:`softland.synthesis`: the SDP (10) for the weight W* and its line search;
- :mod:`softland.relaxed_input`: Algorithm 1, the relaxed input set U;
- :mod:`softland.invariance`: Pre (12), Algorithm 2, its certificate, C_xu (13);
- :mod:`softland.exact`: the certificate rechecked in exact rational arithmetic;
- :mod:`softland.mpc`: the MPC (11) as a condensed QP, its working-set solver (DAQP), the
  OSQP backend and the recovery (certificates, projection, fallback);
- :mod:`softland.controller`: the controller of Sec. 3, the MPC (11) and the rule (7) in
  series with a policy where (11) is infeasible;
- :mod:`softland.simulation`: the closed loop (11) -> (7) -> (6) on a caller's plant;
- :mod:`softland.plotting`: matplotlib helpers (the ``plot`` extra);
- :mod:`softland.tolerances`: every numerical threshold, with its reason.

The case study of Sec. 4 (the vehicle, its ledger, the figures, the report) is the
separate package :mod:`softland.study`, which the core never imports.

Examples
--------
>>> import numpy as np
>>> from softland import RoundingRule
>>> rule = RoundingRule(np.array([[-1.0], [0.0], [1.0]]), np.eye(1))
>>> rule(np.array([[0.4], [-0.7]])).ravel().tolist()
[0.0, -1.0]
"""

__version__ = "0.2.0"  # also in CITATION.cff (tests/test_readme.py checks)

from softland.controller import ControlStep, QuantizedController
from softland.exact import ExactCertificate, exact_certificate
from softland.invariance import (
    InvarianceCertificate,
    InvarianceError,
    RCISet,
    ReducedModel,
    admissible_set,
    algorithm2,
    certify,
    predecessor,
    reduce_cover,
)
from softland.mpc import (
    InfeasibleStateError,
    QuantizedMPC,
    SoftLandingMPC,
    SolverError,
    Status,
    StepResult,
    Tuning,
)
from softland.polyhedra import GeometryError, Polytope
from softland.relaxed_input import RelaxedInputSet, algorithm1
from softland.rounding import RoundingRule
from softland.simulation import Trajectory, margin, simulate
from softland.synthesis import EllipsoidalDesign, InfeasibleDesignError, design_weight
from softland.systems import PolytopicSystem, zoh
from softland.tolerances import DEFAULT, Tolerances
from softland.vertex_enumeration import VertexEnumeration, enumerate_vertices

__all__ = [
    "DEFAULT",
    "ControlStep",
    "EllipsoidalDesign",
    "ExactCertificate",
    "GeometryError",
    "InfeasibleDesignError",
    "InfeasibleStateError",
    "InvarianceCertificate",
    "InvarianceError",
    "Polytope",
    "PolytopicSystem",
    "QuantizedController",
    "QuantizedMPC",
    "RCISet",
    "ReducedModel",
    "RelaxedInputSet",
    "RoundingRule",
    "SoftLandingMPC",
    "SolverError",
    "Status",
    "StepResult",
    "Tolerances",
    "Trajectory",
    "Tuning",
    "VertexEnumeration",
    "__version__",
    "admissible_set",
    "algorithm1",
    "algorithm2",
    "certify",
    "design_weight",
    "enumerate_vertices",
    "exact_certificate",
    "margin",
    "predecessor",
    "reduce_cover",
    "simulate",
    "zoh",
]
