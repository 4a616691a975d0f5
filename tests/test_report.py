"""paper/report.md is exactly what the generator makes of the committed data."""

from __future__ import annotations

import json
from pathlib import Path

from softland.report import render

ROOT = Path(__file__).resolve().parents[1]


def test_report_matches_the_data():
    assert (ROOT / "paper/report.md").read_text() == render(ROOT / "figures/data")


def test_report_quotes_the_monte_carlo_counts():
    """Independent of the template: each run's violated/trials appears in the report."""
    text = (ROOT / "paper/report.md").read_text()
    mc = json.loads((ROOT / "figures/data/montecarlo.json").read_text())
    for r in mc["runs"]:
        row = f"| {r['rule']} | {r['tuning']} | {r['violated_X']}/{r['trials']} |"
        assert row in text
