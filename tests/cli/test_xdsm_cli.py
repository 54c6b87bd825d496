"""``daimyo xdsm`` and ``daimyo n2``."""

import base64
import json
import re
import shutil
import sys
import types
import zlib

import openmdao.api as om
import pytest

from daimyo_mdao import xdsm as xdsm_mod
from daimyo_mdao.cli import main
from daimyo_mdao.cli.n2 import PROBLEM_MODULE
from daimyo_mdao.problems.tailsitter_architecture import (
    TAILSITTER_ARCHITECTURE,
    outer_subsystem_names,
)


def test_xdsm_json_sources_only(tmp_path, capsys):
    out = tmp_path / "diagrams"
    assert main(["xdsm", "--out", str(out), "--no-pdf", "--json"]) == 0
    cap = capsys.readouterr()
    res = json.loads(cap.out)
    assert res["pdf"] is None
    assert res["blocks"] == list(TAILSITTER_ARCHITECTURE.block_names)
    tex = out / "daimyo_xdsm.tex"
    assert res["tex"] == str(tex) and tex.is_file()
    tikz = (out / "daimyo_xdsm.tikz").read_text()
    for name in TAILSITTER_ARCHITECTURE.block_names:
        assert f"({name})" in tikz
    assert (out / "diagram_styles.tex").is_file()


def test_xdsm_without_latex_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(xdsm_mod.shutil, "which", lambda name: None)
    assert main(["xdsm", "--out", str(tmp_path), "--name", "arch"]) == 0
    cap = capsys.readouterr()
    assert "pdflatex not found" in cap.err
    assert cap.out.split() == [str(tmp_path / f) for f in
                               ("arch.tex", "arch.tikz", "diagram_styles.tex")]


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex not installed")
def test_xdsm_pdf(tmp_path, capsys):
    assert main(["xdsm", "--out", str(tmp_path)]) == 0
    pdf = tmp_path / "daimyo_xdsm.pdf"
    assert str(pdf) in capsys.readouterr().out.split()
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_xdsm_bad_out_is_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["xdsm", "--out", str(blocker)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert blocker.read_text() == "x"


def test_n2_without_problem_module_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, PROBLEM_MODULE, None)   # import fails as if absent
    assert main(["n2", "--out", str(tmp_path / "n2.html")]) == 1
    err = capsys.readouterr().err
    assert "error: the assembled problem is not available" in err
    assert not (tmp_path / "n2.html").exists()


def test_n2_writes_html_of_the_built_problem(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("OPENMDAO_WORKDIR", str(tmp_path))
    fake = types.ModuleType(PROBLEM_MODULE)

    def build_problem(**_kwargs):
        prob = om.Problem(reports=False)
        for name in outer_subsystem_names():
            prob.model.add_subsystem(name, om.ExecComp("y = 2.0 * x"))
        return prob

    fake.build_problem = build_problem
    monkeypatch.setitem(sys.modules, PROBLEM_MODULE, fake)
    assert main(["n2", "--out", str(tmp_path / "model"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    html = tmp_path / "model.html"
    assert res == {"file": str(html)}
    text = html.read_text()
    assert "<html" in text.lower()
    # The model tree is embedded zlib-compressed and base64-encoded.
    packed = re.search(r'var compressedModel = "([^"]+)"', text).group(1)
    model = json.loads(zlib.decompress(base64.b64decode(packed)))
    names = [child["name"] for child in model["tree"]["children"]]
    assert [n for n in names if not n.startswith("_")] == list(outer_subsystem_names())
