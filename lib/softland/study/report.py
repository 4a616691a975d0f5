"""The reproduction report ``paper/report.md``, its appendices and the README's generated
blocks, from the data.

Every number in the report is read from a file the pipeline writes
(``figures/data/*.json``); the prose is ``paper/report.template.md`` and the appendices'
``paper/<name>.template.md`` (:data:`APPENDICES`), Jinja2 templates that read the facts of
:mod:`softland.study.report_context`; the verdicts come from :mod:`softland.study.claims`.
``python -m softland.study report`` (the last step of ``nox -s figures``) rewrites the
report, its appendices and the generated blocks of the README; the tests regenerate them
from the committed data and compare.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jinja2

from softland.study import claims, paths, report_context
from softland.study.paths import CASES as CASE_NAMES

DATA = paths.DATA
TEMPLATE = paths.REPORT_TEMPLATE
OUT = paths.REPORT
#: The report's appendices, each rendered from ``paper/<name>.template.md`` with the
#: report's environment and context into ``paper/<name>.md``: the ledger (the values the
#: paper does not give, the tolerances, the readings), the claim atlas in full, the four
#: controllers' table and the timings.
APPENDICES = ("ledger", "atlas", "baselines", "timings")
PAGES = {name: (paths.PAPER / f"{name}.template.md", paths.PAPER / f"{name}.md")
         for name in APPENDICES}
LEDGER_TEMPLATE, LEDGER = PAGES["ledger"]
ATLAS_TEMPLATE, ATLAS = PAGES["atlas"]
BASELINES_TEMPLATE, BASELINES = PAGES["baselines"]
TIMINGS_TEMPLATE, TIMINGS = PAGES["timings"]
README = paths.README
#: Blocks of the README that this module writes: name -> what fills it.
README_BLOCKS = ("headline", "claims", "session timings")

FILES = ("design", "montecarlo", "bench", "sessions", "atlas", "baselines", "unlanded", "case",
         "worst_case", "search_bench")


def load(data: Path = DATA) -> dict[str, dict | None]:
    """Every data file the report reads, by stem (None for a file not written yet)."""
    paths = {name: Path(data) / f"{name}.json" for name in FILES}
    out = {name: json.loads(p.read_text()) if p.exists() else None for name, p in paths.items()}
    # The atlas's progress before atlas.json is written: rows stored (of any code version).
    from softland.study import atlas

    out["atlas_progress"] = list(atlas.stored(Path(data) / "atlas_rows"))
    # The atlas's cases, if the pipeline drew them (which atlas row, and its Monte Carlo).
    out["cases"] = {}
    for name in CASE_NAMES[1:]:
        case = Path(data) / name
        out["cases"][name] = {key: json.loads((case / f"{key}.json").read_text())
                              for key in ("case", "montecarlo", "violations")
                              if (case / f"{key}.json").exists()} or None
    out["paper_like_case"] = out["cases"]["paper_like"]
    return out


def environment(directory: Path) -> jinja2.Environment:
    """The report's Jinja2 environment: a value the template names but the context lacks
    is an error (``StrictUndefined``), block tags take their own line's newline, and the
    context's number formats are filters (:data:`report_context.FILTERS`)."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(directory),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)
    env.filters.update(report_context.FILTERS)
    return env


# -- sections ----------------------------------------------------------------------------
#: The README's two commands; the report's timings list every session.
README_SESSIONS = ("figures", "tests")


def render(data: Path | dict = DATA, template: Path = TEMPLATE) -> str:
    """The report: the template with every placeholder filled from the data files.

    ``data`` is the data directory or what :func:`load` read from it.
    """
    files = data if isinstance(data, dict) else load(data)
    if files.get("design") is None or files.get("montecarlo") is None:
        raise FileNotFoundError(f"{data} lacks design.json or montecarlo.json: run "
                                "`nox -s figures` (python -m softland.study pipeline) first")
    values = report_context.context(files)
    return environment(Path(template).parent).get_template(Path(template).name).render(values)


def _marker(name: str) -> tuple[str, str]:
    return (f"<!-- begin generated: {name} (python -m softland.study report) -->",
            f"<!-- end generated: {name} -->")


def render_readme(readme: str, data: Path | dict = DATA) -> str:
    """The README with its generated blocks (the headline, the claims, the session
    timings) rewritten."""
    files = data if isinstance(data, dict) else load(data)
    d, mc, sessions = files["design"], files["montecarlo"], files["sessions"]
    macros = environment(paths.REPORT_TEMPLATE.parent).get_template("macros.md.j2").module
    found = claims.all_claims(d, mc) + claims.worst_case_claims(d, files.get("worst_case")) \
        if d and mc else []
    a = report_context.atlas_facts(files.get("atlas"), files.get("atlas_progress"),
                                   files.get("paper_like_case"), files.get("cases"))
    blocks = {
        "headline": str(macros.headline(found, report_context.worst_case_facts(
            files.get("worst_case"), mc), a, "paper/report.md")).strip() if d and mc
        else "(no results yet)",
        "claims": str(macros.readme_claims(found, a, "paper/report.md#the-claim-atlas")).strip()
        if d and mc
        else "(no results yet)",
        "session timings": str(macros.sessions_table(sessions, README_SESSIONS)).strip()
        if sessions
        else "(no session timings recorded yet)",
    }
    for name in README_BLOCKS:
        begin, end = _marker(name)
        head, sep, rest = readme.partition(begin)
        _, sep2, tail = rest.partition(end)
        if not (sep and sep2):
            raise ValueError(f"README lacks the markers {begin!r} ... {end!r}")
        readme = f"{head}{begin}\n{blocks[name]}\n{end}{tail}"
    return readme


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m softland.study report``."""
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--pages", type=Path, default=paths.PAPER,
                        help="directory the appendices (" + ", ".join(
                            f"{name}.md" for name in APPENDICES) + ") are written to")
    parser.add_argument("--readme", type=Path, default=README)


def command(args: argparse.Namespace) -> None:
    """``python -m softland.study report``: what the module docstring describes."""
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.pages.mkdir(parents=True, exist_ok=True)
    files = load()
    args.out.write_text(render(files))
    for template, page in PAGES.values():
        (args.pages / page.name).write_text(render(files, template))
    args.readme.write_text(render_readme(args.readme.read_text(), files))
