"""Geometry and mass block against the paper's Table of variables.

Tolerances (issue 2): mass 0.5 %, lengths and area 2e-4 absolute, inertias 3 %.
The table prints four decimals, so 2e-4 covers rounding of both the inputs and
the printed outputs.
"""

import json
import math
import subprocess
import sys

import numpy as np
import openmdao.api as om
import pytest
from openmdao.utils.assert_utils import assert_check_partials

from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
    preset_design,
    validate_design,
)
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.resources import paper_tables

LENGTHS = ("x_cog", "y_cog", "z_cog", "lT_x", "lT_y", "ldelta_x", "ldelta_y", "S", "b", "c")
INERTIAS = ("I_xx", "I_yy", "I_zz")


@pytest.mark.parametrize("name", ["baseline", "design1"])
def test_paper_table_values(name):
    ref = paper_tables()["variables"][name]
    res = geometry_and_mass(preset_design(name), "paper")  # the paper's inertia convention
    assert res["m"] == pytest.approx(ref["m"], rel=5e-3)
    for k in LENGTHS:
        assert res[k] == pytest.approx(ref[k], abs=2e-4), k
    for k in INERTIAS:
        assert res[k] == pytest.approx(ref[k], rel=3e-2), k
    for k in ("I_xy", "I_xz", "I_yz"):
        assert res[k] == 0.0


def test_hand_calculation_baseline():
    # Closed form for linear panels: int c^2 dy = L (c0^2 + c0 c1 + c1^2) / 3.
    d = preset_design("baseline")
    def sq(c0, c1, length):
        return length * (c0**2 + c0 * c1 + c1**2) / 3
    half = sq(0.6, 0.3, 0.2) + sq(0.3, 0.15, 0.3)
    m = 1.0 + 2 * 100.0 * 0.1193 * half
    res = geometry_and_mass(d)
    assert res["m"] == pytest.approx(m, rel=1e-12)
    assert res["AR"] == pytest.approx(res["b"] ** 2 / res["S"], rel=1e-12)
    assert res["c"] == pytest.approx(res["S"] / res["b"], rel=1e-12)


def test_inertia_by_independent_quadrature():
    # Compare the exact Gauss rule with a dense trapezoidal integration of the same integrands.
    d = preset_design("design1")
    y = np.linspace(0.0, d["y_tip"], 20001)
    c = np.interp(y, [0, d["y_fus"], d["y_tip"]], [d["c_sym"], d["c_fus"], d["c_tip"]])
    x = np.interp(y, [0, d["y_fus"], d["y_tip"]], [0.0, d["x_fus"], d["x_tip"]])
    k = 100.0 * 0.1193
    ixx = k * np.trapezoid(c**2 * y**2, y)
    iyy = k * np.trapezoid(c**2 * (x + 0.4 * c - d["c_sym"] / 2) ** 2, y)
    res = geometry_and_mass(d, "paper")
    assert res["I_xx"] == pytest.approx(ixx, rel=1e-6)
    assert res["I_yy"] == pytest.approx(iyy, rel=1e-6)
    assert res["I_zz"] == pytest.approx(ixx + iyy, rel=1e-6)


def test_physical_model_is_heavier_in_inertia_and_symmetric_positive_definite():
    d = preset_design("baseline")
    paper = geometry_and_mass(d, "paper")
    phys = geometry_and_mass(d, "physical")
    assert phys["m"] == pytest.approx(paper["m"])
    # both halves + point masses: at least twice the one-half foam inertia
    assert phys["I_xx"] > 2 * paper["I_xx"]
    assert phys["I_yy"] > 2 * paper["I_yy"]
    tensor = phys["inertia"]
    assert np.allclose(tensor, tensor.T)
    assert np.all(np.linalg.eigvalsh(tensor) > 0)
    # perpendicular-axis theorem holds for the flat (z = 0) baseline: Izz = Ixx + Iyy
    assert phys["I_zz"] == pytest.approx(phys["I_xx"] + phys["I_yy"], rel=1e-9)


def test_physical_point_masses_by_hand():
    d = preset_design("baseline")
    phys = geometry_and_mass(d, "physical")
    y = np.linspace(0.0, d["y_tip"], 20001)
    c = np.interp(y, [0, d["y_fus"], d["y_tip"]], [d["c_sym"], d["c_fus"], d["c_tip"]])
    ixx = 2 * 100.0 * 0.1193 * np.trapezoid(c**2 * y**2, y) + 0.5 * 0.35**2
    assert phys["I_xx"] == pytest.approx(ixx, rel=1e-6)


def _problem(mass_model="physical", check_bounds=True):
    p = om.Problem(reports=False)
    comp = GeometryMassComp(mass_model=mass_model, check_bounds=check_bounds)
    p.model.add_subsystem("geom", comp, promotes=["*"])
    p.setup(force_alloc_complex=False)
    return p


@pytest.mark.parametrize("mass_model", ["paper", "physical"])
def test_partials(mass_model):
    # design 1 sits on the z_tip bound: the FD step must be allowed to cross it
    p = _problem(mass_model, check_bounds=False)
    d = preset_design("design1")
    for n in DESIGN_VARIABLE_NAMES:
        p.set_val(n, d[n], units="deg" if n.startswith("gamma") else None)
    p.run_model()
    data = p.check_partials(method="fd", step=1e-7, out_stream=None)
    assert_check_partials(data, atol=1e-5, rtol=1e-4)


def test_component_matches_function_and_converts_degrees():
    p = _problem()
    d = preset_design("design1")
    for n in DESIGN_VARIABLE_NAMES:
        p.set_val(n, d[n], units="deg" if n.startswith("gamma") else None)
    p.run_model()
    res = geometry_and_mass(d)
    assert p.get_val("m")[0] == pytest.approx(res["m"])
    assert p.get_val("twist", units="deg")[2] == pytest.approx(d["gamma_tip"])
    assert np.allclose(p.get_val("inertia"), res["inertia"])


@pytest.mark.parametrize(
    "change, match",
    [
        ({"c_tip": float("nan")}, "c_tip is not finite"),
        ({"y_tip": 0.7}, "y_tip=0.7 is outside"),
        ({"f_con": 0.9}, "f_con=0.9 is outside"),
    ],
)
def test_bad_design_refused(change, match):
    d = {**preset_design("baseline"), **change}
    with pytest.raises(BadInputError, match=match):
        validate_design(d)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"y_fus": 0.5, "y_tip": 0.5}, "y_fus .* must be < y_tip"),
        ({"c_fus": 0.0}, "c_fus must be a positive chord"),
        ({"c_sym": -0.1}, "c_sym must be a positive chord"),
        ({"f_con": 1.0}, r"f_con must lie in \(0, 1\)"),
        ({"f_con": 0.0}, r"f_con must lie in \(0, 1\)"),
    ],
)
def test_geometric_rules_apply_without_bounds(change, match):
    d = {**preset_design("baseline"), **change}
    with pytest.raises(BadInputError, match=match):
        validate_design(d, check_bounds=False)


def test_component_raises_analysis_error_naming_rule():
    p = _problem()
    p.set_val("y_tip", 0.9)
    with pytest.raises(om.AnalysisError, match="y_tip=0.9 is outside its bounds"):
        p.run_model()
    assert not math.isnan(p.get_val("m")[0])


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "daimyo_mdao.cli", *args],
                          capture_output=True, text=True, timeout=120)


def test_cli_json_contract():
    r = _cli("geometry", "--design", "baseline", "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    keys = "m x_cog y_cog z_cog lT_x lT_y ldelta_x ldelta_y I_xx I_yy I_zz I_xy I_xz I_yz S b c AR"
    assert set(obj) == set(keys.split())
    assert obj["m"] == pytest.approx(2.3764, rel=5e-3)


def test_cli_design_file_and_mass_model(tmp_path):
    f = tmp_path / "d.json"
    f.write_text(json.dumps(preset_design("design1")))
    r = _cli("geometry", "--design", str(f), "--json", "--mass-model", "physical")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["I_xx"] > 0.05


@pytest.mark.parametrize(
    "content, match",
    [
        ('{"c_sym": 0.6}', "missing design variable"),
        (None, "unknown design variable"),
        ("[1, 2]", "must hold a JSON object"),
        ("{not json", "not valid JSON"),
        (None, "nan"),
    ],
)
def test_cli_bad_design_files(tmp_path, content, match):
    f = tmp_path / "bad.json"
    if content is None and match == "unknown design variable":
        content = json.dumps({**preset_design("baseline"), "wing_area": 1.0})
    if content is None and match == "nan":
        content = json.dumps(preset_design("baseline")).replace("0.625", "NaN")
    f.write_text(content)
    r = _cli("geometry", "--design", str(f), "--json")
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert match.lower() in lines[0].lower()


def test_cli_unknown_preset_and_unreadable_file(tmp_path):
    r = _cli("geometry", "--design", "nonsense")
    assert r.returncode == 2 and r.stderr.startswith("error: unknown design preset")
    r = _cli("geometry", "--design", str(tmp_path / "missing.json"))
    assert r.returncode == 2 and r.stderr.startswith("error: cannot read design file")


def test_cli_version_and_help():
    r = _cli("--version")
    assert r.returncode == 0 and "daimyo-mdao" in r.stdout
    r = _cli("--help")
    assert r.returncode == 0 and "geometry" in r.stdout
