"""paper/report.md is exactly what the generator makes of the committed data."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from softland.study.report import APPENDICES, PAGES, render

ROOT = Path(__file__).resolve().parents[2]


def test_report_matches_the_data():
    assert (ROOT / "paper/report.md").read_text() == render(ROOT / "figures/data")


@pytest.mark.parametrize("name", APPENDICES)
def test_every_appendix_matches_the_data(name):
    """The ledger, the atlas, the baselines and the timings pages: each is what its
    template makes of the committed data, and the generator writes each of them."""
    template, page = PAGES[name]
    assert page.relative_to(ROOT / "paper") == Path(f"{name}.md")
    assert page.read_text() == render(ROOT / "figures/data", template)


def test_main_writes_the_report_and_every_appendix(tmp_path, monkeypatch):
    """One command writes the report, every appendix and the README."""
    from softland.study import cli

    readme = tmp_path / "README.md"
    readme.write_text((ROOT / "README.md").read_text())
    cli.main(["report", "--out", str(tmp_path / "report.md"), "--pages", str(tmp_path),
              "--readme", str(readme)])
    assert sorted(p.name for p in tmp_path.glob("*.md")) == sorted(
        ["README.md", "report.md", *(f"{name}.md" for name in APPENDICES)])
    for name in APPENDICES:
        assert (tmp_path / f"{name}.md").read_text() == PAGES[name][1].read_text()


def test_report_quotes_the_monte_carlo_counts():
    """Independent of the template: each run's violated/trials appears in the report."""
    text = (ROOT / "paper/report.md").read_text()
    mc = json.loads((ROOT / "figures/data/montecarlo.json").read_text())
    for r in mc["runs"]:
        row = f"| {r['controller']} | {r['tuning']} | {r['violated_X']}/{r['trials']} |"
        assert row in text


def test_verdicts_follow_the_data(tmp_path):
    """Change the measured counts and the claims table changes with them."""
    import shutil

    data = tmp_path / "data"
    shutil.copytree(ROOT / "figures/data", data, ignore=shutil.ignore_patterns("*.npz"))
    mc = json.loads((data / "montecarlo.json").read_text())
    for r in mc["runs"]:
        r["violated_X"] = r["trials"] if r["controller"] == "naive" else 1
    (data / "montecarlo.json").write_text(json.dumps(mc))
    text = render(data)
    row = next(line for line in text.splitlines() if line.startswith("| with W = I every"))
    assert row.endswith("| reproduced |")
    row = next(line for line in text.splitlines() if line.startswith("| with W* no trajectory"))
    assert row.endswith("| partly |")


def test_a_value_the_template_names_but_the_data_lacks_is_an_error(tmp_path):
    """The template is rendered with StrictUndefined: a missing fact raises, naming it,
    instead of leaving a blank in the report."""
    import jinja2

    from softland.study.report import environment, load

    (tmp_path / "t.md").write_text("C has {{ d.algorithm2.facets }} facets, {{ d.nothing }}.")
    with pytest.raises(jinja2.UndefinedError, match="nothing"):
        environment(tmp_path).get_template("t.md").render(d=load()["design"])


def test_sign_flip_verdict_follows_the_ledger(tmp_path):
    """The 'often' threshold is the ledger's value: lowering it below the measured rate
    turns the verdict around, and the report quotes the threshold."""
    from softland.study.report import load

    files = load(ROOT / "figures/data")
    flips = max(r["sign_flip_fraction"] for r in files["montecarlo"]["runs"]
                if r["controller"] == "designed")
    files["design"]["parameters"]["often_fraction"] = flips / 2
    row = next(line for line in render(files).splitlines() if line.startswith("| q_e often"))
    assert row.endswith("| reproduced |") and f"'often' as >= {flips / 2:.0%}" in row


def _cells(line: str) -> int:
    """Cells of a markdown table line (escaped pipes are text, not separators)."""
    return len(line.strip().strip("|").replace("\\|", "").split("|"))


@pytest.mark.parametrize("page", ["report", *APPENDICES])
def test_every_table_row_has_its_headers_cells(page):
    """Each table of the report and its appendices: every row has as many cells as the
    header above it (a row built from a string once split into one cell per character)."""
    lines = (ROOT / f"paper/{page}.md").read_text().splitlines()
    tables = 0
    for i, line in enumerate(lines[:-1]):
        if line.startswith("|") and lines[i + 1].startswith("|---"):
            tables += 1
            width, j = _cells(line), i + 2
            while j < len(lines) and lines[j].startswith("|"):
                assert _cells(lines[j]) == width, (line, lines[j])
                j += 1
    assert tables >= (5 if page == "report" else 1)


def _timings(files: dict) -> str:
    """The timings page (the report's appendix of ``nox -s bench``) rendered from
    ``files``."""
    from softland.study.report import TIMINGS_TEMPLATE

    return render(files, TIMINGS_TEMPLATE)


def test_the_solver_time_sentence_follows_the_bench():
    """The timings' sentence on the time inside the solvers says what bench.json says:
    above the target 'exceeds', at or below 'stays below', and nothing for a NaN (a
    comparison that is false both ways must not read as 'below')."""
    import copy

    from softland.study.report import load

    files = load()
    target = files["bench"]["targets"]["offline_total_s"]
    for value, word in ((target + 1.0, "exceeds"), (target, "stays below"),
                        (float("nan"), None)):
        f = copy.deepcopy(files)
        f["bench"]["offline"]["inside_solvers"]["solvers_s"] = value
        text = _timings(f)
        assert ("exceeds the" in text) == (word == "exceeds")
        assert ("stays below the" in text) == (word == "stays below")


def test_the_timings_state_the_slowest_designs_and_the_reference_from_the_bench():
    import copy

    from softland.study.report import load

    files = load()
    f = copy.deepcopy(files)
    f["bench"].update({"slowest_atlas_designs": [
        {"id": "sobol_1", "dt": 0.1, "design_s": 130.4, "atlas_design_s": 300.0},
        {"id": "sobol_2", "dt": 0.2, "design_s": 90.0, "atlas_design_s": 200.0}],
        "reference": {"reference": "v1", "commit": "0123456789abcdef", "pairs": 3,
                      "speedup": 1.24, "new": {"total_s": 10.9},
                      "at_reference": {"total_s": 13.5}, "alpha_and_k_agree": False}})
    text = " ".join(_timings(f).split())
    assert "`sobol_1` (dt = 0.100 s) 130 s (300 s)" in text
    assert "`sobol_2` (dt = 0.200 s) 90 s (200 s)." in text
    assert "1.24x as fast" in text and "13.5 s against 10.9 s" in text
    assert "alpha* and k NOT equal" in text
    f["bench"].pop("slowest_atlas_designs"), f["bench"].pop("reference")
    text = _timings(f)
    assert "slowest atlas configurations" not in text and "Against revision" not in text


def test_the_peer_version_is_the_benchs_pin(tmp_path):
    """The report names the psy-taliro the bench installs: the one pin of its lock; a lock
    without it (or with two) is an error naming the file."""
    from softland.study.report_context import peer_version

    lock = tmp_path / "bench.lock"
    lock.write_text("numpy==2.0.0\npsy-taliro==9.1.0\nrtamt==1.0\n")
    assert peer_version(lock) == "9.1.0"
    lock.write_text("numpy==2.0.0\n")
    with pytest.raises(ValueError, match=r"bench\.lock"):
        peer_version(lock)
