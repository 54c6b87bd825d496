"""XDSM writer and the model/diagram consistency check."""

import importlib
import re
import shutil

import openmdao.api as om
import pytest
from openmdao.core.driver import Driver

from daimyo_mdao import xdsm as xdsm_mod
from daimyo_mdao.architecture import Architecture, Block, DataFlow
from daimyo_mdao.problems.tailsitter_architecture import (
    TAILSITTER_ARCHITECTURE,
    outer_subsystem_names,
)
from daimyo_mdao.xdsm import check_model_matches, to_pyxdsm, write_xdsm

ARCH = TAILSITTER_ARCHITECTURE
HAVE_LATEX = shutil.which("pdflatex") is not None


# ---------------------------------------------------------------- writer

def test_tex_written_with_every_block_and_flow(tmp_path):
    files = write_xdsm(ARCH, tmp_path / "x", name="daimyo_xdsm", build=False)
    assert files.pdf is None
    for path in (files.tex, files.tikz, files.styles):
        assert path.is_file() and path.stat().st_size > 0
    tikz = files.tikz.read_text()
    for block in ARCH.blocks:
        assert re.search(rf"\\node \[[A-Za-z]+[^\]]*\] \({block.name}\)", tikz), block.name
    for flow in ARCH.flows:
        if flow.source is not None and flow.target is not None:
            assert f"({flow.source}-{flow.target})" in tikz
        elif flow.source is None:
            assert f"(output_{flow.target})" in tikz
        else:
            assert f"(left_output_{flow.source})" in tikz
    # pyXDSM styles from the block kinds
    assert r"\node [Optimization] (bo)" in tikz
    assert r"\node [SubOptimization] (tuning)" in tikz
    assert r"\node [Function] (geometry)" in tikz
    # The folder is self-contained: the styles are input from the local copy.
    assert r'\input{"diagram_styles"}' in tikz
    assert "site-packages" not in tikz and "site-packages" not in files.tex.read_text()
    assert r'\input{"daimyo_xdsm.tikz"}' in files.tex.read_text()
    assert r"\tikzstyle" in files.styles.read_text() or "tikzset" in files.styles.read_text()


def test_to_pyxdsm_counts():
    x = to_pyxdsm(ARCH)
    assert [s.node_name for s in x.systems] == list(ARCH.block_names)
    n_conn = sum(f.source is not None and f.target is not None for f in ARCH.flows)
    assert len(x.connections) == n_conn
    assert set(x.ins) == {f.target for f in ARCH.flows if f.source is None}
    assert set(x.left_outs) == {f.source for f in ARCH.flows if f.target is None}
    assert len(x.processes) == len(ARCH.process_chains)


def test_build_without_pdflatex_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(xdsm_mod.shutil, "which", lambda name: None)
    with pytest.raises(FileNotFoundError, match="pdflatex is not on PATH"):
        write_xdsm(ARCH, tmp_path, build=True)
    files = write_xdsm(ARCH, tmp_path, build=None)   # auto: sources only
    assert files.pdf is None and files.tex.is_file()


def test_bad_file_name(tmp_path):
    with pytest.raises(ValueError):
        write_xdsm(ARCH, tmp_path, name="a b/c", build=False)


@pytest.mark.skipif(not HAVE_LATEX, reason="pdflatex not installed")
def test_pdf_compiles(tmp_path):
    files = write_xdsm(ARCH, tmp_path, name="d", build=True)
    assert files.pdf is not None
    assert files.pdf.read_bytes()[:5] == b"%PDF-"
    assert files.pdf.stat().st_size > 10_000
    assert not (tmp_path / "d.log").exists()          # build files cleaned up


@pytest.mark.skipif(not HAVE_LATEX, reason="pdflatex not installed")
def test_pdflatex_failure_is_reported(tmp_path):
    bad = Architecture(blocks=(Block("a", r"\undefinedmacro", "function"),
                               Block("b", "B", "function")),
                       flows=(DataFlow("a", "b", "x"),))
    with pytest.raises(RuntimeError, match="pdflatex failed"):
        write_xdsm(bad, tmp_path, build=True)


# ---------------------------------------------------------------- model check

class DaimyoBODriver(Driver):
    """Stand-in with the class name the architecture expects."""


def _problem(names, driver=DaimyoBODriver, ivc=True):
    prob = om.Problem()
    if ivc:
        prob.model.add_subsystem("design_vars", om.IndepVarComp("c_sym", 0.6))
    for name in names:
        prob.model.add_subsystem(name, om.ExecComp("y = 2.0 * x"))
    prob.driver = driver()
    return prob


def test_matching_model():
    res = check_model_matches(ARCH, _problem(outer_subsystem_names()))
    assert res.ok, str(res)
    assert str(res) == "model matches diagram"


def test_missing_and_extra_subsystems_are_reported():
    names = [n for n in outer_subsystem_names() if n != "flight"] + ["postprocess"]
    res = check_model_matches(ARCH, _problem(names))
    assert not res.ok
    assert res.missing_in_model == ("flight",)
    assert res.missing_in_diagram == ("postprocess",)
    assert "flight" in str(res) and "postprocess" in str(res)


def test_wrong_order_is_reported():
    names = list(outer_subsystem_names())
    names[0], names[1] = names[1], names[0]
    res = check_model_matches(ARCH, _problem(names))
    assert not res.missing_in_model and not res.missing_in_diagram
    assert res.order is not None and not res.ok


def test_driver_is_checked():
    res = check_model_matches(ARCH, _problem(outer_subsystem_names(), driver=Driver))
    assert res.driver and "plain om.Driver" in res.driver
    res = check_model_matches(ARCH, _problem(outer_subsystem_names(),
                                             driver=om.ScipyOptimizeDriver))
    assert res.driver and "ScipyOptimizeDriver" in res.driver


def test_containers_and_setup_time_subsystems(tmp_path, monkeypatch):
    """A ParallelGroup around the missions is transparent; Group.setup children count."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("OPENMDAO_WORKDIR", str(tmp_path))
    names = outer_subsystem_names()
    missions = [n for n in names if n.startswith(("bc_", "ocp_"))]

    class Outer(om.Group):
        def setup(self):
            self.add_subsystem("geometry", om.ExecComp("y = x"))
            self.add_subsystem("aero", om.ExecComp("y = x"))
            par = self.add_subsystem("missions", om.ParallelGroup())
            for n in missions:
                par.add_subsystem(n, om.ExecComp("y = x"))
            for n in ("tuning", "flight", "up"):
                self.add_subsystem(n, om.ExecComp("y = x"))

    prob = om.Problem(Outer(), reports=False)
    prob.driver = DaimyoBODriver()
    res = check_model_matches(ARCH, prob)   # sets the problem up to see the subsystems
    assert res.ok, str(res)
    assert "missions" not in res.subsystems


def test_assembled_problem_matches_the_diagram():
    """The real outer model holds the diagram's blocks."""
    mod = importlib.import_module("daimyo_mdao.problems.daimyo_tailsitter")
    res = check_model_matches(ARCH, mod.build_problem())
    assert res.ok, str(res)
