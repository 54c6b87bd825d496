"""OpenMDAO's own command-line tools act on the DAIMYO outer problem, not an inner one."""

import base64
import json
import re
import subprocess
import sys
import zlib
from pathlib import Path

import daimyo_mdao.problems.daimyo_tailsitter as tailsitter
from daimyo_mdao.problems.tailsitter_architecture import outer_subsystem_names

SCRIPT = Path(tailsitter.__file__)
OPENMDAO = str(Path(sys.executable).with_name("openmdao"))


def _run(args, cwd):
    proc = subprocess.run([OPENMDAO, *args, str(SCRIPT)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def _n2_model(html: str) -> dict:
    """Decode the model data the N2 page embeds (zlib-compressed JSON in base64)."""
    found = re.search(r'var compressedModel = "([^"]+)"', html)
    assert found, "no model data in the N2 page"
    return json.loads(zlib.decompress(base64.b64decode(found.group(1))))


def test_openmdao_n2_shows_the_outer_problem(tmp_path):
    _run(["n2", "--no_browser", "-o", str(tmp_path / "n2.html")], tmp_path)
    html = (tmp_path / "n2.html").read_text()
    model = _n2_model(html)
    assert model["driver"]["name"] == "DaimyoBODriver"
    names = [c["name"] for c in model["tree"]["children"]]
    assert set(outer_subsystem_names()) <= set(names), names
    # the script stopped after the setup: no run folder was made
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n2.html"]


def test_openmdao_tree_shows_the_outer_problem(tmp_path):
    out = _run(["tree"], tmp_path)
    assert out.splitlines()[0].strip() == "Driver: DaimyoBODriver", out[:500]
    for name in ("geometry", "aero", "tuning", "flight", "up"):
        assert re.search(rf"\b{name}\b", out), name


def test_openmdao_list_pre_post_shows_the_outer_problem(tmp_path):
    out = _run(["list_pre_post"], tmp_path)
    # the outer model's reference-trajectory integrals feed no objective: post-optimisation
    assert "ocp_cruise.integral" in out, out[:500]
