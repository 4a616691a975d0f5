"""paper/report.md is exactly what the generator makes of the committed data."""

from __future__ import annotations

import json
from pathlib import Path

from softland.study.report import render

ROOT = Path(__file__).resolve().parents[2]


def test_report_matches_the_data():
    assert (ROOT / "paper/report.md").read_text() == render(ROOT / "figures/data")


def test_report_quotes_the_monte_carlo_counts():
    """Independent of the template: each run's violated/trials appears in the report."""
    text = (ROOT / "paper/report.md").read_text()
    mc = json.loads((ROOT / "figures/data/montecarlo.json").read_text())
    for r in mc["runs"]:
        row = f"| {r['rule']} | {r['tuning']} | {r['violated_X']}/{r['trials']} |"
        assert row in text


def test_verdicts_follow_the_data(tmp_path):
    """Change the measured counts and the claims table changes with them."""
    import shutil

    data = tmp_path / "data"
    shutil.copytree(ROOT / "figures/data", data, ignore=shutil.ignore_patterns("*.npz"))
    mc = json.loads((data / "montecarlo.json").read_text())
    for r in mc["runs"]:
        r["violated_X"] = r["trials"] if r["rule"] == "naive" else 1
    (data / "montecarlo.json").write_text(json.dumps(mc))
    text = render(data)
    row = next(line for line in text.splitlines() if line.startswith("| with W = I every"))
    assert row.endswith("| reproduced |")
    row = next(line for line in text.splitlines() if line.startswith("| with W* no trajectory"))
    assert row.endswith("| partly |")


def test_template_placeholders_must_match():
    import pytest

    from softland.study.report import fill

    assert fill("a {{x}} b", {"x": "1"}) == "a 1 b"
    with pytest.raises(KeyError, match="without a value"):
        fill("{{x}} {{y}}", {"x": "1"})
    with pytest.raises(KeyError, match="without a placeholder"):
        fill("{{x}}", {"x": "1", "z": "2"})



def test_sign_flip_verdict_follows_the_ledger(tmp_path):
    """The 'often' threshold is the ledger's value: lowering it below the measured rate
    turns the verdict around, and the report quotes the threshold."""
    from softland.study.report import load

    files = load(ROOT / "figures/data")
    flips = max(r["electric_sign_flips"] for r in files["montecarlo"]["runs"]
                if r["rule"] == "designed")
    files["design"]["parameters"]["often_fraction"] = flips / 2
    row = next(line for line in render(files).splitlines() if line.startswith("| q_e often"))
    assert row.endswith("| reproduced |") and f"'often' as >= {flips / 2:.0%}" in row
