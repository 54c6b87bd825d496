"""The documentation site builds with no warning, and the repository's metadata files.

The build runs Sphinx's Python API on a copy of ``docs/`` in a temporary folder
(warnings are errors, as ``make docs``), so nothing is written into the repository.
"""
import json
import re
import shutil
from pathlib import Path

import pytest
import yaml  # PyYAML: installed with myst-parser (the dev extra)
from sphinx.cmd.build import build_main

# myst-parser 5 touches an attribute Sphinx 9 deprecates; not this project's warning
pytestmark = pytest.mark.filterwarnings("ignore:.*BuildEnvironment.app.*is deprecated")

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"
PAPER_TITLE = ("Introducing DAIMYO: a first-time-right dynamic design architecture and its "
               "application to tail-sitter UAS development")
PAPER_AUTHORS = ("Wauters", "Lefebvre", "Degroote", "Couckuyt", "Crevecoeur")
KEY_CLASSES = (
    "daimyo_mdao.drivers.bo_driver.DaimyoBODriver",
    "daimyo_mdao.nesting.SubproblemComp",
    "daimyo_mdao.uncertainty.MonteCarloUPComp",
    "daimyo_mdao.components.geometry.comp.GeometryMassComp",
    "daimyo_mdao.components.aero.comp.AVLAeroComp",
    "daimyo_mdao.components.flight.emulator_comp.EmulatorComp",
    "daimyo_mdao.problems.evaluation.DesignEvaluationGroup",
    "daimyo_mdao.problems.problem_spec.ProblemSpec",
    "daimyo_mdao.problems.budget.Budget",
)
PAGES = ("index", "getting_started", "architecture", "own_drone", "scale", "results",
         "reproduction", "known_issues", "cli", "api", "changelog", "blocks/geometry",
         "blocks/aero", "blocks/trajectory", "blocks/flight", "blocks/prop_wash",
         "blocks/stall", "blocks/bo_driver")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("docs")
    src = root / "docs"
    shutil.copytree(DOCS, src, ignore=shutil.ignore_patterns("_build", "_generated", "api"))
    # the pages include ../CHANGELOG.md
    shutil.copy(REPO / "CHANGELOG.md", root / "CHANGELOG.md")
    out = root / "html"
    status = build_main(["-b", "html", "-W", "--keep-going", "-q",
                                      "-d", str(root / "doctrees"), str(src), str(out)])
    assert status == 0, "the documentation has warnings or errors (run make docs)"
    return out


def _text(site: Path, page: str) -> str:
    html = (site / f"{page}.html").read_text(encoding="utf-8")
    return " ".join(re.sub(r"<[^>]+>", " ", html).split())


def test_every_page_is_built(site):
    for page in PAGES:
        assert (site / f"{page}.html").is_file(), page


def test_api_reference_documents_the_key_classes(site):
    ids = " ".join((p.read_text(encoding="utf-8")) for p in (site / "api").glob("*.html"))
    for name in KEY_CLASSES:
        assert f'id="{name}"' in ids, name
    api = (site / "api.html").read_text(encoding="utf-8")
    for name in KEY_CLASSES:
        assert name.rsplit(".", 1)[1] in api


def test_architecture_page_lists_every_block_of_the_model(site):
    from daimyo_mdao.problems.tailsitter_architecture import architecture_for

    text = _text(site, "architecture")
    for name in architecture_for().block_names:
        assert name in text
    assert (site / "_images" / "xdsm.png").is_file()


def test_cli_reference_holds_every_subcommands_help(site):
    import argparse

    from daimyo_mdao.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = _text(site, "cli")
    for name in sub.choices:
        assert f"usage: daimyo {name}" in text


def test_pages_state_what_the_issue_asks(site):
    start = _text(site, "getting_started")
    assert "make run" in start and "make test" in start and "574 s" in start
    assert "summary.json" in start and "cases.sql" in start
    repro = _text(site, "reproduction")
    assert "0.8734" in repro and "6.079" in repro
    # the reference run's numbers, as results/paper/summary.json holds them
    summary = json.loads((REPO / "results" / "paper" / "summary.json").read_text())
    assert "results/paper" in repro and f"{summary['n_evaluations']} evaluations" in repro
    assert f"{summary['baseline']['mean']:.1f}" in repro
    table = repro[repro.index("here, baseline"):]       # the rendered table's rows
    for design in summary["pareto"]:
        row = table.split(f"here, {design['label']}")[1].split("here,")[0][:300]
        assert f"{design['mean']:.1f}" in row and f"{design['variance']:.1f}" in row
    wash = _text(site, "blocks/prop_wash")
    assert "prop_wash = true" in wash and "--prop-wash on|off" in wash
    assert "Descent through the own wake" in wash
    stall = _text(site, "blocks/stall")
    assert "stall = true" in stall and "--stall on|off" in stall and "K_D_attached" in stall
    issues = _text(site, "known_issues")
    assert "landing" in issues and "elevon" in issues
    assert "K_phi" in _text(site, "blocks/aero")
    assert PAPER_TITLE in _text(site, "index")


def test_license_is_the_apache_2_text():
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert "END OF TERMS AND CONDITIONS" in text
    assert 'license = { text = "Apache-2.0" }' in (REPO / "pyproject.toml").read_text()


def test_citation_cites_the_paper_as_it_states_itself():
    cff = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["license"] == "Apache-2.0" and cff["authors"] and cff["message"]
    paper = cff["preferred-citation"]
    assert " ".join(paper["title"].split()) == PAPER_TITLE
    assert tuple(a["family-names"] for a in paper["authors"]) == PAPER_AUTHORS
    import daimyo_mdao

    assert str(cff["version"]) == daimyo_mdao.__version__


def test_changelog_and_readme():
    log = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    assert log.startswith("# Changelog") and "## [Unreleased]" in log
    readme = " ".join((REPO / "README.md").read_text(encoding="utf-8").split())
    assert PAPER_TITLE in readme.replace("*", "")
    assert "make docs" in readme and all(a in readme for a in PAPER_AUTHORS)


def test_the_pictured_xdsm_is_the_models(tmp_path):
    # docs/_static/xdsm.png is rendered from xdsm/daimyo_xdsm.pdf, compiled from
    # xdsm/daimyo_xdsm.tikz: that file must be what the architecture draws today
    # (regenerate: python xdsm/make_xdsm.py with LaTeX, then
    # pdftoppm -png -r 110 -singlefile xdsm/daimyo_xdsm.pdf docs/_static/xdsm)
    from daimyo_mdao.problems.tailsitter_architecture import TAILSITTER_ARCHITECTURE
    from daimyo_mdao.xdsm import write_xdsm

    files = write_xdsm(TAILSITTER_ARCHITECTURE, tmp_path, name="daimyo_xdsm", build=False)
    assert files.tikz.read_text() == (REPO / "xdsm" / "daimyo_xdsm.tikz").read_text()
    png = (DOCS / "_static" / "xdsm.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
