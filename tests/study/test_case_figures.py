"""The atlas's cases drawn side by side: each case's steps in order, every case run to
its end, a failure named with its case and command."""

from __future__ import annotations

import io
import sys
import threading

import pytest

from softland.study import case_figures, paths
from softland.study.case_figures import CaseFailedError, Step


def test_a_case_is_its_pipeline_then_its_notebooks_then_their_html(tmp_path):
    s = case_figures.steps("every_claim", tmp_path)
    assert s[0].argv[1:] == ("-m", "softland.study", "pipeline", "--case", "every_claim")
    assert [st.argv[-1] for st in s[1:4]] == list(case_figures.CASE_NOTEBOOKS)
    executed = [str(tmp_path / "every_claim" / f"{n}.ipynb")
                for n in ("fig1_rounding", "fig2_closed_loop", "fig3_inputs")]
    assert [st.argv[st.argv.index("--output") + 1] for st in s[1:4]] == executed
    assert s[4].argv[1:5] == ("-m", "nbconvert", "--to", "html") and \
        list(s[4].argv[5:]) == executed
    assert s[0].backend == "Agg" and {st.backend for st in s[1:]} == {
        case_figures.NOTEBOOK_BACKEND}


@pytest.mark.parametrize("force", [False, True])
def test_the_baseline_is_its_pipeline_the_baselines_then_its_notebooks(tmp_path, force):
    s = case_figures.steps("baseline", tmp_path, force=force)
    assert s[0].argv[1:] == ("-m", "softland.study", "pipeline", *(("--force",) * force))
    assert s[1].argv[1:] == ("-m", "softland.study", "baselines")
    notebooks = case_figures.BASELINE_NOTEBOOKS
    assert [st.argv[-1] for st in s[2:-1]] == list(notebooks)
    executed = [str(tmp_path / f"{nb.split('/')[-1][:-3]}.ipynb") for nb in notebooks]
    assert [st.argv[st.argv.index("--output") + 1] for st in s[2:-1]] == executed
    assert list(s[-1].argv[5:]) == executed  # the HTML, in figures/notebooks itself
    # The atlas's cases draw with the baseline's notebook commands, only --case differs.
    assert not any("--force" in st.argv for st in case_figures.steps("paper_like", tmp_path))


def test_the_figures_session_runs_every_notebook_of_the_notebooks_session_once():
    """nox -s figures: the baseline's chain, then the atlas notebook; together the six
    notebooks nox -s notebooks runs, in its order but the atlas's."""
    import ast
    from pathlib import Path

    tree = ast.parse((Path(__file__).parents[2] / "noxfile.py").read_text())
    values = {t.id: n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
              for t in n.targets if isinstance(t, ast.Name)}
    notebooks = ast.literal_eval(values["NOTEBOOKS"])
    atlas_nb = ast.literal_eval(values["ATLAS_NOTEBOOK"])
    assert [nb for nb in notebooks if nb != atlas_nb] == list(case_figures.BASELINE_NOTEBOOKS)
    assert atlas_nb in notebooks and atlas_nb not in case_figures.BASELINE_NOTEBOOKS


def test_the_cases_command_wants_the_baseline_for_force(capsys):
    from softland.study import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(["cases", "--force"])
    assert exit_.value.code == 2 and "--baseline" in capsys.readouterr().err


def test_a_failing_step_stops_its_case_and_names_case_command_and_output(tmp_path,
                                                                        monkeypatch):
    ran = tmp_path / "ran"
    script = [Step((sys.executable, "-c", "import os; print(os.environ['SOFTLAND_CASE'])")),
              Step((sys.executable, "-c", "import sys; print('boom'); sys.exit(3)")),
              Step((sys.executable, "-c", f"open({str(ran)!r}, 'w')"))]
    monkeypatch.setattr(case_figures, "steps", lambda name, html, force=False: script)
    with pytest.raises(CaseFailedError) as err:
        case_figures.draw("paper_like", tmp_path)
    text = str(err.value)
    assert text.startswith("case paper_like: -c import sys") and "exited with 3" in text
    assert "boom" in text and not ran.exists()


def test_every_case_runs_to_its_end_side_by_side_and_failures_are_raised_together():
    """Two workers: both cases are running at once (a barrier both must reach), a
    failing case does not stop the other, and every failure is in the error."""
    barrier = threading.Barrier(2, timeout=10)
    finished = []

    def run(name, html):
        barrier.wait()  # raises BrokenBarrierError if the cases did not overlap
        if name == "fig2_as_printed":
            raise CaseFailedError(f"case {name}: failed")
        finished.append(name)
        return {"case": name, "seconds": 0.0}

    out = io.StringIO()
    with pytest.raises(CaseFailedError, match="case fig2_as_printed: failed"):
        case_figures.draw_all(["paper_like", "fig2_as_printed"], 2, out=out, run=run)
    assert finished == ["paper_like"]
    assert "2/2 done" in out.getvalue()
    ok = case_figures.draw_all(["every_claim", "paper_like"], 2, out=io.StringIO(),
                               run=lambda n, h: (barrier.wait(), {"case": n})[1])
    assert [r["case"] for r in ok] == ["every_claim", "paper_like"]


def test_without_an_atlas_no_case_is_drawable(tmp_path, monkeypatch):
    monkeypatch.setattr(paths, "ATLAS", tmp_path / "atlas.json")
    names, why = case_figures.drawable()
    assert names == [] and set(why) == set(paths.CASES[1:])


def test_the_cases_command_refuses_no_worker(capsys):
    from softland.study import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(["cases", "--workers", "0"])
    assert exit_.value.code == 2 and "--workers" in capsys.readouterr().err
