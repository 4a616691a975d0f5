"""The README's library example runs and does what its comments say."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from softland.study.report import render_readme

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"


def test_readme_quick_start_runs():
    text = README.read_text()
    section = text[text.index("## Using the library on your own plant"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    result, rci, C_xu, Q, ctrl = (scope[k] for k in ("result", "rci", "C_xu", "Q",
                                                      "controller"))
    # U contains conv(Q), and the error set lies in E(W*) (Corollary 2).
    assert np.all(result.U.contains(Q))
    w = result.error_set.vertices
    assert np.max(np.einsum("ij,jk,ik->i", w, result.design.W, w)) <= 1.0 + 1e-9
    # C is certified and the state the loop ends in is in C; so was every state on the way,
    # which the rerun below checks step by step for both vertex systems and the nominal one.
    assert rci.certificate.holds
    A, B = scope["A"], scope["B"]
    for gain in (0.9, 1.0, 1.1):
        x = np.array([0.8, 0.0])
        assert np.all(rci.C.contains(x[None]))
        ctrl.reset()
        for _ in range(50):
            s = ctrl.step(x)
            u, q = s.u, s.q
            assert s.status == "optimal"  # inside C, (11) is feasible: no fallback
            assert np.all(C_xu.contains(np.r_[x, u][None], tol=1e-9))  # (x0, u0) in C_xu
            np.testing.assert_array_equal(q, result.rule(u[None])[0])  # q = q(u0) by (7)
            assert np.any(np.all(np.isclose(Q, q), axis=1))  # a point of Q
            x = A @ x + gain * B @ q
            assert np.all(rci.C.contains(x[None])), x


def test_readme_timings_match_the_data():
    """The generated block of the README is what the data in figures/data give."""
    text = README.read_text()
    assert text == render_readme(text, ROOT / "figures/data")


def test_citation_names_this_version():
    """CITATION.cff cites the package version that is installed, and the paper by title."""
    from softland import __version__

    text = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^version: (\S+)$", text, re.M).group(1) == __version__
    assert 'title: "Robust Soft-Landing Control with Quantized Input"' in text


def test_the_report_narrates_no_history():
    """The report describes the code as it is: its template and prose name no package
    version (no 'version 0.1.0 trusted it'); versions the report prints come from the data
    files (the benchmark's, the engine's), not from its text."""
    texts = [*sorted((ROOT / "paper").glob("*.template.md")),
             ROOT / "lib/softland/study/report.py"]
    named = {(p.name, v) for p in texts
             for v in re.findall(r"\b\d+\.\d+\.\d+\b", p.read_text())}
    assert not named, named


def test_readme_quotes_the_monte_carlo_counts():
    """Independent of the generator: the README's claims show the counts of montecarlo.json."""
    import json

    text = README.read_text()
    runs = json.loads((ROOT / "figures/data/montecarlo.json").read_text())["runs"]
    for rule in ("designed", "naive"):
        fast, slow = (next(r for r in runs if r["controller"] == rule and r["tuning"] == t)
                      for t in ("fast", "slow"))
        assert (f"violated X: {fast['violated_X']}/{fast['trials']} (fast), "
                f"{slow['violated_X']}/{slow['trials']} (slow)") in text
