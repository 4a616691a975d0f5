"""The README's library example runs and gives what it says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_quick_start_runs():
    text = README.read_text()
    section = text[text.index("## Using the library on your own plant"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    result, q, Q = scope["result"], scope["q"], scope["Q"]
    # The rounded inputs are points of Q, the chosen U contains conv(Q), and the
    # error set lies in E(W*) (Corollary 2), as the README says.
    assert all(np.any(np.all(np.isclose(Q, row), axis=1)) for row in q)
    assert np.all(result.U.contains(Q))
    w = result.error_set.vertices
    assert np.max(np.einsum("ij,jk,ik->i", w, result.design.W, w)) <= 1.0 + 1e-9
