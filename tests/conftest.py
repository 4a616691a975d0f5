"""Shared fixtures and hypothesis profiles for the softland test-suite.

Profiles
--------
ci  : deterministic (derandomize=True), 60 examples per property, no deadline
      (cdd / HiGHS calls have run-to-run timing jitter), blobs printed so that a
      failure can be reproduced with ``@reproduce_failure``.
dev : 200 random examples per property, for local exploration.

Select with the environment variable ``HYPOTHESIS_PROFILE`` (default ``ci``).
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

import softland.study.case_study
import softland.study.vehicle
import softland.systems

settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True,
                          print_blob=True)
settings.register_profile("dev", deadline=None, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def case() -> softland.study.case_study.CaseStudy:
    """The default case study of Sec. 4."""
    return softland.study.case_study.CaseStudy()


@pytest.fixture(scope="session")
def cover(case) -> softland.systems.PolytopicSystem:
    """The polytopic cover (6) of the default case study (built once, ~0.1 s)."""
    return softland.study.vehicle.polytopic_cover(case)


@pytest.fixture(scope="session")
def offline(case):
    """The full offline design (cover, Algorithm 1) of the default case study (~8 s)."""
    import softland.study.design

    return softland.study.design.compute_design(case)


@pytest.fixture(scope="session")
def design():
    """The baseline's committed design (``figures/data/design.json``), loaded once."""
    import softland.study.design
    import softland.study.paths

    return softland.study.design.load_design(softland.study.paths.DESIGN)
